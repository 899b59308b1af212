"""The fixed-rate tick schedule of one instance.

Rules: tick *k* is due at ``start + k / hz`` against ``loop.time()`` (errors do not
accumulate); ``start`` is offset by a fraction of a period per instance (golden-ratio
spacing, so instances that start together still tick at evenly spread moments). A
tick that starts more than a quarter period late counts as late; one more than a
whole period late skips the schedule forward instead of bursting. The counts go to
a :class:`~game_server.seats.TickStats`.
"""

from __future__ import annotations

import asyncio

from game_server.seats import TickStats

__all__ = ["TickSchedule", "phase_offset"]

_GOLDEN: float = 0.6180339887498949


def phase_offset(instance_id: str) -> float:
    """The fraction of a period by which an instance's ticks are offset (from the digits of its id)."""
    number = int("".join(c for c in instance_id if c.isdigit()) or 0)
    return (number * _GOLDEN) % 1.0


class TickSchedule:
    """When the next tick is due, and how late each one started.

    Args:
        tick_hz: ticks a second.
        offset: fraction of a period to offset the start by (:func:`phase_offset`).
        stats: where late and skipped ticks are counted.
    """

    def __init__(self, tick_hz: float, offset: float, stats: TickStats) -> None:
        self.period = 1.0 / tick_hz
        self.offset = offset
        self.stats = stats
        self._start: float | None = None
        self._k = 0

    def begin(self, now: float) -> None:
        """Fix the schedule's start (``now`` plus the offset); tick 1 is due a period later."""
        self._start = now + self.offset * self.period
        self._k = 0

    async def wait_next(self, loop: asyncio.AbstractEventLoop) -> float:
        """Sleep until the next tick is due; count it late or skip ahead if it starts late.

        Args:
            loop: the running loop (its ``time()`` is the clock).

        Returns:
            How late the tick starts, in seconds (negative: early, which does not happen
            after a sleep but may on a coarse clock).

        Raises:
            RuntimeError: if :meth:`begin` was not called.
        """
        if self._start is None:
            raise RuntimeError("TickSchedule.begin() must be called before wait_next()")
        self._k += 1
        due = self._start + self._k * self.period
        delay = due - loop.time()
        if delay > 0:
            await asyncio.sleep(delay)
        late = loop.time() - due
        self.stats.max_late_s = max(self.stats.max_late_s, late)
        if late > self.period / 4:
            self.stats.late += 1
        if late > self.period:  # skip ahead rather than burst
            missed = int(late // self.period)
            self.stats.skipped += missed
            self._k += missed
        return late
