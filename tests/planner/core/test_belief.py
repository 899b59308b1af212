"""Belief updates are exact Bayes filters, batched and single alike, and never NaN."""

import numpy as np
import pytest
import scipy.sparse as sp

from planner.core.belief import BeliefUpdater
from planner.core.errors import ModelError, ZeroProbabilityObservation
from planner.core.interfaces import Updater
from planner.core.pomdp import POMDP


def tiger(p: float = 0.85) -> POMDP:
    reset = np.full((2, 2), 0.5)
    return POMDP.create(
        states=("tiger-left", "tiger-right"),
        actions=("listen", "open-left", "open-right"),
        observations=("tiger-left", "tiger-right"),
        T=[np.eye(2), reset, reset],
        O=[np.array([[p, 1 - p], [1 - p, p]]), np.full((2, 2), 0.5), np.full((2, 2), 0.5)],
        R=np.array([[-1.0, -1.0], [-100.0, 10.0], [10.0, -100.0]]),
        discount=0.95,
    )


def random_model(S: int, A: int, Z: int, k: int, seed: int) -> POMDP:
    """A random sparse model with k successors per state and sparse observations."""
    rng = np.random.default_rng(seed)
    T, O = [], []
    for _ in range(A):
        cols = rng.integers(0, S, size=(S, k))
        vals = rng.random((S, k))
        t = sp.csr_array((vals.ravel(), (np.repeat(np.arange(S), k), cols.ravel())), shape=(S, S))
        t = sp.csr_array(t / t.sum(axis=1)[:, None])
        T.append(t)
        oc = rng.integers(0, Z, size=(S, 2))
        ov = rng.random((S, 2))
        o = sp.csr_array((ov.ravel(), (np.repeat(np.arange(S), 2), oc.ravel())), shape=(S, Z))
        O.append(sp.csr_array(o / o.sum(axis=1)[:, None]))
    names = [f"s{i}" for i in range(S)]
    return POMDP.create(names, [f"a{i}" for i in range(A)], [f"o{i}" for i in range(Z)], T, O, np.zeros((A, S)), 0.95)


def brute_force_update(m: POMDP, b: np.ndarray, a: int, o: int) -> np.ndarray:
    T = m.T[a].toarray()
    O = m.O[a].toarray()
    new = (b @ T) * O[:, o]
    return new / new.sum()


def test_updater_satisfies_the_updater_protocol():
    assert isinstance(BeliefUpdater(tiger()), Updater)


def test_listening_to_the_left_once_gives_the_textbook_posterior():
    b = BeliefUpdater(tiger()).update(np.array([0.5, 0.5]), 0, 0)
    assert np.allclose(b, [0.85, 0.15])


def test_update_does_not_mutate_the_prior():
    b = np.array([0.5, 0.5])
    BeliefUpdater(tiger()).update(b, 0, 1)
    assert np.array_equal(b, [0.5, 0.5])


def test_update_matches_a_dense_bayes_rule_on_a_random_sparse_model():
    m = random_model(50, 3, 7, 4, seed=1)
    upd = BeliefUpdater(m)
    rng = np.random.default_rng(2)
    b = rng.dirichlet(np.ones(50))
    for a in range(3):
        p = upd.observation_probabilities(b, a)
        for o in np.flatnonzero(p > 0):
            assert np.allclose(upd.update(b, a, int(o)), brute_force_update(m, b, a, int(o)))


def test_observation_probabilities_sum_to_one_and_match_the_batch_form():
    m = random_model(40, 3, 5, 3, seed=3)
    upd = BeliefUpdater(m)
    B = np.random.default_rng(4).dirichlet(np.ones(40), size=6)
    acts = np.array([0, 1, 2, 2, 1, 0])
    P = upd.observation_probabilities(B, acts)
    assert P.shape == (6, 5)
    assert np.allclose(P.sum(axis=1), 1.0)
    for i in range(6):
        assert np.allclose(P[i], upd.observation_probabilities(B[i], int(acts[i])))


def test_batched_update_equals_one_by_one_update():
    m = random_model(60, 4, 6, 5, seed=5)
    upd = BeliefUpdater(m)
    rng = np.random.default_rng(6)
    B = rng.dirichlet(np.ones(60), size=30)
    acts = rng.integers(0, 4, size=30)
    obs = np.array([rng.choice(6, p=upd.observation_probabilities(B[i], int(acts[i]))) for i in range(30)])
    batch = upd.update_batch(B, acts, obs)
    for i in range(30):
        assert np.allclose(batch[i], upd.update(B[i], int(acts[i]), int(obs[i])), atol=1e-12)


def test_batched_update_accepts_one_action_for_all_rows():
    upd = BeliefUpdater(tiger())
    B = np.array([[0.5, 0.5], [0.85, 0.15]])
    out = upd.update_batch(B, 0, np.array([0, 0]))
    assert np.allclose(out[0], [0.85, 0.15])
    assert np.allclose(out[1], upd.update(B[1], 0, 0))


def certain_model() -> POMDP:
    # observation "left" is impossible when the state is "right" (perfect sensor)
    return POMDP.create(
        ("left", "right"), ("look",), ("left", "right"), [np.eye(2)], [np.eye(2)], np.zeros((1, 2)), 0.9
    )


def test_zero_probability_observation_raises_naming_the_rows():
    upd = BeliefUpdater(certain_model())
    B = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.5, 0.5]])
    with pytest.raises(ZeroProbabilityObservation) as err:
        upd.update_batch(B, 0, np.array([0, 0, 0, 0]))
    assert err.value.belief_indices == [1, 2]
    assert "[1, 2]" in str(err.value) and "'left'" in str(err.value)


def test_single_zero_probability_update_raises_instead_of_returning_nan():
    with pytest.raises(ZeroProbabilityObservation):
        BeliefUpdater(certain_model()).update(np.array([0.0, 1.0]), 0, 0)


def test_zero_probability_can_keep_the_prior_and_flag_it():
    upd = BeliefUpdater(certain_model())
    B = np.array([[0.0, 1.0], [0.5, 0.5]])
    res = upd.update_batch_flagged(B, 0, np.array([0, 0]), on_zero="keep")
    assert res.zero_rows.tolist() == [True, False]
    assert np.allclose(res.beliefs, [[0.0, 1.0], [1.0, 0.0]])


def test_zero_probability_can_reset_to_the_initial_belief():
    upd = BeliefUpdater(certain_model(), on_zero="reset")
    res = upd.update_flagged(np.array([0.0, 1.0]), 0, 0)
    assert res.zero_probability
    assert np.allclose(res.belief, [0.5, 0.5])


def test_resync_moves_an_impossible_observation_to_the_states_that_give_it():
    upd = BeliefUpdater(certain_model(), on_zero="resync")
    res = upd.update_flagged(np.array([0.0, 1.0]), 0, 0)  # certain of "right", the sensor says "left"
    assert res.zero_probability and res.resynced
    assert np.allclose(res.belief, [1.0, 0.0])  # it follows what it sees, not where the model put it


def test_resync_of_a_batch_leaves_possible_rows_as_bayes_and_flags_the_resynced_ones():
    upd = BeliefUpdater(certain_model())
    B = np.array([[0.0, 1.0], [0.5, 0.5]])
    res = upd.update_batch_flagged(B, 0, np.array([0, 0]), on_zero="resync")
    assert res.zero_rows.tolist() == [True, False] and res.resynced_rows.tolist() == [True, False]
    assert np.allclose(res.beliefs, [[1.0, 0.0], [1.0, 0.0]])
    single = upd.update_flagged(B[0], 0, 0, on_zero="resync")
    assert np.array_equal(res.beliefs[0], single.belief)


def test_resync_gives_the_normalised_likelihood_of_what_was_seen():
    m = random_model(8, 2, 4, 2, seed=4)
    upd = BeliefUpdater(m, on_zero="resync")
    checked = 0
    for s0 in range(8):
        b = np.eye(8)[s0]
        for a in range(2):
            p = upd.observation_probabilities(b, a)
            for o in np.flatnonzero(p == 0):
                col = m.O[a].toarray()[:, o]
                if col.sum() == 0:
                    continue
                res = upd.update_flagged(b, a, int(o))
                assert res.zero_probability and res.resynced
                assert np.allclose(res.belief, col / col.sum())
                checked += 1
    assert checked > 0


def test_resync_with_no_state_giving_the_observation_keeps_the_prediction():
    never = POMDP.create(("a", "b"), ("go",), ("x", "y"), [np.eye(2)], [np.array([[1.0, 0.0], [1.0, 0.0]])],
                         np.zeros((1, 2)), 0.9)  # fmt: skip
    res = BeliefUpdater(never, on_zero="resync").update_flagged(np.array([0.3, 0.7]), 0, 1)
    assert res.zero_probability and not res.resynced
    assert np.allclose(res.belief, [0.3, 0.7])


def test_unknown_zero_rule_is_rejected():
    with pytest.raises(ModelError, match="on_zero"):
        BeliefUpdater(tiger(), on_zero="ignore")


def test_wrong_belief_shape_and_bad_indices_name_the_problem():
    upd = BeliefUpdater(tiger())
    with pytest.raises(ModelError, match="shape"):
        upd.update(np.ones(3) / 3, 0, 0)
    with pytest.raises(ModelError, match="action index 7"):
        upd.update(np.array([0.5, 0.5]), 7, 0)
    with pytest.raises(ModelError, match="observation index 2"):
        upd.update_batch(np.array([[0.5, 0.5]]), 0, np.array([2]))


def test_precomputed_matrices_give_the_same_updates():
    m = random_model(30, 3, 6, 3, seed=8)
    lazy, eager = BeliefUpdater(m), BeliefUpdater(m)
    assert eager.precompute() > 0
    b = np.random.default_rng(9).dirichlet(np.ones(30))
    for a in range(3):
        p = lazy.observation_probabilities(b, a)
        for o in np.flatnonzero(p > 0):
            assert np.array_equal(lazy.update(b, a, int(o)), eager.update(b, a, int(o)))
