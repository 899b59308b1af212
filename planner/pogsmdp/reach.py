"""One time step of a POGSMDP with phase-type clocks, and the reachable state space.

A compiled state is an integer row: the value index of every state variable, then
one clock column per event — ``0`` when the event's clock is not running, ``k + 1``
when it is in phase ``k`` of the event's discrete phase-type chain.

:func:`step_rows` applies one step of ``dt`` to a batch of rows under one action, in
the order ``docs/compilation.md`` states (and this module's tests check):

1. **action** — if the action's precondition holds, the first matching effect case
   draws an outcome (the rest of the probability leaves the state unchanged);
2. **disable** — clocks of events the action has disabled are discarded;
3. **advance and fire** — in decreasing priority (ties: declaration order) each
   running clock advances one step of its chain; if it expires and its event is
   still enabled in the current state, the event fires (first matching effect
   case, one outcome drawn); an expired clock whose event an earlier firing
   disabled is discarded without effect;
4. **restart** — every event enabled in the reached state keeps its clock if it
   was running and did not fire; otherwise a fresh clock starts (phase drawn from
   the chain's ``alpha``); disabled events have no clock;
5. **terminal** — in a terminal state no clock runs.

Everything is vectorised over the batch: rows are expanded into weighted branches
(``src``, ``prob``, ``row``) and merged whenever a stage may have produced
duplicates. :func:`reachable` runs a breadth-first search from the initial
distribution, interning rows as mixed-radix ``int64`` keys.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from planner.core.errors import ModelError
from planner.pogsmdp.expr import Expr, evaluate, evaluate_number
from planner.pogsmdp.model import Action, Effect, Event, POGSMDPModel

__all__ = [
    "BRANCH_BUDGET",
    "Chain",
    "MERGE_AT",
    "PreparedModel",
    "Reachable",
    "initial_rows",
    "prepare",
    "reachable",
    "step_rows",
]

#: Branch probabilities below this are dropped.
EPS = 1e-12


@dataclass(frozen=True, slots=True)
class Chain:
    """An event's clock: a discrete phase-type chain, as lookup tables.

    Attributes:
        alpha: ``(K,)`` start distribution.
        T: ``(K, K)`` phase-to-phase probabilities per step.
        exit: ``(K,)`` firing probability per step from each phase.
        start: ``(K,)`` distribution of a clock already running at time 0 (``alpha``
            for a fresh clock, the equilibrium age for a stationary one).
    """

    alpha: np.ndarray
    T: np.ndarray
    exit: np.ndarray
    start: np.ndarray

    @property
    def n_phases(self) -> int:
        return int(self.alpha.shape[0])

    def tables(self) -> tuple[np.ndarray, np.ndarray]:
        """``(next_code, prob)`` of shape ``(K, W)``: code ``k + 1`` for phase ``k``, ``-1`` for firing."""
        K = self.n_phases
        rows_n: list[list[int]] = []
        rows_p: list[list[float]] = []
        for k in range(K):
            nz = np.flatnonzero(self.T[k] > EPS)
            codes = [int(j) + 1 for j in nz]
            probs = [float(self.T[k, j]) for j in nz]
            if self.exit[k] > EPS:
                codes.append(-1)
                probs.append(float(self.exit[k]))
            rows_n.append(codes)
            rows_p.append(probs)
        W = max(len(r) for r in rows_n)
        nxt = np.zeros((K, W), dtype=np.int32)
        pr = np.zeros((K, W))
        for k in range(K):
            nxt[k, : len(rows_n[k])] = rows_n[k]
            pr[k, : len(rows_p[k])] = rows_p[k]
        return nxt, pr


@dataclass(frozen=True, slots=True)
class _Branches:
    src: np.ndarray  # (N,) source position in the batch
    prob: np.ndarray  # (N,)
    rows: np.ndarray  # (N, D) int32


def _expand(b: _Branches, take: np.ndarray, probs: np.ndarray) -> _Branches:
    """Replicate branch ``take[i]`` with probability multiplied by ``probs[i]``."""
    keep = probs > EPS
    take = take[keep]
    return _Branches(b.src[take], b.prob[take] * probs[keep], b.rows[take].copy())


def _concat(parts: Sequence[_Branches], D: int) -> _Branches:
    parts = [p for p in parts if p.src.size]
    if not parts:
        return _Branches(np.zeros(0, np.int64), np.zeros(0), np.zeros((0, D), np.int32))
    return _Branches(
        np.concatenate([p.src for p in parts]),
        np.concatenate([p.prob for p in parts]),
        np.concatenate([p.rows for p in parts]),
    )


def _assign(rows: np.ndarray, assign: Sequence[tuple[int, int | Expr]], V: int, numbers: Sequence[np.ndarray]) -> None:
    if not assign:
        return
    x = rows[:, :V]
    values = []
    for var, value in assign:
        if isinstance(value, int | np.integer):
            values.append((var, np.full(rows.shape[0], int(value), dtype=np.int32)))
        else:
            num = evaluate_number(value, x)
            if not np.all(np.isfinite(num)):
                raise ModelError(f"an effect computes a non-finite value for variable number {var}")
            # numeric variable: value names are numerals, index = nearest value (clamped)
            values.append((var, num))
    for var, v in values:
        if v.dtype.kind == "f":
            nums = numbers[var]
            rows[:, var] = np.abs(v[:, None] - nums[None, :]).argmin(axis=1).astype(np.int32)
        else:
            rows[:, var] = v


def _apply_effects(b: _Branches, effects: Sequence[Effect], mask: np.ndarray, c: PreparedModel) -> _Branches:
    """Apply conditional effects to the branches where ``mask`` holds."""
    if not effects or not mask.any():
        return b
    V = c.V
    x = b.rows[:, :V]
    unmatched = mask.copy()
    parts = [_Branches(b.src[~mask], b.prob[~mask], b.rows[~mask])]
    for case in effects:
        hit = unmatched & evaluate(case.when, x)
        if not hit.any():
            continue
        unmatched &= ~hit
        idx = np.flatnonzero(hit)
        rest = 1.0
        for out in case.outcomes:
            if out.probability <= EPS:
                continue
            rest -= out.probability
            nb = _Branches(b.src[idx], b.prob[idx] * out.probability, b.rows[idx].copy())
            _assign(nb.rows, out.assign, V, c.numbers)
            parts.append(nb)
        if rest > EPS:
            parts.append(_Branches(b.src[idx], b.prob[idx] * rest, b.rows[idx]))
    if unmatched.any():
        parts.append(_Branches(b.src[unmatched], b.prob[unmatched], b.rows[unmatched]))
    return _concat(parts, b.rows.shape[1])


def _merge(b: _Branches, mult: np.ndarray | None) -> _Branches:
    """Sum the probabilities of identical ``(src, row)`` branches.

    ``mult`` are mixed-radix multipliers that make ``(rows + 1) @ mult`` a unique
    ``int64`` key (clock columns may hold ``-1``); ``None`` falls back to sorting rows.
    """
    if b.src.size <= 1:
        return b
    if mult is not None:
        rk = (b.rows.astype(np.int64) + 1) @ mult
        _, ids = np.unique(rk, return_inverse=True)
    else:
        _, ids = np.unique(b.rows, axis=0, return_inverse=True)
    ids = ids.reshape(-1).astype(np.int64)
    key = b.src.astype(np.int64) * (int(ids.max()) + 1) + ids
    uk, first, inv = np.unique(key, return_index=True, return_inverse=True)
    if uk.size == key.size:
        return b
    prob = np.bincount(inv.reshape(-1), weights=b.prob, minlength=uk.size)
    return _Branches(b.src[first], prob, b.rows[first])


#: Branches are merged within a step only once there are more than this many.
MERGE_AT = 1_500_000


@dataclass(frozen=True, slots=True)
class PreparedModel:
    """The model's parts in the form the step needs (what :func:`prepare` returns)."""

    V: int
    sizes: np.ndarray  # variable domain sizes
    numbers: tuple[np.ndarray, ...]  # each variable's values as numbers (NaN where not numerals)
    events: tuple[Event, ...]
    chains: tuple[Chain, ...]
    tables: tuple[tuple[np.ndarray, np.ndarray], ...]
    order: tuple[int, ...]  # event indices in firing order
    terminal: Expr
    mult: np.ndarray | None  # key multipliers for rows + 1 (None: keys would overflow int64)


def prepare(model: POGSMDPModel, chains: Sequence[Chain]) -> PreparedModel:
    """Bundle a model and its event chains for :func:`step_rows`.

    Args:
        model: the model.
        chains: one clock chain per event, in the model's event order.

    Returns:
        The prepared model: firing order, lookup tables, key multipliers.
    """
    numbers = []
    for v in model.variables:
        try:
            numbers.append(np.array([float(x) for x in v.values]))
        except ValueError:
            numbers.append(np.full(len(v.values), np.nan))
    order = tuple(sorted(range(len(model.events)), key=lambda i: (-model.events[i].priority, i)))
    # radices of (row + 1): variables take 0..n-1, clocks -1..K
    radices = [len(v.values) + 1 for v in model.variables] + [ch.n_phases + 2 for ch in chains]
    total = 1.0
    for r in radices:
        total *= float(r)
    mult = None
    if total < 2.0**62:
        mult = np.ones(len(radices), dtype=np.int64)
        for i in range(len(radices) - 2, -1, -1):
            mult[i] = mult[i + 1] * radices[i + 1]
    return PreparedModel(
        V=len(model.variables),
        sizes=np.array([len(v.values) for v in model.variables], dtype=np.int64),
        numbers=tuple(numbers),
        events=model.events,
        chains=tuple(chains),
        tables=tuple(c.tables() for c in chains),
        order=order,
        terminal=model.terminal,
        mult=mult,
    )


def _start_clocks(c: PreparedModel, b: _Branches, initial: bool = False) -> _Branches:
    """Restart step: enabled events get (or keep) a clock; disabled ones have none."""
    V = c.V
    live = ~evaluate(c.terminal, b.rows[:, :V])
    for e, ev in enumerate(c.events):
        col = V + e
        if live.shape[0] != b.src.size:  # an earlier clock start branched: the batch grew
            live = ~evaluate(c.terminal, b.rows[:, :V])
        en = evaluate(ev.enabled, b.rows[:, :V]) & live
        cur = b.rows[:, col]
        b.rows[~en, col] = 0
        need = en & (cur <= 0)
        if not need.any():
            continue
        dist = c.chains[e].start if initial else c.chains[e].alpha
        support = np.flatnonzero(dist > EPS)
        if support.size == 1:
            b.rows[need, col] = support[0] + 1
            continue
        keep = ~need
        parts = [_Branches(b.src[keep], b.prob[keep], b.rows[keep])]
        idx = np.flatnonzero(need)
        for k in support:
            nb = _Branches(b.src[idx], b.prob[idx] * dist[k], b.rows[idx].copy())
            nb.rows[:, col] = k + 1
            parts.append(nb)
        b = _concat(parts, b.rows.shape[1])
    return b


def step_rows(c: PreparedModel, rows: np.ndarray, action: Action, *, merge: bool = True) -> _Branches:
    """One step of ``dt`` from each row under ``action``.

    Args:
        c: the prepared model.
        rows: ``(N, D)`` non-terminal source rows.
        action: the action taken.

        merge: merge identical ``(src, row)`` branches (the BFS leaves that to the
            sparse matrix constructor, which sums duplicates).

    Returns:
        Branches ``(src, prob, row)``: ``src`` indexes ``rows``; each source's
        probabilities sum to 1.
    """
    V = c.V
    N = rows.shape[0]
    b = _Branches(np.arange(N, dtype=np.int64), np.ones(N), rows.astype(np.int32, copy=True))
    # 1. the action
    pre = evaluate(action.precondition, b.rows[:, :V])
    b = _apply_effects(b, action.effects, pre, c)
    # 2. clocks of events the action disabled are discarded
    for e, ev in enumerate(c.events):
        col = V + e
        on = b.rows[:, col] > 0
        if on.any():
            off = on & ~evaluate(ev.enabled, b.rows[:, :V])
            b.rows[off, col] = 0
    # 3. advance every running clock and fire the expired ones, by priority
    for e in c.order:
        ev = c.events[e]
        col = V + e
        running = np.flatnonzero(b.rows[:, col] > 0)
        if running.size == 0:
            continue
        nxt, pr = c.tables[e]
        W = nxt.shape[1]
        phase = b.rows[running, col] - 1
        if W == 1 and np.all(nxt[phase, 0] > 0):
            b.rows[running, col] = nxt[phase, 0]  # deterministic advance, no branching
            continue
        idle = np.ones(b.src.size, dtype=bool)
        idle[running] = False
        take = np.repeat(running, W)
        codes = nxt[phase].reshape(-1)
        probs = pr[phase].reshape(-1)
        adv = _expand(b, take, probs)
        adv.rows[:, col] = codes[probs > EPS]
        fired = adv.rows[:, col] < 0
        if fired.any():
            adv.rows[fired, col] = -1
            en = fired & evaluate(ev.enabled, adv.rows[:, :V])
            adv = _apply_effects(adv, ev.effects, en, c)
        b = _concat([_Branches(b.src[idle], b.prob[idle], b.rows[idle]), adv], b.rows.shape[1])
        if b.src.size > MERGE_AT:
            b = _merge(b, c.mult)
    # 4. restart; 5. no clocks in terminal states
    b = _start_clocks(c, b)
    term = evaluate(c.terminal, b.rows[:, :V])
    if term.any():
        b.rows[np.ix_(term, np.arange(V, b.rows.shape[1]))] = 0
    return _merge(b, c.mult) if merge else b


def initial_rows(model: POGSMDPModel, c: PreparedModel) -> tuple[np.ndarray, np.ndarray]:
    """The initial distribution: product of the variables' priors, clocks started.

    Returns:
        ``(rows, probs)``, rows unique.

    Raises:
        ModelError: if the prior puts no mass anywhere.
    """
    V = c.V
    D = V + len(c.events)
    rows = np.zeros((1, D), dtype=np.int32)
    probs = np.ones(1)
    for i, var in enumerate(model.variables):
        p = np.asarray(var.initial, dtype=np.float64)
        sup = np.flatnonzero(p > EPS)
        if sup.size == 0:
            raise ModelError(f"variable {var.name!r} has an initial distribution with no mass")
        rows = np.repeat(rows, sup.size, axis=0)
        rows[:, i] = np.tile(sup, probs.size)
        probs = np.repeat(probs, sup.size) * np.tile(p[sup], probs.size)
    b = _Branches(np.zeros(rows.shape[0], np.int64), probs, rows)
    b = _start_clocks(c, b, initial=True)
    b = _merge(b, c.mult)
    return b.rows, b.prob


#: A BFS chunk is sized so that one action's expansion makes about this many branches.
BRANCH_BUDGET = 2_000_000


@dataclass(frozen=True, slots=True)
class Reachable:
    """The reachable state space and its transitions.

    Attributes:
        rows: ``(S, D)`` state rows in discovery order (BFS from the initial support).
        initial: ``(S,)`` initial distribution.
        terminal: ``(S,)`` whether each state is terminal.
        transitions: per action ``(src, dst, prob)`` coordinate arrays.
    """

    rows: np.ndarray
    initial: np.ndarray
    terminal: np.ndarray
    transitions: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]


class _Interner:
    """Row -> state index, vectorised over batches (mixed-radix keys when they fit in int64)."""

    def __init__(self, radices: np.ndarray) -> None:
        self.radices = radices.astype(np.int64)
        total = 1.0
        for r in radices:
            total *= float(r)
        self.fits = total < 2.0**62
        mult = np.ones(len(radices), dtype=np.int64)
        for i in range(len(radices) - 2, -1, -1):
            mult[i] = mult[i + 1] * self.radices[i + 1] if self.fits else 0
        self.mult = mult
        self.keys = np.zeros(0, dtype=np.int64)  # sorted
        self.ids = np.zeros(0, dtype=np.int64)
        self.table: dict[bytes, int] = {}
        self.rows: list[np.ndarray] = []
        self.count = 0

    def intern(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of ``rows`` (new ones are added) and the positions of the new rows."""
        if rows.shape[0] == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        if not self.fits:
            return self._intern_dict(rows)
        keys = rows.astype(np.int64) @ self.mult
        uk, first, inv = np.unique(keys, return_index=True, return_inverse=True)
        pos = np.asarray(np.searchsorted(self.keys, uk))
        found = np.zeros(uk.size, dtype=bool)
        inside = pos < self.keys.size
        found[inside] = self.keys[pos[inside]] == uk[inside]
        ids = np.empty(uk.size, dtype=np.int64)
        ids[found] = self.ids[pos[found]]
        new = np.flatnonzero(~found)
        ids[new] = self.count + np.arange(new.size)
        self.count += new.size
        if new.size:
            self.rows.append(rows[first[new]])
            allk = np.concatenate([self.keys, uk[new]])
            alli = np.concatenate([self.ids, ids[new]])
            o = np.argsort(allk, kind="stable")
            self.keys, self.ids = allk[o], alli[o]
        return ids[inv.reshape(-1)], first[new]

    def _intern_dict(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.empty(rows.shape[0], dtype=np.int64)
        new_pos = []
        r32 = np.ascontiguousarray(rows.astype(np.int32))
        for i in range(r32.shape[0]):
            k = r32[i].tobytes()
            j = self.table.get(k)
            if j is None:
                j = self.count
                self.table[k] = j
                self.count += 1
                new_pos.append(i)
            out[i] = j
        if new_pos:
            self.rows.append(rows[np.asarray(new_pos)])
        return out, np.asarray(new_pos, dtype=np.int64)

    def all_rows(self, D: int) -> np.ndarray:
        return np.concatenate(self.rows) if self.rows else np.zeros((0, D), np.int32)


def reachable(
    model: POGSMDPModel,
    c: PreparedModel,
    *,
    chunk: int | None = None,
    max_states: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> Reachable:
    """Breadth-first search of the states reachable from the initial distribution.

    Args:
        model: the model.
        c: the prepared model (:func:`prepare`).
        chunk: sources expanded at once; ``None`` adapts it after every chunk so that
            one expansion makes about :data:`BRANCH_BUDGET` branches (bounds memory).
        max_states: stop with an error beyond this many states.
        progress: called with a line of text after each BFS level.

    Returns:
        The reachable states and per-action transitions.

    Raises:
        ModelError: if more than ``max_states`` states are reachable.
    """
    V = c.V
    D = V + len(c.events)
    radices = np.concatenate([c.sizes, np.array([ch.n_phases + 1 for ch in c.chains], dtype=np.int64)])
    interner = _Interner(radices)
    rows0, p0 = initial_rows(model, c)
    ids0, _ = interner.intern(rows0)
    frontier = interner.all_rows(D)
    A = len(model.actions)
    trans: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in range(A)]
    term_parts: list[np.ndarray] = []
    first_id = 0
    level = 0
    adaptive = chunk is None
    size = 1024 if chunk is None else int(chunk)
    while frontier.shape[0]:
        next_parts: list[np.ndarray] = []
        lo = 0
        while lo < frontier.shape[0]:
            block = frontier[lo : lo + size]
            src_ids = first_id + lo + np.arange(block.shape[0], dtype=np.int64)
            term = evaluate(c.terminal, block[:, :V])
            term_parts.append(term)
            live = np.flatnonzero(~term)
            dead = np.flatnonzero(term)
            widest = 1.0
            for a, act in enumerate(model.actions):
                if dead.size:
                    trans[a].append((src_ids[dead], src_ids[dead], np.ones(dead.size)))
                if live.size == 0:
                    continue
                br = step_rows(c, block[live], act, merge=False)
                widest = max(widest, br.src.size / live.size)
                dst, new_pos = interner.intern(br.rows)
                if new_pos.size:
                    next_parts.append(br.rows[new_pos])
                trans[a].append((src_ids[live][br.src], dst, br.prob))
            lo += block.shape[0]
            if progress is not None and frontier.shape[0] > block.shape[0]:
                progress(f"BFS level {level}: {lo}/{frontier.shape[0]} expanded, {interner.count} states")
            if max_states is not None and interner.count > max_states:
                raise ModelError(f"more than {max_states} reachable states (stopped at BFS level {level})")
            if adaptive:
                # keep one expansion near the branch budget, whatever the model's branching
                size = int(np.clip(BRANCH_BUDGET / widest, 16, 50_000))
        first_id += frontier.shape[0]
        frontier = np.concatenate(next_parts) if next_parts else np.zeros((0, D), np.int32)
        level += 1
        if progress is not None and (level % 10 == 0 or frontier.shape[0] > 5000):
            progress(f"BFS level {level}: {interner.count} states, frontier {frontier.shape[0]}")
    rows = interner.all_rows(D)
    initial = np.zeros(rows.shape[0])
    np.add.at(initial, ids0, p0)
    terminal = np.concatenate(term_parts) if term_parts else np.zeros(0, dtype=bool)
    tr = tuple(
        (
            np.concatenate([t[0] for t in parts]) if parts else np.zeros(0, np.int64),
            np.concatenate([t[1] for t in parts]) if parts else np.zeros(0, np.int64),
            np.concatenate([t[2] for t in parts]) if parts else np.zeros(0),
        )
        for parts in trans
    )
    return Reachable(rows=rows, initial=initial, terminal=terminal, transitions=tr)
