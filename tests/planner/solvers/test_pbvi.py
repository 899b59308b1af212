"""PBVI keeps expanding until no successor belief is new, so it never stops at the blind policy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.pomdp import POMDP
from planner.core.simulate import evaluate
from planner.io.pomdp_reader import read_pomdp
from planner.solvers import get_solver

SHARED = Path(__file__).resolve().parents[3] / "models"
ELEVATOR = SHARED / "seed" / "elevator-noise40.pomdp"
#: The optimal value of elevator-noise40 at its initial belief (models/README.md).
ELEVATOR_VALUE = 17.11


@pytest.fixture(scope="module")
def elevator() -> POMDP:
    return read_pomdp(ELEVATOR)


def rare_clue(p: float = 0.005, discount: float = 0.95) -> POMDP:
    """A tiger whose 'listen' says nothing (belief unchanged) but with probability ``p``.

    Listening costs 1; opening the tiger's door costs 100, the other door pays 10, and
    either resets the tiger. Waiting for the clue is optimal; always listening is the
    blind policy that a set holding only the initial belief converges to.
    """
    reset = np.full((2, 2), 0.5)
    silent = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    return POMDP.create(
        states=("tiger-left", "tiger-right"),
        actions=("listen", "open-right", "open-left"),
        observations=("nothing", "clue-left", "clue-right"),
        T=[np.eye(2), reset, reset],
        O=[np.array([[1 - p, p, 0.0], [1 - p, 0.0, p]]), silent, silent],
        R=np.array([[-1.0, -1.0], [10.0, -100.0], [-100.0, 10.0]]),
        discount=discount,
        initial=[0.5, 0.5],
    )


def rare_clue_value(p: float = 0.005, g: float = 0.95) -> float:
    """Listen until the clue, open the safe door, start again: ``V = -1 + g((1-p) V + p (10 + g V))``."""
    return (-1.0 + g * p * 10.0) / (1.0 - g * (1.0 - p) - g * g * p)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_pbvi_reaches_the_elevators_value_and_its_policy_boards(elevator, seed):
    r = get_solver("pbvi", seed=seed, max_iterations=150).solve(elevator, time_limit=120, precision=1e-3)
    assert abs(r.value_lower - ELEVATOR_VALUE) < 0.5
    assert len(set(r.policy.alpha_actions.tolist())) > 1  # not "always wait"
    ev = evaluate(r.policy, elevator, episodes=1000, steps=500, seed=seed, discounted=False)
    assert ev.mean > 50


def test_pbvi_with_one_sample_per_action_still_leaves_the_initial_belief(elevator):
    r = get_solver("pbvi", seed=0, max_iterations=150, samples_per_action=1).solve(elevator, time_limit=120)
    assert abs(r.value_lower - ELEVATOR_VALUE) < 0.5


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_pbvi_does_not_converge_before_a_rare_observation_is_in_its_set(seed):
    r = get_solver("pbvi", seed=seed).solve(rare_clue(), time_limit=120, precision=1e-3)
    assert r.converged
    assert r.value_lower == pytest.approx(rare_clue_value(), abs=2e-3)
    assert r.value_lower > -19.5  # always listening is worth -20
