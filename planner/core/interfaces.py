"""The planner's interfaces, in the split POMDPs.jl made standard.

* a model: :class:`planner.core.pomdp.POMDP`;
* a solver: ``solve(pomdp, time_limit, precision) -> SolveResult``;
* a policy: ``action(belief)`` / ``value(belief)`` (batched variants take ``(N, S)``);
* a belief updater: ``update(belief, action, observation)`` returns a new belief and
  never mutates its input;
* a simulator: see :mod:`planner.core.simulate`.

Implementations live beside this module (``planner/solvers/``, ``planner/core/belief.py``,
``planner/core/policy.py``, ``planner/core/simulate.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from planner.core.pomdp import POMDP

__all__ = ["Policy", "Progress", "SolveResult", "Solver", "Updater"]

#: A progress callback: ``progress(message)``; solvers call it from time to time.
Progress = Callable[[str], None]


@runtime_checkable
class Policy(Protocol):
    """Maps beliefs to actions."""

    def action(self, belief: np.ndarray) -> int:
        """The action index for one belief of shape ``(S,)``."""
        ...

    def actions(self, beliefs: np.ndarray) -> np.ndarray:
        """Action indices for beliefs of shape ``(N, S)``; returns shape ``(N,)``."""
        ...

    def value(self, belief: np.ndarray) -> float:
        """The policy's value estimate at one belief."""
        ...


@runtime_checkable
class Updater(Protocol):
    """Bayesian belief filter for one model."""

    def update(self, belief: np.ndarray, action: int, observation: int) -> np.ndarray:
        """Return the posterior belief; never mutates ``belief``.

        Raises:
            planner.core.errors.ZeroProbabilityObservation: if the observation has
                zero probability after ``belief`` and ``action``.
        """
        ...


@dataclass
class SolveResult:
    """What a solver returns: a policy plus what it knows about its quality.

    Attributes:
        policy: the policy (for point-based solvers, an alpha-vector policy).
        solver: the solver's name, as ``comity solve --solver`` spells it.
        value_lower: a lower bound (or estimate) of the optimal value at the initial belief.
        value_upper: an upper bound at the initial belief, or ``None`` if the solver has none.
        seconds: wall-clock time spent.
        iterations: solver iterations (backups, sweeps, trials — solver-specific).
        converged: whether ``precision`` was reached before ``time_limit``.
        history: ``(seconds, lower, upper)`` samples for anytime plots.
        setup_seconds: seconds from the call to the first backup (model preparation
            and start-up bounds), where the solver records it, else ``None``.
    """

    policy: Policy
    solver: str
    value_lower: float
    value_upper: float | None
    seconds: float
    iterations: int = 0
    converged: bool = False
    history: list[tuple[float, float, float | None]] = field(default_factory=list)
    setup_seconds: float | None = None


class Solver(Protocol):
    """Any solver: anytime, stopping at ``time_limit`` seconds or once within ``precision``."""

    name: str

    def solve(
        self,
        pomdp: POMDP,
        time_limit: float = 60.0,
        precision: float = 1e-3,
        progress: Progress | None = None,
    ) -> SolveResult:
        """Solve ``pomdp``.

        Raises:
            planner.core.errors.ModelError: if the model is not one this solver handles
                (for example an undiscounted model for a discounted solver).
        """
        ...
