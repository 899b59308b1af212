"""PBVI (Pineau, Gordon & Thrun 2003) and Perseus (Spaan & Vlassis 2005).

Both keep a set of belief points and alpha vectors that are a lower bound of the
optimal value (started from the blind policies' vectors), and back them up with
:func:`planner.solvers.backup.backup_points`:

* PBVI backs up every point of its set, then expands the set: from each point it
  simulates one step of every action (a few times) and keeps the successor farthest
  (L1) from the set, so the set roughly doubles each expansion; when sampling finds
  nothing new it looks at every successor (every action and observation) before
  concluding; it has converged when three expansions in a row add nothing and a
  backup changes no value;
* Perseus samples a fixed set by random exploration from the initial belief, then
  runs randomized backup stages: back up points drawn at random (a batch at a time)
  until every point's value has improved, keeping a vector only if it improves its
  own point.

Randomness comes only from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from planner.core.interfaces import Progress, SolveResult
from planner.core.pomdp import POMDP
from planner.solvers.backup import AlphaSet, backup_points
from planner.solvers.model import Prepared, prepare, require_discounted
from planner.solvers.result import finish

__all__ = [
    "PBVISolver",
    "PerseusSolver",
    "Stage",
    "perseus_stage",
    "perseus_stage_open",
    "sample_beliefs",
    "step_beliefs",
]


def step_beliefs(prep: Prepared, beliefs: np.ndarray, actions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One simulated step of each belief: sample an observation, return the posteriors.

    Args:
        prep: the prepared model.
        beliefs: ``(N, S)`` dense beliefs.
        actions: ``(N,)`` the action taken from each.
        rng: the random generator.

    Returns:
        ``(N, S)`` posteriors after the sampled observations.
    """
    Z = prep.Z
    out = np.empty_like(beliefs)
    for a in np.unique(actions):
        idx = np.flatnonzero(actions == a)
        n = idx.size
        C = prep.children_many(sp.csr_array(beliefs[idx]), int(a))  # (n*Z, S), kept sparse
        row = np.repeat(np.arange(n * Z), np.diff(C.indptr))
        p = np.bincount(row, weights=C.data, minlength=n * Z).reshape(n, Z)  # P(o | b_n, a)
        cum = np.cumsum(p, axis=1)
        u = rng.random(n) * cum[:, -1]
        o = np.minimum((cum < u[:, None]).sum(axis=1), Z - 1)
        pick = np.arange(n) * Z + o
        out[idx] = C[pick].toarray() / p[np.arange(n), o][:, None]
    return out


def sample_beliefs(
    prep: Prepared,
    n: int,
    rng: np.random.Generator,
    horizon: int = 50,
    walkers: int = 64,
    deadline: float = np.inf,
) -> np.ndarray:
    """Beliefs met by random walks (uniformly random actions) from the initial belief.

    Args:
        prep: the prepared model.
        n: how many beliefs to return (the initial belief is the first).
        rng: the random generator.
        horizon: each walk restarts from the initial belief after this many steps.
        walkers: walks simulated side by side.
        deadline: a ``time.perf_counter()`` value at which to stop early.

    Returns:
        ``(n, S)`` csr beliefs, duplicates removed (so possibly fewer than ``n`` if the
        reachable set is smaller, time ran out, or the walks stopped finding new
        beliefs: fewer than ``window`` in the last ``window`` steps, e.g. on a 2-state
        model whose 87 reachable beliefs trickled in over 600 steps, 0.5 s).
    """
    S = prep.S
    window = 10
    recent: list[int] = []
    found = [sp.csr_array(prep.initial[None, :])]
    count = 1
    cur = np.tile(prep.initial, (walkers, 1))
    steps = 0
    seen: set[bytes] = {np.round(prep.initial, 9).tobytes()}
    stale = 0
    while count < n and stale < 50 and time.perf_counter() < deadline:
        acts = rng.integers(prep.A, size=walkers)
        cur = step_beliefs(prep, cur, acts, rng)
        steps += 1
        if steps % horizon == 0:
            cur[:] = prep.initial
        new = []
        for row in cur:
            key = np.round(row, 9).tobytes()
            if key not in seen:
                seen.add(key)
                new.append(row.copy())
        stale = 0 if new else stale + 1
        recent.append(len(new))
        if len(recent) >= window and sum(recent[-window:]) < window:
            break
        if new:
            found.append(sp.csr_array(np.vstack(new)))
            count += len(new)
    return sp.csr_array(sp.vstack(found, format="csr")[:n]).reshape(-1, S)


def perseus_stage(
    prep: Prepared,
    Bs: sp.csr_array,
    lower: AlphaSet,
    vals: np.ndarray,
    rng: np.random.Generator,
    batch: float = 0.1,
    deadline: float = np.inf,
) -> tuple[AlphaSet, np.ndarray, bool]:
    """One Perseus backup stage over the belief set ``Bs``.

    Points are drawn at random among those whose value has not improved yet, a batch
    (fraction ``batch``) at a time, and backed up against ``lower``; a new vector is
    kept if it improves its own point, else the old best vector of that point is.

    Args:
        prep: the prepared model.
        Bs: ``(N, S)`` csr belief set.
        lower: the current vectors (not modified).
        vals: ``(N,)`` their values at ``Bs``.
        rng: the random generator.
        batch: fraction of the remaining points backed up at once.
        deadline: a ``time.perf_counter()`` value at which to stop early.

    Returns:
        ``(vectors, values, complete)``: the next vector set, its values at ``Bs`` (never
        below ``vals``) and whether every point was improved or kept (if time ran out
        first, the new vectors are added to the old ones). The next set keeps the old
        vectors that its new ones were backed up from (see
        :class:`~planner.solvers.backup.AlphaSet`), so its greedy policy earns its values.
    """
    st = perseus_stage_open(prep, Bs, lower, vals, rng, batch, deadline)
    if st.alphas.shape[0] == 0 and not st.complete:
        return lower, vals, False
    work = lower.copy()  # the new vectors go after the old ones, whose columns they name
    K = work.K
    work.add_many(st.alphas, st.actions, st.kids)
    if not st.complete:
        return work, st.values, False
    work.keep(np.concatenate([st.old, K + np.arange(st.alphas.shape[0])]))  # with what they were built from
    return work, work.values(Bs), True


@dataclass
class Stage:
    """What one Perseus stage found (:func:`perseus_stage_open`).

    The next vector set is ``lower``'s columns ``old`` followed by the new vectors
    ``alphas`` ``(n, S)`` with their ``actions`` ``(n,)`` and successors ``kids``
    ``(n, Z)`` (columns of ``lower``); ``values`` ``(N,)`` are its values at the belief
    set; ``complete`` says whether every belief was improved or kept (otherwise ``old``
    is every column of ``lower``).
    """

    alphas: np.ndarray
    actions: np.ndarray
    kids: np.ndarray
    old: np.ndarray
    values: np.ndarray
    complete: bool


def perseus_stage_open(
    prep: Prepared,
    Bs: sp.csr_array,
    lower: AlphaSet,
    vals: np.ndarray,
    rng: np.random.Generator,
    batch: float = 0.1,
    deadline: float = np.inf,
) -> Stage:
    """One Perseus backup stage over the belief set ``Bs``, without building the next set.

    As :func:`perseus_stage`, but the new vectors are returned apart from the old ones
    (no copy of ``lower``: on RockSample(7,8) a copy of the set is 100 MB), and the
    old vectors are named by column, never pruned to a closure.

    Returns:
        a :class:`Stage`.
    """
    N = Bs.shape[0]
    blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    old: list[np.ndarray] = []
    new_vals = np.full(N, -np.inf)
    todo = np.arange(N)
    while todo.size and time.perf_counter() < deadline:
        k = max(1, int(batch * todo.size))
        pick = rng.choice(todo, size=k, replace=False)
        alphas, acts, bvals, kids = backup_points(prep, Bs[pick], lower)
        good = bvals >= vals[pick] - 1e-12
        block = _dedupe(alphas[good], acts[good], kids[good])
        if block[0].shape[0]:
            blocks.append(block)
            new_vals = np.maximum(new_vals, np.asarray(Bs @ block[0].T).max(axis=1))
        if (~good).any():
            cols = np.unique(lower.best_columns(Bs[pick[~good]]))
            old.append(cols)
            new_vals = np.maximum(new_vals, np.asarray(Bs @ lower.GT[:, cols]).max(axis=1))
        todo = np.flatnonzero(new_vals < vals - 1e-12)
    Z = lower.kids.shape[1]
    if blocks:
        A_, a_, k_ = (np.concatenate(x) for x in zip(*blocks, strict=True))
    else:
        A_, a_, k_ = np.zeros((0, lower.S)), np.zeros(0, dtype=np.int64), np.zeros((0, Z), dtype=np.int64)
    if todo.size == 0 and (blocks or old):
        o = np.unique(np.concatenate(old)) if old else np.zeros(0, dtype=np.int64)
        return Stage(A_, a_, k_, o, new_vals, True)
    return Stage(A_, a_, k_, np.arange(lower.K), np.maximum(vals, new_vals), False)


class _PointBased:
    name = "point-based"

    def __init__(self, seed: int = 0, max_iterations: int | None = None) -> None:
        self.seed = seed
        self.max_iterations = max_iterations

    def _more(self, it: int) -> bool:
        return self.max_iterations is None or it < self.max_iterations

    def _result(
        self,
        pomdp: POMDP,
        lower: AlphaSet,
        t0: float,
        iterations: int,
        converged: bool,
        history: list[tuple[float, float, float | None]],
        progress: Progress | None,
    ) -> SolveResult:
        lo = lower.value(pomdp.initial)
        return finish(
            self.name,
            lower.policy(pomdp.actions),
            lo,
            None,
            t0,
            iterations,
            converged,
            history,
            progress,
            count=f"{iterations} iterations",
            detail=f"lower {lo:.6g}, vectors {len(lower)}",
        )


def _dedupe(alphas: np.ndarray, actions: np.ndarray, kids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first of each group of equal rows (to 9 decimals), in their order, with their actions and successors.

    Rows are compared by two random projections of their rounded entries, so the
    de-duplication is two dense products and a 1-D sort (``np.unique(axis=0)`` sorts
    the rows themselves, about 30 times slower on Tag); distinct rows that collide on
    both are dropped, which keeps the set a lower bound (any subset of valid vectors
    is one).
    """
    if alphas.shape[0] <= 1:
        return alphas, actions, kids
    S = alphas.shape[1]
    proj = _HASH_DIRS.get(S)
    if proj is None:
        proj = _HASH_DIRS[S] = np.random.default_rng(S).standard_normal((S, 2))
    h = np.round(alphas, 9) @ proj
    key = np.round(h[:, 0], 6) + 1j * np.round(h[:, 1], 6)
    _, keep = np.unique(key, return_index=True)
    keep.sort()
    return alphas[keep], actions[keep], kids[keep]


#: Per number of states, the fixed random directions :func:`_dedupe` hashes rows with.
_HASH_DIRS: dict[int, np.ndarray] = {}


class PBVISolver(_PointBased):
    """Point-based value iteration with belief expansion by stochastic simulation.

    Args:
        seed: seed of the random generator.
        backups_per_expansion: full backups of the set between expansions.
        max_points: stop expanding once the set holds this many points.
        max_iterations: stop after this many full backups (``None``: no limit).
        samples_per_action: simulated successors per point and action, of which the
            farthest from the set is kept (one can repeat a point when an observation
            is likely).
    """

    name = "pbvi"

    def __init__(
        self,
        seed: int = 0,
        backups_per_expansion: int = 10,
        max_points: int = 5000,
        max_iterations: int | None = None,
        samples_per_action: int = 3,
    ) -> None:
        super().__init__(seed, max_iterations)
        self.samples_per_action = samples_per_action
        self.backups_per_expansion = backups_per_expansion
        self.max_points = max_points

    def solve(
        self,
        pomdp: POMDP,
        time_limit: float = 60.0,
        precision: float = 1e-3,
        progress: Progress | None = None,
    ) -> SolveResult:
        """Alternate backups and expansions until time is up or the values settle.

        Converged means: for three expansions in a row the set could not grow (no
        successor of any point, under any action and observation, is new) and a full
        backup changed no point's value by more than ``precision * (1 - discount)``.

        Raises:
            planner.core.errors.ModelError: if the model is undiscounted.
        """
        require_discounted(pomdp, self.name)
        t0 = time.perf_counter()
        rng = np.random.default_rng(self.seed)
        prep = prepare(pomdp)
        g = prep.discount
        lower = AlphaSet.blind(pomdp)
        B = prep.initial[None, :].copy()
        history: list[tuple[float, float, float | None]] = []
        it = 0
        stuck = 0
        converged = False
        last = t0
        while time.perf_counter() - t0 < time_limit and self._more(it):
            change = np.inf
            for _ in range(self.backups_per_expansion):
                old = lower.values(B)
                alphas, acts, vals, kids = backup_points(prep, B, lower)
                new = lower.copy()
                start = new.K
                new.add_many(*_dedupe(alphas, acts, kids))
                cols = np.arange(start, new.K)
                # Keep the old vectors where the backup did not improve a point (and,
                # through keep(), those the new ones were built from).
                better = np.maximum(vals, old)
                worse = np.flatnonzero(vals < old - 1e-12)
                if worse.size:
                    cols = np.concatenate([cols, np.unique(lower.best_columns(B[worse]))])
                new.keep(cols)
                lower = new
                it += 1
                change = float(np.max(better - old)) if B.shape[0] else 0.0
                now = time.perf_counter()
                history.append((now - t0, lower.value(prep.initial), None))
                if progress and now - last >= 1.0:
                    last = now
                    progress(
                        f"pbvi: backup {it}, {now - t0:.1f}s, lower {lower.value(prep.initial):.6g}, "
                        f"points {B.shape[0]}, vectors {len(lower)}"
                    )
                if change < precision * (1.0 - g) or now - t0 >= time_limit or not self._more(it):
                    break
            if time.perf_counter() - t0 >= time_limit:
                break
            grown = self._expand(prep, B, rng) if B.shape[0] < self.max_points else B
            if grown.shape[0] == B.shape[0] and B.shape[0] < self.max_points:
                # Samples miss rare observations (a likely one may repeat the point):
                # the set is closed only if no successor at all is new.
                grown = self._expand_all(prep, B)
            stuck = stuck + 1 if grown.shape[0] == B.shape[0] else 0
            if stuck >= 3 and change < precision * (1.0 - g):
                converged = True
                break
            B = grown
        return self._result(pomdp, lower, t0, it, converged, history, progress)

    def _expand(self, prep: Prepared, B: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """For each point, the simulated successor (over all actions) farthest from the set."""
        N, A, k = B.shape[0], prep.A, self.samples_per_action
        # k simulated successors per point and action: (A*k*N, S), grouped by action
        Bk = np.tile(B, (k, 1))
        cands = np.vstack([step_beliefs(prep, Bk, np.full(N * k, a), rng) for a in range(A)])
        per = _distance_to_set(cands, B).reshape(A * k, N)
        best = np.argmax(per, axis=0)
        pick = cands.reshape(A * k, N, -1)[best, np.arange(N)]
        return _grow(B, pick, per[best, np.arange(N)])

    def _expand_all(self, prep: Prepared, B: np.ndarray) -> np.ndarray:
        """For each point, its successor (over every action and observation) farthest from the set."""
        N, S, Z = B.shape[0], prep.S, prep.Z
        far = np.full(N, -1.0)
        pick = np.zeros_like(B)
        chunk = max(1, 2_000_000 // (Z * S))
        for a in range(prep.A):
            for i in range(0, N, chunk):
                C = prep.children_many(sp.csr_array(B[i : i + chunk]), a).toarray().reshape(-1, Z, S)
                n = C.shape[0]
                p = C.sum(axis=2)
                live = p > 1e-12
                post = C / np.where(live, p, 1.0)[:, :, None]
                d = np.where(live, _distance_to_set(post.reshape(n * Z, S), B).reshape(n, Z), -1.0)
                o = np.argmax(d, axis=1)
                dn = d[np.arange(n), o]
                better = np.flatnonzero(dn > far[i : i + n])
                far[i + better] = dn[better]
                pick[i + better] = post[better, o[better]]
        return _grow(B, pick, far)


def _distance_to_set(cands: np.ndarray, B: np.ndarray) -> np.ndarray:
    """L1 distance of every candidate belief to its nearest point of ``B``, in chunks."""
    dist = np.empty(cands.shape[0])
    step = max(1, 2_000_000 // (B.shape[0] * B.shape[1]))
    for i in range(0, cands.shape[0], step):
        dist[i : i + step] = np.abs(cands[i : i + step, None, :] - B[None, :, :]).sum(axis=2).min(axis=1)
    return dist


def _grow(B: np.ndarray, pick: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """``B`` with the picked beliefs that are not already in it (distance above 1e-9), once each."""
    new = pick[dist > 1e-9]
    if new.shape[0]:
        _, u = np.unique(np.round(new, 9), axis=0, return_index=True)
        new = new[np.sort(u)]
    return np.vstack([B, new])


class PerseusSolver(_PointBased):
    """Randomized point-based value iteration over a fixed sampled belief set.

    Args:
        seed: seed of the random generator.
        n_beliefs: size of the belief set sampled by random walks.
        batch: fraction of the not-yet-improved points backed up at once (at least one).
        max_iterations: stop after this many backup stages (``None``: no limit).
    """

    name = "perseus"

    def __init__(
        self, seed: int = 0, n_beliefs: int = 2000, batch: float = 0.1, max_iterations: int | None = None
    ) -> None:
        super().__init__(seed, max_iterations)
        self.n_beliefs = n_beliefs
        self.batch = batch

    def solve(
        self,
        pomdp: POMDP,
        time_limit: float = 60.0,
        precision: float = 1e-3,
        progress: Progress | None = None,
    ) -> SolveResult:
        """Run backup stages until time is up or a stage improves no point by ``precision * (1 - discount)``.

        Raises:
            planner.core.errors.ModelError: if the model is undiscounted.
        """
        require_discounted(pomdp, self.name)
        t0 = time.perf_counter()
        rng = np.random.default_rng(self.seed)
        prep = prepare(pomdp)
        g = prep.discount
        lower = AlphaSet.blind(pomdp)
        B = sample_beliefs(prep, self.n_beliefs, rng, deadline=t0 + 0.3 * time_limit)
        Bs = sp.csr_array(B)
        history: list[tuple[float, float, float | None]] = []
        stages = 0
        converged = False
        last = t0
        vals = lower.values(Bs)
        while time.perf_counter() - t0 < time_limit and self._more(stages):
            old_vals = vals
            lower, vals, complete = perseus_stage(prep, Bs, lower, vals, rng, self.batch, t0 + time_limit)
            improvement = float(np.max(vals - old_vals))
            stages += 1
            now = time.perf_counter()
            lo = lower.value(prep.initial)
            history.append((now - t0, lo, None))
            if progress and now - last >= 1.0:
                last = now
                progress(
                    f"perseus: stage {stages}, {now - t0:.1f}s, lower {lo:.6g}, vectors {len(lower)}, "
                    f"points {B.shape[0]}"
                )
            if complete and improvement < precision * (1.0 - g):
                # A stage can end early (at the deadline) without touching most points; check them all.
                alphas, acts, bvals, kids = backup_points(prep, Bs, lower)
                up = bvals > vals + precision * (1.0 - g)
                if not up.any():
                    converged = True
                    break
                lower.add_many(*_dedupe(alphas[up], acts[up], kids[up]))
                vals = lower.values(Bs)
        return self._result(pomdp, lower, t0, stages, converged, history, progress)
