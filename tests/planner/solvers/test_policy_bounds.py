"""A point-based solver's claimed lower bound is earned by the policy it returns.

The vectors of a point-based solver are lower bounds of the optimal value whenever
they were backed up from other lower bounds; the greedy policy that acts on the set
earns them only if every vector's successors are still in the set. These tests
simulate that policy and check the claim (with a margin of three standard errors and
the truncated tail), on RockSample(4,4), where PBVI once claimed 15.96 while its
policy earned 9.4 and Perseus 20.74 against 11.6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.simulate import evaluate
from planner.generators.rocksample import rocksample
from planner.solvers import get_solver
from planner.solvers.backup import AlphaSet

LONG = 600.0  # the runs are capped in iterations, never in seconds


def _simulated(policy, model, episodes: int = 300) -> tuple[float, float]:
    g = model.discount
    rmax = float(np.max(np.abs(model.R))) or 1.0
    steps = int(min(400, max(10, math.ceil(math.log(0.01 * (1 - g) / rmax) / math.log(g)))))
    r = evaluate(policy, model, episodes=episodes, steps=steps, seed=0, rewards="expected", on_zero="reset")
    return float(r.mean), float(3 * r.stderr + g**steps * rmax / (1 - g))


@pytest.mark.parametrize(("name", "iterations"), [("pbvi", 10), ("perseus", 20), ("sarsop", 60)])
def test_policy_earns_its_claimed_lower_bound_on_rocksample_4_4(name, iterations):
    model = rocksample(4, 4, rng=np.random.default_rng(0))
    r = get_solver(name, seed=0, max_iterations=iterations).solve(model, time_limit=LONG)
    mean, margin = _simulated(r.policy, model)
    assert r.value_lower > 10.0  # a real policy, not the blind bound
    assert r.value_lower <= mean + margin, f"{name} claims {r.value_lower:.3f}, its policy earns {mean:.3f}"


def test_keep_keeps_the_successors_of_kept_vectors():
    s = AlphaSet(np.eye(3), np.arange(3))  # leaves (no successors)
    s.add(np.array([1.0, 1.0, 0.0]), 0, kids=np.array([0, 1]))  # column 3
    s.add(np.array([2.0, 0.0, 0.0]), 1, kids=np.array([3, 3]))  # column 4
    s.keep(np.array([4]))
    # column 4 needs 3, which needs 0 and 1: column 2 goes
    kept = s.GT[:, : s.K].T
    np.testing.assert_array_equal(kept, [[1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 0, 0]])
    assert s.kids[: s.K].tolist() == [[-1, -1], [-1, -1], [0, 1], [2, 2]]
    assert s.actions[: s.K].tolist() == [0, 1, 0, 1]


def test_sarsop_working_set_prunes_while_its_policy_graph_keeps_every_ancestor():
    import scipy.sparse as sp

    from planner.solvers.sarsop import _Lower

    lb = _Lower(AlphaSet(np.eye(3), np.arange(3)), Z=2)  # leaves: columns 0, 1, 2
    lb.add(np.array([1.0, 1.0, 0.0]), 0, kids=np.array([0, 1]))  # work 3, from 0 and 1
    lb.add(np.array([2.0, 0.0, 0.0]), 1, kids=np.array([3, 3]))  # work 4, from 3
    lb.prune(sp.csr_array(np.array([[1.0, 0.0, 0.0]])))  # only vector 4 is best there
    assert lb.work.K == 1
    np.testing.assert_array_equal(lb.work.GT[:, 0], [2, 0, 0])
    g = lb.graph
    # the graph keeps 4, what it was built from (3) and what that was built from (0, 1)
    assert g.K == 4
    np.testing.assert_array_equal(g.V[lb.where[0]], [2, 0, 0])
    rows = {tuple(g.V[i]) for i in range(g.K)}
    assert rows == {(1, 0, 0), (0, 1, 0), (1, 1, 0), (2, 0, 0)}
    top = int(lb.where[0])
    mid = int(g.kids[top, 0])
    np.testing.assert_array_equal(g.V[mid], [1, 1, 0])
    assert {tuple(g.V[k]) for k in g.kids[mid]} == {(1, 0, 0), (0, 1, 0)}
    policy = lb.final(sp.csr_array(np.array([[1.0, 0.0, 0.0]])))
    assert len(policy) == 4
