"""Reachability details: numeric effects, wide models whose keys overflow int64, progress."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.errors import ModelError
from planner.pogsmdp.compile import compile_model
from planner.pogsmdp.reach import _Interner
from scenarios.loader import load_scenario_text

COUNTER = """
model:
  variables:
    pos: {range: [0, 3], initial: 0}
  actions:
    up: {set: {pos: "pos + 1"}}
    down: {set: {pos: "pos - 1"}}
    double: {set: {pos: "pos * 2"}}
"""


def _after(c, actions):
    p = c.pomdp
    b = p.initial
    for a in actions:
        b = p.T[p.action_index(a)].T @ b
    return c.marginals(b)["pos"]


def test_numeric_effects_compute_and_clamp_to_the_range():
    c = compile_model(load_scenario_text(COUNTER).model)
    assert _after(c, ["up", "up"])["2"] == pytest.approx(1.0)
    assert _after(c, ["up"] * 5)["3"] == pytest.approx(1.0)
    assert _after(c, ["down"])["0"] == pytest.approx(1.0)
    assert _after(c, ["up", "double"])["2"] == pytest.approx(1.0)
    assert _after(c, ["up", "up", "double"])["3"] == pytest.approx(1.0)


def _wide(n: int) -> str:
    lines = ["model:", "  variables:"]
    for i in range(n):
        lines.append(f"    v{i}: {{values: [a, b, c], initial: a}}")
    lines += [
        "  actions:",
        "    wait: {}",
        "    poke: {outcomes: [{p: 0.5, set: {v0: b}}, {p: 0.5, set: {v1: c}}]}",
        "  events:",
        "    drift: {when: v0 == b, after: {dist: uniform, low: 1 s, high: 3 s}, set: {v2: b}}",
    ]
    return "\n".join(lines) + "\n"


def test_models_too_wide_for_int64_keys_compile_the_same_way():
    narrow = compile_model(load_scenario_text(_wide(3)).model)
    wide = compile_model(load_scenario_text(_wide(45)).model)  # 3**45 > 2**62: byte keys
    assert wide.pomdp.n_states == narrow.pomdp.n_states
    for a in range(narrow.pomdp.n_actions):
        assert wide.pomdp.T[a].nnz == narrow.pomdp.T[a].nnz


def test_interner_gives_stable_indices_with_either_key_kind():
    rows = np.array([[0, 1], [1, 0], [0, 1], [2, 2]], dtype=np.int32)
    for radices in (np.array([3, 3]), np.array([2**40, 2**40])):
        it = _Interner(radices)
        ids, new = it.intern(rows)
        assert ids[0] == ids[2] and len(set(ids.tolist())) == 3
        again, new2 = it.intern(rows[::-1])
        assert again.tolist() == ids[::-1].tolist()
        assert new2.size == 0
        assert it.all_rows(2).shape == (3, 2)


def test_progress_reports_and_max_states_stops_a_big_compilation():
    text = _wide(3).replace("high: 3 s", "high: 30 s")
    messages = []
    c = compile_model(load_scenario_text(text).model, progress=messages.append)
    assert any("reachable states" in m for m in messages)
    with pytest.raises(ModelError, match="more than 3 reachable states"):
        compile_model(load_scenario_text(text).model, max_states=3)
    assert c.pomdp.n_states > 3
