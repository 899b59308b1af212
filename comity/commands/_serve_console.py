"""What ``comity serve`` prints on its console: who joins and leaves, episodes and their outcomes.

:class:`ServeConsole` is an :attr:`game_server.instance.Instance.watch` callback (set
on the lobby, so every instance gets it): one line per event, on stderr, e.g.::

    comity serve: i1: ann joined as player_0 (human)
    comity serve: i1: episode started
    comity serve: i1: episode over after 8.0 s (the scenario's end condition held):
        Robot (npc) reached its goal; ann (person) did not

(the last line is one line on the console).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from typing import Any, TextIO

__all__ = ["ServeConsole"]

_SEAT_WORDS = {
    "join": "joined as",
    "rejoin": "reconnected to",
    "drop": "dropped from (seat held)",
    "bye": "left",
    "expired": "did not come back to",
}


class ServeConsole:
    """Print an instance's events as lines (``watch(instance, event, detail)``).

    Args:
        out: where lines go (default ``sys.stderr`` at call time).
        prefix: put before every line.
    """

    def __init__(self, out: TextIO | None = None, prefix: str = "comity serve: ") -> None:
        self._out = out
        self.prefix = prefix

    def _say(self, text: str) -> None:
        out = self._out if self._out is not None else sys.stderr
        print(self.prefix + text, file=out, flush=True)

    def __call__(self, inst: Any, event: str, detail: Mapping[str, Any]) -> None:
        """Print one event of instance ``inst`` (``seat``, ``phase`` or ``ended``)."""
        iid = getattr(inst, "id", "?")
        if event == "seat":
            what = detail.get("what", "")
            name = detail.get("name") or "someone"
            words = _SEAT_WORDS.get(what, what)
            self._say(f"{iid}: {name} {words} {detail.get('seat')} ({detail.get('kind')})")
        elif event == "phase":
            if detail.get("step") == "start":
                self._say(f"{iid}: episode started (seed {getattr(inst, 'seed', '?')})")
            elif detail.get("step") in ("close", "stop"):
                self._say(f"{iid}: closed" + (" before its episode ended" if detail.get("step") == "stop" else ""))
        elif event == "ended":
            self._say(f"{iid}: {self.outcome_text(inst, detail.get('outcome'))}")

    @staticmethod
    def outcome_text(inst: Any, outcome: Any) -> str:
        """``episode over after 8.0 s (everyone reached their goal): Robot (npc) reached its goal; ...``."""
        from human_client.account import end_reason_text

        if not isinstance(outcome, Mapping):
            return "episode over (no outcome)"
        hz = float(getattr(getattr(inst, "config", None), "tick_hz", 0) or 0)
        ticks = outcome.get("ticks")
        when = f" after {float(ticks) / hz:.1f} s" if ticks is not None and hz > 0 else ""
        why = end_reason_text(outcome.get("reason"))
        agents = outcome.get("agents") if isinstance(outcome.get("agents"), Mapping) else {}
        parts = []
        for aid, a in agents.items():
            if isinstance(a, Mapping) and "goal_reached" in a:
                seat = (getattr(inst, "seats", None) or {}).get(aid)
                who = getattr(seat, "name", "") or a.get("name") or aid  # a person's own name, else the seat's
                parts.append(f"{who} ({a.get('role')}) {'reached its goal' if a['goal_reached'] else 'did not'}")
        return f"episode over{when} ({why})" + (": " + "; ".join(parts) if parts else "")
