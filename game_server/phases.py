"""Episode phases of an instance: an enum and its transition table.

Rules: the only way to change an instance's phase is :func:`next_phase`; an event that
is illegal in the current phase raises :class:`PhaseError` (our bug, never a client's).
"""

from __future__ import annotations

import enum
from typing import Final

__all__ = ["PHASES", "Phase", "PhaseError", "next_phase"]


class Phase(enum.IntEnum):
    """Episode phases of an instance."""

    WAITING = 0  #: seats still open; no ticks
    RUNNING = 1  #: ticking
    ENDED = 2  #: world done; questionnaire open
    CLOSED = 3  #: footer written; nothing more happens


#: (phase, event) -> next phase.
PHASES: Final[dict[tuple[Phase, str], Phase]] = {
    (Phase.WAITING, "start"): Phase.RUNNING,
    (Phase.WAITING, "stop"): Phase.CLOSED,
    (Phase.RUNNING, "end"): Phase.ENDED,
    (Phase.RUNNING, "stop"): Phase.CLOSED,
    (Phase.ENDED, "close"): Phase.CLOSED,
    (Phase.ENDED, "stop"): Phase.CLOSED,
    (Phase.CLOSED, "stop"): Phase.CLOSED,
}


class PhaseError(AssertionError):
    """An illegal phase transition: a bug in the server, never the client's fault."""


def next_phase(phase: Phase, event: str, who: str = "instance") -> Phase:
    """The phase after ``event`` in ``phase``.

    Args:
        phase: the current phase.
        event: ``start``, ``end``, ``close`` or ``stop``.
        who: named in the error (the instance id).

    Returns:
        The next phase.

    Raises:
        PhaseError: if ``event`` is illegal in ``phase``.
    """
    new = PHASES.get((phase, event))
    if new is None:
        raise PhaseError(f"{who}: event {event!r} is illegal in phase {phase.name}")
    return new
