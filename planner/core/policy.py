"""Alpha-vector policies: a value function as the upper surface of hyperplanes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.core.errors import ModelError

__all__ = ["AlphaVectorPolicy"]


@dataclass(frozen=True, eq=False)
class AlphaVectorPolicy:
    """A policy given by alpha vectors, each labelled with the action it recommends.

    Attributes:
        alphas: ``(K, S)`` array; the value at belief ``b`` is ``max_k alphas[k] @ b``.
        alpha_actions: ``(K,)`` integer array; the action of each vector.
        action_names: names of the actions (for files and messages); optional.
    """

    alphas: np.ndarray
    alpha_actions: np.ndarray
    action_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        a = np.asarray(self.alphas, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] == 0:
            raise ModelError(f"alpha vectors must be a non-empty (K, S) array, got shape {a.shape}")
        acts = np.asarray(self.alpha_actions, dtype=np.int64).reshape(-1)
        if acts.shape[0] != a.shape[0]:
            raise ModelError(f"{a.shape[0]} alpha vectors but {acts.shape[0]} actions")
        object.__setattr__(self, "alphas", a)
        object.__setattr__(self, "alpha_actions", acts)
        object.__setattr__(self, "action_names", tuple(self.action_names))

    @property
    def n_states(self) -> int:
        return int(self.alphas.shape[1])

    def _check(self, b: np.ndarray) -> None:
        if b.shape[-1] != self.alphas.shape[1]:
            raise ModelError(f"belief has {b.shape[-1]} entries, the policy's vectors have {self.alphas.shape[1]}")

    def best(self, beliefs: np.ndarray) -> np.ndarray:
        """Index of the best vector for each belief.

        A tie goes to the vector with the lowest index.

        Args:
            beliefs: ``(N, S)`` beliefs, or one ``(S,)`` belief.

        Returns:
            ``(N,)`` vector indices (``(1,)`` for one belief).

        Raises:
            ModelError: if the beliefs do not have ``S`` entries.
        """
        b = np.asarray(beliefs)
        self._check(b)
        if b.ndim == 1:
            # One belief: a matrix-vector product is up to 1.7x faster here than the
            # (1, S) @ (S, K) product (bench/policy_best.py, one BLAS thread).
            return np.argmax(self.alphas @ b, keepdims=True)
        # A batch: (N, S) @ (S, K) is as fast as alphas @ b.T or faster at most sizes.
        return np.argmax(b @ self.alphas.T, axis=1)

    def action(self, belief: np.ndarray) -> int:
        """The recommended action for one belief ``(S,)``; a tie goes to the lowest-index vector."""
        return int(self.alpha_actions[self.best(belief)[0]])

    def actions(self, beliefs: np.ndarray) -> np.ndarray:
        """Recommended actions for ``(N, S)`` beliefs."""
        return self.alpha_actions[self.best(beliefs)]

    def value(self, belief: np.ndarray) -> float:
        """The value estimate ``max_k alpha_k . b`` at one belief."""
        b = np.asarray(belief, dtype=np.float64)
        self._check(b)
        return float(np.max(self.alphas @ b))

    def action_value(self, belief: np.ndarray) -> tuple[int, float]:
        """The recommended action and the value at one belief ``(S,)``, from one product.

        The same as ``(action(belief), value(belief))`` (a tie goes to the lowest-index
        vector) at the cost of one ``(K, S) @ (S,)`` product: a live controller's choice.

        Raises:
            ModelError: if the belief does not have ``S`` entries.
        """
        b = np.asarray(belief, dtype=np.float64)
        self._check(b)
        vals = self.alphas @ b
        j = int(np.argmax(vals))
        return int(self.alpha_actions[j]), float(vals[j])

    def values(self, beliefs: np.ndarray) -> np.ndarray:
        """Value estimates for ``(N, S)`` beliefs."""
        b = np.atleast_2d(beliefs)
        self._check(b)
        return np.max(b @ self.alphas.T, axis=1)

    def __len__(self) -> int:
        return int(self.alphas.shape[0])
