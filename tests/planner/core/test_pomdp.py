"""The POMDP type validates itself and names what is wrong."""

import numpy as np
import pytest

from planner.core.errors import ModelError
from planner.core.pomdp import POMDP


def tiger(listen_accuracy: float = 0.85) -> POMDP:
    p = listen_accuracy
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


def test_valid_model_has_uniform_default_start():
    m = tiger()
    assert m.n_states == 2 and m.n_actions == 3 and m.n_observations == 2
    assert np.allclose(m.initial, [0.5, 0.5])


def test_row_that_does_not_sum_to_one_names_action_state_and_sum():
    with pytest.raises(ModelError, match=r"action 'listen', state 'tiger-right' sums to 0\.9"):
        POMDP.create(
            states=("tiger-left", "tiger-right"),
            actions=("listen",),
            observations=("x",),
            T=[np.array([[1.0, 0.0], [0.0, 0.9]])],
            O=[np.ones((2, 1))],
            R=np.zeros((1, 2)),
            discount=0.95,
        )


def test_row_within_pomdp_solve_tolerance_is_accepted():
    m = POMDP.create(
        ("a", "b"),
        ("x",),
        ("o",),
        [np.array([[1.0, 0.0], [0.0, 1.0 - 5e-6]])],
        [np.ones((2, 1))],
        np.zeros((1, 2)),
        0.9,
    )
    assert m.n_states == 2


def test_equality_compares_dynamics():
    assert tiger() == tiger()
    assert tiger() != tiger(0.8)


def test_unknown_name_lists_known_ones():
    with pytest.raises(ModelError, match="unknown action 'jump'.*listen"):
        tiger().action_index("jump")
