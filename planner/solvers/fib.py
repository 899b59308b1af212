"""The fast informed bound (Hauskrecht 2000) as a solver: one vector per action.

``Q_a`` is computed by :func:`planner.solvers.bounds.fib_q`; the policy acts greedily on
``max_a Q_a . b``. ``value_upper`` is the FIB value at the initial belief (an upper bound,
at least as tight as QMDP's); ``value_lower`` is the best blind policy's value.
"""

from __future__ import annotations

import time

import numpy as np

from planner.core.interfaces import Progress, SolveResult
from planner.core.policy import AlphaVectorPolicy
from planner.core.pomdp import POMDP
from planner.solvers.bounds import fib_q
from planner.solvers.mdp import blind_lower_bound
from planner.solvers.model import prepare, require_discounted
from planner.solvers.result import finish

__all__ = ["FIBSolver"]


class FIBSolver:
    """Fast informed bound: an upper bound and a policy that acts on it."""

    name = "fib"

    def solve(
        self,
        pomdp: POMDP,
        time_limit: float = 60.0,
        precision: float = 1e-3,
        progress: Progress | None = None,
    ) -> SolveResult:
        """Iterate the FIB operator until it changes less than ``precision * (1 - discount)``.

        Raises:
            planner.core.errors.ModelError: if the model is undiscounted.
        """
        require_discounted(pomdp, self.name)
        t0 = time.perf_counter()
        prep = prepare(pomdp)
        g = prep.discount
        Q = fib_q(prep, epsilon=max(precision * (1.0 - g) / g, 1e-12))
        b0 = prep.initial
        upper = float(np.max(Q @ b0))
        lower = float(np.max(blind_lower_bound(pomdp) @ b0))
        return finish(
            self.name,
            AlphaVectorPolicy(Q, np.arange(prep.A), pomdp.actions),
            lower,
            upper,
            t0,
            1,
            True,
            [],
            progress,
            count="",
            detail=f"lower {lower:.6g}, upper {upper:.6g}",
        )
