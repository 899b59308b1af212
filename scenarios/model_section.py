"""The ``model:`` section of a scenario: from validated YAML data to a POGSMDP model.

The data has been through parameter substitution, index expansion and the JSON
Schema (:mod:`scenarios.schema_check`), so shapes and types are right; this module
checks meaning — names that must exist, probabilities that must sum to 1,
conditions that must parse — and raises a located
:class:`~scenarios.errors.ScenarioError` for the first problem.
``docs/scenarios.md`` is the language reference.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from planner.core.errors import ModelError
from planner.pogsmdp.expr import Const, Expr, ExprError, Or, bind, parse, parse_condition
from planner.pogsmdp.model import (
    NPC,
    Action,
    Agent,
    Effect,
    Event,
    Memoryless,
    ObservationCase,
    ObservationVar,
    Outcome,
    POGSMDPModel,
    RewardRule,
    RewardTerm,
    Variable,
)
from planner.timing.delays import DelaySpecError, delay_from_spec
from scenarios.durations import DurationError, TimeBase, parse_duration
from scenarios.source import YamlDoc
from scenarios.templating import index_values

__all__ = ["LIST_TIME_KEYS", "TIME_KEYS", "parse_delay", "parse_model"]

PathT = tuple[str | int, ...]

#: Keys of a delay mapping whose values are durations.
TIME_KEYS = ("value", "mean", "low", "high", "scale")
#: Keys of a delay mapping that hold lists of durations.
LIST_TIME_KEYS = ("samples", "means")

_PROB_TOL = 1e-6


class _Ctx:
    """Everything a part of the section needs: the document, names, parameters, time base."""

    def __init__(self, doc: YamlDoc, params: Mapping[str, Any], base: TimeBase) -> None:
        self.doc = doc
        self.params = {k: float(v) for k, v in params.items() if isinstance(v, int | float) and not isinstance(v, bool)}
        self.base = base
        self.domains: dict[str, tuple[str, ...]] = {}
        self.indices: dict[str, list[str]] = {}
        self.actions: tuple[str, ...] = ()

    def err(self, path: PathT, message: str) -> Exception:
        return self.doc.error(path, message)

    def condition(self, raw: Any, path: PathT) -> Expr:
        try:
            return parse_condition(raw, self.domains, params=self.params, indices=self.indices)
        except ExprError as e:
            raise self.err(path, f"in condition {raw!r}: {e.message}") from None

    def duration(self, raw: Any, path: PathT) -> float:
        try:
            return parse_duration(raw, self.base)
        except DurationError as e:
            raise self.err(path, str(e)) from None


def parse_delay(ctx_doc: YamlDoc, raw: Any, path: PathT, base: TimeBase) -> object:
    """A delay from ``after:``: a duration (deterministic) or a distribution mapping.

    Raises:
        ScenarioError: if a duration is malformed or the distribution is invalid,
            located at the offending key.
    """

    def dur(v: Any, p: PathT) -> float:
        try:
            return parse_duration(v, base)
        except DurationError as e:
            raise ctx_doc.error(p, str(e)) from None

    def _component(v: Any, p: PathT) -> object:
        if not isinstance(v, str | dict):
            raise ctx_doc.error(p, f"a mixture component must be a duration or a delay mapping, got {v!r}")
        return parse_delay(ctx_doc, v, p, base)

    if isinstance(raw, str):
        spec: dict[str, Any] = {"dist": "deterministic", "value": dur(raw, path)}
    else:
        spec = {}
        for k, v in raw.items():
            if k in TIME_KEYS:
                spec[k] = dur(v, path + (k,))
            elif k in LIST_TIME_KEYS and isinstance(v, list):
                spec[k] = [dur(x, path + (k, i)) for i, x in enumerate(v)]
            elif k == "of" and isinstance(v, list):  # a mixture's components: delays themselves
                spec[k] = [_component(x, path + (k, i)) for i, x in enumerate(v)]
            else:
                spec[k] = v
    try:
        return delay_from_spec(spec)
    except DelaySpecError as e:
        key_path = path + (e.key,) if isinstance(raw, dict) and e.key in raw else path
        raise ctx_doc.error(key_path, str(e)) from None
    except ModelError as e:
        raise ctx_doc.error(path, str(e)) from None


# ----------------------------------------------------------------------------- variables
def _variables(ctx: _Ctx, raw: Mapping[str, Any], path: PathT) -> tuple[Variable, ...]:
    out = []
    for name, spec in raw.items():
        p = path + (name,)
        _check_name(ctx, name, p)
        if ("values" in spec) == ("range" in spec):
            raise ctx.err(p, "give exactly one of 'values' (a list) or 'range' ([first, last])")
        if "values" in spec:
            values = tuple(str(v) for v in spec["values"])
            if len(set(values)) != len(values):
                dup = next(v for v in values if values.count(v) > 1)
                raise ctx.err(p + ("values",), f"value {dup!r} appears twice")
        else:
            lo, hi = spec["range"]
            if hi < lo:
                raise ctx.err(p + ("range",), f"empty range [{lo}, {hi}]")
            values = tuple(str(i) for i in range(lo, hi + 1))
        hidden = bool(spec.get("hidden", False))
        init = spec.get("initial", "uniform" if hidden else values[0])
        out.append(Variable(name, values, _initial(ctx, init, values, p + ("initial",)), hidden, spec.get("doc", "")))
        ctx.domains[name] = values
    return tuple(out)


def _initial(ctx: _Ctx, raw: Any, values: tuple[str, ...], path: PathT) -> tuple[float, ...]:
    if raw == "uniform" and "uniform" not in values:
        return tuple(1.0 / len(values) for _ in values)
    if isinstance(raw, dict):
        probs = [0.0] * len(values)
        for k, pr in raw.items():
            if str(k) not in values:
                raise ctx.err(path + (k,), f"{k!r} is not a value ({', '.join(values)})")
            probs[values.index(str(k))] = float(pr)
        total = sum(probs)
        if abs(total - 1.0) > _PROB_TOL:
            raise ctx.err(path, f"initial probabilities sum to {total:.6g}, not 1")
        return tuple(probs)
    if str(raw) not in values:
        raise ctx.err(path, f"{raw!r} is not a value ({', '.join(values)})")
    return tuple(1.0 if v == str(raw) else 0.0 for v in values)


def _check_name(ctx: _Ctx, name: str, path: PathT) -> None:
    import re

    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ctx.err(path, f"{name!r} is not a valid name (letters, digits and '_', not starting with a digit)")
    if name in ("and", "or", "not", "in", "true", "false", "any", "all", "count"):
        raise ctx.err(path, f"{name!r} is a keyword of the condition language")


# ----------------------------------------------------------------------------- effects
def _assignment(ctx: _Ctx, raw: Mapping[str, Any], path: PathT) -> tuple[tuple[int, int | Expr], ...]:
    names = list(ctx.domains)
    out: list[tuple[int, int | Expr]] = []
    for var, value in raw.items():
        p = path + (var,)
        if var not in ctx.domains:
            raise ctx.err(p, f"unknown variable {var!r} (variables: {', '.join(names)})")
        vals = ctx.domains[var]
        v = names.index(var)
        if isinstance(value, bool):
            raise ctx.err(p, f"expected a value of {var!r} ({', '.join(vals)}), got {value!r}")
        text = value if isinstance(value, str) else (str(int(value)) if float(value).is_integer() else str(value))
        if text in vals:
            out.append((v, vals.index(text)))
            continue
        numeric = all(_is_num(x) for x in vals)
        if numeric and isinstance(value, str):
            try:
                expr = bind(parse(value), ctx.domains, params=ctx.params, indices=ctx.indices)
            except ExprError as e:
                raise ctx.err(p, f"in value {value!r}: {e.message}") from None
            if isinstance(expr, Const) and isinstance(expr.value, bool):
                raise ctx.err(p, f"expected a number for {var!r}, got a condition")
            out.append((v, expr))
            continue
        raise ctx.err(p, f"{value!r} is not a value of {var!r} ({', '.join(vals)})")
    return tuple(out)


def _is_num(x: str) -> bool:
    try:
        float(x)
    except ValueError:
        return False
    return True


def _outcomes(ctx: _Ctx, raw: list[Any], path: PathT) -> tuple[Outcome, ...]:
    out = []
    total = 0.0
    for i, o in enumerate(raw):
        pr = float(o["p"])
        total += pr
        out.append(Outcome(pr, _assignment(ctx, o.get("set", {}), path + (i, "set"))))
    if total > 1.0 + _PROB_TOL:
        raise ctx.err(path, f"outcome probabilities sum to {total:.6g}, more than 1")
    return tuple(out)


def _effects(ctx: _Ctx, spec: Mapping[str, Any], path: PathT) -> tuple[Effect, ...]:
    given = [k for k in ("set", "outcomes", "effects") if k in spec]
    if len(given) > 1:
        raise ctx.err(path + (given[1],), f"give only one of 'set', 'outcomes' or 'effects' (found {', '.join(given)})")
    if not given:
        return ()
    key = given[0]
    if key == "set":
        return (Effect(Const(True), (Outcome(1.0, _assignment(ctx, spec["set"], path + ("set",))),)),)
    if key == "outcomes":
        return (Effect(Const(True), _outcomes(ctx, spec["outcomes"], path + ("outcomes",))),)
    cases = []
    for i, case in enumerate(spec["effects"]):
        p = path + ("effects", i)
        when = ctx.condition(case.get("when", True), p + ("when",))
        if "set" in case and "outcomes" in case:
            raise ctx.err(p + ("outcomes",), "give only one of 'set' or 'outcomes'")
        if "set" in case:
            outs: tuple[Outcome, ...] = (Outcome(1.0, _assignment(ctx, case["set"], p + ("set",))),)
        elif "outcomes" in case:
            outs = _outcomes(ctx, case["outcomes"], p + ("outcomes",))
        else:
            outs = ()
        cases.append(Effect(when, outs))
    return tuple(cases)


# ----------------------------------------------------------------------------- actions and events
def _actions(ctx: _Ctx, raw: Mapping[str, Any], path: PathT, npc: str) -> tuple[Action, ...]:
    out = []
    for name, spec in raw.items():
        p = path + (name,)
        spec = spec or {}
        pre = ctx.condition(spec.get("precondition", True), p + ("precondition",))
        out.append(Action(str(name), pre, _effects(ctx, spec, p), npc, spec.get("doc", "")))
    return tuple(out)


def _events(ctx: _Ctx, raw: Mapping[str, Any], path: PathT, agents: set[str]) -> tuple[Event, ...]:
    out = []
    for name, spec in raw.items():
        p = path + (name,)
        _check_name(ctx, name, p)
        when = ctx.condition(spec.get("when", True), p + ("when",))
        delay = parse_delay(ctx.doc, spec["after"], p + ("after",), ctx.base)
        agent = spec.get("agent")
        if agent is not None and agents and agent not in agents:
            raise ctx.err(p + ("agent",), f"unknown agent {agent!r} (agents: {', '.join(sorted(agents))})")
        ml = None
        if "memoryless" in spec:
            m = spec["memoryless"]
            per = ctx.duration(m.get("per", "1 step"), p + ("memoryless", "per"))
            if not m["p"] > 0:
                raise ctx.err(p + ("memoryless", "p"), "a memoryless event needs a probability above 0")
            ml = Memoryless(float(m["p"]), per)
        out.append(
            Event(
                name=name,
                enabled=when,
                delay=delay,
                effects=_effects(ctx, spec, p),
                priority=int(spec.get("priority", 0)),
                agent=agent,
                clock_start=spec.get("clock", "fresh"),
                memoryless=ml,
                doc=spec.get("doc", ""),
            )
        )
    return tuple(out)


# ----------------------------------------------------------------------------- observations
def _action_list(ctx: _Ctx, raw: Any, path: PathT) -> tuple[str, ...] | None:
    if raw is None:
        return None
    names = [raw] if isinstance(raw, str) else list(raw)
    for n in names:
        if n not in ctx.actions:
            raise ctx.err(path, f"unknown action {n!r} (actions: {', '.join(ctx.actions)})")
    return tuple(names)


def _observations(ctx: _Ctx, raw: Mapping[str, Any], path: PathT) -> tuple[ObservationVar, ...]:
    out = []
    for name, spec in raw.items():
        p = path + (name,)
        symbols = tuple(str(s) for s in spec["symbols"])
        if len(set(symbols)) != len(symbols):
            dup = next(s for s in symbols if symbols.count(s) > 1)
            raise ctx.err(p + ("symbols",), f"symbol {dup!r} appears twice")
        cases = []
        for i, case in enumerate(spec.get("cases", [])):
            cp = p + ("cases", i)
            when = ctx.condition(case.get("when", True), cp + ("when",))
            acts = _action_list(ctx, case.get("action"), cp + ("action",))
            dist = case["p"]
            if dist == "uniform":
                probs = tuple(1.0 / len(symbols) for _ in symbols)
            else:
                pr = [0.0] * len(symbols)
                for sym, x in dist.items():
                    if str(sym) not in symbols:
                        raise ctx.err(cp + ("p", sym), f"{sym!r} is not a symbol of {name!r} ({', '.join(symbols)})")
                    pr[symbols.index(str(sym))] = float(x)
                total = sum(pr)
                if abs(total - 1.0) > _PROB_TOL:
                    raise ctx.err(cp + ("p",), f"observation probabilities sum to {total:.6g}, not 1")
                probs = tuple(pr)
            cases.append(ObservationCase(when, probs, acts))
        out.append(ObservationVar(str(name), symbols, tuple(cases), spec.get("doc", "")))
    return tuple(out)


# ----------------------------------------------------------------------------- agents and rewards
def _agents(ctx: _Ctx, raw: Mapping[str, Any], path: PathT) -> tuple[Agent, ...]:
    out = []
    npcs = [n for n, s in raw.items() if s.get("kind") == "npc"]
    if len(npcs) > 1:
        raise ctx.err(path + (npcs[1], "kind"), f"only one agent can be the npc (already {npcs[0]!r})")
    for name, spec in raw.items():
        p = path + (name,)
        goal = ctx.condition(spec["goal"], p + ("goal",)) if "goal" in spec else None
        if goal is None and ("success" in spec or "failure" in spec):
            raise ctx.err(p, "'success' and 'failure' rewards need a 'goal' condition")
        terms = []
        for i, t in enumerate(spec.get("rewards", [])):
            tp = p + ("rewards", i)
            terms.append(
                RewardTerm(
                    float(t["reward"]),
                    ctx.condition(t.get("when", True), tp + ("when",)),
                    _action_list(ctx, t.get("action"), tp + ("action",)),
                )
            )
        out.append(
            Agent(
                name=str(name),
                kind=spec.get("kind", "person"),
                goal=goal,
                success=float(spec.get("success", 0.0)),
                failure=float(spec.get("failure", 0.0)),
                terms=tuple(terms),
                doc=spec.get("doc", ""),
            )
        )
    return tuple(out)


def _reward_rule(ctx: _Ctx, raw: Mapping[str, Any], path: PathT, agents: set[str]) -> RewardRule:
    weights = []
    for k, w in raw.get("weights", {}).items():
        if k not in agents:
            raise ctx.err(path + ("weights", k), f"unknown agent {k!r} (agents: {', '.join(sorted(agents))})")
        weights.append((k, float(w)))
    return RewardRule(tuple(weights), float(raw.get("simultaneous_failure", 0.0)))


# ----------------------------------------------------------------------------- entry point
def parse_model(doc: YamlDoc, params: Mapping[str, Any], tick_hz: float, name: str) -> POGSMDPModel:
    """Build the POGSMDP model from a scenario's (substituted, expanded, validated) data.

    Args:
        doc: the document; ``doc.data["model"]`` is the section.
        params: the parameters' final values (numbers may be used in conditions).
        tick_hz: world ticks per second (what ``ticks`` means).
        name: the model's name.

    Returns:
        The model.

    Raises:
        ScenarioError: at the first meaningless field: an unknown variable, value,
            action, agent, symbol or index; a malformed condition or duration;
            probabilities that do not sum to 1; an invalid delay distribution.
    """
    section = doc.data["model"]
    root: PathT = ("model",)
    base = TimeBase(tick_hz=tick_hz)
    ctx = _Ctx(doc, params, base)
    step = ctx.duration(section.get("step", "1 tick"), root + ("step",))
    ctx.base = TimeBase(tick_hz=tick_hz, step_seconds=step)
    for ix, raw in section.get("indices", {}).items():
        ctx.indices[ix] = index_values(doc, raw, root + ("indices", ix))
    variables = _variables(ctx, section["variables"], root + ("variables",))
    agents_raw = section.get("agents", {})
    agent_names = set(agents_raw)
    npc = next((n for n, s in agents_raw.items() if s.get("kind") == "npc"), NPC)
    actions = _actions(ctx, section["actions"], root + ("actions",), npc)
    ctx.actions = tuple(a.name for a in actions)
    events = _events(ctx, section.get("events", {}), root + ("events",), agent_names)
    observations = _observations(ctx, section.get("observations", {}), root + ("observations",))
    agents = _agents(ctx, agents_raw, root + ("agents",))
    rule = _reward_rule(ctx, section.get("reward", {}), root + ("reward",), agent_names)
    term_raw = section.get("terminal", False)
    if isinstance(term_raw, list):
        parts = tuple(ctx.condition(t, root + ("terminal", i)) for i, t in enumerate(term_raw))
        terminal: Expr = Or(parts) if parts else Const(False)
    else:
        terminal = ctx.condition(term_raw, root + ("terminal",))
    try:
        return POGSMDPModel(
            name=name,
            variables=variables,
            actions=actions,
            events=events,
            observations=observations,
            agents=agents,
            reward_rule=rule,
            terminal=terminal,
            discount=float(section.get("discount", 0.95)),
            horizon=section.get("horizon"),
            step_seconds=step,
            doc=section.get("doc", ""),
        )
    except ModelError as e:
        raise doc.error(root, str(e)) from None
