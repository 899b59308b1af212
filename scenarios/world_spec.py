"""The ``map:``, ``world:`` and ``grounding:`` sections of a scenario, as frozen records.

:func:`parse_world` reads those three sections of a :class:`~scenarios.source.YamlDoc`
and returns a :class:`WorldSpec`, or ``None`` when the file has no ``map:`` section.
Every problem raises a :class:`~scenarios.errors.ScenarioError` that names the file,
line, column and dotted field: ragged map rows and unknown glyphs name the map row's
own line; a missing spawn, an unknown region, an event the model does not declare or a
goal region that cannot be reached from the seat's spawn name the field that refers to
it. The three sections expand the model's indices first (:func:`expand_world_templates`:
``"player_{i-1}"``, ``"intent_{i}"``, ``for_each: i``), so a scenario with many
people writes each person once.

The schema, in brief (``docs/world.md`` has the full reference)::

    map:
      rows: |                 # one string per row; every row the same width
        #######
        #LLPLL#
        ###D###
        #..N..#
        #######
      legend:                 # glyph -> tile, or {tile, region, spawn}
        "#": wall
        L: {tile: lift, region: cabin}
        P: {tile: lift, region: cabin, spawn: passenger}
        D: {tile: door, region: doorway}
        N: {tile: floor, region: lobby, spawn: robot}
      regions:                # extra regions: {glyphs: "LP"}, {cells: [[x, y]]}, {rect: [x0, y0, x1, y1]}
        lobby: {glyphs: ".N"}
    world:
      tick_hz: 4
      max_seconds: 60         # or max_ticks
      objects:                # timed objects driven by the model's events
        lift_door: {kind: door, cells: doorway, states: [open, closed], initial: open,
                    blocking: [closed], timers: [{in: open, on: door_closes, to: closed}]}
      end: [{object: lift_door, state: closed}]
      intentions: {passenger_goal: {prior: {exit: 0.5, stay: 0.5}}}
      seats:
        npc_0: {role: npc, spawn: robot, goal: {region: cabin, check: end}, reward: {reached: 60, failed: -60}}
        player_0: {role: person, spawn: passenger, intention: passenger_goal,
                   goals: {exit: {region: lobby, check: end}, stay: {region: cabin, check: end}}}
    grounding:
      features: {door_open: {object_state: {object: lift_door, state: open}}}
      observations: {rules: [{when: {door_open: false}, symbol: ec}, {symbol: ps}],
                     noise: [{among: [px, ps], p: noise}]}
      actions: {move: {toward: cabin}, wait: stay}
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from scenarios.durations import DurationError, TimeBase, parse_duration
from scenarios.model_section import parse_delay
from scenarios.source import YamlDoc
from scenarios.templating import expand_indices, index_values
from scenarios.world_fields import FieldReader, show
from scenarios.world_grounding import (
    ActionGrounding,
    FeatureSpec,
    GroundingSpec,
    NoiseGroup,
    ObservationChannel,
    SymbolRule,
    parse_grounding,
)
from scenarios.world_map import TILES, LegendEntry, MapSpec, parse_map, reachable, region_name

__all__ = [
    "ActionGrounding",
    "Delay",
    "EndSpec",
    "FeatureSpec",
    "GoalSpec",
    "GroundingSpec",
    "IntentionSpec",
    "LegendEntry",
    "MapSpec",
    "NoiseGroup",
    "ObjectSpec",
    "ObservationChannel",
    "ROLES",
    "RewardSpec",
    "SeatSpec",
    "ServiceSpec",
    "SymbolRule",
    "TILES",
    "TimerSpec",
    "WorldSpec",
    "expand_world_templates",
    "parse_world",
]

Cell = tuple[int, int]


class Delay(Protocol):
    """What the world needs from a delay distribution (``planner.timing.delays``)."""

    def sample(self, rng: Any, size: int) -> Any:
        """``size`` delays in seconds drawn with ``rng``."""
        ...

    def mean(self) -> float:
        """The mean delay in seconds."""
        ...


#: Seat roles.
ROLES = ("npc", "person", "background")

_OBJECT_KINDS = ("door", "gate", "counter", "light")


@dataclass(frozen=True, slots=True)
class TimerSpec:
    """While the object is in state ``in_state``, after a delay of event ``event`` it goes to ``to_state``."""

    in_state: str
    event: str
    to_state: str


@dataclass(frozen=True, slots=True)
class ServiceSpec:
    """A counter serves the agent standing in ``region`` after a delay of ``event``, while in ``while_state``."""

    region: str
    event: str
    while_state: str


@dataclass(frozen=True, slots=True)
class ObjectSpec:
    """A timed object (door, gate, counter, light) on some cells."""

    id: str
    kind: str
    cells: tuple[Cell, ...]
    states: tuple[str, ...]
    initial: str
    blocking: frozenset[str]
    timers: tuple[TimerSpec, ...] = ()
    interact: Mapping[str, str] = field(default_factory=dict)
    serves: ServiceSpec | None = None
    timer_visible: bool = False


@dataclass(frozen=True, slots=True)
class GoalSpec:
    """A person's goal.

    Attributes:
        name: the intention value it belongs to (``exit``, ``stay``) or ``"goal"``.
        text: what the quest log tells the person.
        kind: ``"region"`` (be in ``target``), ``"served"`` (be served by counter ``target``)
            or ``"always"`` (nothing to do: the goal holds from the start).
        target: region name or counter object id.
        check: ``"reach"`` (done the first tick it holds) or ``"end"`` (judged when the episode ends).
    """

    name: str
    text: str
    kind: str
    target: str
    check: str = "reach"


@dataclass(frozen=True, slots=True)
class IntentionSpec:
    """An intention variable and its prior over values."""

    name: str
    prior: Mapping[str, float]


@dataclass(frozen=True, slots=True)
class RewardSpec:
    """Reward at the end for a goal reached / failed, plus a reward every tick."""

    reached: float = 0.0
    failed: float = 0.0
    per_tick: float = 0.0


@dataclass(frozen=True, slots=True)
class SeatSpec:
    """A seat: one agent slot of a role, with its spawn, goal(s) and reward.

    ``goal`` is a fixed goal; otherwise ``intention`` names an intention variable and
    ``goals`` maps each of its values to a goal. ``scripted`` holds options for the
    scripted controller of this seat (``convention: NAME``; ``hesitation`` and
    ``extra_hesitation``: a model event's name or an inline delay, replaced by the name
    it is registered under in ``WorldSpec.delays``).
    """

    id: str
    role: str
    name: str
    glyph: str
    spawn: str
    goal: GoalSpec | None = None
    intention: str | None = None
    goals: Mapping[str, GoalSpec] = field(default_factory=dict)
    reward: RewardSpec = RewardSpec()
    scripted: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class EndSpec:
    """The episode ends when object ``object`` is in state ``state``."""

    object: str
    state: str


@dataclass(frozen=True, slots=True)
class WorldSpec:
    """Everything the world needs from a scenario.

    Attributes:
        name: scenario name (file stem).
        file: the file it came from.
        map: the map.
        tick_hz: ticks a second.
        max_ticks: the episode is truncated after this many ticks.
        deadlock_ticks: ticks without progress (moves tried, none made, goals left) that count as deadlock.
        personal_space: Manhattan radius of personal space.
        objects: timed objects by id.
        seats: seats by id, in file order.
        intentions: intention variables by name.
        end: conditions that end the episode.
        grounding: the NPC's grounding.
        delays: the model's events (name -> delay) the world may use.
        parameters: the model's scalar parameters (``noise``...).
        end_on_goals: end the episode as soon as every goal holds.
    """

    name: str
    file: str
    map: MapSpec
    tick_hz: float
    max_ticks: int
    deadlock_ticks: int
    personal_space: int
    objects: Mapping[str, ObjectSpec]
    seats: Mapping[str, SeatSpec]
    intentions: Mapping[str, IntentionSpec]
    end: tuple[EndSpec, ...]
    grounding: GroundingSpec
    delays: Mapping[str, Delay]
    parameters: Mapping[str, float] = field(default_factory=dict)
    end_on_goals: bool = True


# --------------------------------------------------------------------------- helpers


# --------------------------------------------------------------------------- world


def _event(p: FieldReader, events: Mapping[str, Delay], value: Any, path: tuple) -> str:
    name = p.name(value, path, "event")
    if name not in events:
        known = ", ".join(sorted(events)) or "none"
        raise p.err(path, f"unknown event {name!r}: the model's events section declares {known}")
    return name


def _parse_object(
    p: FieldReader, mp: MapSpec, events: Mapping[str, Delay], oid: str, raw: Any, path: tuple
) -> ObjectSpec:
    o = p.mapping(raw, path, f"object {oid!r}")
    p.keys(o, path, ("kind", "cells", "states", "initial", "blocking", "timers", "interact", "serves", "timer_visible"))
    kind = o.get("kind")
    if kind not in _OBJECT_KINDS:
        raise p.err(path + ("kind",), f"object kind must be one of {', '.join(_OBJECT_KINDS)}, got {show(kind)}")
    if "cells" not in o:
        raise p.err(path, f"object {oid!r} needs 'cells' (a region name)")
    cells = mp.regions[region_name(p, mp, o["cells"], path + ("cells",))]
    states = p.names(o.get("states", ["open", "closed"]), path + ("states",), "states")
    initial = o.get("initial", states[0])
    if initial not in states:
        raise p.err(path + ("initial",), f"initial state {initial!r} is not one of {list(states)}")
    blocking_raw = o.get("blocking", ["closed"] if "closed" in states and kind in ("door", "gate") else [])
    blocking = frozenset(blocking_raw if isinstance(blocking_raw, list) else [blocking_raw])
    for s in blocking:
        if s not in states:
            raise p.err(path + ("blocking",), f"blocking state {s!r} is not one of {list(states)}")
    timers = []
    traw = o.get("timers", [])
    if not isinstance(traw, list):
        raise p.err(path + ("timers",), "timers must be a list of {in, on, to}")
    for i, t in enumerate(traw):
        tp = path + ("timers", i)
        t = p.mapping(t, tp, "timer")
        p.keys(t, tp, ("in", "on", "to"))
        for k in ("in", "on", "to"):
            if k not in t:
                raise p.err(tp, f"timer needs '{k}'")
        for k in ("in", "to"):
            if t[k] not in states:
                raise p.err(tp + (k,), f"state {t[k]!r} is not one of {list(states)}")
        timers.append(TimerSpec(t["in"], _event(p, events, t["on"], tp + ("on",)), t["to"]))
    seen = [t.in_state for t in timers]
    if len(seen) != len(set(seen)):
        raise p.err(path + ("timers",), "at most one timer per state")
    interact = {}
    if "interact" in o:
        ip = path + ("interact",)
        for a, b in p.mapping(o["interact"], ip, "interact").items():
            if a not in states or b not in states:
                raise p.err(ip + (a,), f"interact maps a state to a state of {list(states)}")
            interact[a] = b
    serves = None
    if "serves" in o:
        sp = path + ("serves",)
        s = p.mapping(o["serves"], sp, "serves")
        p.keys(s, sp, ("region", "on", "while"))
        if "region" not in s or "on" not in s:
            raise p.err(sp, "serves needs 'region' and 'on' (the service event)")
        wh = s.get("while", states[0])
        if wh not in states:
            raise p.err(sp + ("while",), f"state {wh!r} is not one of {list(states)}")
        serves = ServiceSpec(
            region_name(p, mp, s["region"], sp + ("region",)), _event(p, events, s["on"], sp + ("on",)), wh
        )
    tv = o.get("timer_visible", False)
    if not isinstance(tv, bool):
        raise p.err(path + ("timer_visible",), "timer_visible must be true or false")
    return ObjectSpec(oid, kind, cells, states, initial, blocking, tuple(timers), interact, serves, tv)


def _parse_goal(
    p: FieldReader, mp: MapSpec, objects: Mapping[str, ObjectSpec], name: str, raw: Any, path: tuple
) -> GoalSpec:
    g = p.mapping(raw, path, "goal")
    p.keys(g, path, ("text", "region", "served", "always", "check"))
    text = g.get("text", "")
    if not isinstance(text, str):
        raise p.err(path + ("text",), "text must be a string")
    check = g.get("check", "reach")
    if check not in ("reach", "end"):
        raise p.err(path + ("check",), f"check must be 'reach' or 'end', got {show(check)}")
    if g.get("always") is True and "region" not in g and "served" not in g:
        return GoalSpec(name, text, "always", "", check)
    if ("region" in g) == ("served" in g) or "always" in g:
        raise p.err(path, "a goal has exactly one of 'region' (be there), 'served' (a counter's id) or 'always: true'")
    if "region" in g:
        return GoalSpec(name, text, "region", region_name(p, mp, g["region"], path + ("region",)), check)
    cid = p.name(g["served"], path + ("served",), "counter")
    if cid not in objects or objects[cid].serves is None:
        raise p.err(path + ("served",), f"{cid!r} is not an object that serves (has 'serves:')")
    return GoalSpec(name, text, "served", cid, check)


def _goal_cells(mp: MapSpec, objects: Mapping[str, ObjectSpec], goal: GoalSpec) -> tuple[Cell, ...]:
    if goal.kind == "region":
        return mp.regions[goal.target]
    serves = objects[goal.target].serves
    assert serves is not None
    return mp.regions[serves.region]


def _parse_seat(
    p: FieldReader,
    mp: MapSpec,
    objects: Mapping[str, ObjectSpec],
    intentions: Mapping[str, IntentionSpec],
    events: Mapping[str, Delay],
    hz: float,
    sid: str,
    raw: Any,
    path: tuple,
) -> SeatSpec:
    s = p.mapping(raw, path, f"seat {sid!r}")
    p.keys(
        s, path, ("role", "name", "glyph", "spawn", "goal", "intention", "goals", "reward", "model_agent", "scripted")
    )
    role = s.get("role")
    if role not in ROLES:
        raise p.err(path + ("role",), f"role must be one of {', '.join(ROLES)}, got {show(role)}")
    name = s.get("name", sid)
    if not isinstance(name, str):
        raise p.err(path + ("name",), "name must be a string")
    glyph = s.get("glyph", {"npc": "N", "person": "P", "background": "b"}[role])
    if not isinstance(glyph, str) or len(glyph) != 1:
        raise p.err(path + ("glyph",), "glyph must be one character")
    if "spawn" not in s:
        raise p.err(path, f"seat {sid!r} needs a 'spawn' (a spawn point of the map legend)")
    spawn = p.name(s["spawn"], path + ("spawn",), "spawn")
    if spawn not in mp.spawns:
        known = ", ".join(sorted(mp.spawns)) or "none"
        raise p.err(path + ("spawn",), f"missing spawn {spawn!r}: no legend glyph marks it (the map has: {known})")
    goal = None
    goals: dict[str, GoalSpec] = {}
    intention = None
    if "goal" in s:
        goal = _parse_goal(p, mp, objects, "goal", s["goal"], path + ("goal",))
    if "intention" in s:
        intention = p.name(s["intention"], path + ("intention",), "intention")
        if intention not in intentions:
            raise p.err(
                path + ("intention",),
                f"unknown intention {intention!r} (world.intentions has: {', '.join(sorted(intentions)) or 'none'})",
            )
        gp = path + ("goals",)
        graw = p.mapping(s.get("goals"), gp, "goals (one per intention value)")
        for v in intentions[intention].prior:
            if v not in graw:
                raise p.err(gp, f"no goal for intention value {v!r}")
        for v, g in graw.items():
            if v not in intentions[intention].prior:
                raise p.err(gp + (v,), f"{v!r} is not a value of intention {intention!r}")
            goals[v] = _parse_goal(p, mp, objects, v, g, gp + (v,))
    if goal is not None and intention is not None:
        raise p.err(path, "a seat has either a fixed 'goal' or an 'intention' with 'goals', not both")
    # reachability: each goal region reachable from some spawn cell
    reach = reachable(mp.tiles, mp.spawns[spawn][0])
    checks = [(path + ("goal",), goal)] if goal else [(path + ("goals", v), g) for v, g in goals.items()]
    for gp, g in checks:
        if g.kind == "always":
            continue
        cells = _goal_cells(mp, objects, g)
        if not any(c in reach for c in cells):
            raise p.err(
                gp,
                f"unreachable goal: region {g.target!r} cannot be reached from spawn {spawn!r} "
                f"at {list(mp.spawns[spawn][0])}",
            )
    reward = RewardSpec()
    if "model_agent" in s:
        reward = _model_reward(p, s["model_agent"], path + ("model_agent",))
    if "reward" in s:
        rp = path + ("reward",)
        r = p.mapping(s["reward"], rp, "reward")
        p.keys(r, rp, ("reached", "failed", "per_tick"))
        reward = RewardSpec(*(p.number(r.get(k, 0.0), rp + (k,), k) for k in ("reached", "failed", "per_tick")))
    scripted = dict(p.mapping(s.get("scripted", {}), path + ("scripted",), "scripted"))
    for opt in ("hesitation", "extra_hesitation"):
        if opt in scripted:
            hp = path + ("scripted", opt)
            h = scripted[opt]
            if isinstance(h, dict):
                key = f"{sid}.{opt}"
                events[key] = parse_delay(p.doc, h, hp, TimeBase(tick_hz=hz))  # type: ignore[index]
                scripted[opt] = key
            else:
                _event(p, events, h, hp)
    return SeatSpec(sid, role, name, glyph, spawn, goal, intention, goals, reward, scripted)


def _model_reward(p: FieldReader, name: Any, path: tuple) -> RewardSpec:
    """``success``/``failure`` of agent ``name`` in the model section."""
    data = p.doc.data if isinstance(p.doc.data, dict) else {}
    model = data.get("model") if isinstance(data.get("model"), dict) else {}
    agents = model.get("agents") if isinstance(model.get("agents"), dict) else {}
    if name not in agents or not isinstance(agents[name], dict):
        raise p.err(path, f"model_agent {show(name)} is not in model.agents ({', '.join(agents) or 'none'})")
    a = agents[name]
    return RewardSpec(float(a.get("success", 0.0)), float(a.get("failure", 0.0)))


def _parameters(doc: YamlDoc) -> dict[str, float]:
    """Scalar model parameters: ``parameters: {noise: 0.2}`` or ``{noise: {value|default: 0.2}}``."""
    out: dict[str, float] = {}
    data = doc.data if isinstance(doc.data, dict) else {}
    raw = data.get("parameters")
    if isinstance(raw, dict):
        for k, v in raw.items():
            if isinstance(v, dict):
                v = v.get("value", v.get("default"))
            if isinstance(v, int | float) and not isinstance(v, bool):
                out[str(k)] = float(v)
    return out


def _seconds(p: FieldReader, value: Any, path: tuple, hz: float) -> float:
    """A number of seconds, or a duration string (``"60 s"``, ``"40 ticks"``)."""
    if isinstance(value, str):
        try:
            return float(parse_duration(value, TimeBase(tick_hz=hz)))
        except DurationError as e:
            raise p.err(path, str(e)) from None
    return p.number(value, path, path[-1], positive=True)


def _parse_world_section(p: FieldReader, mp: MapSpec, events: Mapping[str, Delay], raw: Any) -> dict[str, Any]:
    path: tuple = ("world",)
    w = p.mapping(raw, path, "world")
    p.keys(
        w,
        path,
        (
            "tick_hz",
            "max_seconds",
            "max_ticks",
            "deadlock_seconds",
            "personal_space",
            "objects",
            "end",
            "end_on_goals",
            "intentions",
            "seats",
        ),
    )
    end_on_goals = w.get("end_on_goals", True)
    if not isinstance(end_on_goals, bool):
        raise p.err(path + ("end_on_goals",), "end_on_goals must be true or false")
    top = p.doc.data.get("tick_hz") if isinstance(p.doc.data, dict) else None
    hz = p.number(w.get("tick_hz", top if top is not None else 4), path + ("tick_hz",), "tick_hz", positive=True)
    if top is not None and "tick_hz" in w and float(top) != hz:
        raise p.err(path + ("tick_hz",), f"world.tick_hz {hz:g} differs from the scenario's tick_hz {top}")
    if "max_ticks" in w:
        max_ticks = int(p.number(w["max_ticks"], path + ("max_ticks",), "max_ticks", minimum=1))
    else:
        max_ticks = math.ceil(_seconds(p, w.get("max_seconds", 60), path + ("max_seconds",), hz) * hz)
    deadlock_ticks = math.ceil(_seconds(p, w.get("deadlock_seconds", 10), path + ("deadlock_seconds",), hz) * hz)
    personal = int(p.number(w.get("personal_space", 1), path + ("personal_space",), "personal_space", minimum=0))
    objects: dict[str, ObjectSpec] = {}
    if "objects" in w:
        op = path + ("objects",)
        for oid, o in p.mapping(w["objects"], op, "objects").items():
            objects[oid] = _parse_object(p, mp, events, oid, o, op + (oid,))
    end = []
    eraw = w.get("end", [])
    if isinstance(eraw, dict):
        eraw = [eraw]
    if not isinstance(eraw, list):
        raise p.err(path + ("end",), "end must be a list of {object, state}")
    for i, e in enumerate(eraw):
        ep = path + ("end", i)
        e = p.mapping(e, ep, "end condition")
        p.keys(e, ep, ("object", "state"))
        oid = e.get("object")
        if oid not in objects:
            raise p.err(ep + ("object",), f"unknown object {show(oid)} (world.objects has: {', '.join(objects)})")
        if e.get("state") not in objects[oid].states:
            raise p.err(ep + ("state",), f"state {show(e.get('state'))} is not one of {list(objects[oid].states)}")
        end.append(EndSpec(oid, e["state"]))
    intentions: dict[str, IntentionSpec] = {}
    if "intentions" in w:
        ip = path + ("intentions",)
        for name, spec in p.mapping(w["intentions"], ip, "intentions").items():
            sp = ip + (name,)
            spec = p.mapping(spec, sp, f"intention {name!r}")
            p.keys(spec, sp, ("prior",))
            prior_raw = p.mapping(spec.get("prior"), sp + ("prior",), "prior (value -> probability)")
            prior = {v: p.number(q, sp + ("prior", v), "probability", minimum=0.0) for v, q in prior_raw.items()}
            total = sum(prior.values())
            if not prior or abs(total - 1.0) > 1e-6:
                raise p.err(sp + ("prior",), f"prior probabilities must sum to 1, they sum to {total:g}")
            intentions[name] = IntentionSpec(name, prior)
    if "seats" not in w:
        raise p.err(path, "world needs 'seats' (at least one npc or person)")
    seats: dict[str, SeatSpec] = {}
    sp = path + ("seats",)
    for sid, s in p.mapping(w["seats"], sp, "seats").items():
        seats[sid] = _parse_seat(p, mp, objects, intentions, events, hz, sid, s, sp + (sid,))
    if not seats:
        raise p.err(sp, "world.seats is empty")
    return dict(
        end_on_goals=end_on_goals,
        tick_hz=hz,
        max_ticks=max_ticks,
        deadlock_ticks=deadlock_ticks,
        personal_space=personal,
        objects=objects,
        end=tuple(end),
        intentions=intentions,
        seats=seats,
    )


# --------------------------------------------------------------------------- templates

_SECTIONS = ("map", "world", "grounding")
_OFFSET_OPEN, _OFFSET_SEP, _OFFSET_CLOSE = "\x00", "\x01", "\x02"
_OFFSET_DONE = re.compile("\x00([^\x01]*)\x01([+-][0-9]+)\x02")


def _rewrite(doc: YamlDoc, fn: Callable[[str, tuple], str]) -> YamlDoc:
    """Apply ``fn(text, path)`` to every key and text value of the world sections (marks follow the keys)."""
    marks = {k: v for k, v in doc.marks.items() if not (k and k[0] in _SECTIONS)}

    def walk(node: Any, src: tuple, dst: tuple) -> Any:
        if src in doc.marks:
            marks[dst] = doc.marks[src]
        if isinstance(node, dict):
            return {fn(k, src + (k,)): walk(v, src + (k,), dst + (fn(k, src + (k,)),)) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v, src + (i,), dst + (i,)) for i, v in enumerate(node)]
        return fn(node, src) if isinstance(node, str) else node

    data = {k: walk(v, (k,), (k,)) if k in _SECTIONS else v for k, v in doc.data.items()}
    return YamlDoc(file=doc.file, data=data, marks=marks)


def expand_world_templates(doc: YamlDoc) -> YamlDoc:
    """Expand the model's indices (``model.indices``) in the ``map:``, ``world:`` and ``grounding:`` sections.

    As in the model (:mod:`scenarios.templating`), a key holding ``{i}`` is written once
    per value of index ``i`` and a list item with ``for_each: i`` once per value. Here a
    numeric index may also carry an offset, ``{i-1}`` or ``{i+1}``, so that person
    ``i = 1..people`` can sit in seat ``player_{i-1}``.

    Args:
        doc: the scenario, parameters substituted and the model already expanded.

    Returns:
        The document with its world sections expanded (the same object if the model has no indices).

    Raises:
        ScenarioError: if an index is malformed, a replicated key collides with another,
            ``for_each`` names an unknown index, or an offset is put on a value that is not a number.
    """
    data = doc.data if isinstance(doc.data, dict) else {}
    model = data.get("model")
    raw = model.get("indices") if isinstance(model, dict) else None
    if not isinstance(raw, dict) or not raw or not any(k in data for k in _SECTIONS):
        return doc
    indices = {str(ix): index_values(doc, r, ("model", "indices", ix)) for ix, r in raw.items()}
    names = "|".join(re.escape(ix) for ix in indices)
    offset = re.compile(r"\{(" + names + r")\s*([+-])\s*([0-9]+)\}")

    def mark(text: str, path: tuple) -> str:
        return offset.sub(lambda m: f"{_OFFSET_OPEN}{{{m[1]}}}{_OFFSET_SEP}{m[2]}{m[3]}{_OFFSET_CLOSE}", text)

    def apply(text: str, path: tuple) -> str:
        def shift(m: re.Match) -> str:
            try:
                return str(int(m[1]) + int(m[2]))
            except ValueError:
                raise doc.error(path, f"an index offset needs a numeric index value, got {m[1]!r}") from None

        return _OFFSET_DONE.sub(shift, text)

    out = _rewrite(doc, mark)
    for section in _SECTIONS:
        out = expand_indices(out, indices, root=(section,))
    return _rewrite(out, apply)


# --------------------------------------------------------------------------- entry point


def parse_world(doc: YamlDoc, events: Mapping[str, Delay]) -> WorldSpec | None:
    """Parse the ``map:``, ``world:`` and ``grounding:`` sections of a scenario.

    Args:
        doc: the scenario file, parsed by :func:`scenarios.source.read_yaml`.
        events: the model's events by name, each a delay with ``sample(rng, size)``
            (seconds) and ``mean()``; the world's timers refer to them by name.

    Returns:
        The world spec, or ``None`` if the file has no ``map:`` section.

    Raises:
        ScenarioError: if a section is malformed (ragged rows, unknown glyphs or tiles,
            missing spawns, unknown regions/objects/events/features, goals that cannot
            be reached from their seat's spawn, bad priors...), located at the line of
            the offending row or field.
    """
    data = doc.data if isinstance(doc.data, dict) else {}
    if "map" not in data:
        if "world" in data or "grounding" in data:
            raise doc.error(("world",) if "world" in data else ("grounding",), "a world needs a 'map' section")
        return None
    doc = expand_world_templates(doc)
    data = doc.data
    p = FieldReader(doc)
    events = dict(events)
    mp = parse_map(p, data["map"])
    if "world" not in data:
        raise doc.error(("map",), "a map needs a 'world' section (seats, objects, timing)")
    world = _parse_world_section(p, mp, events, data["world"])
    params = _parameters(doc)
    grounding = parse_grounding(p, mp, world, params, data.get("grounding", {}))
    name = doc.file.rsplit("/", 1)[-1].rsplit(".", 1)[0]
    return WorldSpec(
        name=name,
        file=doc.file,
        map=mp,
        grounding=grounding,
        delays=dict(events),
        parameters=params,
        **world,
    )
