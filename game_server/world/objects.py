"""Timed objects: doors, gates, counters and lights whose state changes on the model's events.

An object is in one of its declared states. Entering a state that has a timer draws
the delay of the timer's event from the event's distribution (with the world's
generator) and schedules the change for ``tick_entered + ticks_for(delay)``, where
:func:`ticks_for` rounds *up* to whole ticks (a change never happens before its
delay has elapsed). A counter that ``serves`` a region starts a service timer
(again a model event) for the agent standing there while it is in its service state.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from scenarios.world_spec import Delay, ObjectSpec

__all__ = ["TimedObject", "ticks_for"]


def ticks_for(seconds: float, tick_hz: float) -> int:
    """Whole ticks needed for ``seconds`` to elapse (at least 1)."""
    return max(1, math.ceil(seconds * tick_hz - 1e-9))


_RV: dict[int, tuple[Delay, object]] = {}


def draw_seconds(delay: Delay, rng: np.random.Generator) -> float:
    """One delay in seconds, ``delay.sample(rng, 1)`` (negative draws clip to 0).

    Delays of :mod:`planner.timing.delays` that sample through a frozen ``scipy.stats``
    distribution have it built once and reused (the same draws, without rebuilding
    the distribution every call). The others draw through their own ``sample``: a
    phase-type ``erlang_mixture`` picks a branch by its weights, then draws that
    branch's Erlang (``tests/scenarios/test_delay_erlang_mixture.py``).
    """
    hit = _RV.get(id(delay))
    if hit is None or hit[0] is not delay:
        rv = None
        try:
            from planner.timing.delays import Delay as PlannerDelay

            if isinstance(delay, PlannerDelay) and type(delay).sample is PlannerDelay.sample:
                rv = delay._rv()
        except (ImportError, NotImplementedError):  # pragma: no cover - a stand-in delay
            rv = None
        if len(_RV) > 1024:
            _RV.clear()
        hit = _RV[id(delay)] = (delay, rv)
    rv = hit[1]
    if rv is not None:
        return max(0.0, float(rv.rvs(size=1, random_state=rng)[0]))  # type: ignore[attr-defined]
    return max(0.0, float(np.asarray(delay.sample(rng, 1)).reshape(-1)[0]))


class TimedObject:
    """Runtime state of one object.

    Attributes:
        spec: its spec.
        id: its id.
        cells: flat cell indices it occupies.
        state: current state.
        entered_tick: tick it entered ``state``.
        fire_tick: tick its pending timer fires, or ``None``.
        timer_event: the event of the pending timer.
        delay_s: the delay drawn for the pending timer, in seconds.
        blocks: whether its cells are impassable in the current state.
        serving: agent index being served, or ``None``; ``serve_tick``/``serve_delay_s`` its timer.
    """

    __slots__ = (
        "spec",
        "id",
        "cells",
        "state",
        "entered_tick",
        "fire_tick",
        "timer_event",
        "delay_s",
        "blocks",
        "serving",
        "serve_tick",
        "serve_delay_s",
        "_timers",
    )

    def __init__(self, spec: ObjectSpec, cells: tuple[int, ...]) -> None:
        self.spec = spec
        self.id = spec.id
        self.cells = cells
        self._timers = {t.in_state: t for t in spec.timers}
        self.state = spec.initial
        self.entered_tick = 0
        self.fire_tick: int | None = None
        self.timer_event: str | None = None
        self.delay_s: float | None = None
        self.blocks = spec.initial in spec.blocking
        self.serving: int | None = None
        self.serve_tick: int | None = None
        self.serve_delay_s: float | None = None

    def enter(self, state: str, tick: int, rng: np.random.Generator, delays: Mapping[str, Delay], hz: float) -> None:
        """Enter ``state`` at ``tick`` and schedule its timer, if it has one."""
        self.state = state
        self.entered_tick = tick
        self.blocks = state in self.spec.blocking
        t = self._timers.get(state)
        if t is None:
            self.fire_tick = self.timer_event = self.delay_s = None
            return
        s = draw_seconds(delays[t.event], rng)
        self.delay_s = s
        self.timer_event = t.event
        self.fire_tick = tick + ticks_for(s, hz)

    def due(self, tick: int) -> str | None:
        """The state to change to at ``tick`` if the timer fires now, else ``None``."""
        if self.fire_tick is not None and self.fire_tick <= tick:
            return self._timers[self.state].to_state
        return None

    def to_dict(self, map_xy: Callable[[int], tuple[int, int]]) -> dict[str, Any]:
        """Snapshot entry: ``{id, kind, state, cells, timer_visible, [seconds_left]}``."""
        xy = map_xy
        d: dict[str, Any] = {
            "id": self.id,
            "kind": self.spec.kind,
            "state": self.state,
            "cells": [list(xy(c)) for c in self.cells],
            "timer_visible": self.spec.timer_visible,
        }
        return d

    def hash_tuple(self) -> tuple[object, ...]:
        """State for hashing."""
        return (self.id, self.state, self.entered_tick, self.fire_tick, self.serving, self.serve_tick)
