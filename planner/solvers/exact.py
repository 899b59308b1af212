"""Exact value iteration by incremental pruning (Cassandra, Littman & Zhang 1997).

For tiny models only: the number of vectors can grow very fast. One iteration builds,
per action ``a`` and observation ``o``, the projected set
``G[a][o] = {R[a] / Z + discount * M[a][o] @ alpha}``, cross-sums them one observation
at a time with a prune after each sum, and prunes the union over actions. Pruning
removes pointwise-dominated and duplicate vectors, keeps every vector that is the best
at one of a fixed grid of sample beliefs, and decides the rest with Lark's linear
program (``scipy.optimize.linprog``): keep a vector if some belief prefers it to all
others by more than a tolerance.

The iteration is ``V_{n+1} = prune(H V_n  ∪  V_n)``, started from a lower bound ``V_0``
(the blind policies' vectors, improved by a short Perseus run when ``warm_start`` is
set): every iterate stays a lower bound, rises monotonically and converges to the
optimum like exact value iteration. The upper bound is the Bellman-residual bound
``H V_n + discount / (1 - discount) * ||H V_n - V_n||`` with the sup norm over the
simplex computed by linear programs.
"""

from __future__ import annotations

import time

import numpy as np

from planner.core.errors import ModelError, PlannerBug
from planner.core.interfaces import Progress, SolveResult
from planner.core.policy import AlphaVectorPolicy
from planner.core.pomdp import POMDP
from planner.solvers.mdp import blind_lower_bound
from planner.solvers.model import Prepared, prepare, require_discounted
from planner.solvers.result import finish

__all__ = ["IncrementalPruningSolver", "prune"]

#: The most states the exact solver accepts.
MAX_STATES = 40


class _OutOfTime(Exception):
    pass


def _lp_advantage(v: np.ndarray, others: np.ndarray) -> tuple[float, np.ndarray | None]:
    """``max_b min_j (v - others_j) . b`` over the simplex, and the maximising belief."""
    S = v.shape[0]
    if others.shape[0] == 0:
        return np.inf, None
    # variables: b (S), t; maximise t <=> minimise -t
    c = np.zeros(S + 1)
    c[-1] = -1.0
    A_ub = np.hstack([-(v[None, :] - others), np.ones((others.shape[0], 1))])
    b_ub = np.zeros(others.shape[0])
    A_eq = np.zeros((1, S + 1))
    A_eq[0, :S] = 1.0
    bounds = [(0.0, None)] * S + [(None, None)]
    from scipy.optimize import linprog  # imported here: it costs 0.3 s at start-up

    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=bounds, method="highs")
    if res.status != 0:
        return -np.inf, None
    return float(-res.fun), res.x[:S]


def prune(
    alphas: np.ndarray, actions: np.ndarray, grid: np.ndarray, tol: float = 1e-7, deadline: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """The vectors of ``alphas`` that are strictly best at some belief.

    Args:
        alphas: ``(K, S)`` candidate vectors.
        actions: ``(K,)`` their actions.
        grid: ``(G, S)`` sample beliefs; a vector best at one of them is kept without an LP.
        tol: a vector must beat the others by more than this somewhere.
        deadline: ``time.perf_counter()`` value after which pruning gives up.

    Returns:
        The kept ``(alphas, actions)``.
    """
    _, u = np.unique(np.round(alphas, 10), axis=0, return_index=True)
    alphas, actions = alphas[np.sort(u)], actions[np.sort(u)]
    K = alphas.shape[0]
    if K <= 1:
        return alphas, actions
    # pointwise dominance: j dominated if some other i >= j everywhere
    ge = np.asarray((alphas[:, None, :] >= alphas[None, :, :] - tol).all(axis=2))  # ge[i, j]: i >= j
    np.fill_diagonal(ge, False)
    # j is dominated by i unless they are equal within tol, when the first one stays
    lower_index = np.tri(K, K, -1, dtype=bool)  # [i, j]: i < j
    dominated = (ge & (~ge.T | lower_index)).any(axis=0)
    cand = np.flatnonzero(~dominated)
    alphas, actions = alphas[cand], actions[cand]
    K = alphas.shape[0]
    keep = np.zeros(K, dtype=bool)
    keep[np.unique(np.argmax(grid @ alphas.T, axis=1))] = True
    for k in np.flatnonzero(~keep):
        if time.perf_counter() > deadline:
            raise _OutOfTime
        others = alphas[np.arange(K) != k]
        adv, _ = _lp_advantage(alphas[k], others)
        if adv > tol:
            keep[k] = True
    return alphas[keep], actions[keep]


class IncrementalPruningSolver:
    """Exact POMDP value iteration by incremental pruning; for tiny models.

    Args:
        grid_size: sample beliefs used to keep vectors without an LP.
        seed: seed for the sample beliefs.
        warm_start: the fraction of the time limit (at most 2 s) given to Perseus for
            the starting lower bound; 0 starts from the blind policies.
        warm_iterations: if given, the warm start runs Perseus for this many stages (or
            until it converges) within ``warm_start`` of the time limit, without the 2 s
            cap, so that the start, and so the run, does not depend on the machine's
            speed.
        max_iterations: stop after this many exact backups (``None``: no limit).
    """

    name = "ip"

    def __init__(
        self,
        grid_size: int = 200,
        seed: int = 0,
        warm_start: float = 0.1,
        warm_iterations: int | None = None,
        max_iterations: int | None = None,
    ) -> None:
        self.warm_iterations = warm_iterations
        self.max_iterations = max_iterations
        self.grid_size = grid_size
        self.seed = seed
        self.warm_start = warm_start

    def solve(
        self,
        pomdp: POMDP,
        time_limit: float = 60.0,
        precision: float = 1e-3,
        progress: Progress | None = None,
    ) -> SolveResult:
        """Iterate exact backups until the bounds at the initial belief are within ``precision``.

        Returns the last finished iteration's vectors if time runs out mid-iteration.

        Raises:
            planner.core.errors.ModelError: if the model is undiscounted or has more than
                :data:`MAX_STATES` states.
        """
        require_discounted(pomdp, self.name)
        if pomdp.n_states > MAX_STATES:
            raise ModelError(
                f"solver 'ip' is exact and meant for tiny models: {pomdp.n_states} states is more "
                f"than its limit of {MAX_STATES}; use 'sarsop'"
            )
        t0 = time.perf_counter()
        deadline = t0 + time_limit
        prep = prepare(pomdp)
        S, A, Z, g = prep.S, prep.A, prep.Z, prep.discount
        rng = np.random.default_rng(self.seed)
        grid = np.vstack([np.eye(S), prep.initial, rng.dirichlet(np.ones(S), size=self.grid_size)])
        V0, Va0 = blind_lower_bound(pomdp), np.arange(A)
        if self.warm_start > 0:
            from planner.solvers.pbvi import PerseusSolver

            warm_time = self.warm_start * time_limit
            if self.warm_iterations is None:
                warm_time = min(2.0, warm_time)
            warm = PerseusSolver(seed=self.seed, n_beliefs=300, max_iterations=self.warm_iterations).solve(
                pomdp, time_limit=warm_time, precision=precision
            )
            wp = warm.policy
            if not isinstance(wp, AlphaVectorPolicy):
                raise PlannerBug(f"ip warm start: Perseus returned a {type(wp).__name__}, not an AlphaVectorPolicy")
            V0 = np.vstack([V0, wp.alphas])
            Va0 = np.concatenate([Va0, wp.alpha_actions])
        V, Va = prune(V0, Va0, grid)
        b0 = prep.initial
        # per (a, o) the (S, S) matrix M[a][o], dense (tiny models)
        M = np.stack([prep.Mh[a].toarray().reshape(S, Z, S).transpose(1, 0, 2) for a in range(A)])  # (A, Z, S, S)
        history: list[tuple[float, float, float | None]] = []
        upper = None
        lower = float(np.max(V @ b0))
        it = 0
        converged = False
        last = t0
        while time.perf_counter() < deadline:
            if self.max_iterations is not None and it >= self.max_iterations:
                break
            try:
                HV, HA = self._backup(prep, M, V, grid, deadline)
                newV, newA = prune(np.vstack([HV, V]), np.concatenate([HA, Va]), grid, deadline=deadline)
            except _OutOfTime:
                break
            it += 1
            # ||HV - V|| over the simplex, both directions
            resid = 0.0
            for X, Y in ((HV, V), (V, HV)):
                for k in range(X.shape[0]):
                    adv, _ = _lp_advantage(X[k], Y)
                    resid = max(resid, adv)
            V, Va = newV, newA
            lower = float(np.max(V @ b0))
            upper = float(np.max(HV @ b0)) + g / (1.0 - g) * resid
            now = time.perf_counter()
            history.append((now - t0, lower, upper))
            if progress and now - last >= 1.0:
                last = now
                progress(f"ip: iteration {it}, {now - t0:.1f}s, lower {lower:.6g}, upper {upper:.6g}, vectors {len(V)}")
            if upper - lower < precision:
                converged = True
                break
        return finish(
            self.name,
            AlphaVectorPolicy(V, Va, pomdp.actions),
            lower,
            upper,
            t0,
            it,
            converged,
            history,
            progress,
            count=f"{it} iterations",
            detail=f"lower {lower:.6g}, vectors {len(V)}",
            record=False,
        )

    def _backup(
        self, prep: Prepared, M: np.ndarray, V: np.ndarray, grid: np.ndarray, deadline: float
    ) -> tuple[np.ndarray, np.ndarray]:
        A, Z, g = prep.A, prep.Z, prep.discount
        all_v: list[np.ndarray] = []
        all_a: list[np.ndarray] = []
        for a in range(A):
            acc: np.ndarray | None = None
            for o in range(Z):
                G = prep.R[a][None, :] / Z + g * (V @ M[a, o].T)  # (K, S): row k = R/Z + g M @ alpha_k
                G, _ = prune(G, np.full(G.shape[0], a), grid, deadline=deadline)
                if acc is None:
                    acc = G
                else:
                    cross = (acc[:, None, :] + G[None, :, :]).reshape(-1, acc.shape[1])
                    acc, _ = prune(cross, np.full(cross.shape[0], a), grid, deadline=deadline)
            if acc is None:  # Z >= 1: prepare() cannot build a model without observations
                raise PlannerBug(f"ip backup: action {a} has no observations (Z = {Z})")
            all_v.append(acc)
            all_a.append(np.full(acc.shape[0], a))
        return prune(np.vstack(all_v), np.concatenate(all_a), grid, deadline=deadline)
