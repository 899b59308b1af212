"""A POMDP prepared for point-based backups: the sparse products every solver shares.

For action ``a`` and observation ``o`` let ``M[a][o] = T[a] @ diag(O[a][:, o])``, so that
``b @ M[a][o]`` is the unnormalised belief after ``a`` and ``o`` (its sum is
``P(o | b, a)``) and ``M[a][o] @ alpha`` is ``alpha`` projected back one step. They are
kept side by side per action, ``Mh[a] = [M[a][0] | M[a][1] | ...]`` of shape
``(S, Z*S)``, and, for all actions at once, ``Mall`` of shape ``(S, A*Z*S)``: one sparse
row-vector product gives every child belief of ``b``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from planner.core.errors import ModelError
from planner.core.pomdp import POMDP

__all__ = ["DENSE_O_MAX", "Prepared", "csr_segments", "prepare", "require_discounted"]

#: :attr:`Prepared.Od` (dense observation probabilities) is built up to this many entries.
DENSE_O_MAX = 4_000_000


@dataclass(frozen=True, slots=True, eq=False)
class Prepared:
    """Sparse matrices of one model, built once per solve.

    Attributes:
        S, A, Z: numbers of states, actions and observations.
        discount: the model's discount.
        R: ``(A, S)`` expected rewards.
        T: per action the ``(S, S)`` transition matrix (csr).
        O: per action the ``(S, Z)`` csr observation probabilities ``P(o | s2, a)``.
        Od: the same as one dense ``(A, S, Z)`` array when it has at most
            :data:`DENSE_O_MAX` entries, else ``None`` (a 154,774-state compiled queue
            would need 900 MB for it).
        Mh: per action the ``(S, Z*S)`` csr matrix ``[M[a][0] | ... | M[a][Z-1]]``.
        Mall: ``(S, A*Z*S)`` csr, the ``Mh`` of every action side by side.
        initial: the initial belief.
    """

    S: int
    A: int
    Z: int
    discount: float
    R: np.ndarray
    T: tuple[sp.csr_array, ...]
    O: tuple[sp.csr_array, ...]
    Od: np.ndarray | None
    Mh: tuple[sp.csr_array, ...]
    Mall: sp.csr_array
    initial: np.ndarray

    def observe_sum(self, a: int, GT: np.ndarray, ks: np.ndarray) -> np.ndarray:
        """``v[s, n] = sum_o P(o | s, a) GT[s, ks[n, o]]``: the observation step of a backup.

        Args:
            a: the action.
            GT: ``(S, K)`` vectors, transposed.
            ks: ``(n, Z)`` the column chosen per observation, for ``n`` backups.

        Returns:
            ``(S, n)``.
        """
        if self.Od is not None:
            return np.einsum("snz,sz->sn", GT[:, ks], self.Od[a])
        Oa = self.O[a]
        rows = np.repeat(np.arange(self.S), np.diff(Oa.indptr))
        out = np.zeros((self.S, ks.shape[0]))
        step = max(1, 2_000_000 // max(1, ks.shape[0]))
        for i in range(0, Oa.nnz, step):
            r, c, d = rows[i : i + step], Oa.indices[i : i + step], Oa.data[i : i + step]
            np.add.at(out, r, d[:, None] * GT[r[:, None], ks[:, c].T])
        return out

    def children(self, belief: np.ndarray) -> sp.csr_array:
        """Every unnormalised child belief of one belief.

        Args:
            belief: ``(S,)``.

        Returns:
            ``(A*Z, S)`` csr with sorted indices; row ``a*Z + o`` is ``belief @ M[a][o]``,
            which sums to ``P(o | belief, a)``.
        """
        S, A, Z = self.S, self.A, self.Z
        supp = np.flatnonzero(belief)
        L, flat = csr_segments(self.Mall.indptr, supp)
        keys, inv = np.unique(self.Mall.indices[flat], return_inverse=True)
        data = np.bincount(inv, weights=self.Mall.data[flat] * np.repeat(belief[supp], L))
        rows = keys // S
        indptr = np.zeros(A * Z + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=A * Z), out=indptr[1:])
        return sp.csr_array((data, keys - rows * S, indptr), shape=(A * Z, S))

    def children_many(self, beliefs: sp.csr_array, a: int) -> sp.csr_array:
        """Unnormalised children of many beliefs under one action.

        Args:
            beliefs: ``(N, S)`` csr.
            a: the action.

        Returns:
            ``(N*Z, S)`` csr; row ``n*Z + o`` is ``beliefs[n] @ M[a][o]``.
        """
        S, Z = self.S, self.Z
        N = beliefs.shape[0]
        prod = beliefs @ self.Mh[a]
        if not prod.has_sorted_indices:
            prod.sort_indices()
        # Within a row of the product, the columns o*S + s are sorted, so the entries of
        # child (n, o) are already contiguous and in order: only indptr is new.
        o = prod.indices // S
        row = np.repeat(np.arange(N), np.diff(prod.indptr))
        indptr = np.zeros(N * Z + 1, dtype=np.int64)
        np.cumsum(np.bincount(row * Z + o, minlength=N * Z), out=indptr[1:])
        return sp.csr_array((prod.data, prod.indices - o * S, indptr), shape=(N * Z, S))


def csr_segments(indptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The entries of some rows of a csr structure, gathered in one pass.

    Args:
        indptr: the csr row pointer.
        rows: the rows wanted (any order, repeats allowed).

    Returns:
        ``(lengths, flat)``: each row's entry count, and the positions in ``indices``/``data``
        of all their entries, row after row.
    """
    L = indptr[rows + 1] - indptr[rows]
    offs = np.zeros(L.size, dtype=np.int64)
    np.cumsum(L[:-1], out=offs[1:])
    flat = np.arange(int(L.sum())) - np.repeat(offs - indptr[rows], L)
    return L, flat


def prepare(pomdp: POMDP) -> Prepared:
    """Build the shared matrices of ``pomdp``.

    Args:
        pomdp: the model.

    Returns:
        The prepared model.
    """
    S, A, Z = pomdp.n_states, pomdp.n_actions, pomdp.n_observations
    O = tuple(sp.csr_array(pomdp.O[a], copy=True) for a in range(A))
    for Oa in O:
        Oa.sum_duplicates()
        Oa.eliminate_zeros()
    Od = np.stack([Oa.toarray() for Oa in O]) if A * S * Z <= DENSE_O_MAX else None
    Mh = []
    for a in range(A):
        # every transition (s, s2) times every observation o that s2 can emit under a
        Ta, Oa = pomdp.T[a].tocoo(), O[a]
        L, flat = csr_segments(Oa.indptr, Ta.col)
        rows = np.repeat(Ta.row, L)
        cols = Oa.indices[flat].astype(np.int64) * S + np.repeat(Ta.col, L)
        vals = np.repeat(Ta.data, L) * Oa.data[flat]
        keep = vals != 0.0
        Mh.append(sp.csr_array((vals[keep], (rows[keep], cols[keep])), shape=(S, Z * S)))
    Mall = sp.csr_array(sp.hstack(Mh, format="csr"))
    return Prepared(
        S=S,
        A=A,
        Z=Z,
        discount=pomdp.discount,
        R=np.ascontiguousarray(pomdp.R),
        T=tuple(sp.csr_array(t) for t in pomdp.T),
        O=O,
        Od=Od,
        Mh=tuple(Mh),
        Mall=Mall,
        initial=np.asarray(pomdp.initial, dtype=np.float64),
    )


def require_discounted(pomdp: POMDP, solver: str) -> None:
    """Raise ``ModelError`` unless the model is discounted.

    Raises:
        ModelError: if ``pomdp.discount`` is 1 (point-based bounds need a discount below 1).
    """
    if pomdp.discount >= 1.0:
        raise ModelError(
            f"solver {solver!r} needs a discount below 1 (the model's is {pomdp.discount}); "
            "use 'vi' for an undiscounted model"
        )
