"""The compiler's public surface: what other planner modules may use of it."""

from __future__ import annotations

import ast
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
    rows = np.asarray(c.pomdp.meta["state_values"])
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
