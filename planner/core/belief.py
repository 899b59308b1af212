"""Bayesian belief updates for a :class:`~planner.core.pomdp.POMDP`.

After action ``a`` and observation ``o`` the posterior is::

    b'(s2) ∝ O[a][s2, o] * sum_s b(s) T[a][s, s2]

:class:`BeliefUpdater` implements the :class:`planner.core.interfaces.Updater` protocol.
An update multiplies the belief by one precomputed sparse matrix per ``(a, o)``
pair (``diag(O[a][:, o]) @ T[a].T``, built on first use and cached); a batch of
beliefs is grouped by ``(a, o)`` pair and each group goes through its matrix in one
sparse-dense product. Neither ever mutates its input.

An observation whose probability is zero after the belief and action (the model
says it cannot happen) is handled by the ``on_zero`` rule:

* ``"raise"`` (default): raise :class:`~planner.core.errors.ZeroProbabilityObservation`
  naming the offending batch rows; never return NaN;
* ``"keep"``: keep the prior belief for those rows;
* ``"reset"``: restart those rows from the model's initial belief;
* ``"resync"``: mix the prediction ``b @ T[a]`` with a small uniform part before
  conditioning on the observation, so the belief moves to the states that agree with
  what was seen instead of staying where the model expected it. Since the
  observation had probability zero after ``b``, the prediction is zero wherever the
  observation is possible, and the result is the observation's likelihood column
  ``O[a][:, o]`` normalised, whatever the size of the uniform part. This is the live
  NPC's rule: the world did something the model's timing rules out (the player
  crossed the bridge a step early) and the NPC must follow what it sees, its own
  position above all. If no state at all gives the observation after the action,
  the row is the prediction.

The ``*_flagged`` methods return which rows hit that case (and, for ``"resync"``,
which of them were resynchronised rather than left at the prediction).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp

from planner.core.errors import ModelError, ZeroProbabilityObservation
from planner.core.pomdp import POMDP

__all__ = ["BatchBeliefUpdate", "BeliefUpdate", "BeliefUpdater", "OnZero"]

#: What to do with an observation of zero probability.
OnZero = Literal["raise", "keep", "reset", "resync"]
_ON_ZERO = ("raise", "keep", "reset", "resync")
_RESYNC_MIX = 1e-3  # the uniform mass of "resync" (it cancels out; kept for bit-identical beliefs)


@dataclass(frozen=True, slots=True)
class BeliefUpdate:
    """One posterior and whether the observation had zero probability.

    Attributes:
        belief: the new belief, shape ``(S,)``.
        zero_probability: ``True`` if the observation was impossible under the model
            and ``belief`` is the kept prior, the reset initial belief, or (``"resync"``)
            the resynchronised belief or the prediction.
        resynced: ``True`` if the ``"resync"`` rule moved the belief to states that
            give the observation (``False`` where no state gives it: the prediction).
    """

    belief: np.ndarray
    zero_probability: bool
    resynced: bool = False


@dataclass(frozen=True, slots=True)
class BatchBeliefUpdate:
    """A batch of posteriors and which rows saw a zero-probability observation.

    Attributes:
        beliefs: the new beliefs, shape ``(N, S)``.
        zero_rows: boolean mask of shape ``(N,)``; ``True`` where the observation was
            impossible and the row holds the kept prior, the initial belief or (``"resync"``)
            the resynchronised belief or the prediction.
        resynced_rows: boolean mask ``(N,)``; ``True`` where the ``"resync"`` rule moved the
            row to states that give the observation (``None`` unless the rule was ``"resync"``).
    """

    beliefs: np.ndarray
    zero_rows: np.ndarray
    resynced_rows: np.ndarray | None = None


class BeliefUpdater:
    """Exact Bayesian filter over one model's states.

    Args:
        pomdp: the model whose ``T``, ``O`` and ``initial`` define the filter.
        on_zero: default rule for zero-probability observations (see the module
            docstring); each call may override it.

    Raises:
        ModelError: if ``on_zero`` is not one of ``"raise"``, ``"keep"``, ``"reset"``,
            ``"resync"``.
    """

    def __init__(self, pomdp: POMDP, on_zero: OnZero = "raise") -> None:
        self.pomdp = pomdp
        self.on_zero: OnZero = _check_on_zero(on_zero)
        self._S = pomdp.n_states
        self._A = pomdp.n_actions
        self._Z = pomdp.n_observations
        # T[a].T as CSR: predicted belief = TT[a] @ b.
        self._TT = tuple(sp.csr_array(t.T) for t in pomdp.T)
        self._Ocsc = tuple(sp.csc_array(o) for o in pomdp.O)
        self._TT_rows = tuple(np.repeat(np.arange(self._S), np.diff(t.indptr)) for t in self._TT)
        self._M: dict[tuple[int, int], sp.csr_array] = {}

    # ------------------------------------------------------------------ properties
    @property
    def initial(self) -> np.ndarray:
        """A copy of the model's initial belief, shape ``(S,)``."""
        return self.pomdp.initial.copy()

    def precompute(self) -> int:
        """Build every ``(a, o)`` matrix now rather than on first use.

        For a live controller that must not pay the first-use cost mid-episode.

        Returns:
            The total number of stored non-zeros.
        """
        for a in range(self._A):
            possible = np.flatnonzero(np.diff(self._Ocsc[a].indptr) > 0)
            for o in possible:
                self._matrix(a, int(o))
        return sum(m.nnz for m in self._M.values())

    # ------------------------------------------------------------------ helpers
    def _matrix(self, a: int, o: int) -> sp.csr_array:
        """``diag(O[a][:, o]) @ T[a].T`` as CSR (cached): unnormalised posterior = M @ b."""
        key = (a, o)
        m = self._M.get(key)
        if m is None:
            tt = self._TT[a]
            ocol = self._Ocsc[a][:, [o]].toarray().reshape(-1)
            data = tt.data * ocol[self._TT_rows[a]]
            m = sp.csr_array((data, tt.indices.copy(), tt.indptr.copy()), shape=tt.shape)
            m.eliminate_zeros()
            self._M[key] = m
        return m

    def _check_belief(self, b: np.ndarray, ndim: int) -> np.ndarray:
        arr = np.asarray(b, dtype=np.float64)
        if arr.ndim != ndim or arr.shape[-1] != self._S:
            want = "(S,)" if ndim == 1 else "(N, S)"
            raise ModelError(f"belief must have shape {want} with S={self._S}, got {arr.shape}")
        return arr

    @staticmethod
    def _check_one(i: int, n: int, kind: str) -> None:
        if not 0 <= i < n:
            raise ModelError(f"{kind} index {i} out of range: the model has {n} {kind}s")

    def _check_index(self, idx: np.ndarray, n: int, kind: str) -> None:
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            bad = int(idx[(idx < 0) | (idx >= n)][0])
            raise ModelError(f"{kind} index {bad} out of range: the model has {n} {kind}s")

    # ------------------------------------------------------------------ predictions
    def predict(self, belief: np.ndarray, action: int) -> np.ndarray:
        """The state distribution after ``action``, before observing: ``b @ T[a]``.

        Args:
            belief: shape ``(S,)``.
            action: action index.

        Returns:
            Shape ``(S,)``.

        Raises:
            ModelError: if the belief has the wrong shape or the action is out of range.
        """
        b = self._check_belief(belief, 1)
        self._check_one(int(action), self._A, "action")
        return self._TT[action] @ b

    def observation_probabilities(self, belief: np.ndarray, action: int | np.ndarray) -> np.ndarray:
        """``P(o | b, a)`` for every observation.

        Args:
            belief: shape ``(S,)`` or a batch ``(N, S)``.
            action: an action index, or for a batch, one per row ``(N,)``.

        Returns:
            Shape ``(Z,)`` for one belief, ``(N, Z)`` for a batch.

        Raises:
            ModelError: if shapes do not match or an action is out of range.
        """
        arr = np.asarray(belief, dtype=np.float64)
        if arr.ndim == 1:
            b = self._check_belief(arr, 1)
            a = int(action)
            self._check_one(a, self._A, "action")
            return self.pomdp.O[a].T @ (self._TT[a] @ b)
        B = self._check_belief(arr, 2)
        acts = self._actions_for(B.shape[0], action)
        out = np.zeros((B.shape[0], self._Z))
        for a in np.unique(acts):
            rows = np.flatnonzero(acts == a)
            pred_t = self._TT[a] @ B[rows].T  # (S, n)
            out[rows] = (self.pomdp.O[a].T @ pred_t).T
        return out

    def _actions_for(self, n: int, actions: int | np.ndarray) -> np.ndarray:
        acts = np.asarray(actions, dtype=np.int64)
        if acts.ndim == 0:
            acts = np.full(n, int(acts), dtype=np.int64)
        if acts.shape != (n,):
            raise ModelError(f"expected {n} actions (one per belief), got shape {acts.shape}")
        self._check_index(acts, self._A, "action")
        return acts

    # ------------------------------------------------------------------ single updates
    def update(self, belief: np.ndarray, action: int, observation: int, on_zero: OnZero | None = None) -> np.ndarray:
        """The posterior after ``action`` and ``observation``; never mutates ``belief``.

        Args:
            belief: shape ``(S,)``.
            action: action index.
            observation: observation index.
            on_zero: override of the updater's zero-probability rule.

        Returns:
            The new belief, shape ``(S,)``, summing to 1.

        Raises:
            ZeroProbabilityObservation: if the observation has zero probability and the
                rule is ``"raise"`` (``belief_indices`` is ``[0]``).
            ModelError: if the belief has the wrong shape, an index is out of range or
                ``on_zero`` is unknown.
        """
        return self.update_flagged(belief, action, observation, on_zero).belief

    def update_flagged(
        self, belief: np.ndarray, action: int, observation: int, on_zero: OnZero | None = None
    ) -> BeliefUpdate:
        """Like :meth:`update`, also telling whether the observation was impossible.

        Args:
            belief: shape ``(S,)``.
            action: action index.
            observation: observation index.
            on_zero: override of the updater's zero-probability rule.

        Returns:
            A :class:`BeliefUpdate`.

        Raises:
            ZeroProbabilityObservation: if the observation has zero probability and the
                rule is ``"raise"``.
            ModelError: if the belief has the wrong shape, an index is out of range or
                ``on_zero`` is unknown.
        """
        rule = self.on_zero if on_zero is None else _check_on_zero(on_zero)
        b = self._check_belief(belief, 1)
        a, o = int(action), int(observation)
        self._check_one(a, self._A, "action")
        self._check_one(o, self._Z, "observation")
        new = self._matrix(a, o) @ b
        total = new.sum()
        if total > 0:
            return BeliefUpdate(new / total, False)
        if rule == "raise":
            raise ZeroProbabilityObservation(a, o, [0], self._detail(a, o))
        if rule == "resync":
            post, ok = self._resync(b, a, o)
            return BeliefUpdate(post, True, ok)
        return BeliefUpdate(b.copy() if rule == "keep" else self.initial, True)

    def _resync(self, b: np.ndarray, a: int, o: int) -> tuple[np.ndarray, bool]:
        """The ``"resync"`` rule for one belief: ``(posterior, True)``, or ``(prediction, False)``."""
        pred = self._TT[a] @ b
        col = self._Ocsc[a][:, [o]].toarray().reshape(-1)
        post = col * (pred + _RESYNC_MIX / pred.shape[0])
        z = post.sum()
        if z > 0:
            return post / z, True
        return pred, False

    # ------------------------------------------------------------------ batched updates
    def update_batch(
        self,
        beliefs: np.ndarray,
        actions: int | np.ndarray,
        observations: np.ndarray,
        on_zero: OnZero | None = None,
    ) -> np.ndarray:
        """Posteriors for a batch; row ``i`` equals ``update(beliefs[i], actions[i], observations[i])``.

        Args:
            beliefs: shape ``(N, S)``.
            actions: one action index for all rows, or ``(N,)``.
            observations: ``(N,)`` observation indices.
            on_zero: override of the updater's zero-probability rule.

        Returns:
            New beliefs ``(N, S)``; the input is not modified.

        Raises:
            ZeroProbabilityObservation: if some row's observation has zero probability and
                the rule is ``"raise"``; ``belief_indices`` lists every such row and the
                ``action``/``observation`` fields are those of the first one.
            ModelError: if shapes do not match, an index is out of range or ``on_zero``
                is unknown.
        """
        return self.update_batch_flagged(beliefs, actions, observations, on_zero).beliefs

    def update_batch_flagged(
        self,
        beliefs: np.ndarray,
        actions: int | np.ndarray,
        observations: np.ndarray,
        on_zero: OnZero | None = None,
    ) -> BatchBeliefUpdate:
        """Like :meth:`update_batch`, also returning the mask of zero-probability rows.

        Args:
            beliefs: shape ``(N, S)``.
            actions: one action index for all rows, or ``(N,)``.
            observations: ``(N,)`` observation indices.
            on_zero: override of the updater's zero-probability rule.

        Returns:
            A :class:`BatchBeliefUpdate`.

        Raises:
            ZeroProbabilityObservation: if some row's observation has zero probability and
                the rule is ``"raise"``.
            ModelError: if shapes do not match, an index is out of range or ``on_zero``
                is unknown.
        """
        rule = self.on_zero if on_zero is None else _check_on_zero(on_zero)
        B = self._check_belief(beliefs, 2)
        n = B.shape[0]
        acts = self._actions_for(n, actions)
        obs = np.asarray(observations, dtype=np.int64).reshape(-1)
        if obs.shape != (n,):
            raise ModelError(f"expected {n} observations (one per belief), got shape {obs.shape}")
        self._check_index(obs, self._Z, "observation")
        out = np.empty_like(B)
        # Group rows by (action, observation) and apply each pair's cached matrix.
        pair = acts * self._Z + obs
        order = np.argsort(pair, kind="stable")
        keys, starts = np.unique(pair[order], return_index=True)
        ends = np.append(starts[1:], n)
        for key, lo, hi in zip(keys.tolist(), starts.tolist(), ends.tolist(), strict=True):
            rows = order[lo:hi]
            m = self._matrix(key // self._Z, key % self._Z)
            if hi - lo == 1:
                out[rows[0]] = m @ B[rows[0]]
            else:
                out[rows] = (m @ B[rows].T).T
        totals = out.sum(axis=1)
        zero = ~(totals > 0)
        if zero.any():
            bad = np.flatnonzero(zero)
            if rule == "raise":
                a0, o0 = int(acts[bad[0]]), int(obs[bad[0]])
                raise ZeroProbabilityObservation(a0, o0, bad.tolist(), self._detail(a0, o0))
            totals[bad] = 1.0
            if rule == "resync":
                resynced = np.zeros(n, dtype=bool)
                for i in bad.tolist():
                    out[i], resynced[i] = self._resync(B[i], int(acts[i]), int(obs[i]))
                out[~zero] /= totals[~zero, None]
                return BatchBeliefUpdate(out, zero, resynced)
            out[bad] = B[bad] if rule == "keep" else self.pomdp.initial
        out /= totals[:, None]
        return BatchBeliefUpdate(out, zero, np.zeros(n, dtype=bool) if rule == "resync" else None)

    def _detail(self, a: int, o: int) -> str:
        m = self.pomdp
        return f"observation {m.observations[o]!r} cannot follow action {m.actions[a]!r} from this belief"


def _check_on_zero(rule: str) -> OnZero:
    if rule not in _ON_ZERO:
        raise ModelError(f"on_zero must be one of {', '.join(_ON_ZERO)}; got {rule!r}")
    return rule  # type: ignore[return-value]
