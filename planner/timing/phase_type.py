"""Phase-type distributions: the chains that stand in for non-exponential delays.

Contract other modules rely on (the compiler in particular):

* :class:`DiscretePH` is a discrete phase-type distribution for a fixed time step:
  ``alpha`` (shape ``(K,)``) is the probability of starting in each transient phase,
  ``T`` (shape ``(K, K)``) the sub-stochastic phase-to-phase matrix per step, and
  ``exit = 1 - T.sum(axis=1)`` the probability of absorbing (the event firing) from
  each phase in one step. The delay in steps is the number of steps until absorption
  (>= 1 when ``alpha`` sums to 1).
* :class:`ContinuousPH` is a continuous phase-type distribution: ``alpha`` as above
  (its deficit ``1 - alpha.sum()`` is a probability mass at time 0) and a sub-generator
  ``S`` (rates per second). :meth:`ContinuousPH.uniformize` turns it into a
  :class:`DiscretePH` for a step ``dt``.

The fitting functions and their result ``PhaseFit`` live in :mod:`planner.timing.ph_fit`
(``fit_dph``, ``memoryless``) and :mod:`planner.timing.ph_cph` (``fit_cph``); they import
this module, never the other way round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from planner.core.errors import ModelError

__all__ = ["ContinuousPH", "DiscretePH"]

#: Probabilities may miss their bounds (row sums, ``alpha`` summing to 1) by this much.
PROB_TOLERANCE = 1e-9
#: Survival probability below which a chain counts as absorbed when scanning its pmf.
_TAIL = 1e-12
#: At most this many steps are scanned for a pmf or a cdf.
_MAX_SCAN = 2_000_000
#: Sampling inverts the CDF for chains with at most this mean (steps), over at most this many steps.
_INVERT_MEAN = 20_000
_INVERT_STEPS = 200_000


def _as_vector(x: object, what: str) -> np.ndarray:
    a = np.array(x, dtype=np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ModelError(f"{what}: expected a non-empty vector, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{what}: entries must be finite")
    return a


def _as_square(x: object, k: int, what: str) -> np.ndarray:
    m = np.array(x, dtype=np.float64)
    if m.shape != (k, k):
        raise ModelError(f"{what}: expected shape {(k, k)}, got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ModelError(f"{what}: entries must be finite")
    return m


def _check_alpha(alpha: np.ndarray, what: str, *, allow_deficit: bool) -> np.ndarray:
    if np.any(alpha < -PROB_TOLERANCE):
        i = int(np.argmin(alpha))
        raise ModelError(f"{what}: alpha[{i}] = {alpha[i]!r} is negative")
    alpha = np.clip(alpha, 0.0, None)
    total = float(alpha.sum())
    if total > 1.0 + PROB_TOLERANCE:
        raise ModelError(f"{what}: alpha sums to {total!r} > 1")
    if not allow_deficit and total < 1.0 - PROB_TOLERANCE:
        raise ModelError(f"{what}: alpha sums to {total!r}, not 1 (the delay must be >= 1 step)")
    return alpha


# =========================================================================== discrete
@dataclass(frozen=True, eq=False, slots=True)
class DiscretePH:
    """A discrete phase-type distribution (see module docstring).

    ``DiscretePH(alpha, T)`` converts its inputs to float arrays and validates them:
    ``alpha`` is a probability vector summing to 1, ``T`` is non-negative with row sums
    at most 1, and absorption is certain from every phase (``I - T`` is invertible).
    Tiny negative round-off (within ``PROB_TOLERANCE``) is clipped to 0.

    Raises:
        ModelError: if a shape does not match, an entry is negative or not finite, ``alpha``
            does not sum to 1, a row of ``T`` sums to more than 1, or some phase can
            never absorb.
    """

    alpha: np.ndarray
    T: np.ndarray

    def __post_init__(self) -> None:
        alpha = _check_alpha(_as_vector(self.alpha, "DiscretePH"), "DiscretePH", allow_deficit=False)
        T = _as_square(self.T, alpha.size, "DiscretePH.T")
        if np.any(T < -PROB_TOLERANCE):
            i, j = np.unravel_index(int(np.argmin(T)), T.shape)
            raise ModelError(f"DiscretePH.T[{i}, {j}] = {T[i, j]!r} is negative")
        T = np.clip(T, 0.0, None)
        rows = T.sum(axis=1)
        if np.any(rows > 1.0 + PROB_TOLERANCE):
            r = int(np.argmax(rows))
            raise ModelError(f"DiscretePH.T row {r} sums to {rows[r]!r} > 1")
        over = rows > 1.0
        if np.any(over):
            T[over] /= rows[over, None]
        object.__setattr__(self, "alpha", alpha / alpha.sum())
        object.__setattr__(self, "T", T)
        tau = self._solve(np.ones(alpha.size))
        if not np.all(np.isfinite(tau)) or np.any(tau < 1.0 - 1e-6):
            raise ModelError("DiscretePH: some phase never absorbs (I - T is singular): the event could never fire")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_hazards(cls, hazards: object, *, loop_last: bool = False) -> DiscretePH:
        """Build the chain ``1 -> 2 -> ... -> K`` whose phase ``i`` fires with probability ``hazards[i]``.

        The chain starts in phase 1 and spends one step in each phase: from phase ``i`` it
        fires with probability ``h_i`` or moves on to phase ``i + 1``. The delay is then
        ``n < K`` steps with probability ``h_n * prod_{i<n} (1 - h_i)``. The last phase
        fires for sure (its hazard is forced to 1), unless ``loop_last`` is set: then it
        stays with probability ``1 - h_K`` (a geometric tail with mean ``1/h_K`` steps).

        Args:
            hazards: per-phase firing probabilities in ``[0, 1]``.
            loop_last: let the last phase loop on itself instead of firing for sure.

        Returns:
            The chain.

        Raises:
            ModelError: if a hazard is outside ``[0, 1]``, there is none, or ``loop_last``
                is set and the last hazard is 0 (the event would never fire).
        """
        h = _as_vector(hazards, "DiscretePH.from_hazards")
        if np.any(h < -PROB_TOLERANCE) or np.any(h > 1.0 + PROB_TOLERANCE):
            raise ModelError(f"DiscretePH.from_hazards: hazards must lie in [0, 1], got {h.tolist()[:10]}")
        h = np.clip(h, 0.0, 1.0)
        if not loop_last:
            h[-1] = 1.0
        elif h[-1] <= 0.0:
            raise ModelError("DiscretePH.from_hazards: a looping last phase needs a hazard above 0")
        k = h.size
        T = np.zeros((k, k))
        idx = np.arange(k - 1)
        T[idx, idx + 1] = 1.0 - h[:-1]
        T[k - 1, k - 1] = 1.0 - h[-1]
        alpha = np.zeros(k)
        alpha[0] = 1.0
        return cls(alpha, T)

    @classmethod
    def geometric(cls, p: float) -> DiscretePH:
        """Return the one-phase chain that fires with probability ``p`` each step (mean ``1/p``).

        Raises:
            ModelError: if ``p`` is not in ``(0, 1]``.
        """
        if not (0.0 < p <= 1.0):
            raise ModelError(f"DiscretePH.geometric: p must be in (0, 1], got {p!r}")
        return cls(np.ones(1), np.array([[1.0 - p]]))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DiscretePH:
        """Rebuild a chain from :meth:`to_dict` output.

        Raises:
            ModelError: if ``alpha`` or ``T`` is missing or invalid.
        """
        if "alpha" not in data or "T" not in data:
            raise ModelError("DiscretePH.from_dict: needs keys 'alpha' and 'T'")
        return cls(data["alpha"], data["T"])

    # ------------------------------------------------------------------ properties
    @property
    def n_phases(self) -> int:
        """The number of transient phases ``K``."""
        return int(self.alpha.shape[0])

    @property
    def exit(self) -> np.ndarray:
        """Per-phase probability of firing in one step, ``1 - T.sum(axis=1)``."""
        return np.clip(1.0 - self.T.sum(axis=1), 0.0, 1.0)

    # ------------------------------------------------------------------ moments
    def _solve(self, b: np.ndarray) -> np.ndarray:
        """Solve ``(I - T) x = b``; back substitution when ``T`` is upper triangular (acyclic chains)."""
        k = self.n_phases
        A = np.eye(k) - self.T
        try:
            if k > 32 and not np.any(np.tril(self.T, -1)):
                if np.any(np.diag(A) <= 0.0):
                    return np.full(k, np.nan)
                return scipy.linalg.solve_triangular(A, b, lower=False, check_finite=False)
            return np.linalg.solve(A, b)
        except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
            return np.full(k, np.nan)

    def mean(self) -> float:
        """Return the mean delay in steps, ``alpha (I - T)^-1 1``."""
        return float(self.alpha @ self._solve(np.ones(self.n_phases)))

    def var(self) -> float:
        """Return the variance of the delay in steps squared.

        Uses the factorial moment ``E[N(N-1)] = 2 alpha T (I - T)^-2 1``.
        """
        u = self._solve(np.ones(self.n_phases))
        w = self._solve(u)
        m = float(self.alpha @ u)
        fact2 = 2.0 * float(self.alpha @ (self.T @ w))
        return max(fact2 + m - m * m, 0.0)

    # ------------------------------------------------------------------ distribution
    def _step_matrix(self) -> np.ndarray | sp.csr_array:
        """``T`` transposed, sparse for long chains, so that ``v_next = M @ v``."""
        if self.n_phases > 64:
            return sp.csr_array(self.T.T)
        return self.T.T

    def _scan(self, n_max: int) -> tuple[np.ndarray, np.ndarray]:
        """Return ``pmf[0..n_max]`` and ``survival[0..n_max]`` (``P(N > n)``)."""
        n_max = int(n_max)
        if n_max > _MAX_SCAN:
            raise ModelError(f"DiscretePH: refusing to scan {n_max} steps (more than {_MAX_SCAN})")
        M = self._step_matrix()
        ex = self.exit
        pmf = np.zeros(n_max + 1)
        surv = np.ones(n_max + 1)
        v = self.alpha.copy()
        for n in range(1, n_max + 1):
            pmf[n] = float(v @ ex)
            v = M @ v
            surv[n] = float(v.sum())
        return pmf, surv

    def _scan_until(self, tail: float = _TAIL) -> tuple[np.ndarray, np.ndarray]:
        """Return ``pmf`` and ``survival`` up to the first step where survival ``<= tail``."""
        M = self._step_matrix()
        ex = self.exit
        pmfs = [0.0]
        survs = [1.0]
        v = self.alpha.copy()
        for _ in range(_MAX_SCAN):
            pmfs.append(float(v @ ex))
            v = M @ v
            s = float(v.sum())
            survs.append(s)
            if s <= tail:
                break
        return np.asarray(pmfs), np.asarray(survs)

    def pmf(self, n: object) -> np.ndarray:
        """Return ``P(N = n)`` for each step count ``n`` (0 for ``n < 1`` or a fraction), shaped like ``n``.

        Raises:
            ModelError: if the largest ``n`` is more than ``_MAX_SCAN`` steps.
        """
        steps = np.asarray(n)
        ints = np.floor(steps).astype(np.int64)
        top = int(ints.max(initial=0))
        table, _ = self._scan(max(top, 0))
        out = np.where((ints >= 1) & (ints == steps), table[np.clip(ints, 0, top)], 0.0)
        return np.asarray(out, dtype=np.float64)

    def cdf(self, n: object) -> np.ndarray:
        """Return ``P(N <= n)`` for each ``n`` (a step count; fractions round down), shaped like ``n``.

        Raises:
            ModelError: if the largest ``n`` is more than ``_MAX_SCAN`` steps.
        """
        steps = np.floor(np.asarray(n, dtype=np.float64))
        top = int(np.clip(steps, 0, None).max(initial=0))
        _, surv = self._scan(top)
        idx = np.clip(steps, 0, top).astype(np.int64)
        return np.where(steps >= 0, 1.0 - surv[idx], 0.0)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] = 1) -> np.ndarray:
        """Draw delays in steps, exactly.

        For chains with a mean of at most ``_INVERT_MEAN`` steps, inverts the CDF up to the
        step where the survival falls below ``1e-12`` (or ``_INVERT_STEPS`` steps); the
        draws beyond it continue from the phase distribution there by jump-chain
        simulation. Longer chains are simulated directly by their jump chain: a
        geometric number of steps in each phase visited, then a move drawn from the
        phase's row, so the cost grows with the phases visited, not the steps.

        Args:
            rng: the generator to draw from.
            size: the shape of the result.

        Returns:
            An ``int64`` array of shape ``size``, every entry ``>= 1``.
        """
        shape = (int(size),) if isinstance(size, int | np.integer) else tuple(size)
        count = int(np.prod(shape))
        if self.mean() > _INVERT_MEAN:
            phase = rng.choice(self.n_phases, size=count, p=self.alpha)
            return np.maximum(self._jump_chain(rng, phase), 1).reshape(shape)
        u = rng.random(count)
        M = self._step_matrix()
        ex = self.exit
        cdf = [0.0]
        v = self.alpha.copy()
        for _ in range(_INVERT_STEPS):
            cdf.append(cdf[-1] + float(v @ ex))
            v = M @ v
            if 1.0 - cdf[-1] <= _TAIL:
                break
        table = np.asarray(cdf)
        n_top = table.size - 1
        out = np.searchsorted(table, u, side="left").astype(np.int64)
        beyond = out > n_top
        if np.any(beyond):
            left = v / v.sum() if v.sum() > 0.0 else self.alpha
            phase = rng.choice(self.n_phases, size=int(beyond.sum()), p=left)
            out[beyond] = n_top + self._jump_chain(rng, phase)
        return np.maximum(out, 1).reshape(shape)

    def _jump_chain(self, rng: np.random.Generator, phase: np.ndarray) -> np.ndarray:
        """Steps to absorption from each start ``phase``, simulated phase visit by phase visit."""
        k = self.n_phases
        stay = np.diag(self.T).copy()
        leave = 1.0 - stay
        moves = self.T - np.diag(stay)
        rows = sp.csr_array(np.hstack([moves, self.exit[:, None]]) / leave[:, None])
        rows.eliminate_zeros()
        # one increasing array over all rows: row r's cumulative probabilities shifted by r
        counts = np.diff(rows.indptr)
        row_of = np.repeat(np.arange(k), counts)
        cum = np.empty(rows.data.size)
        for r in np.flatnonzero(counts):
            lo, hi = rows.indptr[r], rows.indptr[r + 1]
            c = np.cumsum(rows.data[lo:hi])
            c[-1] = 1.0
            cum[lo:hi] = c
        keys = cum + row_of
        steps = np.zeros(phase.size, dtype=np.int64)
        phase = phase.copy()
        alive = np.ones(phase.size, dtype=bool)
        while np.any(alive):
            idx = np.flatnonzero(alive)
            ph = phase[idx]
            steps[idx] += rng.geometric(leave[ph])
            pos = np.searchsorted(keys, ph + rng.random(idx.size), side="right")
            pos = np.minimum(pos, rows.indptr[ph + 1] - 1)
            dest = rows.indices[pos]
            fired = dest >= k
            alive[idx[fired]] = False
            phase[idx[~fired]] = dest[~fired]
        return steps

    # ------------------------------------------------------------------ export
    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready description: phases, ``alpha``, ``T``, ``exit``, mean and variance in steps."""
        return {
            "n_phases": self.n_phases,
            "alpha": self.alpha.tolist(),
            "T": self.T.tolist(),
            "exit": self.exit.tolist(),
            "mean_steps": self.mean(),
            "var_steps": self.var(),
        }


# =========================================================================== continuous
@dataclass(frozen=True, eq=False, slots=True)
class ContinuousPH:
    """A continuous phase-type distribution: time to absorption of a CTMC.

    ``alpha`` (``(K,)``) is the initial phase distribution; ``1 - alpha.sum()`` is a mass
    at time 0. ``S`` (``(K, K)``, rates per second) is a sub-generator: negative diagonal,
    non-negative off-diagonal, row sums ``<= 0``; the exit rates are ``-S.sum(axis=1)``.

    Raises:
        ModelError: if a shape does not match, an entry is not finite, ``alpha`` is
            negative or sums to more than 1, ``S`` is not a sub-generator, or some phase
            can never absorb.
    """

    alpha: np.ndarray
    S: np.ndarray

    def __post_init__(self) -> None:
        alpha = _check_alpha(_as_vector(self.alpha, "ContinuousPH"), "ContinuousPH", allow_deficit=True)
        S = _as_square(self.S, alpha.size, "ContinuousPH.S")
        diag = np.diag(S)
        if np.any(diag >= 0.0):
            i = int(np.argmax(diag))
            raise ModelError(f"ContinuousPH.S[{i}, {i}] = {diag[i]!r} must be < 0")
        off = S - np.diag(diag)
        if np.any(off < -PROB_TOLERANCE * np.abs(diag).max()):
            r, c = (int(x) for x in np.unravel_index(int(np.argmin(off)), off.shape))
            raise ModelError(f"ContinuousPH.S[{r}, {c}] = {S[r, c]!r} is a negative rate")
        S = np.diag(diag) + np.clip(off, 0.0, None)
        rows = S.sum(axis=1)
        if np.any(rows > PROB_TOLERANCE * np.abs(diag)):
            i = int(np.argmax(rows))
            raise ModelError(f"ContinuousPH.S row {i} sums to {rows[i]!r} > 0")
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "S", S)
        try:
            tau = np.linalg.solve(-S, np.ones(alpha.size))
        except np.linalg.LinAlgError:
            tau = np.full(alpha.size, np.nan)
        if not np.all(np.isfinite(tau)) or np.any(tau <= 0.0):
            raise ModelError("ContinuousPH: some phase never absorbs (S is singular)")

    @property
    def n_phases(self) -> int:
        """The number of transient phases ``K``."""
        return int(self.alpha.shape[0])

    @property
    def exit_rates(self) -> np.ndarray:
        """Per-phase absorption rate (per second), ``-S.sum(axis=1)``."""
        return np.clip(-self.S.sum(axis=1), 0.0, None)

    @property
    def zero_mass(self) -> float:
        """The probability that the delay is exactly 0, ``1 - alpha.sum()``."""
        return max(0.0, 1.0 - float(self.alpha.sum()))

    def moment(self, k: int) -> float:
        """Return the raw moment ``E[X**k] = k! alpha (-S)^-k 1`` (seconds to the ``k``).

        Raises:
            ModelError: if ``k`` is not an integer >= 1.
        """
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ModelError(f"moment order must be an integer >= 1, got {k!r}")
        v = np.ones(self.n_phases)
        for _ in range(int(k)):
            v = np.linalg.solve(-self.S, v)
        return math.factorial(int(k)) * float(self.alpha @ v)

    def mean(self) -> float:
        """Return the mean delay in seconds."""
        return self.moment(1)

    def var(self) -> float:
        """Return the variance in seconds squared."""
        m = self.mean()
        return max(self.moment(2) - m * m, 0.0)

    def scv(self) -> float:
        """Return the squared coefficient of variation."""
        m = self.mean()
        return self.var() / (m * m)

    def cdf(self, t: object) -> np.ndarray:
        """Return ``P(X <= t) = 1 - alpha expm(S t) 1`` for each ``t`` (seconds), shaped like ``t``.

        The times are sorted and the phase distribution is carried from one to the next,
        ``v(t') = v(t) expm(S (t' - t))``, with the step matrices computed in batches.
        """
        times = np.asarray(t, dtype=np.float64)
        flat = np.clip(times.reshape(-1), 0.0, None)
        order = np.argsort(flat, kind="stable")
        gaps = np.diff(np.concatenate([[0.0], flat[order]]))
        surv = np.empty(flat.size)
        v = self.alpha.copy()
        for start in range(0, flat.size, 512):
            mats = scipy.linalg.expm(self.S[None, :, :] * gaps[start : start + 512, None, None])
            for i, m in enumerate(mats):
                v = v @ m
                surv[order[start + i]] = v.sum()
        out = np.where(times.reshape(-1) < 0.0, 0.0, np.clip(1.0 - surv, 0.0, 1.0))
        return out.reshape(times.shape)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] = 1) -> np.ndarray:
        """Draw delays (seconds) by simulating the CTMC.

        Args:
            rng: the generator to draw from.
            size: the shape of the result.

        Returns:
            A float array of shape ``size``.
        """
        shape = (size,) if isinstance(size, int | np.integer) else tuple(size)
        count = int(np.prod(shape))
        k = self.n_phases
        rates = -np.diag(self.S)
        jump = np.hstack([self.S - np.diag(np.diag(self.S)), self.exit_rates[:, None]]) / rates[:, None]
        cum = np.cumsum(jump, axis=1)
        cum[:, -1] = 1.0
        start = np.append(self.alpha, self.zero_mass)
        phase = rng.choice(k + 1, size=count, p=start / start.sum())
        out = np.zeros(count)
        alive = phase < k
        while np.any(alive):
            idx = np.flatnonzero(alive)
            ph = phase[idx]
            out[idx] += rng.exponential(1.0 / rates[ph])
            nxt = (rng.random(idx.size)[:, None] > cum[ph]).sum(axis=1)
            phase[idx] = nxt
            alive[idx[nxt >= k]] = False
        return out.reshape(shape)

    def uniformize(self, dt: float, method: str = "exact") -> DiscretePH:
        """Return the discrete chain of this CTMC observed every ``dt`` seconds.

        Two discretisations, chosen by ``method``:

        * ``"exact"`` (the default): the one-step matrix is ``P = expm(S dt)``, the exact
          transition probabilities of the CTMC over ``dt`` seconds. (Uniformization with
          rate ``L >= max rate`` computes exactly this matrix as the Poisson-weighted
          series ``sum_j Pois(j; L dt) (I + S/L)^j``; scipy's Padé ``expm`` gives the same
          matrix to machine precision.) The delay in steps is ``N = ceil(X / dt)``:
          ``P(N <= n) = F(n dt)`` at every grid point, the same convention as
          :func:`planner.timing.ph_fit.fit_dph`, so the fit's CDF on the grid is the CTMC's own.
          The price of rounding up is a mean of about ``mean/dt + 1/2`` steps. It works
          for any ``dt``, however coarse.
        * ``"first-order"``: ``P = I + S dt``, the uniformized chain with rate ``1/dt``,
          valid only when ``dt * max rate <= 1`` (otherwise a diagonal entry would be
          negative). It keeps the mean exactly (``mean/dt`` steps) but the steps are
          then Poisson epochs, not fixed ticks: ``Var(N dt) = Var(X) - dt E[X]``, so the
          delay comes out less variable than it is. Use it only to compare.

        A mass at zero (``1 - alpha.sum()``) becomes one extra phase that fires at step 1,
        since a discrete delay is at least one step.

        Args:
            dt: the step in seconds, ``> 0``.
            method: ``"exact"`` or ``"first-order"``.

        Returns:
            The discrete chain.

        Raises:
            ModelError: if ``dt`` is not a positive finite number, ``method`` is unknown,
                or ``method="first-order"`` is asked for with ``dt * max rate > 1``.
        """
        if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating) or not (0.0 < dt < math.inf):
            raise ModelError(f"uniformize: dt must be a positive number of seconds, got {dt!r}")
        rate = float(np.max(-np.diag(self.S)))
        if method == "exact":
            P = scipy.linalg.expm(self.S * dt)
        elif method == "first-order":
            if rate * dt > 1.0 + 1e-12:
                raise ModelError(
                    f"uniformize: first-order needs dt * max rate <= 1, got dt={dt!r} * {rate:.6g} = {rate * dt:.6g}; "
                    "use method='exact'"
                )
            P = np.eye(self.n_phases) + self.S * dt
        else:
            raise ModelError(f"uniformize: unknown method {method!r}; expected 'exact' or 'first-order'")
        P = np.clip(P, 0.0, 1.0)
        z = self.zero_mass
        alpha = self.alpha
        if z > PROB_TOLERANCE:
            P = np.pad(P, ((0, 1), (0, 1)))
            alpha = np.append(alpha, z)
        return DiscretePH(alpha / alpha.sum(), P)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready description: phases, ``alpha``, ``S``, mean and variance (seconds)."""
        return {
            "n_phases": self.n_phases,
            "alpha": self.alpha.tolist(),
            "S": self.S.tolist(),
            "mean": self.mean(),
            "var": self.var(),
        }
