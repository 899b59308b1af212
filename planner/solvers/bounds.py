"""Upper bounds: the fast informed bound and sawtooth interpolation over a point set.

* :func:`fib_q` is Hauskrecht's (2000) fast informed bound: per action a vector
  ``Q_a(s) = R(a, s) + discount * sum_o max_a' sum_s2 M[a][o][s, s2] Q_a'(s2)``; the
  upper surface ``max_a Q_a . b`` is an upper bound, tighter than QMDP's.
* :class:`Sawtooth` is the sawtooth interpolation of HSVI (Smith & Simmons 2004): the
  upper bound ``U(b) = Vc . b + min_i phi_i(b) (v_i - Vc . b_i)`` over corner values ``Vc``
  and points ``(b_i, v_i)``, with ``phi_i(b) = min_{s in supp b_i} b(s) / b_i(s)``. It is
  positively homogeneous, so it is evaluated on unnormalised beliefs directly:
  ``U(c b) = c U(b)``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from planner.solvers.model import Prepared, csr_segments

__all__ = ["Sawtooth", "fib_q"]

#: Models with at most this many states keep a dense indicator of the points' supports:
#: the points whose support lies inside a query's are found by one BLAS product.
_DENSE_MAX_STATES = 300
_CHUNK = 2_000_000


def fib_q(prep: Prepared, epsilon: float = 1e-6, max_iter: int = 10_000, deadline: float = math.inf) -> np.ndarray:
    """The fast informed bound's vectors, by iteration from ``max R / (1 - discount)``.

    Every iterate is an upper bound (the operator is monotone and the start is above
    its fixed point), so stopping early, at ``deadline``, is safe. When every row of
    ``T`` sums to 1 the operator shifts constants by ``discount``, so MacQueen's bounds
    hold: the fixed point lies between ``H Q + discount / (1 - discount) * min(H Q - Q)``
    and the same with ``max``; the result is the upper one (tighter than ``H Q``) and
    the loop stops once the two are within ``epsilon``.

    Args:
        prep: the prepared model (discounted).
        epsilon: stop once the bounds on the fixed point are this close (or, for a model
            whose rows do not sum to 1, once no entry changes more than this).
        max_iter: the most iterations.
        deadline: a ``time.perf_counter()`` value after which to stop.

    Returns:
        ``(A, S)``; row ``a`` is ``Q_a``.
    """
    S, A, g = prep.S, prep.A, prep.discount
    # The non-zero rows (a, o, s) of every M[a][o], stacked: a row's maximum over the
    # next action's vector is summed into its (a, s) entry (zero rows contribute nothing).
    Mv, keys_l = [], []
    for a in range(A):
        c = prep.Mh[a].tocoo()
        o = c.col // S
        keys, inv = np.unique(o * S + c.row, return_inverse=True)
        Mv.append(sp.csr_array((c.data, (inv, c.col - o * S)), shape=(keys.size, S)))
        keys_l.append(a * S + keys % S)
    Mstack = sp.csr_array(sp.vstack(Mv, format="csr"))
    row_key = np.concatenate(keys_l)
    rowsum = np.bincount(row_key, weights=np.asarray(Mstack.sum(axis=1)).ravel(), minlength=A * S)
    stochastic = bool(np.all(np.abs(rowsum - 1.0) < 1e-9))
    R = np.ascontiguousarray(prep.R, dtype=np.float64).ravel()
    Q = np.full(A * S, prep.R.max() / (1.0 - g))
    shift = 0.0
    for it in range(max_iter):
        Qa = Q.reshape(A, S)
        best = Mstack @ Qa[0]
        for b in range(1, A):
            np.maximum(best, Mstack @ Qa[b], out=best)
        new = R + g * np.bincount(row_key, weights=best, minlength=A * S)
        change = new - Q
        Q = new
        hi, lo = float(change.max()), float(change.min())
        if stochastic:
            shift = g / (1.0 - g) * min(hi, 0.0)
            done = g / (1.0 - g) * (hi - lo) < epsilon
        else:
            done = max(abs(hi), abs(lo)) < epsilon
        if done or (it % 4 == 3 and time.perf_counter() > deadline):
            break
    return (Q + shift).reshape(A, S)


class Sawtooth:
    """A sawtooth upper bound: corner values plus belief points with their bound values.

    Points live in growable CSR arrays; the state-to-points index used to find the
    points whose support lies inside a query's support is rebuilt every
    ``rebuild_every`` additions, the newest points being checked by a small dense
    product in between.
    """

    def __init__(self, corners: np.ndarray, rebuild_every: int = 64, prune: bool = False) -> None:
        """Start with corner values only.

        Args:
            corners: ``(S,)`` upper-bound values of the deterministic beliefs.
            rebuild_every: how many points to add between index rebuilds.
            prune: drop a point once a newer one bounds it at least as tightly at the
                point's own belief (as SARSOP does). Any subset of points is still an
                upper bound, and no added point's belief gets a looser bound than the
                value it was added with, but elsewhere the bound may loosen.
        """
        self._prune = prune
        self._dead = 0  # points dropped, still stored until the next rebuild
        self.Vc = np.asarray(corners, dtype=np.float64).copy()
        self.S = self.Vc.shape[0]
        self._indptr = [0]
        self._indices = np.empty(1024, dtype=np.int64)
        self._data = np.empty(1024)
        self._nnz = 0
        self._values: list[float] = []
        self._lens = np.empty(256, dtype=np.int64)
        self._delta = np.empty(256)
        self._alive = np.ones(256, dtype=bool)
        self._n = 0
        self._rebuild_every = rebuild_every
        self._indexed = 0  # points covered by the transposed index
        self._pt_ptr = np.zeros(self.S + 1, dtype=np.int64)  # state -> range in _pt_ids
        self._pt_ids = np.zeros(0, dtype=np.int64)  # indexed points, grouped by state
        self._recent = np.zeros((rebuild_every, self.S))  # indicator rows of unindexed points
        self._indptr_arr = np.zeros(1, dtype=np.int64)
        # Dense support indicators of the points (small models): candidates by BLAS.
        # None when the model is too large for them (the state-to-points index is used).
        self._dense_ok = self.S <= _DENSE_MAX_STATES
        self._ind: np.ndarray | None = np.zeros((64, self.S)) if self._dense_ok else None
        # ... and the points themselves, dense (0 off their support), for the ratios.
        self._bd: np.ndarray | None = np.zeros((64, self.S)) if self._dense_ok else None

    # ---------------------------------------------------------------- points
    @property
    def n_points(self) -> int:
        """Number of interpolation points (corners and dropped points not counted)."""
        return self._n - self._dead

    def points(self) -> tuple[sp.csr_array, np.ndarray]:
        """The live points as a ``(n, S)`` csr matrix and their values ``(n,)``."""
        ip = np.asarray(self._indptr, dtype=np.int64)
        m = sp.csr_array((self._data[: self._nnz], self._indices[: self._nnz], ip), shape=(self._n, self.S))
        alive = self._alive[: self._n]
        return sp.csr_array(m[np.flatnonzero(alive)]), np.asarray(self._values)[alive]

    def add(self, belief: np.ndarray, value: float) -> None:
        """Add a point ``(belief, value)``; a deterministic belief lowers a corner instead.

        Args:
            belief: ``(S,)`` normalised belief.
            value: an upper bound of the optimal value at ``belief``.
        """
        supp = np.flatnonzero(belief)
        if supp.size == 1:
            s = int(supp[0])
            if value < self.Vc[s]:
                self.Vc[s] = value
                self._recompute_delta()
            return
        k = supp.size
        while self._nnz + k > self._indices.shape[0]:
            self._indices = np.resize(self._indices, 2 * self._indices.shape[0])
            self._data = np.resize(self._data, 2 * self._data.shape[0])
        self._indices[self._nnz : self._nnz + k] = supp
        self._data[self._nnz : self._nnz + k] = belief[supp]
        self._nnz += k
        self._indptr.append(self._nnz)
        self._values.append(float(value))
        if self._n >= self._lens.shape[0]:
            self._lens = np.resize(self._lens, 2 * self._lens.shape[0])
            self._delta = np.resize(self._delta, 2 * self._delta.shape[0])
            alive = np.ones(2 * self._alive.shape[0], dtype=bool)
            alive[: self._n] = self._alive[: self._n]
            self._alive = alive
        self._lens[self._n] = k
        self._delta[self._n] = min(0.0, value - float(self.Vc[supp] @ belief[supp]))
        self._recent[self._n - self._indexed, supp] = 1.0
        ind, bd = self._ind, self._bd
        if ind is not None and bd is not None:
            if self._n >= ind.shape[0]:
                W = np.zeros((2 * ind.shape[0], self.S))
                W[: self._n] = ind[: self._n]
                self._ind = ind = W
                W = np.zeros((2 * bd.shape[0], self.S))
                W[: self._n] = bd[: self._n]
                self._bd = bd = W
            ind[self._n, supp] = 1.0
            bd[self._n, supp] = belief[supp]
        self._n += 1
        if self._prune and self._n > 1:
            self._drop_dominated(self._n - 1, supp, belief[supp], float(value))
        if self._n - self._indexed >= self._rebuild_every:
            self._rebuild()

    def _drop_dominated(self, new: int, supp: np.ndarray, bs: np.ndarray, value: float) -> None:
        """Mark dead the older points where the new point ``(bs on supp, value)`` bounds them as tightly."""
        d_new = self._delta[new]
        if d_new >= 0.0:
            return
        n = new  # older points only
        ip = np.asarray(self._indptr[: n + 1], dtype=np.int64)
        # older points whose support contains the new one's
        if self._ind is not None:
            cnt = self._ind[:n, supp].sum(axis=1)
            cand = np.flatnonzero(cnt == supp.size)
        else:
            cand = self._containing(supp, n)
        cand = cand[self._delta[cand] < 0.0]
        if cand.size == 0:
            return
        inv = np.zeros(self.S)
        inv[supp] = 1.0 / bs
        lens = self._lens[cand]
        offs = np.zeros(lens.size, dtype=np.int64)
        np.cumsum(lens[:-1], out=offs[1:])
        flat = np.arange(int(lens.sum())) - np.repeat(offs - ip[cand], lens)
        cols, data = self._indices[flat], self._data[flat]
        r = data * inv[cols]
        r[r == 0.0] = np.inf  # states outside the new point's support
        phi = np.minimum.reduceat(r, offs)
        base = np.add.reduceat(data * self.Vc[cols], offs)
        vals = np.asarray(self._values)[cand]
        dead = cand[base + phi * d_new <= vals - 1e-12]
        if dead.size:
            self._delta[dead] = 0.0  # never the minimum: a dead point changes no query
            self._alive[dead] = False
            self._dead += dead.size

    def _containing(self, supp: np.ndarray, n: int) -> np.ndarray:
        """The points among the first ``n`` whose support contains ``supp``, by the index."""
        ni = min(self._indexed, n)
        out: list[np.ndarray] = []
        if ni:
            L, flat = csr_segments(self._pt_ptr, supp)
            if flat.size:
                cnt = np.bincount(self._pt_ids[flat], minlength=ni)
                out.append(np.flatnonzero(cnt == supp.size))
        if n > ni:
            cntr = self._recent[: n - ni, supp].sum(axis=1)
            out.append(np.flatnonzero(cntr == supp.size) + ni)
        return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)

    def _compact(self) -> None:
        """Remove the dead points from storage (before an index rebuild)."""
        n = self._n
        alive = self._alive[:n].copy()
        ip = np.asarray(self._indptr, dtype=np.int64)
        lens = np.diff(ip)
        keep_entries = np.repeat(alive, lens)
        idx = self._indices[: self._nnz][keep_entries]
        dat = self._data[: self._nnz][keep_entries]
        m = idx.size
        self._indices[:m] = idx
        self._data[:m] = dat
        self._nnz = m
        kl = lens[alive]
        self._indptr = [0, *np.cumsum(kl).tolist()]
        self._values = [v for v, a in zip(self._values, alive, strict=True) if a]
        k = int(alive.sum())
        self._lens[:k] = kl
        self._delta[:k] = self._delta[:n][alive]
        self._alive[:k] = True
        self._alive[k:] = True
        if self._ind is not None and self._bd is not None:
            self._ind[:k] = self._ind[:n][alive]
            self._ind[k:n] = 0.0
            self._bd[:k] = self._bd[:n][alive]
            self._bd[k:n] = 0.0
        self._n = k
        self._dead = 0
        self._indptr_arr = np.asarray(self._indptr, dtype=np.int64)

    def _rebuild(self) -> None:
        if self._dead:
            self._compact()
        n = self._n
        ip = np.asarray(self._indptr, dtype=np.int64)
        self._indptr_arr = ip
        idx = self._indices[: self._nnz]
        order = np.argsort(idx, kind="stable")
        self._pt_ids = np.repeat(np.arange(n), np.diff(ip))[order]
        self._pt_ptr = np.zeros(self.S + 1, dtype=np.int64)
        np.cumsum(np.bincount(idx, minlength=self.S), out=self._pt_ptr[1:])
        self._indexed = n
        self._recent[:] = 0.0

    def _recompute_delta(self) -> None:
        if self._n == 0:
            return
        ip = np.asarray(self._indptr, dtype=np.int64)
        prod = self.Vc[self._indices[: self._nnz]] * self._data[: self._nnz]
        dots = np.add.reduceat(prod, ip[:-1])
        self._delta[: self._n] = np.minimum(0.0, np.asarray(self._values) - dots) * self._alive[: self._n]

    # ---------------------------------------------------------------- queries
    def query(self, Q: sp.csr_array) -> np.ndarray:
        """Upper bounds of (possibly unnormalised) beliefs.

        Args:
            Q: ``(m, S)`` csr; each row a non-negative vector.

        Returns:
            ``(m,)``: the sawtooth bound of each row (homogeneous: a row scaled by ``c``
            gets ``c`` times the bound of the normalised row; a zero row gets 0).
        """
        return self.query_raw(Q.indptr, Q.indices, Q.data)

    def query_raw(self, indptr: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """:meth:`query` on the raw CSR arrays of the rows (no sparse object needed)."""
        m = indptr.shape[0] - 1
        rowlen = np.diff(indptr)
        n = self._n
        if n and 0 < np.count_nonzero(rowlen) < m:
            # Empty rows (impossible observations) have bound 0: query the others only, so
            # that the (rows x points) work below does not grow with them (Tag: 30
            # observations per action, most of them impossible from a given belief).
            full = np.flatnonzero(rowlen)
            out = np.zeros(m)
            out[full] = self.query_raw(np.concatenate(([0], np.cumsum(rowlen[full]))), cols, vals)
            return out
        rowid = np.repeat(np.arange(m), rowlen)
        base = np.bincount(rowid, weights=vals * self.Vc[cols], minlength=m)
        if n == 0 or cols.size == 0:
            return base
        Qd = np.zeros((m, self.S))
        Qd[rowid, cols] = vals
        rows_l: list[np.ndarray] = []
        pts_l: list[np.ndarray] = []
        if self._ind is not None and self._bd is not None:
            # points with no support state where the query is zero
            zero = Qd <= 0.0
            outside = self._ind[:n] @ zero.T  # (n, m)
            cc, rr = np.nonzero(outside == 0.0)
            if rr.size * self.S <= _CHUNK:
                # dense ratios: 1 / phi = max_s b_i(s) / q(s), over the point's support,
                # which lies inside the query's (b_i is 0 elsewhere, and so is 1 / q
                # where q is 0): a few whole-array operations instead of a gather of
                # every pair's support (Hallway's evaluate 0.58x, Hallway2's 0.37x, same values).
                qinv = np.divide(1.0, Qd, out=np.zeros_like(Qd), where=~zero)
                phi = 1.0 / (self._bd[cc] * qinv[rr]).max(axis=1)
                best = np.zeros(m)
                np.minimum.at(best, rr, phi * self._delta[cc])
                return base + best
            rows_l.append(rr)
            pts_l.append(cc)
        else:
            self._index_candidates(cols, rowid, m, rows_l, pts_l)
        rows = np.concatenate(rows_l) if rows_l else np.zeros(0, dtype=np.int64)
        if rows.size == 0:
            return base
        pts = np.concatenate(pts_l)
        if self._indptr_arr.shape[0] != n + 1:
            self._indptr_arr = np.asarray(self._indptr, dtype=np.int64)
        ip = self._indptr_arr
        lens = self._lens[pts]
        offs = np.zeros(lens.size, dtype=np.int64)
        np.cumsum(lens[:-1], out=offs[1:])
        total = int(lens.sum())
        flat = np.arange(total) - np.repeat(offs - ip[pts], lens)
        qv = Qd[np.repeat(rows, lens), self._indices[flat]]
        phi = np.minimum.reduceat(qv / self._data[flat], offs)
        corr = phi * self._delta[pts]
        best = np.zeros(m)
        np.minimum.at(best, rows, corr)
        return base + best

    def _index_candidates(
        self, cols: np.ndarray, rowid: np.ndarray, m: int, rows_l: list[np.ndarray], pts_l: list[np.ndarray]
    ) -> None:
        """Append the (row, point) pairs whose point support lies inside the row's, by the index."""
        n, ni = self._n, self._indexed
        if ni:
            L, flat = csr_segments(self._pt_ptr, cols)
            if flat.size:
                keys = np.repeat(rowid, L) * ni + self._pt_ids[flat]
                cnt = np.bincount(keys, minlength=m * ni).reshape(m, ni)
                rr, cc = np.nonzero(cnt == self._lens[:ni][None, :])
                rows_l.append(rr)
                pts_l.append(cc)
        r = n - ni
        if r:
            E = np.zeros((cols.size, m))
            E[np.arange(cols.size), rowid] = 1.0
            cntr = self._recent[:r, cols] @ E  # (r, m)
            cc, rr = np.nonzero(cntr == self._lens[ni:n][:, None])
            rows_l.append(rr)
            pts_l.append(cc + ni)

    def value(self, belief: np.ndarray) -> float:
        """The bound at one belief ``(S,)``."""
        supp = np.flatnonzero(belief)
        return float(self.query_raw(np.array([0, supp.size]), supp, belief[supp])[0])
