"""Later-wins resolution of wildcard entries, for the ``.pomdp`` reader.

A ``.pomdp`` file sets the cells of T, O and R with lines that may use ``*`` in any
position, and a later line overrides an earlier one on the cells they share. The
reader records every line as *entries*: one index per dimension (``-1`` for a
wildcard), a value and an order (its position in the file). Row and matrix lines
become a zero-valued wildcard entry (which clears what they cover) followed by their
non-zero cells, so zeros of dense rows cost nothing.

:func:`resolve` then finds, for every cell that can end up non-zero, the entry with
the highest order that covers it, without ever expanding a zero-valued wildcard: it
groups entries by which dimensions they fix (at most 16 groups), keeps the last entry
per key inside each group, and looks candidate cells up in each group with
``searchsorted``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["EntryTable", "ExpansionTooLarge", "MAX_CELLS", "resolve", "strides_of"]

#: A model may have at most this many candidate cells of one kind (T, O or R).
MAX_CELLS = 50_000_000


class ExpansionTooLarge(Exception):
    """Raised by :func:`resolve` when wildcard lines would expand past :data:`MAX_CELLS`.

    Attributes:
        order: the order of the first entry that would not fit.
        cells: how many cells were asked for.
    """

    def __init__(self, order: int, cells: int) -> None:
        self.order = order
        self.cells = cells
        super().__init__(f"entry {order} expands to {cells} cells")


@dataclass(slots=True)
class EntryTable:
    """Entries of one kind (T, O or R), in file order.

    Single entries go into Python lists (the common, fast case): their indices one
    after another in ``flat`` (``ndim`` per entry), their values and orders beside.
    Row and matrix lines add numpy blocks.
    """

    ndim: int
    flat: list[int] = field(default_factory=list)
    vals: list[float] = field(default_factory=list)
    orders: list[int] = field(default_factory=list)
    blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)

    def add(self, idx: tuple[int, ...], value: float, order: int) -> None:
        """Add one entry: ``ndim`` indices (``-1`` for ``*``), its value and order."""
        self.flat += idx
        self.vals.append(value)
        self.orders.append(order)

    def add_block(self, idx: list[np.ndarray | int], vals: np.ndarray | float, order: int) -> None:
        """Add many entries of one line: ``idx`` per dimension (array or scalar)."""
        vals = np.atleast_1d(np.asarray(vals, dtype=np.float64))
        n = vals.shape[0]
        cols = np.empty((self.ndim, n), dtype=np.int64)
        for d, c in enumerate(idx):
            cols[d] = c
        self.blocks.append((cols, vals, np.full(n, order, dtype=np.int64)))

    def single_index(self) -> np.ndarray:
        """The indices of the single entries, shape ``(ndim, N)``."""
        return np.array(self.flat, dtype=np.int64).reshape(-1, self.ndim).T

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All entries as ``(idx (D, N), values (N,), orders (N,))``."""
        parts_i = [self.single_index()]
        parts_v = [np.array(self.vals, dtype=np.float64)]
        parts_o = [np.array(self.orders, dtype=np.int64)]
        for c, v, o in self.blocks:
            parts_i.append(c)
            parts_v.append(v)
            parts_o.append(o)
        return np.concatenate(parts_i, axis=1), np.concatenate(parts_v), np.concatenate(parts_o)


def strides_of(dims: tuple[int, ...]) -> np.ndarray:
    """Row-major strides of a cell key over ``dims``."""
    st = np.ones(len(dims), dtype=np.int64)
    for d in range(len(dims) - 2, -1, -1):
        st[d] = st[d + 1] * dims[d + 1]
    return st


def resolve(
    idx: np.ndarray,
    vals: np.ndarray,
    orders: np.ndarray,
    dims: tuple[int, ...],
    extra_keys: np.ndarray | None = None,
    expand_wildcards: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Value of every candidate cell under later-wins override.

    Args:
        idx: ``(D, N)`` indices, ``-1`` for a wildcard.
        vals: ``(N,)`` values.
        orders: ``(N,)`` file order of each entry (higher wins).
        dims: size of each dimension.
        extra_keys: more candidate cells (flat row-major keys) to evaluate.
        expand_wildcards: whether non-zero wildcard entries add the cells they cover
            to the candidates (for R only fully specified entries do, since R's
            candidates are the cells the dynamics can reach).

    Returns:
        ``(keys, components (D, M), values (M,), winning orders (M,))`` for the sorted
        unique candidate cells; a cell no entry covers has value 0 and order -1.

    Raises:
        ExpansionTooLarge: if candidates would exceed :data:`MAX_CELLS`.
    """
    D = len(dims)
    st = strides_of(dims)
    bits = (idx >= 0).astype(np.int64) * (np.int64(1) << np.arange(D, dtype=np.int64))[:, None]
    mask = bits.sum(axis=0) if idx.shape[1] else np.zeros(0, dtype=np.int64)
    groups: list[tuple[list[int], np.ndarray, np.ndarray, np.ndarray]] = []
    cand: list[np.ndarray] = [] if extra_keys is None else [np.asarray(extra_keys, dtype=np.int64)]
    total = 0 if extra_keys is None else len(extra_keys)
    full = (1 << D) - 1
    for m in np.unique(mask):
        sel = np.flatnonzero(mask == m)
        fixed = [d for d in range(D) if (m >> d) & 1]
        key = np.zeros(sel.size, dtype=np.int64)
        for d in fixed:
            key += idx[d, sel] * st[d]
        o, v = orders[sel], vals[sel]
        perm = np.lexsort((o, key))
        key, o, v = key[perm], o[perm], v[perm]
        last = np.ones(key.size, dtype=bool)
        last[:-1] = key[1:] != key[:-1]
        key, o, v = key[last], o[last], v[last]
        groups.append((fixed, key, o, v))
        if not expand_wildcards and m != full:
            continue
        nz = np.flatnonzero(v != 0)
        if nz.size == 0:
            continue
        free = [d for d in range(D) if not (m >> d) & 1]
        per = int(np.prod([dims[d] for d in free], dtype=np.float64)) if free else 1
        total += nz.size * per
        if total > MAX_CELLS:
            raise ExpansionTooLarge(int(o[nz].min()), total)
        base = key[nz]
        for d in free:
            base = (base[:, None] + np.arange(dims[d], dtype=np.int64) * st[d]).reshape(-1)
        cand.append(base)
    keys = np.unique(np.concatenate(cand)) if cand else np.zeros(0, dtype=np.int64)
    comps = np.empty((D, keys.size), dtype=np.int64)
    for d in range(D):
        comps[d] = (keys // st[d]) % dims[d]
    best_o = np.full(keys.size, -1, dtype=np.int64)
    best_v = np.zeros(keys.size, dtype=np.float64)
    for fixed, key, o, v in groups:
        gk = np.zeros(keys.size, dtype=np.int64)
        for d in fixed:
            gk += comps[d] * st[d]
        pos = np.searchsorted(key, gk)
        np.minimum(pos, key.size - 1, out=pos)
        hit = key[pos] == gk
        better = hit & (o[pos] > best_o)
        best_o[better] = o[pos][better]
        best_v[better] = v[pos][better]
    return keys, comps, best_v, best_o
