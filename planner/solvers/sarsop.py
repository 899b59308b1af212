"""A bound-tracking point-based solver in the HSVI2 / SARSOP family.

It keeps two bounds of the optimal value function:

* a lower bound: alpha vectors (:class:`~planner.solvers.backup.AlphaSet`), started
  from the blind policies' vectors;
* an upper bound: a sawtooth point set (:class:`~planner.solvers.bounds.Sawtooth`),
  started from the fast informed bound's corner values.

Each trial walks down from the initial belief, depth first, as in HSVI2 (Smith &
Simmons 2005): at a belief it takes the action that is best for the upper bound and
the observation whose child has the largest weighted excess gap, and stops once the
gap at depth ``t`` is below ``epsilon / discount**t``. Both bounds are then backed up at
every belief of the path, deepest first. The trial target ``epsilon`` is a fraction of
the current gap at the initial belief (SARSOP's habit of sampling near the optimal
reachable space first, Kurniawati et al. 2008), never below ``precision``. Vectors that
are best at none of the beliefs visited so far are pruned from time to time.

The solver stops at ``time_limit`` or once ``upper - lower < precision`` at the initial
belief, and reports both bounds there.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from planner.core.interfaces import Progress, SolveResult
from planner.core.pomdp import POMDP
from planner.solvers.backup import AlphaSet
from planner.solvers.bounds import Sawtooth, fib_q
from planner.solvers.model import Prepared, prepare, require_discounted
from planner.solvers.pbvi import Stage, perseus_stage_open, sample_beliefs
from planner.solvers.result import finish

__all__ = ["SARSOPSolver"]

#: Belief entries below this are dropped from a trial's beliefs.
_TINY = 1e-12


class _BeliefSet:
    """Distinct beliefs met so far, kept sparse as a growing csr matrix."""

    def __init__(self, S: int) -> None:
        self.S = S
        self._keys: set[bytes] = set()
        self._blocks: list[sp.csr_array] = []
        self._n = 0
        self._csr: sp.csr_array | None = None

    def __len__(self) -> int:
        return self._n

    def add(self, beliefs: np.ndarray | sp.csr_array) -> None:
        """Add the rows not met before (compared to 9 decimals)."""
        B = sp.csr_array(beliefs)
        keep = []
        for i in range(B.shape[0]):
            lo, hi = B.indptr[i], B.indptr[i + 1]
            key = B.indices[lo:hi].tobytes() + np.round(B.data[lo:hi], 9).tobytes()
            if key not in self._keys:
                self._keys.add(key)
                keep.append(i)
        if keep:
            self._blocks.append(B[np.asarray(keep)] if len(keep) < B.shape[0] else B)
            self._n += len(keep)
            self._csr = None

    def csr(self) -> sp.csr_array:
        """Every belief as one ``(n, S)`` csr matrix."""
        if self._csr is None:
            self._csr = sp.csr_array(sp.vstack(self._blocks, format="csr"))
            self._blocks = [self._csr]
        return self._csr


class _Graph:
    """Vectors with their actions and successors, stored as rows (never multiplied).

    The policy graph behind the working set (:class:`_Lower`): appending a row costs
    no copy of the others (growth by half), whereas the working set's transposed,
    padded layout (:class:`~planner.solvers.backup.AlphaSet`) pays a full copy per
    growth and on RockSample(7,8) is 100 MB.
    """

    def __init__(self, start: AlphaSet, Z: int) -> None:
        K = start.K
        cap = max(64, 2 * K)
        self.V = np.empty((cap, start.S))
        self.V[:K] = start.GT[:, :K].T
        self.actions = np.zeros(cap, dtype=np.int64)
        self.actions[:K] = start.actions[:K]
        self.kids = np.full((cap, Z), -1, dtype=np.int64)
        self.K = K

    def add_many(self, alphas: np.ndarray, actions: np.ndarray, kids: np.ndarray) -> np.ndarray:
        """Append rows; returns their indices."""
        n = alphas.shape[0]
        need = self.K + n
        if need > self.V.shape[0]:
            cap = max(need, self.V.shape[0] + self.V.shape[0] // 2)
            V = np.empty((cap, self.V.shape[1]))
            V[: self.K] = self.V[: self.K]
            acts = np.zeros(cap, dtype=np.int64)
            acts[: self.K] = self.actions[: self.K]
            kd = np.full((cap, self.kids.shape[1]), -1, dtype=np.int64)
            kd[: self.K] = self.kids[: self.K]
            self.V, self.actions, self.kids = V, acts, kd
        self.V[self.K : need] = alphas
        self.actions[self.K : need] = actions
        self.kids[self.K : need] = -1
        self.kids[self.K : need, : kids.shape[1]] = kids
        self.K = need
        return np.arange(need - n, need)

    def keep(self, rows: np.ndarray) -> np.ndarray:
        """Keep ``rows`` and their successors, transitively; returns the old-to-new row map (-1: gone)."""
        mark = np.zeros(self.K, dtype=bool)
        front = np.unique(rows)
        while front.size:
            mark[front] = True
            nxt = self.kids[front].ravel()
            nxt = np.unique(nxt[nxt >= 0])
            front = nxt[~mark[nxt]]
        kept = np.flatnonzero(mark)
        where = np.full(self.K, -1, dtype=np.int64)
        where[kept] = np.arange(kept.size)
        n = kept.size
        self.V[:n] = self.V[kept]
        self.actions[:n] = self.actions[kept]
        old = self.kids[kept]
        self.kids[:n] = np.where(old >= 0, where[np.maximum(old, 0)], -1)
        self.K = n
        return where

    def alphaset(self) -> AlphaSet:
        """The graph as an :class:`~planner.solvers.backup.AlphaSet` (the policy)."""
        return AlphaSet(self.V[: self.K], self.actions[: self.K], self.kids[: self.K])


class _Lower:
    """The lower bound as a small working set over a policy graph kept beside it.

    ``work`` holds the vectors the search reads (the best at some belief met, plus
    those added since the last pruning); ``graph`` holds those and every vector they
    were backed up from, transitively, so that the greedy policy of the final set
    earns its lower bound. ``where[j]`` is the graph row of work column ``j``. Pruning
    the working set by the beliefs met drops what no search step needs (on
    elevator-noise40 the policy graph held 7,000 vectors where 260 were best at a
    belief met); the graph drops what no working vector descends from.
    """

    def __init__(self, start: AlphaSet, Z: int) -> None:
        self.graph = _Graph(start, Z)
        self.work = start
        self.where = np.arange(start.K, dtype=np.int64)
        self._graph_size = max(start.K, 16)

    def add(self, alpha: np.ndarray, action: int, kids: np.ndarray) -> None:
        """Append a vector backed up from the working columns ``kids``."""
        g = self.graph.add_many(alpha[None, :], np.array([action]), self.where[kids][None, :])
        self.work.add(alpha, action)
        self.where = np.append(self.where, g)

    def absorb(self, st: Stage) -> None:
        """Take a stage's result: the working columns ``st.old`` and the new vectors (built from working columns)."""
        n = st.alphas.shape[0]
        rows = self.graph.add_many(st.alphas, st.actions, np.where(st.kids >= 0, self.where[st.kids], -1))
        if st.old.size == self.work.K:
            self.work.add_many(st.alphas, st.actions)
            self.where = np.concatenate([self.where, rows])
        else:
            old = self.work.GT[:, st.old]
            acts = np.concatenate([self.work.actions[st.old], st.actions])
            self.work = AlphaSet(np.vstack([old.T, st.alphas]) if n else old.T, acts)
            self.where = np.concatenate([self.where[st.old], rows])
        if 2 * self._graph_size < self.graph.K:
            self.collect()

    def prune(self, beliefs: sp.csr_array) -> None:
        """Keep the working vectors best at one of ``beliefs``; then :meth:`collect`."""
        cols = np.unique(self.work.best_columns(beliefs))
        cols = cols[cols < self.work.K]
        if cols.size:
            self.work.keep(cols, closed=False)
            self.where = self.where[cols]
        self.collect()

    def collect(self) -> None:
        """Drop the graph's vectors that no working vector descends from."""
        moved = self.graph.keep(self.where)
        self.where = moved[self.where]
        self._graph_size = max(self.graph.K, 16)

    def final(self, beliefs: sp.csr_array) -> AlphaSet:
        """The policy graph of the working vectors best at ``beliefs``."""
        self.prune(beliefs)
        return self.graph.alphaset()


class _Node:
    """One belief on a trial's path, with its children cached."""

    __slots__ = ("b", "supp", "C", "p", "ub", "exact", "a")

    def __init__(self, prep: Prepared, b: np.ndarray) -> None:
        self.b = b
        self.supp = np.flatnonzero(b)
        self.C = prep.children(b)  # (A*Z, S)
        self.p = np.add.reduceat(np.append(self.C.data, 0.0), self.C.indptr[:-1]) * (np.diff(self.C.indptr) > 0)
        # the children's upper bounds from the trial's way down, which actions' are exact
        # sawtooth values (the others: corner-only), and the action the trial took
        self.ub: np.ndarray | None = None
        self.exact: np.ndarray | None = None
        self.a = -1


class SARSOPSolver:
    """HSVI2/SARSOP-style search with lower and upper bounds at the initial belief.

    Args:
        gap_fraction: a trial's target ``epsilon`` is this fraction of the current gap at
            the initial belief (HSVI2 proper uses ``precision`` throughout: ``0``). A tuple
            of fractions shares the trial time equally among them: shallow trials
            (large fractions) tighten the bounds near the start, deep ones (``0``) reach
            the beliefs that far-sighted plans need.
        max_depth: the deepest a trial goes.
        prune_growth: prune the lower bound once it has grown by this factor since the
            last pruning.
        max_iterations: stop after this many trials (``None``: no limit).
        stage_share: the share of time given to Perseus stages over the beliefs met so
            far (random-walk samples plus every trial's path); 0 runs trials only.
        n_sample: random-walk beliefs sampled at the start for those stages (for at
            most 0.1 s or 5% of ``time_limit``: in the first second of a long run they
            used to take up to 0.5 s; a sample cut short is completed at the first round
            of stages after 1 s).
        seed: seed of the random generator (sampling and stage order).
        corner_states: on models with at most this many states, the upper bound is also
            backed up at every corner (deterministic belief) after each round of stages.
        startup_share: the blind lower bound and the fast informed bound stop improving
            once these fractions of ``time_limit`` have passed (each is a valid bound
            whenever it stops; the fast informed bound usually converges well before:
            RockSample(7,8)'s takes 0.3 s, and one stopped at 0.15 s left its upper
            bound at 113 instead of 28.5).
        reuse_upper: in a trial's backups, keep the children's upper bounds found on the
            way down (still upper bounds) and query the sawtooth again only for the
            action taken and for actions whose cached bound can still be the best
            (sawtooth queries to convergence -35% on RockSample(4,4), -8 to -19% on
            teleporting-tiger-2 and elevator-noise40, same trials).
        stage_every: seconds of trials between two rounds of stages (each round
            re-reads every belief met, so rounds after every trial cost more than
            they give).
    """

    name = "sarsop"

    def __init__(
        self,
        gap_fraction: float | tuple[float, ...] = (0.95, 0.5),
        max_depth: int = 300,
        prune_growth: float = 1.5,
        max_iterations: int | None = None,
        stage_share: float = 0.25,
        n_sample: int = 2000,
        seed: int = 0,
        corner_states: int = 100,
        startup_share: tuple[float, float] = (0.2, 0.5),
        stage_every: float = 0.2,
        reuse_upper: bool = True,
    ) -> None:
        self.startup_share = (float(startup_share[0]), float(startup_share[1]))
        self.stage_every = stage_every
        self.corner_states = corner_states
        self.max_iterations = max_iterations
        self.stage_share = stage_share
        self.n_sample = n_sample
        self.seed = seed
        self.gap_fraction = (gap_fraction,) if isinstance(gap_fraction, int | float) else tuple(gap_fraction)
        self.max_depth = max_depth
        self.prune_growth = prune_growth
        self.reuse_upper = reuse_upper

    # ------------------------------------------------------------------ bounds at a node
    def _evaluate(
        self, prep: Prepared, node: _Node, lower: AlphaSet, upper: Sawtooth, reuse: bool = False
    ) -> tuple[np.ndarray, ...]:
        """Children's bounds, unnormalised: ``(lb_vals, lb_arg, ub_vals, rb)``.

        ``lb_vals``, ``lb_arg`` and ``ub_vals`` have one entry per child ``a*Z + o``;
        ``rb`` is ``R . b`` per action. The sawtooth is evaluated lazily: an action whose
        corner-only bound is below the best exact ``Q_U`` found so far keeps the
        corner-only values (still upper bounds), so ``argmax`` of ``Q_U`` is an action
        whose children's values are exact. With ``reuse`` the values cached on ``node``
        by its previous evaluation are kept, except those of the action the trial took
        from it (``node.a``); the values and which are exact are cached on ``node``.
        """
        A, Z, g = prep.A, prep.Z, prep.discount
        P = node.C @ lower.GT
        arg = np.argmax(P, axis=1)
        lb = P[np.arange(P.shape[0]), arg]
        b, supp = node.b, node.supp
        rb = prep.R[:, supp] @ b[supp]
        corner = node.C @ upper.Vc
        if reuse and node.ub is not None and node.exact is not None:
            # Back on the way up: every child value found on the way down is still an upper
            # bound (of the optimal value, whatever the sawtooth has become since); only the
            # taken action's children, backed up since, are queried again, and any action
            # whose cached bound can still beat the best.
            ub, exact = node.ub, node.exact
            if node.a >= 0:
                sl = slice(node.a * Z, (node.a + 1) * Z)
                ub[sl] = corner[sl]
                exact[node.a] = False
        else:
            ub, exact = corner, np.zeros(A, dtype=bool)
        if upper.n_points:
            cheap = rb + g * ub.reshape(A, Z).sum(axis=1)
            best = float(cheap[exact].max()) if exact.any() else -np.inf
            for a in np.argsort(-cheap):
                if exact[a]:
                    continue
                if cheap[a] < best:
                    # strict: an action whose corner-only bound ties the best is evaluated
                    # too, else argmax may pick it and read its children's loose corner
                    # values (RockSample(4,4): trials then descended forever to a belief
                    # already closed and the gap never closed).
                    break
                sl = slice(a * Z, (a + 1) * Z)
                ip = node.C.indptr[a * Z : (a + 1) * Z + 1]
                lo, hi = ip[0], ip[-1]
                ub[sl] = upper.query_raw(ip - lo, node.C.indices[lo:hi], node.C.data[lo:hi])
                exact[a] = True
                best = max(best, rb[a] + g * ub[sl].sum())
        node.ub, node.exact = ub, exact
        return lb, arg, ub, rb

    def solve(
        self,
        pomdp: POMDP,
        time_limit: float = 60.0,
        precision: float = 1e-3,
        progress: Progress | None = None,
    ) -> SolveResult:
        """Run trials until the gap at the initial belief is below ``precision`` or time is up.

        Raises:
            planner.core.errors.ModelError: if the model is undiscounted.
        """
        require_discounted(pomdp, self.name)
        t0 = time.perf_counter()
        prep = prepare(pomdp)
        A, Z, g = prep.A, prep.Z, prep.discount
        # Start-up bounds get a share of the time: both are valid whenever they stop.
        blind = AlphaSet.blind(pomdp, deadline=t0 + self.startup_share[0] * time_limit, tol=0.01 * precision)
        lb_set = _Lower(blind, prep.Z)
        lower = lb_set.work
        upper = Sawtooth(fib_q(prep, deadline=t0 + self.startup_share[1] * time_limit).max(axis=0), prune=True)
        b0 = prep.initial
        history: list[tuple[float, float, float | None]] = []
        history.append((time.perf_counter() - t0, lower.value(b0), upper.value(b0)))
        rng = np.random.default_rng(self.seed)
        points = _BeliefSet(prep.S)
        topup = False  # the first sample was cut short: the rest comes after the first second
        if self.stage_share > 0:
            t_s = time.perf_counter()
            cap = min(0.05 * time_limit, 0.1)
            first = sample_beliefs(prep, self.n_sample, rng, deadline=t_s + cap)
            points.add(first)
            topup = first.shape[0] < self.n_sample and time.perf_counter() - t_s >= cap
        else:
            points.add(b0[None, :])
        vals = lower.values(points.csr())
        since_stages = time.perf_counter()
        stages = 0
        kind_time = np.zeros(len(self.gap_fraction))
        last_prune_size = max(len(lower), 16)
        lo, hi = lower.value(b0), upper.value(b0)
        history.append((time.perf_counter() - t0, lo, hi))
        trials = backups = 0
        setup = time.perf_counter() - t0
        last_report = t0
        converged = hi - lo < precision
        while not converged and time.perf_counter() - t0 < time_limit:
            if self.max_iterations is not None and trials >= self.max_iterations:
                break
            kind = int(np.argmin(kind_time))
            trial_start = time.perf_counter()
            eps = max(precision, self.gap_fraction[kind] * (hi - lo))
            path: list[_Node] = []
            b = b0
            u_known = hi
            depth = 0
            while True:
                node = _Node(prep, b)
                path.append(node)
                if depth >= self.max_depth:
                    break
                lb, _, ub, rb = self._evaluate(prep, node, lower, upper)
                qu = rb + g * ub.reshape(A, Z).sum(axis=1)
                ql = rb + g * lb.reshape(A, Z).sum(axis=1)
                u_here = min(u_known, float(qu.max()))
                l_here = max(lower.value(b), float(ql.max()))
                if u_here - l_here <= eps * g ** (-depth):
                    break
                a = int(np.argmax(qu))
                node.a = a
                sl = slice(a * Z, (a + 1) * Z)
                excess = ub[sl] - lb[sl] - eps * g ** (-(depth + 1)) * node.p[sl]
                o = int(np.argmax(excess))
                if node.p[sl][o] <= 0.0 or excess[o] <= 0.0:
                    break
                k = a * Z + o
                i0, i1 = node.C.indptr[k], node.C.indptr[k + 1]
                b = np.zeros(prep.S)
                b[node.C.indices[i0:i1]] = node.C.data[i0:i1] / node.p[k]
                b[b < _TINY] = 0.0  # drop round-off mass (keeps supports small, ratios finite)
                b /= b.sum()
                u_known = ub[a * Z + o] / node.p[a * Z + o]
                depth += 1
                if time.perf_counter() - t0 >= time_limit:
                    break
            for node in reversed(path):
                self._backup(prep, node, lb_set, upper)
                backups += 1
                if time.perf_counter() - t0 >= time_limit:
                    break  # the bounds stay valid: the shallower beliefs keep theirs
            points.add(np.vstack([node.b for node in path]))
            trials += 1
            kind_time[kind] += time.perf_counter() - trial_start
            now = time.perf_counter()
            if self.stage_share > 0 and now - t0 < time_limit and now - since_stages >= self.stage_every:
                # Perseus stages over every belief met so far: fast batched lower-bound
                # backups, for as long as the trials since the last stages took (scaled by
                # stage_share), or until they no longer improve any of these beliefs.
                budget = (now - since_stages) * self.stage_share / (1.0 - self.stage_share)
                if topup and now - t0 >= 1.0:
                    # the rest of the random-walk sample (at 10 s, Tag's lower bound was
                    # -6.34 and -6.12 with 1,212 and 1,523 beliefs, -6.11 and -6.18 with 2,000)
                    topup = False
                    points.add(sample_beliefs(prep, self.n_sample, rng, deadline=now + min(0.05 * time_limit, 0.5)))
                Bs = points.csr()
                vals = lower.values(Bs)
                while True:
                    deadline = min(t0 + time_limit, now + budget)
                    old = vals
                    st = perseus_stage_open(prep, Bs, lower, vals, rng, deadline=deadline)
                    lb_set.absorb(st)
                    lower, vals, complete = lb_set.work, st.values, st.complete
                    stages += 1
                    if not complete or float(np.max(vals - old)) < precision * (1.0 - g):
                        break
                    if time.perf_counter() >= min(t0 + time_limit, now + budget):
                        break
                if self.corner_states >= prep.S:
                    self._backup_corners(prep, lower, upper)
                now = since_stages = time.perf_counter()
            lo, hi = lower.value(b0), upper.value(b0)
            history.append((now - t0, lo, hi))
            converged = hi - lo < precision
            if len(lower) > self.prune_growth * last_prune_size:
                lb_set.prune(points.csr())
                lower = lb_set.work
                last_prune_size = max(len(lower), 16)
            if progress and now - last_report >= 1.0:
                last_report = now
                progress(
                    f"sarsop: trial {trials}, {now - t0:.1f}s, lower {lo:.6g}, upper {hi:.6g}, "
                    f"gap {hi - lo:.4g}, vectors {len(lower)}, points {upper.n_points}, "
                    f"beliefs {len(points)}, stages {stages}"
                )
        lower = lb_set.final(points.csr())
        lo, hi = lower.value(b0), upper.value(b0)
        return finish(
            self.name,
            lower.policy(pomdp.actions),
            lo,
            hi,
            t0,
            trials,
            converged,
            history,
            progress,
            count=f"{trials} trials",
            detail=f"lower {lo:.6g}, upper {hi:.6g}, vectors {len(lower)}, points {upper.n_points}",
            setup_seconds=setup,
        )

    def _backup_corners(self, prep: Prepared, lower: AlphaSet, upper: Sawtooth) -> None:
        """Back up the upper bound at every deterministic belief (lowers the corner values)."""
        A, Z, g = prep.A, prep.Z, prep.discount
        for s in range(prep.S):
            b = np.zeros(prep.S)
            b[s] = 1.0
            node = _Node(prep, b)
            _, _, ub, rb = self._evaluate(prep, node, lower, upper)
            u = float((rb + g * ub.reshape(A, Z).sum(axis=1)).max())
            if u < upper.Vc[s] - 1e-12:
                upper.add(b, u)

    def _backup(self, prep: Prepared, node: _Node, lb_set: _Lower, upper: Sawtooth) -> None:
        """Back up both bounds at one belief."""
        A, Z, g = prep.A, prep.Z, prep.discount
        b = node.b
        lower = lb_set.work
        lb, arg, ub, rb = self._evaluate(prep, node, lower, upper, reuse=self.reuse_upper)
        ql = rb + g * lb.reshape(A, Z).sum(axis=1)
        qu = rb + g * ub.reshape(A, Z).sum(axis=1)
        a = int(np.argmax(ql))
        if ql[a] > lower.value(b) + 1e-12:
            ks = arg[a * Z : (a + 1) * Z]
            v = prep.observe_sum(a, lower.GT, ks[None, :])[:, 0]
            alpha = prep.R[a] + g * (prep.T[a] @ v)
            lb_set.add(alpha, a, kids=ks)
        u = float(qu.max())
        if u < upper.value(b) - 1e-12:
            upper.add(b, u)
