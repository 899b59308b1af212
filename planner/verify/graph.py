"""The joint (world state, NPC belief) graph that social verification solves on.

The NPC runs a fixed belief-based policy: at every step it picks an action from
its belief over its own compiled model, the world moves one step of ``dt``
(:func:`planner.pogsmdp.reach.step_rows`), the NPC observes a symbol drawn from the
model's observation cases in the reached state, and filters its belief. The NPC is
then part of the environment, and the environment's state is the pair ``(world
row, NPC belief)``. :func:`explore` enumerates the pairs reachable from the start,
level by level, with beliefs rounded to ``decimals`` and merged when equal (the
approximation: beliefs that agree to that many decimals are one node; the NPC's
action at a node is its policy's action at the node's first belief). With the
``"policy"`` key, beliefs are merged by what the policy does with them: the alpha
vector it picks (hence its action) plus their per-variable marginals rounded to
``decimals`` (coarse, default 1 decimal); :meth:`NPCFilter.audit` measures
what the merging cost (see :class:`MergeAudit`).

One graph can carry several *variants* of the world step, each a prepared model
with its own event chains: the person's choices (see :mod:`planner.verify.check`) are
variants whose chains for the person's events either fire at once or never.

Everything is vectorised over a level's nodes; the Python loops run over actions,
variants and levels, not over states.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from planner.core.errors import PlannerError
from planner.pogsmdp.compile import Compiled, StateSpace, observation_model
from planner.pogsmdp.expr import evaluate
from planner.pogsmdp.model import Action, POGSMDPModel
from planner.pogsmdp.reach import EPS, PreparedModel, step_rows

__all__ = [
    "AUTO_EXACT_STATES",
    "BELIEF_KEYS",
    "DEFAULT_DECIMALS",
    "JointGraph",
    "MergeAudit",
    "NPCFilter",
    "VerificationError",
    "explore",
    "resolve_belief_key",
]

#: How beliefs are keyed for merging (see :class:`NPCFilter`); ``auto`` picks one (:func:`resolve_belief_key`).
BELIEF_KEYS: tuple[str, ...] = ("joint", "marginals", "policy")
#: ``auto`` merges exactly (``joint``) up to this many NPC model states, else by ``policy``.
AUTO_EXACT_STATES = 1000
#: Default rounding per belief key.
DEFAULT_DECIMALS: dict[str, int] = {"joint": 6, "marginals": 6, "policy": 1}
#: Merges kept (the first ones) for the audit of their next-step behaviour.
AUDIT_SAMPLE = 2000

#: Beliefs updated at once (bounds the dense ``(chunk, S)`` temporaries).
_CHUNK = 1024


class VerificationError(PlannerError):
    """Social verification cannot be done as asked (too many joint states, no person, bad policy)."""


@dataclass(frozen=True, slots=True)
class MergeAudit:
    """What merging NPC beliefs into nodes cost (:meth:`NPCFilter.audit`).

    A *merge* is a belief update whose result joined an existing node with a belief
    that differs from the node's stored (first) belief.

    Attributes:
        key: the belief key (``joint``, ``marginals`` or ``policy``).
        decimals: the rounding used in the key.
        updates: belief updates interned (each a distinct (node, action, observation)).
        merges: updates that joined a node whose stored belief differs (L1 > 1e-9).
        max_l1: the largest L1 distance between a merged belief and its node's belief.
        mean_l1: the mean of that distance over the merges (0 with none).
        same_action: fraction of merges where the NPC's action at the merged belief is
            the node's action (1 by construction for ``policy``).
        audited: merges whose next step was checked (the first :data:`AUDIT_SAMPLE`).
        next_action_agreement: over the audited merges, the probability (over the NPC's
            next observation, as its model predicts it from the merged belief) that
            the action after one more update equals the action after the same update
            of the node's belief; 1 when nothing was audited.
    """

    key: str
    decimals: int
    updates: int
    merges: int
    max_l1: float
    mean_l1: float
    same_action: float
    audited: int
    next_action_agreement: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return asdict(self)


def _marginal_matrix(states: StateSpace, clocks: bool = True) -> sp.csr_array:
    """``(S, M)`` indicator: state -> each variable's value and (``clocks``) each clock's phase (``off`` too)."""
    cols = [np.asarray(states.state_values, dtype=np.int64)]
    if clocks and states.state_clocks.size:
        cols.append(np.asarray(states.state_clocks, dtype=np.int64) + 1)
    X = np.concatenate(cols, axis=1)
    S = X.shape[0]
    offsets = np.concatenate([[0], np.cumsum(X.max(axis=0) + 1)[:-1]])
    j = (X + offsets[None, :]).reshape(-1)
    i = np.repeat(np.arange(S), X.shape[1])
    M = int((X.max(axis=0) + 1).sum())
    return sp.csr_array(sp.coo_array((np.ones(i.size), (i, j)), shape=(S, M)))


def resolve_belief_key(key: str, n_states: int) -> str:
    """The belief key to use: ``key`` itself, or for ``"auto"`` ``joint`` (exact up to rounding)
    when the NPC's model has at most :data:`AUTO_EXACT_STATES` states, else ``policy``.

    Raises:
        VerificationError: if ``key`` is neither ``"auto"`` nor one of :data:`BELIEF_KEYS`.
    """
    if key == "auto":
        return "joint" if n_states <= AUTO_EXACT_STATES else "policy"
    if key not in BELIEF_KEYS:
        raise VerificationError(f"unknown belief key {key!r} (auto or one of {', '.join(BELIEF_KEYS)})")
    return key


class NPCFilter:
    """The NPC's fixed policy and belief filter, with beliefs interned as nodes.

    Args:
        compiled: the NPC's compiled model (its belief lives over ``compiled.pomdp``'s states).
        policy: anything with ``actions(beliefs) -> action indices`` over the POMDP's actions
            (and, for the ``"policy"`` key, ideally ``best(beliefs) -> alpha vector indices``).
        model: the POGSMDP whose observation cases generate what the NPC sees.
        decimals: what the key rounds is rounded to this many decimals (``None``:
            :data:`DEFAULT_DECIMALS` of the key).
        key: what beliefs are merged by: ``"joint"`` the belief itself, rounded;
            ``"marginals"`` its marginal over each variable and each event clock's phase
            (coarser: beliefs with the same marginals are one node even if their
            correlations differ); ``"policy"`` what the policy does with it — the alpha
            vector it picks (its ``best``; its action if it has none) — plus its marginal
            over each variable (not the clocks: the alpha vector carries the timing the
            policy acts on), rounded coarsely. Merging by ``"policy"`` is exact for the NPC's
            action at the merged belief; later actions follow the node's stored belief,
            which is the approximation :meth:`audit` measures.

    Raises:
        VerificationError: if the key is unknown, the policy's vectors do not fit the
            POMDP's states, the NPC's model observes the whole state, or the model lacks
            one of the NPC's actions.
    """

    def __init__(
        self, compiled: Compiled, policy: Any, model: POGSMDPModel, decimals: int | None = None, key: str = "joint"
    ) -> None:
        pomdp = compiled.pomdp
        self.pomdp = pomdp
        if key not in BELIEF_KEYS:
            raise VerificationError(f"unknown belief key {key!r} (one of {', '.join(BELIEF_KEYS)})")
        self.key = key
        self.summary = (
            _marginal_matrix(compiled.states, clocks=key == "marginals") if key in ("marginals", "policy") else None
        )
        self.policy = policy
        self.model = model
        self.decimals = int(DEFAULT_DECIMALS[key] if decimals is None else decimals)
        self.intent = compiled.states.intent
        if self.intent == "full":
            raise VerificationError(
                "the NPC's model observes the whole state (intent 'full'); verify needs its observations"
            )
        n = getattr(policy, "n_states", pomdp.n_states)
        if n != pomdp.n_states:
            raise VerificationError(f"the policy has vectors over {n} states, the NPC's model {pomdp.n_states}")
        by_name = {a.name: a for a in model.actions}
        missing = [a for a in pomdp.actions if a not in by_name]
        if missing:
            raise VerificationError(f"the model has no action {missing[0]!r} of the NPC's policy")
        self.action_objs: list[Action] = [by_name[a] for a in pomdp.actions]
        self.T = [sp.csr_array(t) for t in pomdp.T]
        self.O = [sp.csr_array(o).toarray() for o in pomdp.O]
        self.obs_index = {o: i for i, o in enumerate(pomdp.observations)}
        self._support: list[np.ndarray] = []
        self._values: list[np.ndarray] = []
        self.belief_bytes = 0
        self.acts: list[int] = []
        self._ids: dict[bytes, int] = {}
        self._next: dict[tuple[int, int, int], int] = {}
        self.zero_updates = 0
        # merge accounting (see audit())
        self._updates = 0
        self._merges = 0
        self._l1_sum = 0.0
        self._l1_max = 0.0
        self._same = 0
        self._sample: list[tuple[np.ndarray, np.ndarray, int]] = []

    # ------------------------------------------------------------------ beliefs
    def _tags(self, B: np.ndarray) -> np.ndarray | None:
        """The policy's alpha vector index (or action) per belief, for the ``policy`` key."""
        if self.key != "policy":
            return None
        best = getattr(self.policy, "best", None)
        picks = best(B) if callable(best) else self.policy.actions(B)
        return np.asarray(picks, dtype=np.int64).reshape(-1)

    def intern(self, B: np.ndarray) -> np.ndarray:
        """Node ids of ``(n, S)`` beliefs (new ones get their policy action).

        A belief is stored sparse (its support and values) and keyed by a digest of
        the key's rounded support and values (with the policy's pick for ``policy``).
        A belief that joins a node with a different stored belief is counted as a merge.
        """
        R = np.round(B if self.summary is None else np.asarray(self.summary.T @ B.T).T, self.decimals) + 0.0
        tags = self._tags(B)
        out = np.empty(R.shape[0], dtype=np.int64)
        fresh: list[int] = []
        hits: list[int] = []
        for i in range(R.shape[0]):
            nz = np.flatnonzero(R[i])
            head = b"" if tags is None else int(tags[i]).to_bytes(8, "little", signed=True)
            k = hashlib.blake2b(head + nz.tobytes() + R[i, nz].tobytes(), digest_size=16).digest()
            j = self._ids.get(k)
            if j is None:
                j = len(self._support)
                self._ids[k] = j
                sup = np.flatnonzero(B[i] > 0)
                self._support.append(sup.astype(np.int32))
                self._values.append(B[i, sup])
                self.belief_bytes += sup.size * 12 + 200
                fresh.append(i)
            else:
                hits.append(i)
            out[i] = j
        self._updates += R.shape[0]
        if fresh:
            acts = np.asarray(self.policy.actions(B[fresh]), dtype=np.int64).reshape(-1)
            self.acts.extend(int(a) for a in acts)
        if hits:
            self._account(B, np.asarray(hits, dtype=np.int64), out)
        return out

    def _dense(self, nodes: np.ndarray) -> np.ndarray:
        """Stored beliefs of ``nodes`` as a dense ``(n, S)`` array."""
        sup = [self._support[int(j)] for j in nodes]
        D = np.zeros((len(sup), self.pomdp.n_states))
        if sup:
            r = np.repeat(np.arange(len(sup)), [x.size for x in sup])
            D[r, np.concatenate(sup)] = np.concatenate([self._values[int(j)] for j in nodes])
        return D

    def _account(self, B: np.ndarray, hits: np.ndarray, out: np.ndarray) -> None:
        """Count the merges among ``hits`` (rows of ``B`` that joined an existing node)."""
        nodes = out[hits]
        l1 = np.abs(B[hits] - self._dense(nodes)).sum(axis=1)
        merged = l1 > 1e-9
        if not merged.any():
            return
        hm, nm = hits[merged], nodes[merged]
        self._merges += int(merged.sum())
        self._l1_sum += float(l1[merged].sum())
        self._l1_max = max(self._l1_max, float(l1[merged].max()))
        acts = np.asarray(self.policy.actions(B[hm]), dtype=np.int64).reshape(-1)
        self._same += int((acts == np.asarray(self.acts, dtype=np.int64)[nm]).sum())
        room = AUDIT_SAMPLE - len(self._sample)
        for i, j in zip(hm[:room].tolist(), nm[:room].tolist(), strict=True):
            sup = np.flatnonzero(B[i] > 0)
            self._sample.append((sup.astype(np.int32), B[i, sup].copy(), int(j)))

    def _next_actions(self, B: np.ndarray, a: int) -> tuple[np.ndarray, np.ndarray]:
        """Per belief of ``(n, S)`` and each observation: its probability and the action after it."""
        pred = (self.T[a].T @ B.T).T  # (n, S)
        n, S = pred.shape
        K = self.O[a].shape[1]
        new = pred[:, None, :] * self.O[a].T[None, :, :]  # (n, K, S)
        z = new.sum(axis=2)
        bad = z <= EPS
        new = np.where(bad[:, :, None], pred[:, None, :], new)
        new /= new.sum(axis=2, keepdims=True)
        acts = np.asarray(self.policy.actions(new.reshape(n * K, S)), dtype=np.int64).reshape(n, K)
        return z, acts

    def audit(self) -> MergeAudit:
        """What merging beliefs cost so far (see :class:`MergeAudit`).

        The next-step check takes each sampled merge, applies the node's action to the
        merged belief and to the node's stored belief, updates both on every observation
        and compares the policy's actions, weighted by the observation's probability
        under the merged belief.
        """
        m = self._merges
        agree, weight = 0.0, 0.0
        for lo in range(0, len(self._sample), 64):
            part = self._sample[lo : lo + 64]
            nodes = np.asarray([j for _, _, j in part], dtype=np.int64)
            Bm = np.zeros((len(part), self.pomdp.n_states))
            for r, (sup, vals, _) in enumerate(part):
                Bm[r, sup] = vals
            Bn = self._dense(nodes)
            acts = np.asarray(self.acts, dtype=np.int64)[nodes]
            for a in np.unique(acts).tolist():
                sel = acts == a
                z, am = self._next_actions(Bm[sel], a)
                _, an = self._next_actions(Bn[sel], a)
                agree += float((z * (am == an)).sum())
                weight += float(z.sum())
        return MergeAudit(
            key=self.key,
            decimals=self.decimals,
            updates=self._updates,
            merges=m,
            max_l1=self._l1_max,
            mean_l1=self._l1_sum / m if m else 0.0,
            same_action=self._same / m if m else 1.0,
            audited=len(self._sample),
            next_action_agreement=agree / weight if weight > 0 else 1.0,
        )

    @property
    def n_beliefs(self) -> int:
        """Distinct belief nodes met so far."""
        return len(self._support)

    def belief(self, j: int) -> np.ndarray:
        """Belief node ``j`` as a dense ``(S,)`` vector."""
        b = np.zeros(self.pomdp.n_states)
        b[self._support[j]] = self._values[j]
        return b

    def initial(self) -> int:
        """The node of the NPC's initial belief."""
        return int(self.intern(np.asarray(self.pomdp.initial, dtype=np.float64)[None, :])[0])

    def action_of(self, bids: np.ndarray) -> np.ndarray:
        """The NPC's action at each belief node."""
        return np.asarray(self.acts, dtype=np.int64)[bids]

    def successors(self, bids: np.ndarray, a: int, obs: np.ndarray) -> np.ndarray:
        """Belief nodes after action ``a`` and NPC observation indices ``obs`` (``-1``: unknown).

        An observation the NPC's model deems impossible (or does not know) leaves the
        predicted belief ``b T_a`` (the observation is ignored); such updates are counted.
        """
        out = np.empty(bids.size, dtype=np.int64)
        todo: list[int] = []
        for i, (b, o) in enumerate(zip(bids.tolist(), obs.tolist(), strict=True)):
            j = self._next.get((b, a, o))
            if j is None:
                todo.append(i)
            else:
                out[i] = j
        if not todo:
            return out
        pairs = np.unique(np.stack([bids[todo], obs[todo]], axis=1), axis=0)
        for lo in range(0, pairs.shape[0], _CHUNK):
            chunk = pairs[lo : lo + _CHUNK]
            B = np.stack([self.belief(int(b)) for b in chunk[:, 0]])
            pred = (self.T[a].T @ B.T).T
            lik = np.where(chunk[:, 1:2] >= 0, self.O[a][:, np.maximum(chunk[:, 1], 0)].T, 0.0)
            new = pred * lik
            z = new.sum(axis=1)
            bad = z <= EPS
            self.zero_updates += int(bad.sum())
            new[bad] = pred[bad]
            new /= new.sum(axis=1, keepdims=True)
            ids = self.intern(new)
            for (b, o), j in zip(chunk.tolist(), ids.tolist(), strict=True):
                self._next[(b, a, o)] = j
        for i in todo:
            out[i] = self._next[(int(bids[i]), a, int(obs[i]))]
        return out

    # ------------------------------------------------------------------ observations
    def observe(self, rows: np.ndarray, a: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the NPC may see in each reached row after its action ``a``.

        Returns:
            ``(row index, NPC observation index or -1, probability)`` triples.
        """
        V = len(self.model.variables)
        labels, O = observation_model(self.model, rows[:, :V], self.intent)
        mi = [x.name for x in self.model.actions].index(self.pomdp.actions[a])
        coo = sp.coo_array(O[mi])
        lab = np.array([self.obs_index.get(x, -1) for x in labels], dtype=np.int64)
        return coo.row.astype(np.int64), lab[coo.col] if lab.size else coo.col, coo.data


@dataclass(frozen=True, eq=False)
class JointGraph:
    """The reachable joint states and, per variant, their transition matrix.

    Attributes:
        rows: ``(N, D)`` world rows.
        bids: ``(N,)`` NPC belief node (``-1`` in terminal states, where the NPC is done).
        terminal: ``(N,)`` bool.
        P: per variant, an ``(N, N)`` CSR matrix (terminal rows are empty).
        initial: ``(N,)`` start distribution.
    """

    rows: np.ndarray
    bids: np.ndarray
    terminal: np.ndarray
    P: tuple[sp.csr_array, ...]
    initial: np.ndarray

    @property
    def n(self) -> int:
        return int(self.rows.shape[0])


class _Nodes:
    def __init__(self, D: int) -> None:
        self.ids: dict[tuple[bytes, int], int] = {}
        self.rows: list[np.ndarray] = []
        self.bids: list[int] = []
        self.D = D

    def intern(self, rows: np.ndarray, bids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.empty(rows.shape[0], dtype=np.int64)
        new = []
        r32 = np.ascontiguousarray(rows, dtype=np.int32)
        for i in range(r32.shape[0]):
            k = (r32[i].tobytes(), int(bids[i]))
            j = self.ids.get(k)
            if j is None:
                j = len(self.rows)
                self.ids[k] = j
                self.rows.append(r32[i].copy())
                self.bids.append(int(bids[i]))
                new.append(j)
            out[i] = j
        return out, np.asarray(new, dtype=np.int64)


def explore(
    model: POGSMDPModel,
    variants: Sequence[PreparedModel],
    npc: NPCFilter,
    start: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    masks: Sequence[int] | None = None,
    running: Callable[[np.ndarray], np.ndarray] | None = None,
    max_states: int = 1_000_000,
    max_belief_bytes: float = 5e8,
    progress: Callable[[str], None] | None = None,
) -> JointGraph:
    """Enumerate the joint states reachable from ``start`` under every variant.

    Variants may be labelled by bit masks (the person's choice: which of their
    events fire now). A choice that includes an event whose clock is not running
    at a state does the same as the choice without it; such nodes are stepped only
    under the reduced choice, and its transitions are shared.

    Args:
        model: the model (its terminal condition and variables).
        variants: prepared models (:func:`planner.pogsmdp.reach.prepare`) of one row layout.
        npc: the NPC's filter.
        masks: per variant, the bit mask of person events it fires (``None``: no sharing).
        running: rows -> bit mask of the person events whose clocks run there.
        start: ``(rows, probs)`` world start distributions, each paired with the
            NPC's initial belief; extra entries with zero probability seed more nodes.
        max_states: fail beyond this many joint states.
        max_belief_bytes: fail when the NPC's distinct beliefs take more memory than this.
        progress: called with a line now and then.

    Returns:
        The graph.

    Raises:
        VerificationError: if more than ``max_states`` joint states are reachable, or
            the distinct NPC beliefs outgrow ``max_belief_bytes``.
    """
    V = len(model.variables)
    D = int(start[0][0].shape[1])
    nodes = _Nodes(D)
    b0 = npc.initial()
    init_ids: list[np.ndarray] = []
    init_p: list[np.ndarray] = []
    for rows, probs in start:
        term = evaluate(model.terminal, rows[:, :V])
        bids = np.where(term, -1, b0)
        ids, _ = nodes.intern(rows, bids)
        init_ids.append(ids)
        init_p.append(np.asarray(probs, dtype=np.float64))
    frontier = np.unique(np.concatenate(init_ids))
    edges: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in variants]
    level = 0
    while frontier.size:
        rows = np.stack([nodes.rows[i] for i in frontier])
        bids = np.asarray([nodes.bids[i] for i in frontier], dtype=np.int64)
        live = bids >= 0
        acts = np.full(frontier.size, -1, dtype=np.int64)
        acts[live] = npc.action_of(bids[live])
        reached: list[np.ndarray] = []
        run = running(rows) if running is not None else None
        for k, c in enumerate(variants):
            todo = np.ones(frontier.size, dtype=bool)
            if masks is not None and run is not None:
                todo = (masks[k] & ~run) == 0
            for a in np.unique(acts[live & todo]):
                idx = np.flatnonzero((acts == a) & todo)
                br = step_rows(c, rows[idx], npc.action_objs[int(a)])
                src = idx[br.src]
                r_idx, o, po = npc.observe(br.rows, int(a))
                nrows = br.rows[r_idx]
                p = br.prob[r_idx] * po
                bsrc = bids[src[r_idx]]
                term = evaluate(model.terminal, nrows[:, :V])
                nb = np.full(nrows.shape[0], -1, dtype=np.int64)
                if (~term).any():
                    nb[~term] = npc.successors(bsrc[~term], int(a), o[~term])
                dst, new = nodes.intern(nrows, nb)
                keep = p > EPS
                edges[k].append((frontier[src[r_idx]][keep], dst[keep], p[keep]))
                reached.append(new)
            if npc.belief_bytes > max_belief_bytes:
                raise VerificationError(
                    f"the NPC's distinct beliefs ({npc.n_beliefs} over {npc.pomdp.n_states} states) outgrow "
                    f"{max_belief_bytes / 1e9:g} GB; merge beliefs more coarsely "
                    "(belief_key policy, fewer belief_decimals)"
                )
            if len(nodes.rows) > max_states:
                break
        if len(nodes.rows) > max_states:
            raise VerificationError(
                f"more than {max_states} joint (state, NPC belief) pairs are reachable; "
                "merge beliefs more coarsely (belief_key policy, fewer belief_decimals) or raise max_states"
            )
        frontier = np.unique(np.concatenate(reached)) if reached else np.zeros(0, np.int64)
        level += 1
        if progress is not None:
            progress(f"verify: level {level}, {len(nodes.rows)} joint states, {npc.n_beliefs} NPC beliefs")
    N = len(nodes.rows)
    all_rows = np.stack(nodes.rows) if N else np.zeros((0, D), np.int32)
    all_bids = np.asarray(nodes.bids, dtype=np.int64)
    terminal_arr = all_bids < 0
    raw = []
    for k in range(len(variants)):
        if edges[k]:
            s = np.concatenate([e[0] for e in edges[k]])
            d = np.concatenate([e[1] for e in edges[k]])
            p = np.concatenate([e[2] for e in edges[k]])
        else:
            s = d = np.zeros(0, np.int64)
            p = np.zeros(0)
        raw.append(sp.csr_array(sp.coo_array((p, (s, d)), shape=(N, N))))
    P = raw
    if masks is not None and running is not None and N:
        run_all = running(all_rows)
        where = {int(m): j for j, m in enumerate(masks)}
        P = []
        for k in range(len(variants)):
            eff = np.array([where[int(x)] for x in (masks[k] & run_all)], dtype=np.int64)
            if np.all(eff == k):
                P.append(raw[k])
                continue
            acc = None
            for j in np.unique(eff):
                sel = sp.diags_array((eff == j).astype(np.float64))
                part = sp.csr_array(sel @ raw[int(j)])
                acc = part if acc is None else acc + part
            P.append(sp.csr_array(acc))
    init = np.zeros(N)
    for ids, p in zip(init_ids, init_p, strict=True):
        np.add.at(init, ids, p)
    return JointGraph(rows=all_rows, bids=all_bids, terminal=terminal_arr, P=tuple(P), initial=init)
