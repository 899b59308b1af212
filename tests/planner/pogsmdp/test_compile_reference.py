"""The vectorised compiler agrees with a one-state-at-a-time reading of the step rules.

``_reference_step`` spells out docs/compilation.md's order of things for a single
state in plain Python; hypothesis draws small random models (variables, actions with
preconditions and probabilistic effects, events with priorities and delays, a
terminal condition) and every compiled transition row must equal the reference.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.pogsmdp.compile import compile_model, event_chain
from planner.pogsmdp.expr import evaluate
from scenarios.loader import load_scenario_text

VALUES = ["a", "b", "c"]


def _holds(expr, x) -> bool:
    return bool(evaluate(expr, np.asarray([x]))[0])


def _effects(effects, x, p):
    """Branches ``(x, p)`` after the first matching effect case."""
    for case in effects:
        if _holds(case.when, x):
            out, rest = [], 1.0
            for o in case.outcomes:
                y = list(x)
                for var, val in o.assign:
                    y[var] = val
                out.append((y, p * o.probability))
                rest -= o.probability
            if rest > 1e-12:
                out.append((list(x), p * rest))
            return out
    return [(list(x), p)]


def _reference_step(model, chains, x, c, action):
    term = model.terminal
    branches = []
    if _holds(action.precondition, x):
        branches = [(y, list(c), q) for y, q in _effects(action.effects, x, 1.0)]
    else:
        branches = [(list(x), list(c), 1.0)]
    # disable
    for y, cc, _ in branches:
        for e, ev in enumerate(model.events):
            if cc[e] > 0 and not _holds(ev.enabled, y):
                cc[e] = 0
    order = sorted(range(len(model.events)), key=lambda i: (-model.events[i].priority, i))
    for e in order:
        ev, ch = model.events[e], chains[e]
        nxt = []
        for y, cc, q in branches:
            if cc[e] <= 0:
                nxt.append((y, cc, q))
                continue
            k = cc[e] - 1
            for k2 in range(ch.n_phases):
                if ch.T[k, k2] > 0:
                    c2 = list(cc)
                    c2[e] = k2 + 1
                    nxt.append((list(y), c2, q * ch.T[k, k2]))
            if ch.exit[k] > 1e-12:
                c2 = list(cc)
                c2[e] = -1
                if _holds(ev.enabled, y):
                    for y2, q2 in _effects(ev.effects, y, q * ch.exit[k]):
                        nxt.append((y2, list(c2), q2))
                else:
                    nxt.append((list(y), c2, q * ch.exit[k]))
        branches = nxt
    out = defaultdict(float)
    for y, cc, q in branches:
        t = _holds(term, y)
        rows = [(list(cc), 1.0)]
        for e, ev in enumerate(model.events):
            new = []
            for c2, w in rows:
                if t or not _holds(ev.enabled, y):
                    c3 = list(c2)
                    c3[e] = 0
                    new.append((c3, w))
                elif c2[e] > 0:
                    new.append((c2, w))
                else:
                    for k, a in enumerate(chains[e].alpha):
                        if a > 0:
                            c3 = list(c2)
                            c3[e] = k + 1
                            new.append((c3, w * a))
            rows = new
        for c2, w in rows:
            out[tuple(y) + tuple(c2)] += q * w
    return out


@st.composite
def models(draw):
    nvars = draw(st.integers(1, 3))
    sizes = [draw(st.integers(2, 3)) for _ in range(nvars)]
    names = [f"v{i}" for i in range(nvars)]

    def cond():
        if draw(st.booleans()):
            return "true"
        i = draw(st.integers(0, nvars - 1))
        return f"{names[i]} {draw(st.sampled_from(['==', '!=']))} {VALUES[draw(st.integers(0, sizes[i] - 1))]}"

    def assignment():
        i = draw(st.integers(0, nvars - 1))
        return f"{{{names[i]}: {VALUES[draw(st.integers(0, sizes[i] - 1))]}}}"

    def effects(indent):
        pad = " " * indent
        kind = draw(st.sampled_from(["set", "outcomes", "effects"]))
        if kind == "set":
            return f"{pad}set: {assignment()}\n"
        if kind == "outcomes":
            p = draw(st.sampled_from([0.3, 0.5, 1.0]))
            return (
                f"{pad}outcomes: [{{p: {p}, set: {assignment()}}}, {{p: {round(1 - p, 2) / 2}, set: {assignment()}}}]\n"
            )
        case1 = f"{pad}  - {{when: {cond()}, set: {assignment()}}}\n"
        case2 = f"{pad}  - {{when: {cond()}, set: {assignment()}}}\n"
        return f"{pad}effects:\n{case1}{case2}"

    lines = ["model:", "  variables:"]
    for n, k in zip(names, sizes, strict=True):
        lines.append(f"    {n}: {{values: [{', '.join(VALUES[:k])}], initial: uniform}}")
    lines.append("  actions:")
    lines.append("    wait: {}")
    for a in range(draw(st.integers(1, 2))):
        lines.append(f"    act{a}:")
        lines.append(f"      precondition: {cond()}")
        lines.append(effects(6).rstrip("\n"))
    lines.append("  events:")
    for e in range(draw(st.integers(1, 3))):
        delay = draw(
            st.sampled_from(
                ["1 s", "2 s", "3 s", "{dist: uniform, low: 0.5 s, high: 3 s}", "{dist: exponential, mean: 2 s}"]
            )
        )
        lines.append(f"    e{e}:")
        lines.append(f"      when: {cond()}")
        lines.append(f"      after: {delay}")
        lines.append(f"      priority: {draw(st.integers(0, 2))}")
        lines.append(f"      clock: {draw(st.sampled_from(['fresh', 'stationary']))}")
        lines.append(effects(6).rstrip("\n"))
    if draw(st.booleans()):
        lines.append(f"  terminal: {cond().replace('true', 'false')}")
    return "\n".join(lines) + "\n"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(models(), st.sampled_from(["phase", "memoryless"]))
def test_compiled_transitions_match_the_reference_step(text, time_model):
    model = load_scenario_text(text).model
    c = compile_model(model, time_model=time_model)
    p = c.pomdp
    chains = [event_chain(ev, model.step_seconds, time_model)[0] for ev in model.events]
    V = len(model.variables)
    rows = np.concatenate([c.states.state_values, c.states.state_clocks + 1], axis=1)
    index = {tuple(r): i for i, r in enumerate(rows.tolist())}
    for a, act in enumerate(model.actions):
        T = p.T[a].toarray()
        for s in range(p.n_states):
            if c.states.terminal[s]:
                assert T[s, s] == pytest.approx(1.0)
                continue
            ref = _reference_step(model, chains, rows[s, :V].tolist(), rows[s, V:].tolist(), act)
            expect = np.zeros(p.n_states)
            for key, q in ref.items():
                if q < 1e-15:
                    continue  # a zero-probability outcome reaches nothing
                assert key in index, f"reference reaches {key}, which the compiler did not"
                expect[index[key]] += q
            assert np.allclose(T[s], expect, atol=1e-9), (text, act.name, p.states[s])


def test_compiling_twice_gives_the_same_model():
    text = (
        "model:\n  variables: {x: {values: [a, b], initial: uniform}}\n  actions: {wait: {}}\n"
        "  events: {flip: {after: {dist: uniform, low: 1 s, high: 4 s}, outcomes: [{p: 0.5, set: {x: b}}]}}\n"
    )
    m = load_scenario_text(text).model
    a, b = compile_model(m).pomdp, compile_model(m).pomdp
    assert a == b
