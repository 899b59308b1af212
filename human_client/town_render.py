"""Pure rendering of the town (``comity serve --town``): a client's view -> lines of text.

The town sends each person a viewport around them (``town_state``); the screen
shows as much of it as the terminal holds, centred on you (``@``), beside a panel
with the zone you are in or take part in (its encounter, your seat and that seat's
goal), your quest and who is near, above the log of local chat, notices and the
answers to ``look``. Any terminal from 80x24 up gets the whole layout; smaller ones
get the map and the log. No terminal, socket or clock here: the curses client, the
``--plain`` client and the town log's playback all draw with these functions.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

from game_server import protocol
from human_client.render import entity_glyph, object_glyph

__all__ = ["TownModel", "describe_town_state", "draw_level", "panel_lines", "render_town_screen"]

#: Columns of the side panel (wide terminals, then 80 columns and up).
_PANEL_WIDE: Final = 36
_PANEL: Final = 27
#: Rows the log keeps at least, below the map.
_MIN_LOG: Final = 5


@dataclass(slots=True)
class TownModel:
    """What a town client knows: the static levels, the latest state, and the log.

    Attributes:
        name: your display name.
        you: your town id.
        token: the reconnect token.
        town: the town's name.
        tick_hz: town ticks a second.
        levels: level -> static map rows.
        view: the viewport's width and height.
        chat_radius: who hears you.
        state: the latest ``town_state``.
        log: chat, notices and descriptions (newest last).
        status: the connection's status line.
    """

    name: str = ""
    you: str | None = None
    token: str | None = None
    town: str = ""
    tick_hz: float = 0.0
    levels: dict[str, tuple[str, ...]] = field(default_factory=dict)
    view: tuple[int, int] = (0, 0)
    chat_radius: int = 0
    state: protocol.TownState | None = None
    log: deque[str] = field(default_factory=lambda: deque(maxlen=300))
    status: str = "connecting"

    def apply(self, msg: protocol.ServerMessage) -> None:
        """Fold one server message into the model."""
        if isinstance(msg, protocol.TownWelcome):
            self.you, self.token, self.town, self.tick_hz = msg.player_id, msg.token, msg.town, msg.tick_hz
            self.levels, self.view, self.chat_radius = dict(msg.levels), msg.view, msg.chat_radius
            self.status = f"in {msg.town} as {msg.player_id}"
        elif isinstance(msg, protocol.TownState):
            self.state = msg
            self.log.extend(f"* {m}" for m in msg.messages)
        elif isinstance(msg, protocol.Chat):
            self.log.append(f"{msg.name}: {msg.text}" if msg.kind == "say" else f"* {msg.name} {msg.text}")
        elif isinstance(msg, protocol.Description):
            lines = msg.text.splitlines() or [msg.place]
            self.log.append(f"[look] {lines[0]}")
            self.log.extend(f"  {line}" for line in lines[1:])
        elif isinstance(msg, protocol.Error):
            self.log.append(f"! {msg.code}: {msg.message}")


def draw_level(
    rows: Sequence[str],
    entities: Iterable[Mapping[str, Any]],
    objects: Iterable[Mapping[str, Any]],
    you: str | None,
    window: tuple[int, int, int, int],
) -> list[str]:
    """The ``window`` ``(x0, y0, width, height)`` of a level, with its objects, people and you (``@``) drawn.

    Cells off the level are blank; entities and object cells outside the window are skipped.
    """
    x0, y0, w, h = window
    grid = [list((rows[y][x0 : x0 + w] if 0 <= y < len(rows) else "").ljust(w)) for y in range(y0, y0 + h)]

    def put(pos: Any, ch: str) -> None:
        try:
            x, y = int(pos[0]) - x0, int(pos[1]) - y0
        except (TypeError, ValueError, IndexError):
            return
        if 0 <= y < h and 0 <= x < w:
            grid[y][x] = ch

    for obj in objects:
        glyph = object_glyph(obj)
        if glyph:
            for cell in obj.get("cells") or ():
                put(cell, glyph)
    mine = None
    for ent in entities:
        if ent.get("id") == you:
            mine = ent
            continue
        put(ent.get("pos"), entity_glyph(ent))
    if mine is not None:
        put(mine.get("pos"), "@")
    return ["".join(r) for r in grid]


def _window(state: protocol.TownState, cols: int, rows: int) -> tuple[int, int, int, int]:
    """The part of the state's viewport that fits ``cols`` x ``rows``, centred on you."""
    vx, vy, vw, vh = state.view
    w, h = max(1, min(cols, vw)), max(1, min(rows, vh))
    x0 = min(max(vx, state.pos[0] - w // 2), vx + vw - w)
    y0 = min(max(vy, state.pos[1] - h // 2), vy + vh - h)
    return x0, y0, w, h


def panel_lines(model: TownModel) -> list[str]:
    """The side panel: where you are, your encounter and quest, who is near."""
    st = model.state
    if st is None:
        return [f"Town {model.town}", "(waiting for the town)"]
    out = [f"{model.town} - {st.level} ({st.pos[0]},{st.pos[1]})", f"tick {st.tick}"]
    z = st.zone
    if z:
        out.append(f"Zone: {z.get('id')} ({z.get('scenario')}, {z.get('status')})")
        if z.get("seat"):
            out.append(f"Encounter #{z.get('occurrence')}: you are {z.get('seat')}")
            if z.get("goal"):
                out.append(f"Goal: {z['goal']}")
    else:
        out.append("Zone: the streets")
    q = st.quest
    if q:
        out.append(f"Quest: {q.get('text')}" + (" (done)" if q.get("done") else ""))
        if q.get("step") and not q.get("done"):
            out.append(f"Next: {q['step']}")
    else:
        out.append("Quest: none")
    for o in st.objects:
        if o.get("seconds_left") is not None:
            out.append(f"{o.get('id')} ({o.get('zone')}): {o.get('state')} {float(o['seconds_left']):.0f}s")
    out.append("")
    out.append("Near:" if st.nearby else "Near: nobody")
    for n in st.nearby:
        out.append(f"{entity_glyph(n)} {n.get('name')} - {n.get('where')}")
    return out


def _fit(line: str, width: int) -> str:
    return line[:width].ljust(width)


def _wrap(lines: Iterable[str], width: int) -> list[str]:
    import textwrap

    out: list[str] = []
    for line in lines:
        out.extend(textwrap.wrap(line, max(8, width), subsequent_indent="  ") or [""])
    return out


def _log_window(log: list[str], width: int, rows: int) -> list[str]:
    """The log lines shown in ``rows`` rows: the newest, except that a ``look`` answer that came last
    and does not fit is shown from its title down (a small terminal cuts its end, not its head)."""
    recent = _wrap(log[-rows:], width)
    last = next((i for i in range(len(log) - 1, -1, -1) if log[i].startswith("[look] ")), None)
    if last is not None and all(x.startswith("  ") for x in log[last + 1 :]):
        look = _wrap(log[last:], width)
        if len(look) > rows:
            return look[:rows]
    return recent[-rows:]


def render_town_screen(model: TownModel, width: int, height: int, *, prompt: str | None = None) -> list[str]:
    """The whole town screen: map window and panel, the log, the status line.

    Args:
        model: the client's view.
        width: columns available.
        height: rows available.
        prompt: the line being typed (talk mode), above the status line.

    Returns:
        Exactly ``height`` strings of exactly ``width`` characters.
    """
    width, height = max(width, 20), max(height, 6)
    panel_w = _PANEL_WIDE if width >= 110 else _PANEL if width >= 80 else 0
    map_cols = width - panel_w - (1 if panel_w else 0)
    bottom = ([_fit("say> " + prompt, width)] if prompt is not None else []) + [
        _fit(f"{model.name} | {model.status} | arrows move  t talk  x look  ? help  q quit", width)
    ]
    body_rows = height - len(bottom)
    st = model.state
    map_rows_avail = max(1, body_rows - _MIN_LOG - 1)
    if st is not None:
        win = _window(st, map_cols, map_rows_avail)
        grid = draw_level(model.levels.get(st.level, ()), st.entities, st.objects, model.you, win)
    else:
        grid = ["(waiting for the town)"]
    panel = _wrap(panel_lines(model), panel_w) if panel_w else []
    top_rows = min(map_rows_avail, max(len(grid), min(len(panel), map_rows_avail)))
    top = []
    for i in range(top_rows):
        left = _fit(grid[i] if i < len(grid) else "", map_cols)
        top.append(left + (" " + _fit(panel[i] if i < len(panel) else "", panel_w) if panel_w else ""))
    log_rows = body_rows - len(top) - 1
    lines = top + ["-" * width]
    if log_rows > 0:
        lines += [_fit(m, width) for m in _log_window(list(model.log), width, log_rows)]
    while len(lines) < body_rows:
        lines.append(" " * width)
    return lines[:body_rows] + bottom


def describe_town_state(state: protocol.TownState) -> str:
    """One ``--plain`` line for a town state: tick, where you are, your zone and quest, who is near."""
    parts = [f"tick {state.tick}", f"{state.level} ({state.pos[0]},{state.pos[1]})"]
    z = state.zone
    if z:
        where = f"zone {z.get('id')} ({z.get('scenario')}, {z.get('status')})"
        if z.get("seat"):
            where += f" as {z['seat']}" + (f": {z['goal']}" if z.get("goal") else "")
        parts.append(where)
    if state.quest:
        parts.append(f"quest {state.quest.get('text')}" + (" (done)" if state.quest.get("done") else ""))
    if state.nearby:
        parts.append("near " + ", ".join(f"{n.get('name')} {n.get('where')}" for n in state.nearby))
    return " | ".join(parts)
