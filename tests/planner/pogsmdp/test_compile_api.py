"""The compiler's public surface: what other planner modules may use of it."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import planner.pogsmdp.compile as compile_mod
from planner.core.errors import ModelError
from planner.pogsmdp.compile import compile_model, observation_model
from scenarios.loader import load_scenario

ROOT = Path(__file__).resolve().parents[3]


def _imported_from_compile(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == "planner.pogsmdp.compile":
            names.update(a.name for a in node.names)
    return names


@pytest.mark.parametrize("module", ["planner/verify/graph.py", "planner/verify/check.py"])
def test_verification_imports_only_public_names_of_the_compiler(module):
    used = _imported_from_compile(ROOT / module)
    assert used <= set(compile_mod.__all__), f"{module} uses private names {sorted(used - set(compile_mod.__all__))}"


@pytest.mark.parametrize("intent", ["hidden", "observable"])
def test_observation_model_gives_the_compiled_models_observations(intent):
    m = load_scenario("elevator", with_world=False).model
    c = compile_model(m, intent=intent)
    V = len(m.variables)
    rows = c.states.state_values
    labels, O = observation_model(m, rows, intent)
    assert len(O) == len(m.actions)
    col = [list(c.pomdp.observations).index(x) for x in labels]
    for a in range(len(m.actions)):
        mine = O[a].toarray()
        theirs = sp.csr_array(c.pomdp.O[a]).toarray()[:, col]
        np.testing.assert_allclose(mine, theirs)
        np.testing.assert_allclose(mine.sum(axis=1), 1.0)
    assert rows.shape[1] == V


def test_observation_model_refuses_the_full_intent():
    m = load_scenario("elevator", with_world=False).model
    with pytest.raises(ModelError, match="intent must be 'hidden' or 'observable'"):
        observation_model(m, np.zeros((1, len(m.variables)), dtype=np.int64), "full")


def test_compile_returns_what_each_state_stands_for_as_a_typed_record():
    m = load_scenario("elevator", with_world=False).model
    c = compile_model(m, time_model="memoryless", intent="observable")
    st = c.states
    assert (st.time_model, st.intent, st.dt) == ("memoryless", "observable", m.step_seconds)
    assert st.n_states == c.pomdp.n_states == st.state_values.shape[0] == st.terminal.shape[0]
    assert st.variables == tuple(m.variable_names) and st.hidden == tuple(m.hidden_variables)
    assert st.state_clocks.shape == (st.n_states, len(m.events))
    exit_ = st.states_where("intent", "exit")
    assert exit_.dtype == bool and 0 < exit_.sum() < st.n_states
    assert (
        st.state_values[exit_, st.variable_index("intent")] == st.values[st.variable_index("intent")].index("exit")
    ).all()
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.dt = 2.0  # type: ignore[misc]
    assert "state_values" not in c.pomdp.meta


def test_state_space_look_ups_name_what_is_missing():
    c = compile_model(load_scenario("elevator", with_world=False).model)
    with pytest.raises(ModelError, match="no variable 'mood'"):
        c.states.variable_index("mood")
    with pytest.raises(ModelError, match="variable 'intent' has no value 'dance'"):
        c.states.states_where("intent", "dance")
