"""Playback of a town log (``comity replay town.jsonl``): the whole town, one frame per ``positions`` line.

A frame draws every level of the town (as much of each as the terminal holds) with
everyone on it (``P`` people, ``N`` NPCs, ``x`` an occurrence's extras), a line per
level naming its zones and their status, and below, the town events and chat since
the previous frame. :class:`TownPlayback` has the interface ``comity replay``'s
player loop uses for session logs (:class:`human_client.playback.Playback`):
``step``, ``seek_tick``, ``faster``, ``at_end``, ``tick_hz``, ``screen``, ``plain_line``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from game_server.session_log import SessionLogContents
from game_server.town.town_log import TownLogContents
from human_client.render import ClientModel
from human_client.town_render import draw_level

__all__ = ["TownPlayback"]


def _event_text(rec: Mapping[str, Any]) -> str:
    """One line for an ``event`` or ``chat`` record."""
    if rec.get("kind") == "chat":
        return f"[{rec.get('tick')}] {rec.get('name')}: {rec.get('text')}"
    e = rec.get("event") or {}
    kind = e.get("type")
    if kind == "joined":
        what = f"{e.get('person')} joined ({e.get('role')}) at {e.get('level')} {tuple(e.get('cell') or ())}"
    elif kind == "left":
        what = f"{e.get('person')} left" + (f" in the middle of {e.get('zone')}" if e.get("zone") else "")
    elif kind == "occurrence_started":
        cast = ", ".join(f"{p} as {s}" for p, s in (e.get("cast") or {}).items())
        what = f"{e.get('zone')} #{e.get('number')} ({e.get('scenario')}) started: {cast}"
    elif kind == "occurrence_ended":
        what = f"{e.get('zone')} #{e.get('number')} ended ({e.get('reason')}), log {e.get('log')}"
    elif kind == "rode":
        what = f"{e.get('person')} rode {e.get('frm')} -> {e.get('to')}"
    else:
        what = f"{kind}: " + ", ".join(f"{k}={v}" for k, v in e.items() if k not in ("type", "tick"))
    return f"[{rec.get('tick')}] {what}"


@dataclass
class TownPlayback:
    """A town log being played back (frames are its ``positions`` lines).

    Attributes:
        town: the read log.
        index: the frame shown (-1: the start, before the first frame).
        speed: playback speed multiplier (1.0: the town's own pace).
        paused: whether playback is paused.
    """

    town: TownLogContents
    index: int = -1
    speed: float = 1.0
    paused: bool = False

    SPEEDS: ClassVar[tuple[float, ...]] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 64.0)

    @property
    def contents(self) -> SessionLogContents:
        """The raw log (``truncated``, ``footer``), as ``comity replay`` reads it."""
        return self.town.raw

    @property
    def tick_hz(self) -> float:
        """Frames a second of town time (the town's rate over the ticks between frames)."""
        h = self.town.header
        return float(h.get("tick_hz") or 1.0) / max(1, int(h.get("positions_every") or 1))

    @property
    def at_end(self) -> bool:
        """The last frame is shown."""
        return self.index >= len(self.town.positions) - 1

    def seek_tick(self, tick: int) -> None:
        """Show the first frame at or after town tick ``tick``."""
        for i, rec in enumerate(self.town.positions):
            if int(rec["tick"]) >= tick:
                self.index = i
                return
        self.index = len(self.town.positions) - 1

    def step(self, delta: int) -> None:
        """Move ``delta`` frames (negative: back), within the log."""
        self.index = max(-1, min(len(self.town.positions) - 1, self.index + delta))

    def faster(self, up: bool) -> None:
        """Next speed up (or down) in :attr:`SPEEDS`."""
        s = self.SPEEDS
        i = min(range(len(s)), key=lambda j: abs(s[j] - self.speed))
        self.speed = s[min(len(s) - 1, i + 1) if up else max(0, i - 1)]

    def current(self) -> Mapping[str, Any] | None:
        """The shown ``positions`` line (``None`` at the start)."""
        return self.town.positions[self.index] if self.index >= 0 else None

    def _ticks(self) -> tuple[int, int]:
        """The town ticks after the previous frame and up to the shown one."""
        hi = int(self.current()["tick"]) if self.index >= 0 else 0  # type: ignore[index]
        lo = int(self.town.positions[self.index - 1]["tick"]) if self.index > 0 else -1
        return lo, hi

    def happenings(self) -> list[str]:
        """The events and chat of the town ticks since the previous frame, one line each."""
        lo, hi = self._ticks()
        recs = [r for r in self.town.raw.records if r["kind"] in ("event", "chat") and lo < int(r["tick"]) <= hi]
        return [_event_text(r) for r in recs]

    def model(self) -> ClientModel:
        """A client model of the ground level (for the replay's help legend)."""
        levels = self.town.header.get("levels") or {}
        m = ClientModel(name="replay")
        m.map_rows = tuple(next(iter(levels.values()), ()))
        m.scenario = f"town {self.town.header.get('town')}"
        return m

    def _entities(self, level: str) -> list[dict[str, Any]]:
        rec = self.current() or {}
        ents = [
            {"id": p["id"], "pos": p["pos"], "role": p.get("role"), "glyph": "N" if p.get("role") == "npc" else "P"}
            for p in rec.get("people") or ()
            if p.get("level") == level
        ]
        ents += [
            {"id": f"{x.get('zone')}/{x.get('seat')}", "pos": x["pos"], "glyph": "x"}
            for x in rec.get("extras") or ()
            if x.get("level") == level
        ]
        return ents

    def _head(self) -> str:
        h = self.town.header
        n = len(self.town.positions)
        rec = self.current()
        if rec is None:
            return f"town {h.get('town')} seed {h.get('seed')}: {n} frames | space pause, n/p step, +/- speed, q quit"
        state = "paused" if self.paused else f"x{self.speed:g}"
        people = len(rec.get("people") or ())
        when = f"t={float(rec.get('time', 0)):.0f} s (tick {rec['tick']})"
        return f"town {h.get('town')} | {when} | frame {self.index + 1}/{n} {state} | {people} in town"

    def _zones_line(self, level: str) -> str:
        rec = self.current() or {}
        parts = []
        for z in rec.get("zones") or ():
            if z.get("level") != level:
                continue
            mark = f"#{z.get('occurrence')}" if z.get("status") == "active" else z.get("status")
            parts.append(f"{z.get('id')} {mark}")
        return f"{level}: " + ", ".join(parts)

    def screen(self, width: int, height: int) -> list[str]:
        """The frame: every level (cropped to fit), its zones' status, then what happened since the last frame.

        Returns:
            ``height`` strings of ``width`` characters.
        """
        levels: dict[str, list[str]] = dict(self.town.header.get("levels") or {})
        out = [self._head()]
        room = max(0, height - 1 - 4)  # keep a few rows for what happened
        for name, rows in levels.items():
            if room <= 1:
                break
            rows_h = min(len(rows), room - 1)
            out += draw_level(rows, self._entities(name), (), None, (0, 0, width, rows_h))
            out.append(self._zones_line(name))
            room -= rows_h + 1
        out += self.happenings()[-(height - len(out)) :] if height > len(out) else []
        out = [line[:width].ljust(width) for line in out[:height]]
        return out + [" " * width] * (height - len(out))

    def plain_line(self) -> str:
        """One ``--plain`` line for the shown frame: time, who is where, zones, what happened."""
        rec = self.current()
        if rec is None:
            h = self.town.header
            zones = ", ".join(z["id"] for z in h.get("zones") or ())
            levels = ", ".join(h.get("levels") or {})
            return f"start: town {h.get('town')} seed {h.get('seed')} levels {levels} zones {zones}"
        people = " ".join(f"{p['id']}@{p.get('level')}{tuple(p['pos'])}" for p in rec.get("people") or ())
        active = [f"{z['id']}#{z.get('occurrence')}" for z in rec.get("zones") or () if z.get("status") == "active"]
        parts = [f"tick {rec['tick']} t={float(rec.get('time', 0)):.0f}s", people or "nobody"]
        if active:
            parts.append("active " + ",".join(active))
        parts += self.happenings()
        return " | ".join(parts)
