"""Oracle people models: what a population really draws, written as a people-model file.

:func:`oracle_people_model` reads a population (:mod:`npc_agent.population_file`) and a
scenario and writes, in the people-model format of ``PEOPLE.md`` (``people_model: 1``),
the delays of the person events that the population's scripted players draw
themselves, and the intention priors the world draws from. A model compiled from it
plans with the population's own distributions: the upper reference of the experiment
(``bench/people_experiment.py``), against which a model fitted from logs is judged.

Which events: a model event owned by a person (``agent:`` in the model) whose seat's
scripted ``hesitation`` option names it (the lift passenger's ``passenger_exits``), or
its ``browse_for`` option (the queue's ``wanders_off_i``: drawn as it is, the type's own
delay else the world's). Per
person type its delay is ``hesitation * D`` with ``D`` the type's own delay for the
event (else the world's), plus ``(hesitation - 1)`` times one draw of the seat's
``extra_hesitation`` where it has one and ``hesitation > 1``; a type with
``hesitation: 0`` draws nothing and is written as one world tick. Several types give
a ``mixture`` by their weights. Scaling keeps the family (uniform, lognormal, gamma,
...); a sum with the extra hesitation is written as an ``empirical`` delay of 4000
seeded draws.

Walking is part of the delay where the convention walks around its hesitation: the
``lift_passenger`` walks to a cell by the door while it hesitates (the hesitation
runs from the episode's start) and then walks out; the event fires (the abstraction
reads ``passenger = outside``) when it reaches its goal region. So the oracle's delay
is, per type, ``max(H, walk in) + walk out`` in whole ticks, where ``H`` is the
hesitation above rounded up to ticks, each walk is its number of moves on the map at
one move every ``speed`` ticks (with the type's random phase), and is written as an
``empirical`` delay of 4000 seeded draws: a ``slow`` passenger (a move every third
tick) differs from the authored model by its walk alone, and the oracle says so.

What it leaves out, and says so in the file's ``fit.notes``: person events whose
timing emerges from walking on the grid (the bridge walker's arrival, the queue's
moves) rather than from one drawn delay keep the authored delay; a type's random
steps (``noise``) are not added to the walk.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from npc_agent.population_file import PersonType, Population
from planner.timing.delays import (
    Delay,
    Deterministic,
    Empirical,
    Erlang,
    Exponential,
    Gamma,
    LogNormal,
    Mixture,
    Uniform,
    Weibull,
)

__all__ = ["delay_spec", "lift_walk", "oracle_people_model", "scaled", "walk_ticks", "write_oracle"]

_MC_DRAWS = 4000


def _s(x: float) -> str:
    return f"{float(x):.6g} s"


def delay_spec(delay: Delay) -> dict[str, Any]:
    """A delay in the scenario language's delay syntax (times as ``"N s"``).

    Raises:
        ValueError: for a delay kind it cannot write.
    """
    if isinstance(delay, Deterministic):
        return {"dist": "deterministic", "value": _s(delay.value)}
    if isinstance(delay, Exponential):
        return {"dist": "exponential", "mean": _s(delay.mean())}
    if isinstance(delay, Uniform):
        return {"dist": "uniform", "low": _s(delay.low), "high": _s(delay.high)}
    if isinstance(delay, Erlang):
        return {"dist": "erlang", "k": int(delay.k), "mean": _s(delay.mean())}
    if isinstance(delay, Gamma | Weibull):
        return {"dist": delay.kind, "shape": float(delay.shape), "scale": _s(delay.scale)}
    if isinstance(delay, LogNormal):
        return {"dist": "lognormal", "mean": _s(delay.mean()), "cv": float(np.sqrt(delay.scv()))}
    if isinstance(delay, Empirical):
        return {"dist": "empirical", "samples": [_s(x) for x in delay.samples]}
    if isinstance(delay, Mixture):
        return {"dist": "mixture", "weights": list(delay.weights), "of": [delay_spec(c) for c in delay.components]}
    raise ValueError(f"cannot write a {type(delay).__name__} delay in the delay syntax")


def scaled(delay: Delay, factor: float) -> Delay:
    """``factor * X`` for a delay ``X`` (``factor > 0``), in the same family where it has one.

    Raises:
        ValueError: for a delay kind it cannot scale.
    """
    f = float(factor)
    if f == 1.0:
        return delay
    if isinstance(delay, Deterministic):
        return Deterministic(delay.value * f)
    if isinstance(delay, Exponential):
        return Exponential(delay.mean() * f)
    if isinstance(delay, Uniform):
        return Uniform(delay.low * f, delay.high * f)
    if isinstance(delay, Erlang):
        return Erlang(delay.k, delay.mean() * f)
    if isinstance(delay, Gamma | Weibull):
        return type(delay)(delay.shape, delay.scale * f)
    if isinstance(delay, LogNormal):
        return LogNormal(delay.mu + float(np.log(f)), delay.sigma)
    if isinstance(delay, Empirical):
        return Empirical(tuple(x * f for x in delay.samples))
    if isinstance(delay, Mixture):
        return Mixture(delay.weights, tuple(scaled(c, f) for c in delay.components))
    raise ValueError(f"cannot scale a {type(delay).__name__} delay")


def _type_delay(
    t: PersonType, seat: Any, event: str, world_delays: Mapping[str, Delay], tick_s: float, walk: tuple[int, int] | None
) -> Delay:
    """The delay a person of type ``t`` in ``seat`` really waits before ``event`` (module docstring).

    ``walk``: the moves to the door and out of the lift (:func:`lift_walk`), or ``None`` where the
    convention does not walk around its hesitation.
    """
    factor = t.params.hesitation
    if factor <= 0:
        out: Delay = Deterministic(tick_s)
    else:
        base = t.delays.get(event, t.delays.get("hesitation", world_delays[event]))
        out = scaled(base, factor)
        extra_name = seat.scripted.get("extra_hesitation")
        if extra_name is not None and factor > 1:
            extra = t.delays.get(extra_name, t.delays.get("extra_hesitation", world_delays[extra_name]))
            rng = np.random.default_rng([len(event), 12])
            draws = out.sample(rng, _MC_DRAWS) + (factor - 1.0) * np.maximum(extra.sample(rng, _MC_DRAWS), 0.0)
            out = Empirical(tuple(float(x) for x in np.sort(draws)))
    if walk is None:
        return out
    rng = np.random.default_rng([len(event), 13])
    hz = 1.0 / tick_s
    hes = out.sample(rng, _MC_DRAWS) if factor > 0 else np.zeros(_MC_DRAWS)
    ticks = [walk_ticks(_ticks(h, hz) if factor > 0 else 0, walk, t.params.speed, rng) for h in hes]
    return Empirical(tuple(float(x) * tick_s for x in np.sort(ticks)))


def _ticks(seconds: float, hz: float) -> int:
    """Whole ticks of a drawn hesitation, as the scripted player counts them (``ticks_for``, 0 for none)."""
    from game_server.world.objects import ticks_for

    return ticks_for(seconds, hz) if seconds > 0 else 0


def walk_ticks(hesitate: int, walk: tuple[int, int], speed: int, rng: np.random.Generator) -> int:
    """Ticks from the start until a ``lift_passenger`` of ``speed`` is out: ``walk = (in, out)`` moves.

    The player acts on ticks ``t`` with ``(t + offset) % speed == 0`` (``offset`` drawn in
    ``[0, speed)``), makes its ``in`` moves to the door at once, stands there while ``t <
    hesitate``, then makes its ``out`` moves; the event is seen after the tick of the last move.
    """
    speed = max(1, int(speed))
    offset = int(rng.integers(speed)) if speed > 1 else 0
    n_in, n_out = walk
    moves, t = 0, 0
    while True:
        if (t + offset) % speed == 0 and (moves < n_in or t >= hesitate):
            moves += 1
            if moves >= n_in + n_out:
                return t + 1
        t += 1


def lift_walk(spec: Any, sid: str, intention: str | None = None) -> tuple[int, int] | None:
    """The moves of a ``lift_passenger`` seat to a cell by the doorway and from there to its goal region.

    Args:
        spec: the world spec.
        sid: the seat.
        intention: the intention whose goal region it walks to (default: the first one
            whose goal is outside the seat's starting region).

    Returns:
        ``(in, out)`` moves, or ``None`` if the seat is no ``lift_passenger`` or has no such goal.
    """
    from game_server.world import World
    from game_server.world.maps import UNREACHABLE

    seat = spec.seats[sid]
    if seat.scripted.get("convention") != "lift_passenger":
        return None
    world = World(spec, 0)
    m = world.map
    start = world.agent(sid).cell
    doorway = m.regions[seat.scripted.get("doorway", "doorway")]
    for name, goal in seat.goals.items():
        if intention is not None and name != intention:
            continue
        region = getattr(goal, "region", None) or getattr(goal, "target", None)
        if region not in m.regions or start in m.regions[region]:
            continue
        cells = m.regions[region]
        ready = {c2 for c in doorway for c2 in m.step_to[c][1:5] if c2 >= 0 and c2 not in doorway and c2 not in cells}
        to_ready = m.field_to(frozenset(ready))
        n_in = int(to_ready[start])
        at = min(ready, key=lambda c: (m.distance_field(region)[c], c) if to_ready[c] == 0 else (UNREACHABLE, c))
        n_out = int(m.distance_field(region)[at])
        if n_in >= UNREACHABLE or n_out >= UNREACHABLE:
            return None
        return n_in, n_out
    return None


def oracle_people_model(population: Population, scenario: Any) -> dict[str, Any]:
    """The people model of what ``population`` really draws in ``scenario`` (module docstring).

    Args:
        population: the population.
        scenario: the loaded scenario (with a world section).

    Returns:
        The people-model file's data (``people_model: 1``, ``scenario``, ``content_hash``,
        ``population``, ``events``, ``priors``, ``fit``).

    Raises:
        ValueError: if the scenario has no world.
        scenarios.errors.ScenarioError: if the population does not fit the scenario.
    """
    spec = scenario.world
    if spec is None:
        raise ValueError(f"scenario {scenario.name!r} has no world: no population plays it")
    population.check(spec)
    people = {a.name for a in scenario.model.agents if a.kind == "person"}
    person_events = {e.name: e for e in scenario.model.events if e.agent in people}
    tick_s = 1.0 / float(spec.tick_hz)
    events: dict[str, Any] = {}
    written: list[str] = []
    for sid, seat in spec.seats.items():
        if seat.role != "person":
            continue
        types = population.for_seat(sid, seat.role).types
        for option in ("hesitation", "browse_for"):
            event = seat.scripted.get(option)
            if event not in person_events or event in events:
                continue
            if option == "hesitation":
                walk = lift_walk(spec, sid)
                delays = [_type_delay(t, seat, event, spec.delays, tick_s, walk) for t in types]
            else:  # drawn as it is, not scaled by the hesitation
                delays = [t.delays.get(event, t.delays.get(option, spec.delays[event])) for t in types]
            d = delays[0] if len(delays) == 1 else Mixture(tuple(t.weight for t in types), tuple(delays))
            events[event] = delay_spec(d)
            written.append(f"{event}: drawn by {sid} ({', '.join(f'{t.name} {t.weight:g}' for t in types)})")
            if option == "hesitation" and walk is not None:
                moves = f"{walk[0]} moves to the door, {walk[1]} out"
                written.append(f"{event}: with {sid}'s walk ({moves}) at each type's speed")
    kept = sorted(set(person_events) - set(events))
    priors = {var: dict(ispec.prior) for var, ispec in spec.intentions.items()}
    notes = written + [f"{e}: authored delay kept (its timing emerges from walking on the grid)" for e in kept]
    return {
        "people_model": 1,
        "scenario": scenario.name,
        "content_hash": scenario.content_hash,
        "population": population.name,
        "events": events,
        "priors": priors,
        "fit": {"oracle": True, "population_hash": population.content_hash, "notes": notes},
    }


def write_oracle(population: Population, scenario: Any, path: str | Path) -> Path:
    """Write :func:`oracle_people_model` as YAML to ``path`` (parent directories made).

    Raises:
        OSError: if the file cannot be written.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(yaml.safe_dump(oracle_people_model(population, scenario), sort_keys=False), encoding="utf-8")
    return p
