"""The ``grounding:`` section: features, observation channels with noise, abstract actions.

Parsed by :func:`parse_grounding` (called from :func:`scenarios.world_spec.parse_world`)::

    grounding:
      observer: npc_0                  # whose observations (default: the first npc seat)
      features:                        # name -> {KIND: {args}}
        door_open: {object_state: {object: lift_door, state: open}}
        near_door: {distance: {agent: player_0, region: doorway}}
      observations:                    # one channel per model observation (same names, same order)
        cue:
          rules:                       # first match wins; the last rule has no `when`
            - {when: {door_open: false}, symbol: ec}
            - {symbol: ps}
          noise: [{among: [px, ps], p: noise}]   # p: a number or a model parameter's name
      abstraction: {...}               # model variable -> how to read it as truth (scenarios.world_abstraction)
      actions:                         # stay | interact | north.. | {toward|away: REGION} | {queue_end: {line, front}}
        move: {toward: cabin, noop: stay}   # ... plus the options below, in the mapping form
        wait: stay                          # {do: stay} is the mapping form of a plain kind

A single channel may be written without its name (``observations: {rules, noise}``).
Channels and their symbols are checked against ``model.observations`` when the file has a model.

Options of an action (how a policy NPC carries the model's decision out on the grid;
see ``docs/scenarios.md``, "Grounding options"):

* ``noop: stay`` — where the NPC's belief puts less than half its mass on states in
  which the action does something in the model (its precondition holds and, if it has
  effects, one of their conditions), stand still instead (default ``act``: carry it out).
* ``timed_by: EVENT`` (or a list) — the model moves the NPC by this timed event
  whatever it does (the bridge's ``npc_crosses``); on the grid it has to walk: while
  the belief puts at least half its mass where the event is enabled, an idle decision
  (an action without effects, or a no-op) is carried out as this action.
* ``persist: true`` — the NPC does not observe its own progress through this action
  (the queue's ``join``: in line in one model step, a longer walk on the grid): an idle
  decision after it goes on carrying it out until the policy picks another action that
  does something.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from scenarios.world_abstraction import AbstractionSpec, parse_abstraction
from scenarios.world_fields import FieldReader, show
from scenarios.world_map import MapSpec, region_name

__all__ = [
    "ActionGrounding",
    "FEATURE_KINDS",
    "FeatureSpec",
    "NOOP_RULES",
    "GroundingSpec",
    "NoiseGroup",
    "ObservationChannel",
    "SymbolRule",
    "parse_grounding",
]

#: Feature kinds and what they compute (for agent ``agent``, default ``self``).
FEATURE_KINDS: dict[str, str] = {
    "in_region": "1 if the agent stands in `region`, else 0",
    "distance": "shortest-path distance (moves) from the agent to `region` (-1 if unreachable)",
    "object_state": "1 if `object` is in `state`, else 0",
    "count_in_region": "number of other agents in `region`",
    "moved_toward": "1 if the agent's last move brought it closer to `region`",
    "stood_still": "1 if the agent has not moved for at least `ticks` ticks",
    "time_in_state": "seconds `object` has been in its current state",
    "served": "1 if the agent has been served (by any counter)",
    "free_ahead": "1 if the agent is not in `region` and a shortest-path step toward it is free",
    "moves_in": "how many of the last `ticks` ticks (at most 8) the agent moved in: its pace",
}
_DIRECTIONS = ("north", "south", "east", "west")
_KIND_KEYS = ("do", "toward", "away", "queue_end")
_OPTION_KEYS = ("noop", "timed_by", "persist")
#: What ``noop:`` may say.
NOOP_RULES = ("act", "stay")


@dataclass(frozen=True, slots=True)
class FeatureSpec:
    """A named feature computed from the world (kinds: :data:`FEATURE_KINDS`)."""

    name: str
    kind: str
    agent: str = "self"
    region: str | None = None
    object: str | None = None
    state: str | None = None
    ticks: int = 1


@dataclass(frozen=True, slots=True)
class SymbolRule:
    """Emit ``symbol`` when every feature in ``when`` has the given value (first rule wins)."""

    symbol: str
    when: Mapping[str, float]


@dataclass(frozen=True, slots=True)
class NoiseGroup:
    """With probability ``p`` a symbol of the group reads as one of the others (uniformly)."""

    symbols: tuple[str, ...]
    p: float


@dataclass(frozen=True, slots=True)
class ObservationChannel:
    """One observation factor: its name (``None`` for a lone unnamed channel), symbols, rules and noise."""

    name: str | None
    symbols: tuple[str, ...]
    rules: tuple[SymbolRule, ...]
    noise: tuple[NoiseGroup, ...] = ()


@dataclass(frozen=True, slots=True)
class ActionGrounding:
    """Grid behaviour of an abstract action: ``stay``, ``interact``, a direction, ``toward``/``away``
    a region, or ``queue_end`` (walk to the end of the line ``region`` whose front is ``front``,
    then move up when the place ahead frees); with the options of the module docstring.

    Attributes:
        name: the model's action name.
        kind: ``stay``, ``interact``, ``direction``, ``toward``, ``away`` or ``queue_end``.
        region: the region of ``toward``/``away`` (the line of ``queue_end``).
        direction: the direction of ``direction``.
        front: the front region of ``queue_end``.
        noop: ``act`` or ``stay`` (what to do where the model says the action does nothing).
        timed_by: model events that move the NPC on their own; this action walks them.
        persist: an idle decision after this action goes on carrying it out.
    """

    name: str
    kind: str
    region: str | None = None
    direction: str | None = None
    front: str | None = None
    noop: str = "act"
    timed_by: tuple[str, ...] = ()
    persist: bool = False


@dataclass(frozen=True, slots=True)
class GroundingSpec:
    """Features, observation channels and abstract actions."""

    features: tuple[FeatureSpec, ...] = ()
    channels: tuple[ObservationChannel, ...] = ()
    actions: Mapping[str, ActionGrounding] = field(default_factory=dict)
    observer: str = "npc_0"
    abstraction: AbstractionSpec | None = None  # grounding.abstraction (scenarios.world_abstraction)


def _parse_feature(
    p: FieldReader, mp: MapSpec, objects: Mapping, seats: Mapping, name: str, raw: Any, path: tuple
) -> FeatureSpec:
    f = p.mapping(raw, path, f"feature {name!r}")
    if len(f) != 1:
        raise p.err(path, f"a feature is one kind: {{KIND: {{...}}}} with KIND one of {', '.join(FEATURE_KINDS)}")
    kind, args = next(iter(f.items()))
    kp = path + (kind,)
    if kind not in FEATURE_KINDS:
        raise p.err(kp, f"unknown feature kind {kind!r} (expected one of: {', '.join(FEATURE_KINDS)})")
    args = p.mapping(args, kp, f"{kind} arguments")
    p.keys(args, kp, ("agent", "region", "object", "state", "ticks"))
    agent = args.get("agent", "self")
    if agent != "self" and agent not in seats:
        raise p.err(kp + ("agent",), f"agent must be 'self' or a seat ({', '.join(seats)}), got {show(agent)}")
    region = obj = state = None
    ticks = 1
    if kind in ("in_region", "distance", "count_in_region", "moved_toward", "free_ahead"):
        if "region" not in args:
            raise p.err(kp, f"{kind} needs 'region'")
        region = region_name(p, mp, args["region"], kp + ("region",))
    if kind in ("object_state", "time_in_state"):
        if "object" not in args:
            raise p.err(kp, f"{kind} needs 'object'")
        obj = args["object"]
        if obj not in objects:
            raise p.err(kp + ("object",), f"unknown object {show(obj)} (world.objects has: {', '.join(objects)})")
        if kind == "object_state":
            state = args.get("state")
            if state not in objects[obj].states:
                raise p.err(kp + ("state",), f"state {show(state)} is not one of {list(objects[obj].states)}")
    if kind in ("stood_still", "moves_in"):
        ticks = int(p.number(args.get("ticks", 1), kp + ("ticks",), "ticks", minimum=1))
        if kind == "moves_in" and ticks > 8:
            raise p.err(kp + ("ticks",), f"moves_in looks back at most 8 ticks, got {ticks}")
    return FeatureSpec(name, kind, agent, region, obj, state, ticks)


def _parse_channel(
    p: FieldReader, name: str | None, raw: Any, path: tuple, fnames: set[str], params: Mapping[str, float]
) -> ObservationChannel:
    o = p.mapping(raw, path, "observation channel")
    p.keys(o, path, ("rules", "noise"))
    rraw = o.get("rules", [])
    if not isinstance(rraw, list) or not rraw:
        raise p.err(path + ("rules",), "rules must be a non-empty list of {when, symbol}")
    rules: list[SymbolRule] = []
    symbols: list[str] = []
    for i, r in enumerate(rraw):
        rp = path + ("rules", i)
        r = p.mapping(r, rp, "rule")
        p.keys(r, rp, ("when", "symbol"))
        sym = r.get("symbol")
        sym = (
            str(sym) if isinstance(sym, int) and not isinstance(sym, bool) else p.name(sym, rp + ("symbol",), "symbol")
        )
        when = {}
        for fn, val in p.mapping(r.get("when", {}), rp + ("when",), "when").items():
            if fn not in fnames:
                raise p.err(
                    rp + ("when", fn), f"unknown feature {fn!r} (grounding.features has: {', '.join(sorted(fnames))})"
                )
            when[fn] = float(p.number(float(val) if isinstance(val, bool) else val, rp + ("when", fn), fn))
        rules.append(SymbolRule(sym, when))
        if sym not in symbols:
            symbols.append(sym)
    if rules[-1].when:
        raise p.err(path + ("rules", len(rules) - 1), "the last rule must have no 'when' (the default symbol)")
    nraw = o.get("noise", [])
    if not isinstance(nraw, list):
        raise p.err(path + ("noise",), "noise must be a list of {among, p}")
    noise: list[NoiseGroup] = []
    for i, n in enumerate(nraw):
        np_ = path + ("noise", i)
        n = p.mapping(n, np_, "noise group")
        p.keys(n, np_, ("among", "p"))
        among = p.names(n.get("among"), np_ + ("among",), "among")
        for s in among:
            if s not in symbols:
                raise p.err(np_ + ("among",), f"symbol {s!r} is not produced by any rule")
        q = n.get("p")
        if isinstance(q, str):
            if q not in params:
                raise p.err(
                    np_ + ("p",),
                    f"parameter {q!r} is not in the model's parameters ({', '.join(sorted(params)) or 'none'})",
                )
            q = params[q]
        q = p.number(q, np_ + ("p",), "p", minimum=0.0)
        if q > 1:
            raise p.err(np_ + ("p",), f"p must be at most 1, got {q}")
        noise.append(NoiseGroup(among, q))
    return ObservationChannel(name, tuple(symbols), tuple(rules), tuple(noise))


def _model_observations(p: FieldReader) -> dict[str, tuple[str, ...]]:
    """The model's observation variables and their symbols, from ``model.observations`` (in order)."""
    data = p.doc.data if isinstance(p.doc.data, dict) else {}
    model = data.get("model") if isinstance(data.get("model"), dict) else {}
    obs = model.get("observations")
    out: dict[str, tuple[str, ...]] = {}
    if isinstance(obs, dict):
        for k, o in obs.items():
            if isinstance(o, dict) and isinstance(o.get("symbols"), list):
                out[str(k)] = tuple(str(s) for s in o["symbols"])
    return out


def _check_model_observations(
    p: FieldReader, channels: list[ObservationChannel], op: tuple, written: bool
) -> list[ObservationChannel]:
    """Check the channels against ``model.observations``; return them in the model's order.

    Raises:
        ScenarioError: if the model observes something and the grounding has no
            ``observations``; an unnamed channel stands for a model with several
            observations; a channel is not one of the model's, or one of the model's has
            no channel; or a rule emits a symbol the model does not declare (located at
            that rule's ``symbol``).
    """
    model = _model_observations(p)
    if not model:
        return channels
    if not written:
        raise p.err(op[:-1], f"no observations: the model observes {', '.join(model)} (model.observations)")
    if len(channels) == 1 and channels[0].name is None:
        if len(model) > 1:
            raise p.err(
                op,
                f"one unnamed channel, but the model has {len(model)} observations: "
                f"name a channel for each of {', '.join(model)}",
            )
        located = [(channels[0], model[next(iter(model))], op)]
    else:
        located = []
        for c in channels:
            if c.name not in model:
                raise p.err(
                    op + (c.name,), f"channel {c.name!r} is not one of the model's observations ({', '.join(model)})"
                )
            located.append((c, model[c.name], op + (c.name,)))
        missing = [m for m in model if m not in {c.name for c in channels}]
        if missing:
            raise p.err(op, f"no channel for the model's observation(s) {', '.join(missing)}")
    for c, declared, cp in located:
        name = c.name or next(iter(model))
        for i, r in enumerate(c.rules):
            if r.symbol not in declared:
                raise p.err(
                    cp + ("rules", i, "symbol"),
                    f"symbol {r.symbol!r} is not one of the model's symbols for {name!r} ({', '.join(declared)})",
                )
    order = list(model)
    return sorted(channels, key=lambda c: order.index(c.name) if c.name in model else 0)


def _parse_action(
    p: FieldReader, mp: MapSpec, name: str, a: Any, pp: tuple, events: Mapping[str, Any] | None
) -> ActionGrounding:
    """One entry of ``grounding.actions``: a plain kind, or a mapping of one kind key and options."""
    bad = (
        "an action grounds to stay, interact, a direction, {toward|away: REGION} or "
        f"{{queue_end: {{line, front}}}} (with options {', '.join(_OPTION_KEYS)} in the mapping form), got {show(a)}"
    )
    options: dict[str, Any] = {}
    if isinstance(a, dict):
        p.keys(a, pp, _KIND_KEYS + _OPTION_KEYS)
        kinds = [k for k in _KIND_KEYS if k in a]
        if len(kinds) != 1:
            raise p.err(pp, f"an action's mapping needs exactly one of {', '.join(_KIND_KEYS)}; got {show(a)}")
        options = {k: a[k] for k in _OPTION_KEYS if k in a}
        k = kinds[0]
        if k == "do":
            a = a["do"]
            pp = pp + ("do",)
        else:
            a = {k: a[k]}
    if "noop" in options and options["noop"] not in NOOP_RULES:
        raise p.err(pp + ("noop",), f"noop must be one of {', '.join(NOOP_RULES)}, got {show(options['noop'])}")
    if "persist" in options and not isinstance(options["persist"], bool):
        raise p.err(pp + ("persist",), f"persist must be true or false, got {show(options['persist'])}")
    timed = options.get("timed_by", ())
    timed = (timed,) if isinstance(timed, str) else timed
    if not isinstance(timed, list | tuple) or not all(isinstance(e, str) for e in timed):
        raise p.err(pp + ("timed_by",), f"timed_by must be an event name or a list of them, got {show(timed)}")
    for e in timed:
        if events is not None and e not in events:
            raise p.err(pp + ("timed_by",), f"no model event {e!r} (events: {', '.join(events)})")
    extra = {"noop": options.get("noop", "act"), "timed_by": tuple(timed), "persist": options.get("persist", False)}
    if a in ("stay", "interact"):
        return ActionGrounding(name, a, **extra)
    if a in _DIRECTIONS:
        return ActionGrounding(name, "direction", direction=a, **extra)
    if isinstance(a, dict) and len(a) == 1 and next(iter(a)) in ("toward", "away"):
        k = next(iter(a))
        return ActionGrounding(name, k, region=region_name(p, mp, a[k], pp + (k,)), **extra)
    if isinstance(a, dict) and len(a) == 1 and next(iter(a)) == "queue_end":
        q = p.mapping(a["queue_end"], pp + ("queue_end",), "queue_end")
        p.keys(q, pp + ("queue_end",), ("line", "front"))
        for k in ("line", "front"):
            if k not in q:
                raise p.err(pp + ("queue_end",), f"queue_end needs '{k}' (a region)")
        line = region_name(p, mp, q["line"], pp + ("queue_end", "line"))
        front = region_name(p, mp, q["front"], pp + ("queue_end", "front"))
        return ActionGrounding(name, "queue_end", region=line, front=front, **extra)
    raise p.err(pp, bad)


def parse_grounding(
    p: FieldReader, mp: MapSpec, world: dict[str, Any], params: Mapping[str, float], raw: Any
) -> GroundingSpec:
    """Parse the ``grounding:`` section (see module docstring).

    Args:
        p: the located-error reader (:class:`scenarios.world_fields.FieldReader`).
        mp: the parsed map.
        world: the parsed ``world:`` section (``seats``, ``objects``).
        params: the model's numeric parameters.
        raw: the section's data.

    Returns:
        The grounding spec.

    Raises:
        ScenarioError: on unknown feature kinds, regions, objects, seats or features; a
            symbol the model does not declare; bad noise; an action that does not ground.
    """
    path: tuple = ("grounding",)
    g = p.mapping(raw, path, "grounding")
    p.keys(g, path, ("observer", "features", "observations", "actions", "abstraction"))
    seats = world["seats"]
    observer = g.get("observer", next((s for s in seats if seats[s].role == "npc"), next(iter(seats))))
    if observer not in seats:
        raise p.err(path + ("observer",), f"observer must be a seat ({', '.join(seats)}), got {show(observer)}")
    features = []
    fp = path + ("features",)
    for name, f in p.mapping(g.get("features", {}), fp, "features").items():
        features.append(_parse_feature(p, mp, world["objects"], seats, name, f, fp + (name,)))
    fnames = {f.name for f in features}
    channels: list[ObservationChannel] = []
    op = path + ("observations",)
    if "observations" in g:
        o = p.mapping(g["observations"], op, "observations")
        if "rules" in o:
            channels.append(_parse_channel(p, None, o, op, fnames, params))
        else:
            for cname, c in o.items():
                channels.append(_parse_channel(p, cname, c, op + (cname,), fnames, params))
    channels = _check_model_observations(p, channels, op, "observations" in g)
    actions: dict[str, ActionGrounding] = {}
    if "actions" in g:
        ap = path + ("actions",)
        data = p.doc.data if isinstance(p.doc.data, dict) else {}
        model = data.get("model") if isinstance(data.get("model"), dict) else {}
        events = model.get("events") if isinstance(model.get("events"), dict) else None
        for name, a in p.mapping(g["actions"], ap, "actions").items():
            actions[name] = _parse_action(p, mp, name, a, ap + (name,), events)
        if isinstance(model.get("actions"), dict):
            for name in model["actions"]:
                if name not in actions:
                    raise p.err(ap, f"the model's action {name!r} has no grounding")
    abstraction = None
    if "abstraction" in g:
        abstraction = parse_abstraction(p, g["abstraction"], fnames, world["intentions"], path + ("abstraction",))
    return GroundingSpec(tuple(features), tuple(channels), actions, observer, abstraction)
