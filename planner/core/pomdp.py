"""The POMDP type every solver, policy, updater and simulator works on.

Conventions (all indices are 0-based positions in the name tuples):

* ``T[a]`` is a ``scipy.sparse.csr_array`` of shape ``(S, S)``:
  ``T[a][s, s2] = P(s2 | s, a)``; every row sums to 1.
* ``O[a]`` is a ``scipy.sparse.csr_array`` of shape ``(S, O)``:
  ``O[a][s2, o] = P(o | s2, a)`` — the observation depends on the state *reached*
  and the action taken, as in Cassandra's format; every row sums to 1.
* ``R`` is a dense ``numpy`` array of shape ``(A, S)``: the expected immediate reward
  of taking action ``a`` in state ``s`` (already averaged over ``s2`` and ``o``).
  Solvers use only this.
* ``R_detail`` (optional) keeps rewards that depend on the next state or the
  observation, as a file gave them: per action a ``csr_array`` of shape
  ``(S, S * O)`` whose entry ``[s, s2 * O + o]`` is ``r(s, a, s2, o)``. ``R`` is always
  the expectation of ``R_detail`` under ``T`` and ``O``. It exists so that
  ``read(write(m)) == m`` holds for such files.
* ``initial`` is the initial belief, a dense vector of shape ``(S,)`` summing to 1.
* ``discount`` is in ``(0, 1]``.

The object is immutable by convention (frozen dataclass; do not write into its arrays).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from planner.core.errors import ModelError

__all__ = ["POMDP", "ROW_SUM_TOLERANCE"]

#: A probability row may miss 1 by this much (pomdp-solve accepts the same).
ROW_SUM_TOLERANCE = 1e-5


def _as_csr(m: object, shape: tuple[int, int], what: str) -> sp.csr_array:
    arr = sp.csr_array(m, dtype=np.float64)
    if arr.shape != shape:
        raise ModelError(f"{what}: expected shape {shape}, got {arr.shape}")
    arr.sum_duplicates()
    arr.eliminate_zeros()
    return arr


@dataclass(frozen=True, eq=False)
class POMDP:
    """A finite POMDP with named states, actions and observations.

    Build one with :meth:`POMDP.create`, which converts and validates its inputs.
    """

    states: tuple[str, ...]
    actions: tuple[str, ...]
    observations: tuple[str, ...]
    T: tuple[sp.csr_array, ...]
    O: tuple[sp.csr_array, ...]
    R: np.ndarray
    discount: float
    initial: np.ndarray
    R_detail: tuple[sp.csr_array, ...] | None = None
    #: Free-form provenance: the file it came from, the compiler's state-variable map, etc.
    meta: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(
        cls,
        states: Sequence[str],
        actions: Sequence[str],
        observations: Sequence[str],
        T: Sequence[object],
        O: Sequence[object],
        R: object,
        discount: float,
        initial: object | None = None,
        R_detail: Sequence[object] | None = None,
        meta: dict[str, Any] | None = None,
        validate: bool = True,
    ) -> POMDP:
        """Convert inputs to the canonical types and (by default) validate.

        Args:
            states, actions, observations: the names, in index order.
            T: per action, an ``(S, S)`` matrix (dense or sparse).
            O: per action, an ``(S, O)`` matrix.
            R: ``(A, S)`` expected immediate rewards.
            discount: in ``(0, 1]``.
            initial: ``(S,)`` initial belief; ``None`` means uniform.
            R_detail: optional per-action ``(S, S*O)`` rewards (see module docstring).
            meta: provenance to carry along.
            validate: run :meth:`validate` (default ``True``).

        Returns:
            The model.

        Raises:
            ModelError: if shapes do not match, names repeat, or (with ``validate``)
                a probability row does not sum to 1.
        """
        S, A, Z = len(states), len(actions), len(observations)
        if len(T) != A or len(O) != A:
            raise ModelError(f"expected {A} transition and observation matrices, got {len(T)} and {len(O)}")
        Tt = tuple(_as_csr(t, (S, S), f"T[{actions[i]}]") for i, t in enumerate(T))
        Ot = tuple(_as_csr(o, (S, Z), f"O[{actions[i]}]") for i, o in enumerate(O))
        Rr = np.asarray(R, dtype=np.float64)
        if Rr.shape != (A, S):
            raise ModelError(f"R: expected shape {(A, S)}, got {Rr.shape}")
        b0 = np.full(S, 1.0 / S) if initial is None else np.asarray(initial, dtype=np.float64).reshape(-1)
        Rd = None
        if R_detail is not None:
            Rd = tuple(_as_csr(r, (S, S * Z), f"R_detail[{actions[i]}]") for i, r in enumerate(R_detail))
        m = cls(
            states=tuple(states),
            actions=tuple(actions),
            observations=tuple(observations),
            T=Tt,
            O=Ot,
            R=Rr,
            discount=float(discount),
            initial=b0,
            R_detail=Rd,
            meta=dict(meta or {}),
        )
        if validate:
            m.validate()
        return m

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def n_observations(self) -> int:
        return len(self.observations)

    def state_index(self, name: str) -> int:
        """Index of a state name. Raises ``ModelError`` naming the unknown state."""
        return _index(self.states, name, "state")

    def action_index(self, name: str) -> int:
        """Index of an action name. Raises ``ModelError`` naming the unknown action."""
        return _index(self.actions, name, "action")

    def observation_index(self, name: str) -> int:
        """Index of an observation name. Raises ``ModelError`` naming the unknown observation."""
        return _index(self.observations, name, "observation")

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Check that the model is a proper POMDP.

        Raises:
            ModelError: naming the first offending item — a repeated name, a negative
                or non-finite probability, a transition or observation row that does
                not sum to 1 within :data:`ROW_SUM_TOLERANCE` (naming action, state
                and sum), a bad initial belief, or a discount outside ``(0, 1]``.
        """
        for kind, names in (("state", self.states), ("action", self.actions), ("observation", self.observations)):
            if not names:
                raise ModelError(f"a POMDP needs at least one {kind}")
            seen: set[str] = set()
            for n in names:
                if n in seen:
                    raise ModelError(f"{kind} name {n!r} appears twice")
                seen.add(n)
        if not (0.0 < self.discount <= 1.0):
            raise ModelError(f"discount must be in (0, 1], got {self.discount}")
        for label, mats in (("T", self.T), ("O", self.O)):
            for a, m in enumerate(mats):
                if m.nnz and (not np.all(np.isfinite(m.data)) or m.data.min() < 0):
                    bad = np.flatnonzero(~np.isfinite(m.data) | (m.data < 0))[0]
                    row = int(np.searchsorted(m.indptr, bad, side="right") - 1)
                    raise ModelError(
                        f"{label}[{self.actions[a]}] row {self.states[row]!r}: "
                        f"probability {m.data[bad]} is negative or not finite"
                    )
                sums = np.asarray(m.sum(axis=1)).reshape(-1)
                off = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
                if off.size:
                    s = int(off[0])
                    what = "transition" if label == "T" else "observation"
                    raise ModelError(
                        f"{what} row for action {self.actions[a]!r}, state {self.states[s]!r} "
                        f"sums to {sums[s]:.6g}, not 1" + (f" ({off.size} rows in all)" if off.size > 1 else "")
                    )
        if not np.all(np.isfinite(self.R)):
            raise ModelError("R contains a non-finite reward")
        b = self.initial
        if b.shape != (self.n_states,) or not np.all(np.isfinite(b)) or b.min() < 0:
            raise ModelError("initial belief must be a non-negative vector with one entry per state")
        if abs(b.sum() - 1.0) > ROW_SUM_TOLERANCE:
            raise ModelError(f"initial belief sums to {b.sum():.6g}, not 1")

    # ------------------------------------------------------------------ comparison
    def equals(self, other: object, atol: float = 1e-9) -> bool:
        """Whether two models have the same names, dynamics, rewards, discount and start.

        ``R_detail`` is compared only when both models carry it.
        """
        if not isinstance(other, POMDP):
            return False
        if (self.states, self.actions, self.observations) != (other.states, other.actions, other.observations):
            return False
        if abs(self.discount - other.discount) > atol:
            return False
        if not np.allclose(self.initial, other.initial, atol=atol, rtol=0):
            return False
        if not np.allclose(self.R, other.R, atol=atol, rtol=0):
            return False
        for a in range(self.n_actions):
            if abs(self.T[a] - other.T[a]).max() > atol or abs(self.O[a] - other.O[a]).max() > atol:
                return False
            if (
                self.R_detail is not None
                and other.R_detail is not None
                and abs(self.R_detail[a] - other.R_detail[a]).max() > atol
            ):
                return False
        return True

    def __eq__(self, other: object) -> bool:  # noqa: D105
        return isinstance(other, POMDP) and self.equals(other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"POMDP(states={self.n_states}, actions={self.n_actions}, "
            f"observations={self.n_observations}, discount={self.discount})"
        )


def _index(names: tuple[str, ...], name: str, kind: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        shown = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
        raise ModelError(f"unknown {kind} {name!r} (known: {shown})") from None
