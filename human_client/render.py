"""Pure rendering: a client's view of the game -> lines of text.

Nothing here touches a terminal, a socket or a clock, so the same functions draw
the curses screen, print ``--plain`` lines, and draw replays of session logs
(``render_map`` over a logged tick's positions and objects).

The view a client keeps is a :class:`ClientModel`; :meth:`ClientModel.apply`
folds each server message into it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

from game_server import protocol

__all__ = [
    "START_LINE",
    "WAITING_LINE",
    "ClientModel",
    "describe_state",
    "entity_glyph",
    "object_glyph",
    "outcome_line",
    "quest_text",
    "render_map",
    "render_screen",
    "start_line",
    "study_lines",
    "timers_text",
]

#: Glyphs for object kinds and states, drawn over the map (the help screen's legend names them).
_OBJECT_GLYPHS: Final[dict[tuple[str, str], str]] = {
    ("door", "open"): "'",
    ("door", "closed"): "+",
    ("gate", "open"): "'",
    ("gate", "closed"): "|",
}


def object_glyph(obj: Mapping[str, Any]) -> str:
    """The glyph drawn for an object dict (its own ``glyph``, else by kind and state), or ``""``."""
    glyph = obj.get("glyph") or _OBJECT_GLYPHS.get((str(obj.get("kind")), str(obj.get("state"))))
    return str(glyph)[0] if glyph else ""


def entity_glyph(ent: Mapping[str, Any]) -> str:
    """The glyph drawn for an entity dict other than yourself (its ``glyph``, else ``N`` / ``P`` by role)."""
    return str(ent.get("glyph") or ("N" if ent.get("role") == "npc" else "P"))[0]


@dataclass(slots=True)
class ClientModel:
    """What a client knows: the map, the latest state, the quest and a message log.

    Attributes:
        name: the player's display name.
        map_rows: the map from ``welcome``.
        you: the avatar id (``None`` when observing).
        token: the reconnect token.
        instance: the instance id.
        scenario: the scenario name.
        tick_hz: ticks a second.
        state: the latest ``state`` (``None`` before the first).
        quest: the latest quest.
        log: recent chat and notices (newest last).
        status: connection status shown on the status line.
        ended: the ``episode_end`` message once it came.
        study: a study's consent and instructions from ``welcome`` (``None`` outside a study).
        waiting_start: the episode waits for every person's first action (``welcome.start_on_action``)
            and has not ticked yet.
        acted: this client has sent an action (so it only waits for the others).
        end_detail: the ``detail`` of the world's ``episode_ended`` event (``"lift_door closed"``).
    """

    name: str = ""
    map_rows: tuple[str, ...] = ()
    you: str | None = None
    token: str | None = None
    instance: str | None = None
    scenario: str = ""
    tick_hz: float = 0.0
    state: protocol.State | None = None
    quest: Any = None
    log: deque[str] = field(default_factory=lambda: deque(maxlen=200))
    status: str = "connecting"
    ended: protocol.EpisodeEnd | None = None
    study: Any = None
    waiting_start: bool = False
    acted: bool = False
    end_detail: str = ""

    def apply(self, msg: protocol.ServerMessage) -> None:
        """Fold one server message into the model."""
        if isinstance(msg, protocol.Welcome):
            self.map_rows, self.you, self.token = msg.map, msg.player_id, msg.token
            self.instance, self.scenario, self.tick_hz = msg.instance, msg.scenario, msg.tick_hz
            self.quest = msg.quest
            self.study = msg.study or self.study
            self.waiting_start = msg.start_on_action and msg.phase == "waiting" and msg.player_id is not None
            self.status = f"joined {msg.instance} as {msg.player_id or 'observer'} ({msg.phase})"
        elif isinstance(msg, protocol.State):
            self.state = msg
            if msg.tick > 0 and self.status.endswith("(waiting)"):
                self.status = self.status[: -len("(waiting)")] + "(running)"
            if msg.tick > 0:
                self.waiting_start = False
            if msg.quest is not None:
                self.quest = msg.quest
            for ev in msg.events:
                if isinstance(ev, Mapping) and ev.get("type") == "episode_ended":
                    self.end_detail = str(ev.get("detail") or "")
            self.log.extend(f"* {m}" for m in msg.messages)
        elif isinstance(msg, protocol.Chat):
            if msg.kind == "say":
                self.log.append(f"{msg.name}: {msg.text}")
            elif msg.kind == "emote":
                self.log.append(f"* {msg.name} {msg.text}")
            else:
                self.log.append(f"* {msg.text}")
        elif isinstance(msg, protocol.EpisodeEnd):
            self.ended = msg
            self.waiting_start = False
            self.log.append(f"* {outcome_line(msg.outcome, self.you)}")
        elif isinstance(msg, protocol.Error):
            self.log.append(f"! {msg.code}: {msg.message}")


#: What a person reads while the episode waits for their first action.
START_LINE: Final = "Press any move key (or . to wait) to start."
#: ... and once they acted, while it waits for the other people.
WAITING_LINE: Final = "Waiting for the other players to start..."


def start_line(model: ClientModel) -> str | None:
    """The line telling a person how the episode starts, or ``None`` once it runs (or outside start-on-action)."""
    if not model.waiting_start:
        return None
    return WAITING_LINE if model.acted else START_LINE


def _outcome_text(outcome: Any) -> str:
    if isinstance(outcome, Mapping):
        return ", ".join(f"{k}={v}" for k, v in outcome.items()) or "-"
    return str(outcome)


def render_map(
    map_rows: Sequence[str],
    entities: Iterable[Mapping[str, Any]],
    objects: Iterable[Mapping[str, Any]] = (),
    you: str | None = None,
) -> list[str]:
    """The map with objects and entities drawn on it.

    Args:
        map_rows: the map as ``welcome`` (or a log header) gives it.
        entities: entity dicts with ``id``, ``pos`` ``[x, y]``, optionally ``glyph`` and ``role``.
        objects: object dicts with ``kind``, ``state`` and ``cells`` (or ``pos``).
        you: the avatar drawn as ``@``.

    Returns:
        One string per map row (entities outside the map are skipped).
    """
    grid = [list(row) for row in map_rows]

    def put(pos: Any, ch: str) -> None:
        try:
            x, y = int(pos[0]), int(pos[1])
        except (TypeError, ValueError, IndexError, KeyError):
            return
        if 0 <= y < len(grid) and 0 <= x < len(grid[y]):
            grid[y][x] = ch

    for obj in objects:
        glyph = object_glyph(obj)
        if not glyph:
            continue
        for cell in obj.get("cells") or ([obj["pos"]] if "pos" in obj else []):
            put(cell, glyph)
    for ent in entities:
        if ent.get("id") == you:
            continue
        put(ent.get("pos"), entity_glyph(ent))
    for ent in entities:
        if ent.get("id") == you:
            put(ent.get("pos"), "@")
    return ["".join(row) for row in grid]


def study_lines(study: Any, width: int = 80) -> list[str]:
    """The consent and instruction screen of a study (``welcome.study``), wrapped to ``width``."""
    import textwrap

    if not isinstance(study, Mapping):
        return []
    out = [f"Study: {study.get('name') or ''}".rstrip(), ""]
    for title, key in (("Consent", "consent"), ("Instructions", "instructions")):
        text = str(study.get(key) or "").strip()
        if text:
            out.append(title)
            for para in text.split("\n"):
                out.extend(textwrap.wrap(para, max(20, width - 2)) or [""])
            out.append("")
    out.append("Press y (or Enter) to agree and play, q to leave.")
    return out


def outcome_line(outcome: Any, you: str | None) -> str:
    """One line on how the episode ended for ``you`` (from ``episode_end.outcome``)."""
    agents = outcome.get("agents") if isinstance(outcome, Mapping) else None
    mine = agents.get(you) if isinstance(agents, Mapping) and you is not None else None
    if not isinstance(mine, Mapping) or "goal_reached" not in mine:
        return f"Episode over: {_outcome_text(outcome)}"
    goal = quest_text(mine.get("goal"))
    verdict = "you made it" if mine["goal_reached"] else "you did not make it"
    return f"Episode over: {verdict} ({goal})."


def quest_text(quest: Any) -> str:
    """One line describing a quest dict (``text``, else ``goal``) or string."""
    if quest is None:
        return "(no quest)"
    if isinstance(quest, Mapping):
        return str(quest.get("text") or quest.get("goal") or _outcome_text(quest))
    return str(quest)


def timers_text(objects: Iterable[Mapping[str, Any]], tick_hz: float = 0.0) -> list[str]:
    """Lines for the objects whose state (and timer, when visible) a player can see."""
    out = []
    for obj in objects:
        line = f"{obj.get('id', obj.get('kind', '?'))}: {obj.get('state', '?')}"
        if obj.get("timer_visible") and obj.get("seconds_left") is not None:
            line += f" ({float(obj['seconds_left']):.1f}s)"
        out.append(line)
    return out


def _entity_at(state: protocol.State, agent: str | None) -> Mapping[str, Any] | None:
    return next((e for e in state.entities if e.get("id") == agent), None)


def describe_state(state: protocol.State, you: str | None) -> str:
    """One ``--plain`` line for a state: tick, your position, the others, objects."""
    parts = [f"tick {state.tick}"]
    me = _entity_at(state, you)
    if me is not None:
        parts.append(f"you {me.get('id')} at {tuple(me.get('pos', ()))}")
    others = [
        f"{e.get('name') or e.get('id')}({e.get('role', '?')}) at {tuple(e.get('pos', ()))}"
        for e in state.entities
        if e.get("id") != you
    ]
    if others:
        parts.append("others " + ", ".join(others))
    objs = timers_text(state.objects)
    if objs:
        parts.append("objects " + ", ".join(objs))
    return " | ".join(parts)


def _fit(line: str, width: int) -> str:
    return line[:width].ljust(width)


def _wrap(lines: Iterable[str], width: int) -> list[str]:
    """Each line wrapped to ``width`` (continuations indented two spaces); blank lines kept."""
    import textwrap

    out: list[str] = []
    for line in lines:
        out.extend(textwrap.wrap(line, max(8, width), subsequent_indent="  ", drop_whitespace=True) or [""])
    return out


#: The side panel goes below the map when fewer columns than this are left beside it.
_MIN_SIDE: Final = 24


def render_screen(
    model: ClientModel, width: int, height: int, *, prompt: str | None = None, banner: str | None = None
) -> list[str]:
    """The whole client screen: map and side panel, message log, status line.

    Every text (the quest, timers, the log) is wrapped to the columns it has, never cut;
    the side panel sits beside the map, or below it when the terminal is too narrow.

    Args:
        model: the client's view.
        width: columns available.
        height: rows available.
        prompt: a line being typed (talk mode), shown above the status line.
        banner: a line shown above the status line in place of the start line
            (``Episode over ...`` on the final frame).

    Returns:
        Exactly ``height`` strings of exactly ``width`` characters.
    """
    width, height = max(width, 20), max(height, 5)
    state = model.state
    if state is not None:
        grid = render_map(model.map_rows, state.entities, state.objects, model.you)
    else:
        grid = list(model.map_rows) or ["(waiting for the world)"]
    map_w = max((len(r) for r in grid), default=0)
    side = [f"Quest: {quest_text(model.quest)}", ""]
    if state is not None:
        side.append(f"Tick {state.tick}")
        side.extend(timers_text(state.objects, model.tick_hz))
        side.append("")
        for e in state.entities:
            mark = "@" if e.get("id") == model.you else entity_glyph(e)
            side.append(f"{mark} {e.get('name') or e.get('id')} ({e.get('role', '?')})")
    side_w = width - map_w - 2
    if side_w >= _MIN_SIDE:
        side = _wrap(side, side_w)
        top = []
        for i in range(max(len(grid), len(side))):
            left = grid[i] if i < len(grid) else ""
            right = side[i] if i < len(side) else ""
            top.append(left.ljust(map_w) + "  " + right)
    else:
        top = [*grid, *_wrap(side, width)]
    status = f"{model.name} | {model.scenario} {model.instance or ''} | {model.status} | ? help  q quit"
    start = banner if banner is not None else start_line(model)
    bottom = []
    if start is not None:
        bottom += _wrap([(">>> " + start) if banner is None else start], width)
    if prompt is not None:
        bottom += _wrap(["say> " + prompt], width)[-1:]
    bottom.append(status)
    reserved = len(bottom)
    log_rows = max(0, height - reserved - len(top) - 1)
    top = top[: height - reserved]
    lines = [_fit(t, width) for t in top]
    if log_rows > 0:
        lines.append("-" * width)
        recent = _wrap(list(model.log)[-log_rows:], width)[-(log_rows - 1) :] if log_rows > 1 else []
        lines.extend(_fit(m, width) for m in recent)
    while len(lines) < height - reserved:
        lines.append(" " * width)
    lines.extend(_fit(b, width) for b in bottom)
    return lines[-height:] if len(lines) > height else lines
