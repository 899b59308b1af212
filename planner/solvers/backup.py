"""Point-based Bellman backups over many beliefs at once, and the lower-bound vector set.

A backup at belief ``b`` against a set of alpha vectors ``Gamma`` (Pineau et al. 2003)::

    k*(a, o)   = argmax_k  (b @ M[a][o]) . Gamma_k
    Q(b, a)    = R[a] . b + discount * sum_o (b @ M[a][o]) . Gamma_{k*(a, o)}
    alpha_b    = R[a*] + discount * T[a*] @ sum_o O[a*][:, o] * Gamma_{k*(a*, o)}

with ``a* = argmax_a Q(b, a)``. :func:`backup_points` does this for ``N`` beliefs with
one sparse product per action (chunked so that no temporary exceeds a few million
entries) and builds vectors only for each belief's best action.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from planner.core.policy import AlphaVectorPolicy
from planner.core.pomdp import POMDP
from planner.solvers.mdp import blind_lower_bound
from planner.solvers.model import Prepared

__all__ = ["AlphaSet", "backup_points", "PAD"]

#: Value of the unused columns of :attr:`AlphaSet.GT`: never the maximum.
PAD = -1e30

_CHUNK = 2_000_000


class AlphaSet:
    """A growable set of alpha vectors stored transposed, ``GT`` of shape ``(S, capacity)``.

    Unused columns hold :data:`PAD`, so ``beliefs @ GT`` can be maximised over all
    columns without slicing (slicing would copy the array on every product).

    The set is also a policy graph: ``kids[k, o]`` is the column of the vector that
    vector ``k`` was backed up from for observation ``o`` (``-1``: none, for a vector
    such as a blind policy's that is its own successor). Dropping vectors
    (:meth:`keep`, :meth:`prune`) always keeps every successor of a kept vector, so
    that the greedy policy of the set earns at least ``max_k alpha_k . b`` from every
    belief ``b``: a vector whose successor is gone is still a lower bound of the
    optimal value, but no longer of what the policy that acts on the set earns
    (Perseus without this claimed 20.7 on RockSample(4,4) while its policy earned 11.5).
    """

    def __init__(self, alphas: np.ndarray, actions: np.ndarray, kids: np.ndarray | None = None) -> None:
        """Start from ``alphas`` ``(K, S)`` with their ``actions`` ``(K,)`` and ``kids`` ``(K, Z)`` (none: ``-1``)."""
        alphas = np.atleast_2d(np.asarray(alphas, dtype=np.float64))
        K, S = alphas.shape
        cap = _capacity(K)
        self.S = S
        self.GT = _padded(alphas.T, cap)
        self.actions = np.zeros(cap, dtype=np.int64)
        self.actions[:K] = actions
        width = 1 if kids is None else max(1, np.shape(kids)[1])
        self.kids = np.full((cap, width), -1, dtype=np.int64)
        if kids is not None:
            self.kids[:K, : np.shape(kids)[1]] = kids
        self.K = K

    def copy(self) -> AlphaSet:
        """An independent copy (same vectors, actions and successors)."""
        return AlphaSet(self.GT[:, : self.K].T, self.actions[: self.K], self.kids[: self.K])

    def _grow(self, need: int, width: int) -> None:
        """Make room for ``need`` columns and successor rows ``width`` wide."""
        cap = self.GT.shape[1]
        if need > cap:
            cap = _capacity(need)
            GT = _padded(self.GT[:, : self.K], cap)
            acts = np.zeros(cap, dtype=np.int64)
            acts[: self.K] = self.actions[: self.K]
            self.GT, self.actions = GT, acts
        if cap > self.kids.shape[0] or width > self.kids.shape[1]:
            kids = np.full((cap, max(width, self.kids.shape[1])), -1, dtype=np.int64)
            kids[: self.K, : self.kids.shape[1]] = self.kids[: self.K]
            self.kids = kids

    @classmethod
    def blind(cls, pomdp: POMDP, deadline: float = math.inf, tol: float = 1e-9) -> AlphaSet:
        """The blind policies' vectors (:func:`~planner.solvers.mdp.blind_lower_bound`), one per action.

        Args:
            pomdp: the model; must be discounted.
            deadline: a ``time.perf_counter()`` value at which to stop improving them
                (they are lower bounds whenever they stop).
            tol: stop once they are this close to the blind policies' values.

        Returns:
            A set whose vector ``a`` is "always take action ``a``", labelled with action ``a``.

        Raises:
            planner.core.errors.ModelError: if the model is undiscounted.
        """
        alphas = blind_lower_bound(pomdp, tol=tol, deadline=deadline)
        return cls(alphas, np.arange(alphas.shape[0]))

    def __len__(self) -> int:
        return self.K

    def add(self, alpha: np.ndarray, action: int, kids: np.ndarray | None = None) -> int:
        """Append one vector backed up from the columns ``kids`` ``(Z,)``; returns its column."""
        width = 1 if kids is None else len(kids)
        self._grow(self.K + 1, width)
        self.GT[:, self.K] = alpha
        self.actions[self.K] = action
        self.kids[self.K] = -1
        if kids is not None:
            self.kids[self.K, :width] = kids
        self.K += 1
        return self.K - 1

    def add_many(self, alphas: np.ndarray, actions: np.ndarray, kids: np.ndarray | None = None) -> None:
        """Append vectors ``(n, S)`` with their actions and successor columns ``(n, Z)``."""
        alphas = np.atleast_2d(alphas)
        n = alphas.shape[0]
        width = 1 if kids is None else np.shape(kids)[1]
        self._grow(self.K + n, width)
        self.GT[:, self.K : self.K + n] = alphas.T
        self.actions[self.K : self.K + n] = actions
        self.kids[self.K : self.K + n] = -1
        if kids is not None:
            self.kids[self.K : self.K + n, :width] = kids
        self.K += n

    def closure(self, columns: np.ndarray) -> np.ndarray:
        """``columns`` and every successor of theirs, transitively, sorted."""
        mark = np.zeros(self.K, dtype=bool)
        front = np.unique(np.asarray(columns, dtype=np.int64))
        while front.size:
            mark[front] = True
            nxt = self.kids[front].ravel()
            nxt = np.unique(nxt[nxt >= 0])
            front = nxt[~mark[nxt]]
        return np.flatnonzero(mark)

    def keep(self, columns: np.ndarray, closed: bool = True) -> np.ndarray:
        """Keep the given columns and their successors (:meth:`closure`), dropping the others.

        Args:
            columns: the columns to keep.
            closed: keep their successors too (``False``: exactly ``columns``; a kept
                vector's successor that goes is then ``-1``, so the set is no longer a
                policy graph: for a working set whose graph is kept elsewhere).

        Returns:
            ``(K_before,)``: the new column of each old one, ``-1`` for those dropped.
            The kept columns keep their order.
        """
        columns = self.closure(columns) if closed else np.unique(np.asarray(columns, dtype=np.int64))
        n = columns.size
        cap = _capacity(n)
        GT = _padded(self.GT[:, columns], cap)
        acts = np.zeros(cap, dtype=np.int64)
        acts[:n] = self.actions[columns]
        where = np.full(self.K, -1, dtype=np.int64)
        where[columns] = np.arange(n)
        kids = np.full((cap, self.kids.shape[1]), -1, dtype=np.int64)
        old = self.kids[columns]
        kids[:n] = np.where(old >= 0, where[np.maximum(old, 0)], -1)
        self.GT, self.actions, self.kids, self.K = GT, acts, kids, n
        return where

    def values(self, beliefs: np.ndarray | sp.csr_array) -> np.ndarray:
        """``max_k alpha_k . b`` for each row of ``beliefs`` ``(N, S)``."""
        return _rowmax(beliefs, self.GT)[0]

    def value(self, belief: np.ndarray) -> float:
        """``max_k alpha_k . b`` at one belief ``(S,)``."""
        supp = np.flatnonzero(belief)
        # rows of the support, used columns only (GT[supp] would copy every padded column)
        return float(np.max(belief[supp] @ self.GT[supp, : self.K]))

    def best_columns(self, beliefs: np.ndarray | sp.csr_array) -> np.ndarray:
        """The maximising column for each row of ``beliefs``."""
        return _rowmax(beliefs, self.GT)[1]

    def prune(self, beliefs: np.ndarray | sp.csr_array) -> None:
        """Keep only vectors that are the best at one of ``beliefs``, and their successors.

        At least one vector stays.
        """
        cols = np.unique(self.best_columns(beliefs))
        cols = cols[cols < self.K]
        if cols.size:
            self.keep(cols)

    def policy(self, action_names: tuple[str, ...] = ()) -> AlphaVectorPolicy:
        """The alpha vectors as a policy."""
        return AlphaVectorPolicy(self.GT[:, : self.K].T.copy(), self.actions[: self.K].copy(), action_names)


def _capacity(n: int) -> int:
    """Columns to allocate for ``n`` vectors: products read the padded columns too, so
    the slack is a quarter (a doubling wasted half of every product)."""
    return max(64, n + max(16, n // 4))


def _padded(cols: np.ndarray, cap: int) -> np.ndarray:
    """``(S, cap)``: ``cols`` ``(S, n)`` then :data:`PAD` columns (only those are filled)."""
    S, n = cols.shape
    GT = np.empty((S, cap))
    GT[:, :n] = cols
    GT[:, n:] = PAD
    return GT


def _rowmax(B: np.ndarray | sp.csr_array, GT: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row-wise max and argmax of ``B @ GT``, in chunks of rows."""
    N = B.shape[0]
    vals = np.empty(N)
    arg = np.empty(N, dtype=np.int64)
    step = max(1, _CHUNK // GT.shape[1])
    for i in range(0, N, step):
        P = B[i : i + step] @ GT
        P = np.asarray(P)
        arg[i : i + step] = np.argmax(P, axis=1)
        vals[i : i + step] = P[np.arange(P.shape[0]), arg[i : i + step]]
    return vals, arg


def backup_points(
    prep: Prepared, beliefs: sp.csr_array | np.ndarray, lower: AlphaSet
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Point-based backups of many beliefs against one vector set.

    Args:
        prep: the prepared model.
        beliefs: ``(N, S)`` beliefs (dense or csr).
        lower: the current vectors.

    Returns:
        ``(alphas, actions, values, kids)``: ``(N, S)`` new vectors, ``(N,)`` their
        actions, ``(N,)`` the backed-up values ``alpha_n . b_n`` and ``(N, Z)`` the
        columns of ``lower`` each was built from, per observation.
    """
    B = sp.csr_array(beliefs)
    N = B.shape[0]
    A, Z, S, g = prep.A, prep.Z, prep.S, prep.discount
    Qv = np.empty((A, N))
    kstar = np.empty((A, N, Z), dtype=np.int64)
    BR = np.asarray(B @ prep.R.T)  # (N, A)
    for a in range(A):
        C = prep.children_many(B, a)  # (N*Z, S)
        vals, arg = _rowmax(C, lower.GT)
        # zero rows (impossible observations) give 0 for every column: any vector will do.
        kstar[a] = arg.reshape(N, Z)
        Qv[a] = BR[:, a] + g * vals.reshape(N, Z).sum(axis=1)
    best = np.argmax(Qv, axis=0)
    values = Qv[best, np.arange(N)]
    alphas = np.empty((N, S))
    step = max(1, _CHUNK // (S * Z))
    for a in range(A):
        idx = np.flatnonzero(best == a)
        for i in range(0, idx.size, step):
            sel = idx[i : i + step]
            v = prep.observe_sum(a, lower.GT, kstar[a, sel])  # (S, n)
            alphas[sel] = (prep.R[a][:, None] + g * (prep.T[a] @ v)).T
    kids = kstar[best, np.arange(N)]  # (N, Z)
    return alphas, best, values, kids
