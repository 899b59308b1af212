"""MDP-based solvers: value iteration on the underlying MDP, and QMDP.

Both ignore partial observability when computing values: ``V*_MDP(b) = max_a Q(a) . b``
is an upper bound on the POMDP's optimal value at every belief, and the policy that
acts greedily on the belief-weighted ``Q`` is the QMDP policy (Littman et al. 1995).

:func:`value_iteration` is also the exact tool for a fully observable model: it works
undiscounted (``discount=1``) on models whose absorbing states make it converge.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from planner.core.errors import ModelError, PlannerError
from planner.core.interfaces import Progress, SolveResult
from planner.core.policy import AlphaVectorPolicy
from planner.core.pomdp import POMDP
from planner.solvers.result import finish

__all__ = ["QMDPSolver", "ValueIterationSolver", "blind_lower_bound", "value_iteration"]


def _stack_T(pomdp: POMDP) -> sp.csr_array:
    """All transition matrices stacked vertically: ``(A*S, S)``."""
    return sp.csr_array(sp.vstack(pomdp.T, format="csr"))


def value_iteration(
    pomdp: POMDP,
    epsilon: float = 1e-6,
    max_iter: int = 1_000_000,
    discount: float | None = None,
    V0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Value iteration on the fully observable MDP underlying ``pomdp``.

    Iterates ``Q[a] = R[a] + discount * T[a] @ V``, ``V = max_a Q[a]`` until the largest
    change of ``V`` in one sweep is below ``epsilon``.

    Args:
        pomdp: the model (observations are ignored).
        epsilon: stop when ``max |V_new - V| < epsilon``.
        max_iter: the most sweeps to run.
        discount: overrides ``pomdp.discount`` (for example ``1.0`` for the undiscounted
            values of an episodic model); ``None`` keeps the model's.
        V0: starting values ``(S,)``; zeros by default (which is what an undiscounted
            model with zero-reward absorbing states needs).

    Returns:
        ``(V, Q)``: ``V`` of shape ``(S,)`` and ``Q`` of shape ``(A, S)``.

    Raises:
        PlannerError: if the values have not converged after ``max_iter`` sweeps (an
            undiscounted model without reachable absorbing states, for example).
        ModelError: if ``discount`` is outside ``(0, 1]``.
    """
    g = pomdp.discount if discount is None else float(discount)
    if not 0.0 < g <= 1.0:
        raise ModelError(f"discount must be in (0, 1], got {g}")
    S, A = pomdp.n_states, pomdp.n_actions
    Tall = _stack_T(pomdp)
    R = pomdp.R
    V = np.zeros(S) if V0 is None else np.asarray(V0, dtype=np.float64).copy()
    for _ in range(max_iter):
        Q = R + g * (Tall @ V).reshape(A, S)
        V_new = Q.max(axis=0)
        delta = float(np.max(np.abs(V_new - V)))
        V = V_new
        if delta < epsilon or not np.isfinite(delta):
            break
    else:
        raise PlannerError(
            f"value iteration did not converge in {max_iter} sweeps (last change {delta:.3g}, "
            f"discount {g}); an undiscounted model needs absorbing states that every policy reaches"
        )
    if not np.isfinite(delta):
        raise PlannerError(f"value iteration diverged (discount {g}): values are not finite")
    Q = R + g * (Tall @ V).reshape(A, S)
    return Q.max(axis=0), Q


def blind_lower_bound(
    pomdp: POMDP, iterations: int = 10_000, tol: float = 1e-9, deadline: float = math.inf
) -> np.ndarray:
    """Alpha vectors of the blind policies "always take action a" (Hauskrecht 1997).

    Each ``alpha_a`` solves ``alpha_a = R[a] + discount * T[a] @ alpha_a``; every one is
    a lower bound of the optimal value, so ``max_a alpha_a . b`` is too.

    The vectors are computed by iteration from the worst constant value
    ``min R / (1 - discount)``, which keeps each iterate a lower bound (so stopping
    early, at ``deadline``, is safe), with one sparse product of the block-diagonal
    ``diag(T[0], ..., T[A-1])`` per sweep. When every row of ``T`` sums to 1, the last
    sweep is raised by MacQueen's bound ``discount / (1 - discount) * min(change)``
    per action, still a lower bound and much closer to the fixed point after a few
    sweeps.

    Args:
        pomdp: the model; must be discounted.
        iterations: the most iterations of policy evaluation.
        tol: stop once MacQueen's bounds are this close (without them: once no entry
            changes more than this).
        deadline: a ``time.perf_counter()`` value after which to stop iterating.

    Returns:
        ``(A, S)`` alpha vectors, row ``a`` for action ``a``.

    Raises:
        ModelError: if the model is undiscounted (``discount == 1``).
    """
    g = pomdp.discount
    if g >= 1.0:
        raise ModelError("blind-policy lower bounds need a discount below 1")
    S, A = pomdp.n_states, pomdp.n_actions
    Tb = sp.csr_array(sp.block_diag(pomdp.T, format="csr"))
    R = np.ascontiguousarray(pomdp.R, dtype=np.float64).ravel()
    alpha = np.full(A * S, R.min() / (1.0 - g))
    stochastic = bool(np.all(np.abs(Tb.sum(axis=1) - 1.0) < 1e-9))
    change = None
    for it in range(iterations):
        new = R + g * (Tb @ alpha)
        change = new - alpha
        alpha = new
        if stochastic:
            per = change.reshape(A, S)
            done = float(np.max(per.max(axis=1) - per.min(axis=1))) * g / (1.0 - g) < tol
        else:
            done = float(np.max(np.abs(change))) < tol
        if done or (it % 4 == 3 and time.perf_counter() > deadline):
            break
    out = alpha.reshape(A, S).copy()
    if stochastic and change is not None:
        low = change.reshape(A, S).min(axis=1)
        out += (g / (1.0 - g) * np.maximum(low, 0.0))[:, None]
    return out


def _upper_init(pomdp: POMDP) -> np.ndarray:
    g = pomdp.discount
    return np.full(pomdp.n_states, pomdp.R.max() / (1.0 - g))


class ValueIterationSolver:
    """Value iteration on the underlying MDP; the policy acts on the belief-weighted Q.

    ``value_upper`` is ``max_a Q(a) . b0``, the MDP value, an upper bound of the POMDP's
    optimum; ``value_lower`` is the best blind policy's value (a lower bound), or
    ``-inf`` for an undiscounted model.
    """

    name = "vi"

    def __init__(self, max_iter: int = 1_000_000) -> None:
        self.max_iter = max_iter

    def solve(
        self,
        pomdp: POMDP,
        time_limit: float = 60.0,
        precision: float = 1e-3,
        progress: Progress | None = None,
    ) -> SolveResult:
        """Run value iteration until the residual bound is below ``precision`` or time is up.

        For a discounted model the values start at ``max R / (1 - discount)`` and fall
        monotonically, so they stay an upper bound at every step; the loop stops once
        ``discount / (1 - discount) * residual < precision``. An undiscounted model starts
        at zero and stops once the residual is below ``precision``.

        Raises:
            PlannerError: if an undiscounted model's values diverge.
        """
        t0 = time.perf_counter()
        g = pomdp.discount
        S, A = pomdp.n_states, pomdp.n_actions
        Tall = _stack_T(pomdp)
        R = pomdp.R
        b0 = pomdp.initial
        V = _upper_init(pomdp) if g < 1.0 else np.zeros(S)
        history: list[tuple[float, float, float | None]] = []
        converged = False
        it = 0
        last_report = t0
        Q = R + g * (Tall @ V).reshape(A, S)
        while it < self.max_iter:
            it += 1
            Q = R + g * (Tall @ V).reshape(A, S)
            V_new = Q.max(axis=0)
            delta = float(np.max(np.abs(V_new - V)))
            V = V_new
            if not np.isfinite(delta):
                raise PlannerError(f"value iteration diverged on an undiscounted model after {it} sweeps")
            bound = delta * g / (1.0 - g) if g < 1.0 else delta
            now = time.perf_counter()
            if bound < precision:
                converged = True
                break
            if now - t0 >= time_limit:
                break
            if progress and now - last_report >= 1.0:
                last_report = now
                progress(f"vi: sweep {it}, {now - t0:.1f}s, value {float(V @ b0):.6g}, residual {delta:.3g}")
        upper = float(np.max(Q @ b0))
        lower = float(np.max(blind_lower_bound(pomdp) @ b0)) if g < 1.0 else float("-inf")
        policy = AlphaVectorPolicy(Q.copy(), np.arange(A), pomdp.actions)
        return finish(
            self.name,
            policy,
            lower,
            upper,
            t0,
            it,
            converged,
            history,
            progress,
            count=f"{it} sweeps",
            detail=f"lower {lower:.6g}, upper {upper:.6g}",
        )


class QMDPSolver(ValueIterationSolver):
    """QMDP (Littman, Cassandra & Kaelbling 1995): one alpha vector ``Q(a, .)`` per action.

    The same computation as :class:`ValueIterationSolver`; it exists under its own
    name because the literature treats QMDP as a POMDP policy in its own right.
    """

    name = "qmdp"
