"""The questionnaire after an episode: which answers are valid, and when it is over.

Rules: only people (seats of kind ``human`` that someone took) are asked; a seat a
client took over from the NPC, a remote NPC and scripted players are never waited
for. The questionnaire is over when every person still connected (or held for
their grace period) has answered every item, or at the timeout.
"""

from __future__ import annotations

from typing import Any

from game_server.seats import InstanceConfig, JoinError, Seat

__all__ = ["Questionnaire"]


class Questionnaire:
    """The questionnaire of one instance.

    Args:
        config: the instance settings (its items and timeout).
        seats: the instance's :class:`~game_server.seating.SeatTable`.
    """

    def __init__(self, config: InstanceConfig, seats: Any) -> None:
        self.items = tuple(config.questionnaire)
        self.timeout_s = config.questionnaire_timeout_s
        self.seats = seats

    def check(self, item: str, value: int) -> None:
        """Check one answer against the items asked.

        Raises:
            JoinError: ``invalid`` for an item not asked or a value outside its scale
                (field names which).
        """
        spec = next((q for q in self.items if q["item"] == item), None)
        if spec is None:
            raise JoinError("invalid", f"field 'item': no questionnaire item {item!r}", "item")
        if not spec["min"] <= value <= spec["max"]:
            raise JoinError("invalid", f"field 'value': {value} is outside {spec['min']}..{spec['max']}", "value")

    def asked(self, seat: Seat) -> bool:
        """Whether this seat is asked the questionnaire (a person's seat)."""
        return seat in self.seats.people()

    def _names(self) -> set[str]:
        return {q["item"] for q in self.items}

    def all_answered(self) -> bool:
        """Every person still here (connected or held) has answered every item."""
        items = self._names()
        waiting = [s for s in self.seats.people() if s.member is not None or s.held_until is not None]
        return all(items <= s.answers.keys() for s in waiting)

    def reason(self) -> str:
        """``answered`` if every person answered everything, else ``participants_left``."""
        items = self._names()
        complete = all(items <= s.answers.keys() for s in self.seats.people())
        return "answered" if complete else "participants_left"
