"""Playing a session log back: a cursor over its ticks drawn with the client's renderer.

:class:`Playback` is pure: it turns each logged tick into the client's own
:class:`human_client.render.ClientModel` view plus the NPC's belief
(:func:`belief_lines`). The terminal loop (``comity replay``) only reads keys and
draws its lines. Checking a log by re-simulation is :mod:`game_server.replay`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from game_server import protocol
from game_server.analysis.metrics import intention_distribution
from game_server.session_log import SessionLogContents
from human_client.render import ClientModel, render_screen

__all__ = ["Playback", "belief_lines"]


def belief_lines(beliefs: Any, truth: Mapping[str, Any] | None = None, width: int = 20) -> list[str]:
    """Lines showing the NPC's belief as bars: ``*exit      0.82 ################``.

    Args:
        beliefs: the tick line's ``beliefs``: ``{npc_id: entry}`` where an entry is a
            policy controller's decision (``intentions: {var: {value: p}}``, ``goals:
            {person: {goal: p}}``, ``action``) or a plain ``{intention: p}``; or ``None``.
        truth: ``agent -> true intention`` (marked with ``*``).
        width: bar width for probability 1.

    Returns:
        Lines (empty without a belief).
    """
    if not isinstance(beliefs, Mapping):
        return []
    out: list[str] = []
    true_set = {str(v) for v in (truth or {}).values() if v is not None}

    def bars(dist: Mapping[str, float]) -> None:
        for intention, p in dist.items():
            pf = max(0.0, min(1.0, float(p)))
            mark = "*" if str(intention) in true_set else " "
            out.append(f"{mark}{str(intention)[:10]:<10} {float(p):4.2f} {'#' * int(round(pf * width))}")

    def sections(group: Any, title: Callable[[str], str]) -> bool:
        """Bars for each ``{name: distribution}`` of ``group``; whether it had any."""
        if not (isinstance(group, Mapping) and group):
            return False
        for name, dist in group.items():
            if isinstance(dist, Mapping):
                out.append(title(str(name)))
                bars(dist)
        return True

    for npc, entry in beliefs.items():
        if not isinstance(entry, Mapping):
            continue
        had_model = sections(entry.get("intentions"), lambda var: f"Belief of {npc} ({var}):")  # noqa: B023
        had_goals = sections(entry.get("goals"), lambda who: f"Goal tracker of {npc}, {who}:")  # noqa: B023
        if not had_model and not had_goals:
            dist = intention_distribution(entry)
            if dist:
                out.append(f"Belief of {npc}:")
                bars(dist)
        if "action" in entry:
            out.append(f" NPC action: {entry['action']}")
    if out and true_set:
        out.append("(* = true intention)")
    return out


@dataclass(slots=True)
class Playback:
    """A cursor over a log's ticks for playing it back.

    Attributes:
        contents: the log.
        index: the tick line shown (-1: the initial state from the header).
        speed: playback speed multiplier (1.0 = the logged tick rate).
        paused: whether playback is paused.
    """

    contents: SessionLogContents
    index: int = -1
    speed: float = 1.0
    paused: bool = False
    _lines: list[str] = field(default_factory=list)

    SPEEDS: ClassVar[tuple[float, ...]] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)

    @property
    def tick_hz(self) -> float:
        """The logged tick rate."""
        h = self.contents.header or {}
        return float(h.get("tick_hz") or 10.0)

    @property
    def at_end(self) -> bool:
        """The last tick is shown."""
        return self.index >= len(self.contents.ticks) - 1

    def seek_tick(self, tick: int) -> None:
        """Show the first tick line at or after ``tick`` (0 or less: the start)."""
        self.index = -1
        for i, rec in enumerate(self.contents.ticks):
            if int(rec.get("tick", 0)) >= tick:
                self.index = i if tick > 0 else -1
                return
        self.index = len(self.contents.ticks) - 1

    def step(self, delta: int) -> None:
        """Move ``delta`` ticks forward (negative: back), within the log."""
        self.index = max(-1, min(len(self.contents.ticks) - 1, self.index + delta))

    def faster(self, up: bool) -> None:
        """Next speed up (or down) in :attr:`SPEEDS`."""
        speeds = self.SPEEDS
        i = min(range(len(speeds)), key=lambda j: abs(speeds[j] - self.speed))
        self.speed = speeds[min(len(speeds) - 1, i + 1) if up else max(0, i - 1)]

    def truth(self) -> dict[str, Any]:
        """Each agent's true intention, from the footer's outcome (empty if missing)."""
        footer = self.contents.footer or {}
        agents = ((footer.get("outcome") or {}).get("agents")) or {}
        return {a: v.get("intention") for a, v in agents.items() if isinstance(v, Mapping)}

    def model(self) -> ClientModel:
        """The client's view of the shown tick."""
        header = self.contents.header or {}
        m = ClientModel(name="replay")
        m.map_rows = tuple(header.get("map") or ())
        m.scenario = str(header.get("scenario", ""))
        m.instance = str(header.get("instance", ""))
        m.tick_hz = self.tick_hz
        roles = {a: (s or {}).get("role", "?") for a, s in (header.get("seats") or {}).items()}
        agents = (((self.contents.footer or {}).get("outcome") or {}).get("agents")) or {}
        quests = [
            f"{a}: {(v.get('goal') or {}).get('text') or v.get('intention')}"
            for a, v in agents.items()
            if isinstance(v, Mapping) and v.get("role") == "person"
        ]
        m.quest = "; ".join(quests) or None
        shown = self.contents.ticks[: self.index + 1]
        for rec in shown[-8:]:
            for c in rec.get("chat") or ():
                who = c.get("from") or "?"
                m.log.append(f"[{rec.get('tick')}] {who}: {c.get('text', '')}")
        if self.index >= 0:
            rec = self.contents.ticks[self.index]
            positions = rec.get("positions") or {}
            ents = tuple(
                {"id": a, "pos": p, "role": roles.get(a, "?"), "glyph": "N" if roles.get(a) == "npc" else "P"}
                for a, p in positions.items()
            )
            m.state = protocol.State(int(rec.get("tick", 0)), None, ents, tuple(rec.get("objects") or ()))
        state = "paused" if self.paused else f"x{self.speed:g}"
        n = len(self.contents.ticks)
        extra = " (log cut)" if self.contents.truncated else ""
        m.status = f"tick line {self.index + 1}/{n}{extra} {state} | space pause, n/p step, +/- speed"
        return m

    def current(self) -> Mapping[str, Any] | None:
        """The shown tick line (``None`` at the start)."""
        return self.contents.ticks[self.index] if self.index >= 0 else None

    def screen(self, width: int, height: int) -> list[str]:
        """The whole replay screen: the client's screen with the belief beside the map.

        Args:
            width: columns.
            height: rows.

        Returns:
            ``height`` strings of ``width`` characters.
        """
        rec = self.current()
        bl = belief_lines(rec.get("beliefs") if rec else None, self.truth())
        map_w = max((len(r) for r in (self.contents.header or {}).get("map") or ()), default=0)
        base = render_screen(self.model(), width, height)
        if not bl:
            return base
        top = len((self.contents.header or {}).get("map") or ()) or len(bl)
        col = min(width - 1, max([map_w + 24, *(len(line.rstrip()) + 2 for line in base[:top])]))
        out = []
        for i, line in enumerate(base):
            if i < len(bl) and col < width:
                line = (line[:col].ljust(col) + " " + bl[i])[:width].ljust(width)
            out.append(line)
        return out

    def plain_line(self) -> str:
        """One ``--plain`` line for the shown tick: tick, actions, positions, events, belief."""
        rec = self.current()
        if rec is None:
            h = self.contents.header or {}
            return f"start: scenario {h.get('scenario')} seed {h.get('seed')} seats {', '.join(h.get('seats') or {})}"
        acts = " ".join(f"{a}={v}" for a, v in (rec.get("actions") or {}).items())
        pos = " ".join(f"{a}@{tuple(p)}" for a, p in (rec.get("positions") or {}).items())
        ev = ",".join(str(e.get("type")) for e in rec.get("events") or () if isinstance(e, Mapping))
        parts = [f"tick {rec.get('tick')}", acts, pos]
        if ev:
            parts.append(f"events {ev}")
        for c in rec.get("chat") or ():
            parts.append(f"{c.get('from')}: {c.get('text')}")
        beliefs = rec.get("beliefs")
        if isinstance(beliefs, Mapping):
            for npc, post in beliefs.items():
                if isinstance(post, Mapping) and all(not isinstance(v, Mapping) for v in post.values()):
                    parts.append(f"belief {npc} " + " ".join(f"{k}={float(v):.2f}" for k, v in post.items()))
        return " | ".join(parts)
