"""Alpha-vector policies pick the best vector, and break ties towards the lowest index."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.errors import ModelError
from planner.core.policy import AlphaVectorPolicy


def tied_policy() -> AlphaVectorPolicy:
    # Vectors 0 and 1 are equal; vector 2 ties with them at the uniform belief.
    return AlphaVectorPolicy(np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]), np.array([2, 0, 1, 3]))


def test_a_tie_goes_to_the_vector_with_the_lowest_index():
    p = tied_policy()
    assert p.best(np.array([1.0, 0.0])).tolist() == [0]
    assert p.action(np.array([1.0, 0.0])) == 2
    assert p.best(np.array([0.5, 0.5])).tolist() == [0]
    assert p.best(np.array([0.0, 1.0])).tolist() == [2]


def test_a_batch_breaks_ties_as_single_beliefs_do():
    p = tied_policy()
    beliefs = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    assert p.best(beliefs).tolist() == [0, 0, 2]
    assert p.actions(beliefs).tolist() == [p.action(b) for b in beliefs]


def test_one_belief_and_a_batch_pick_the_same_vectors_on_random_policies():
    rng = np.random.default_rng(7)
    for S, K in ((3, 5), (300, 40)):
        alphas = rng.standard_normal((K, S))
        alphas[K // 2] = alphas[0]  # an exact duplicate
        p = AlphaVectorPolicy(alphas, rng.integers(0, 4, size=K))
        beliefs = rng.dirichlet(np.ones(S), size=200)
        one_by_one = [int(p.best(b)[0]) for b in beliefs]
        assert p.best(beliefs).tolist() == one_by_one
        assert K // 2 not in one_by_one


def test_the_chosen_vector_attains_the_value_estimate():
    rng = np.random.default_rng(3)
    p = AlphaVectorPolicy(rng.standard_normal((20, 50)), np.arange(20))
    for b in rng.dirichlet(np.ones(50), size=20):
        assert p.alphas[p.best(b)[0]] @ b == pytest.approx(p.value(b), abs=1e-12)


def test_action_value_is_action_and_value_in_one_product():
    rng = np.random.default_rng(5)
    p = AlphaVectorPolicy(rng.standard_normal((30, 40)), rng.integers(0, 3, size=30))
    for b in rng.dirichlet(np.ones(40), size=50):
        assert p.action_value(b) == (p.action(b), p.value(b))
    t = tied_policy()
    assert t.action_value(np.array([1.0, 0.0])) == (2, 1.0)  # the tie goes to the lowest index here too
    with pytest.raises(ModelError, match="belief has 3 entries"):
        t.action_value(np.ones(3) / 3)


def test_a_belief_of_the_wrong_length_is_refused():
    with pytest.raises(ModelError, match="belief has 3 entries, the policy's vectors have 2"):
        tied_policy().action(np.ones(3) / 3)
