"""The load benchmark's accounting of late ticks against the stall meter's record."""

from __future__ import annotations

import pytest

from bench.load import classify_ticks, frozen_between

STALLS = [(10.0, 10.1), (20.0, 20.03), (30.0, 30.01)]


@pytest.mark.parametrize(
    ("a", "b", "frozen"),
    [
        (0.0, 5.0, 0.0),  # before every stall
        (9.9, 10.2, 0.1),  # covers the first whole
        (10.05, 10.5, 0.05),  # starts inside it
        (9.0, 20.01, 0.11),  # two of them, the second in part
        (30.005, 40.0, 0.005),
        (40.0, 50.0, 0.0),  # after the last
    ],
)
def test_frozen_between_sums_the_stall_time_inside_the_interval(a: float, b: float, frozen: float) -> None:
    assert frozen_between(STALLS, a, b) == pytest.approx(frozen)


def test_a_late_tick_is_explained_only_when_the_freeze_covers_its_lateness() -> None:
    ticks = [
        (5.0, 0.001),  # on time
        (10.12, 0.12),  # due at 10.0, the machine frozen 100 ms of its 120: explained
        (10.2, 0.15),  # due at 10.05, frozen 50 ms of 150: the server's own
        (15.0, 0.04),  # late with no freeze near: the server's own
        (20.04, 0.05),  # due at 19.99, frozen 30 of 50 ms: explained (20 ms is within 25)
    ]
    assert classify_ticks(ticks, STALLS, 0.025) == (4, 2)
    assert classify_ticks(ticks, [], 0.025) == (4, 0)
    assert classify_ticks(ticks, STALLS, 0.2) == (0, 0)
