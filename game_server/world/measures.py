"""Per-agent outcomes and social measures, counted as the world ticks.

Per agent:

* ``ticks_blocked``: ticks in which one of its moves was stopped by another agent;
* ``ticks_blocking``: ticks in which it stopped another agent's move;
* ``collisions_attempted``: moves it asked for into a cell another agent held,
  wanted at the same time (and lost), or swapped with;
* ``personal_space_intrusions``: ticks in which its own move brought it within
  ``personal_space`` (Manhattan) of an agent that did not move that tick and was
  farther away before;
* ``bumps``: moves into walls or closed doors; ``moves``: moves made.

Per episode: ``deadlock`` (``deadlock_ticks`` consecutive ticks in which an agent whose
goal is still open was blocked by another and nobody moved) and ``ticks``.
"""

from __future__ import annotations

__all__ = ["Measures", "COUNTERS"]

COUNTERS = (
    "ticks_blocked",
    "ticks_blocking",
    "collisions_attempted",
    "personal_space_intrusions",
    "bumps",
    "moves",
)


class Measures:
    """Counters per agent (lists indexed by agent index) plus episode flags."""

    __slots__ = COUNTERS + ("deadlock", "stuck_ticks")

    ticks_blocked: list[int]
    ticks_blocking: list[int]
    collisions_attempted: list[int]
    personal_space_intrusions: list[int]
    bumps: list[int]
    moves: list[int]

    def __init__(self, n: int) -> None:
        for c in COUNTERS:
            setattr(self, c, [0] * n)
        self.deadlock = False
        self.stuck_ticks = 0

    def record_tick(self, blocked: list[tuple[int, int, int, str]]) -> None:
        """Count the blocks of one tick (``(agent, blocker, cell, reason)``)."""
        if not blocked:
            return
        seen_a: set[int] = set()
        seen_b: set[int] = set()
        for a, b, _c, _r in blocked:
            self.collisions_attempted[a] += 1
            if a not in seen_a:
                seen_a.add(a)
                self.ticks_blocked[a] += 1
            if b not in seen_b:
                seen_b.add(b)
                self.ticks_blocking[b] += 1

    def agent(self, i: int) -> dict[str, int]:
        """Counters of agent ``i``."""
        return {c: getattr(self, c)[i] for c in COUNTERS}

    def hash_tuple(self) -> tuple[object, ...]:
        """State for hashing."""
        return tuple(tuple(getattr(self, c)) for c in COUNTERS) + (self.deadlock, self.stuck_ticks)
