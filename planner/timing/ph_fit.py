"""Fitting phase-type chains to delay distributions.

Three ways to turn a :class:`planner.timing.delays.Delay` into a :class:`DiscretePH` for a time
step ``dt`` (seconds), each returning a :class:`PhaseFit` that says how good it is:

* :func:`fit_dph` — the exact discretisation of the delay on the ``dt`` grid as a chain
  of per-phase hazards (exact for a deterministic delay), reduced by moment matching
  (and optionally maximum likelihood) when it needs more phases than allowed;
* :func:`planner.timing.ph_cph.fit_cph` — a continuous phase-type fit by moment matching
  (2 moments: Coxian-2 or an Erlang mixture; 3 moments: an Erlang–Coxian),
  discretised with :meth:`PhaseFit.at`;
* :func:`memoryless` — one geometric phase with the right mean: the plain POMDP's
  "self-transition" model of an event.

Conventions: a delay ``X`` seconds fires at step ``N = ceil(X / dt)`` (at least 1), so
``P(N <= n) = F(n dt)`` on the grid. ``PhaseFit.mean_error`` compares ``E[N] dt`` with
``E[X]`` and therefore includes the rounding-up bias (about ``dt / 2``);
``PhaseFit.ks`` is ``max_n |P(N <= n) - F(n dt)|`` over the steps ``n >= 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, TypedDict

import numpy as np
import scipy.optimize
import scipy.special

from planner.core.errors import ModelError
from planner.timing.delays import Delay
from planner.timing.phase_type import ContinuousPH, DiscretePH

__all__ = ["ROUNDING_SHIFT", "PhaseFit", "fit_dph", "memoryless"]

#: Grid points are nudged up by this fraction of a step, so that a delay of exactly
#: ``n dt`` (a deterministic 8 s at 1 s steps) counts as firing at step ``n``.
_GRID_NUDGE = 1e-9
#: Tail probability at which the KS scan and the moment sums stop.
_KS_TAIL = 1e-7
_MOMENT_TAIL = 1e-12
#: Largest grid scanned for moments or KS.
_MAX_GRID = 1_000_000
#: Largest exact chain :func:`fit_dph` builds without ``max_phases``.
MAX_EXACT_PHASES = 4096


# =========================================================================== result
@dataclass(frozen=True, eq=False, slots=True)
class PhaseFit:
    """A phase-type fit of a delay and how good it is.

    Attributes:
        ph: the discrete chain, in steps of ``dt``; ``None`` for a continuous fit that has
            not been discretised yet (call :meth:`at`).
        method: how it was made: ``dph-exact``, ``dph-moments``, ``dph-ml``, ``memoryless``,
            ``cph-exponential``, ``cph-coxian2``, ``cph-erlang-mixture``, ``cph-erlang``, ``cph-ec``.
        n_phases: the number of phases of ``ph`` (of ``cph`` before discretisation).
        target_mean: the delay's mean in seconds.
        target_var: the delay's variance in seconds squared.
        fit_mean: the fit's mean in seconds (``E[N] dt`` for a discrete chain).
        fit_var: the fit's variance in seconds squared (``Var(N) dt**2``).
        mean_error: ``(fit_mean - target_mean) / target_mean``.
        var_error: ``(fit_var - target_var) / target_var``; for a delay with no variance,
            ``fit_var / target_mean**2`` (the fit's squared coefficient of variation).
        ks: ``max_n |P(N <= n) - F(n dt)|`` over steps ``n >= 1``; ``None`` before discretisation.
        dt: the step in seconds, ``None`` before discretisation.
        cph: the continuous chain of a :func:`fit_cph` fit, else ``None``.
        delay: the delay that was fitted.
        note: what the fit could not do (for example a variance it cannot reach), or ``""``.
        rounding: how a delay maps to steps, ``"up"`` (``N = ceil(X/dt)``) or ``"nearest"``;
            ``ks`` compares with ``F((n + 1/2) dt)`` for the latter.
    """

    ph: DiscretePH | None
    method: str
    n_phases: int
    target_mean: float
    target_var: float
    fit_mean: float
    fit_var: float
    mean_error: float
    var_error: float
    ks: float | None
    dt: float | None
    cph: ContinuousPH | None = None
    delay: Delay | None = None
    note: str = ""
    rounding: str = "up"

    def at(self, dt: float) -> PhaseFit:
        """Return this fit as a discrete chain with step ``dt`` seconds.

        A continuous fit is discretised exactly (``ContinuousPH.uniformize(dt)``, one
        step matrix ``expm(S dt)``) and its errors and KS distance are measured on the
        new grid. A discrete fit is tied to the step it was made for.

        Args:
            dt: the step in seconds.

        Returns:
            The discretised fit (``self`` when it already has that step).

        Raises:
            ModelError: if ``dt`` is not a positive number, or this is a discrete fit
                made for another step (fit again with that step instead).
        """
        dt = _check_dt(dt)
        if self.dt is not None and math.isclose(dt, self.dt, rel_tol=1e-12):
            return self
        if self.cph is None or self.delay is None:
            raise ModelError(
                f"PhaseFit.at: this {self.method} fit was made for dt={self.dt!r} s; fit again for dt={dt!r} s"
            )
        fit = _make_fit(self.delay, self.cph.uniformize(dt), dt, self.method, self.note)
        return replace(fit, cph=self.cph)

    def report(self) -> dict[str, Any]:
        """Return a JSON-ready summary (non-finite numbers become ``None``)."""

        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        out: dict[str, Any] = {
            "method": self.method,
            "n_phases": self.n_phases,
            "dt": num(self.dt),
            "delay": self.delay.describe() if self.delay is not None else None,
            "target_mean": num(self.target_mean),
            "target_var": num(self.target_var),
            "fit_mean": num(self.fit_mean),
            "fit_var": num(self.fit_var),
            "mean_error": num(self.mean_error),
            "var_error": num(self.var_error),
            "ks": num(self.ks),
        }
        if self.rounding != "up":
            out["rounding"] = self.rounding
        if self.note:
            out["note"] = self.note
        return out


# =========================================================================== helpers
def _check_dt(dt: object) -> float:
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.integer | np.floating):
        raise ModelError(f"dt must be a positive number of seconds, got {dt!r}")
    x = float(dt)
    if not (0.0 < x < math.inf):
        raise ModelError(f"dt must be a positive number of seconds, got {dt!r}")
    return x


def _check_delay(delay: object) -> Delay:
    if not isinstance(delay, Delay):
        raise ModelError(f"expected a planner.timing.delays.Delay, got {type(delay).__name__}: {delay!r}")
    return delay


#: Where step ``n`` ends, in steps, for each rounding: ``N <= n`` iff ``X <= (n + shift) dt``.
ROUNDING_SHIFT = {"up": 0.0, "nearest": 0.5}


def _grid_cdf(delay: Delay, n: np.ndarray, dt: float, shift: float = 0.0) -> np.ndarray:
    """``F((n + shift) dt)``, nudged up so that a delay on a boundary fires at that step."""
    return delay.cdf((np.asarray(n, dtype=np.float64) + shift + _GRID_NUDGE) * dt)


def _steps_for_quantile(delay: Delay, q: float, dt: float, what: str, shift: float = 0.0) -> int:
    t = float(delay.quantile(q))
    if not math.isfinite(t):
        raise ModelError(f"{what}: the {q} quantile of {delay.describe()} is not finite; use a quantile below 1")
    return max(1, math.ceil(t / dt - shift - _GRID_NUDGE))


def _discretised_pmf(delay: Delay, dt: float, n_max: int, shift: float = 0.0) -> np.ndarray:
    """``P(N = n)`` for ``n = 0..n_max`` (``N >= 1`` the rounded delay); the tail is folded into ``n_max``."""
    F = _grid_cdf(delay, np.arange(n_max + 1), dt, shift)
    F = np.maximum.accumulate(np.clip(F, 0.0, 1.0))
    pmf = np.zeros(n_max + 1)
    pmf[1:] = np.diff(F)
    pmf[1] += F[0]  # a delay of 0 still takes one step
    pmf[n_max] += 1.0 - F[n_max]
    return np.clip(pmf, 0.0, None)


def _hazard_chain(pmf: np.ndarray) -> DiscretePH:
    p = pmf[1:]
    surv = np.cumsum(p[::-1])[::-1]  # P(N >= i)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(surv > 0.0, p / surv, 1.0)
    return DiscretePH.from_hazards(np.clip(h, 0.0, 1.0))


def _grid_survival(delay: Delay, dt: float, shift: float = 0.0) -> np.ndarray:
    """``S[k] = P(N > k)`` for ``k = 0 .. n_hi`` (``S[0] = 1``: a delay takes at least one step).

    Taken from the delay's ``sf`` so that far-tail hazards are accurate; ``n_hi`` is the
    step of the ``1 - 1e-12`` quantile, at most ``_MAX_GRID``.
    """
    n_hi = min(_steps_for_quantile(delay, 1.0 - _MOMENT_TAIL, dt, "fit_dph", shift), _MAX_GRID)
    S = delay.sf((np.arange(n_hi + 1, dtype=np.float64) + shift + _GRID_NUDGE) * dt)
    S = np.minimum.accumulate(np.clip(S, 0.0, 1.0))
    S[0] = 1.0
    return S


def _geometric_tail_hazards(S: np.ndarray, n_max: int) -> tuple[np.ndarray, bool]:
    """Exact hazards for steps ``1 .. n_max - 1``, then one looping phase with the tail's mean.

    The last phase fires with ``h = 1 / E[N - n_max + 1 | N >= n_max]``, so the mean of ``N``
    is kept (the survival beyond the grid is extended geometrically with the grid's last
    hazard); a run of hazards just before it equal to ``h`` within ``1e-7`` (a geometric
    stretch: an exponential delay comes out as one exact phase) is merged into the loop.

    Args:
        S: ``P(N > k)`` for ``k = 0 .. n_hi`` (see :func:`_grid_survival`).
        n_max: the step where the exact part ends.

    Returns:
        The hazards and whether the last phase loops.
    """
    n_max = max(1, min(n_max, S.size - 1))
    head = n_max - 1
    prev, nxt = S[:head], S[1 : head + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.clip(np.where(prev > 0.0, 1.0 - nxt / prev, 1.0), 0.0, 1.0)
    base = S[head]  # P(N >= n_max)
    if base <= _MOMENT_TAIL:
        return np.append(h, 1.0), False
    rest = S[head:]
    extra = 0.0
    if S.size >= 2 and S[-1] > 0.0 and S[-2] > 0.0:
        h_end = 1.0 - S[-1] / S[-2]
        extra = S[-1] * (1.0 - h_end) / h_end if h_end > 0.0 else 0.0
    residual = (float(rest.sum()) + extra) / base
    h_tail = min(1.0, 1.0 / max(residual, 1.0))
    h = np.append(h, h_tail)
    same = np.abs(h - h_tail) <= 1e-7 * h_tail + 1e-15
    j = h.size - 1
    while j > 0 and same[j - 1]:
        j -= 1
    return h[: j + 1], True


def _relative(fit: float, target: float, scale: float) -> float:
    if target > 0.0:
        return (fit - target) / target
    return fit / scale if scale > 0.0 else math.inf


def _ks(delay: Delay, ph: DiscretePH, dt: float, shift: float = 0.0) -> float:
    n_true = _steps_for_quantile(delay, 1.0 - _KS_TAIL, dt, "ks", shift)
    _, surv = ph._scan_until(_KS_TAIL)
    n_hi = min(max(n_true, surv.size - 1), _MAX_GRID)
    if surv.size - 1 < n_hi:
        _, surv = ph._scan(n_hi)
    n = np.arange(1, n_hi + 1)
    return float(np.max(np.abs((1.0 - surv[1 : n_hi + 1]) - _grid_cdf(delay, n, dt, shift))))


class _MomentFields(TypedDict):
    target_mean: float
    target_var: float
    fit_mean: float
    fit_var: float
    mean_error: float
    var_error: float


def _moment_fields(delay: Delay, fit_mean: float, fit_var: float) -> _MomentFields:
    """The :class:`PhaseFit` fields that compare a fit's mean and variance with the delay's."""
    tm, tv = delay.mean(), delay.var()
    return {
        "target_mean": tm,
        "target_var": tv,
        "fit_mean": fit_mean,
        "fit_var": fit_var,
        "mean_error": _relative(fit_mean, tm, tm),
        "var_error": _relative(fit_var, tv, tm * tm),
    }


def _make_fit(delay: Delay, ph: DiscretePH, dt: float, method: str, note: str = "", rounding: str = "up") -> PhaseFit:
    return PhaseFit(
        ph=ph,
        method=method,
        n_phases=ph.n_phases,
        **_moment_fields(delay, ph.mean() * dt, ph.var() * dt * dt),
        ks=_ks(delay, ph, dt, ROUNDING_SHIFT[rounding]),
        dt=dt,
        delay=delay,
        note=note,
        rounding=rounding,
    )


# =========================================================================== memoryless
def memoryless(delay: Delay, dt: float) -> PhaseFit:
    """Fit one geometric phase with the delay's mean: the event fires with ``p = min(1, dt/mean)`` a step.

    This is the plain POMDP's model of a timed event as a self-transition (seed, section
    5.4): the mean is kept (``E[N] dt = mean`` when ``mean >= dt``), the shape is not.

    Args:
        delay: the delay.
        dt: the step in seconds.

    Returns:
        The fit (method ``memoryless``).

    Raises:
        ModelError: if ``delay`` is not a Delay or ``dt`` is not a positive number.
    """
    delay = _check_delay(delay)
    dt = _check_dt(dt)
    return _make_fit(delay, DiscretePH.geometric(min(1.0, dt / delay.mean())), dt, "memoryless")


# =========================================================================== discrete fits
def _discrete_moments(S: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Mean and variance (steps) of ``N = ceil(X/dt)`` from its survival, and its pmf on that grid.

    ``E[N] = sum_k P(N > k)`` and ``E[N**2] = sum_k (2k + 1) P(N > k)``; the pmf has the
    mass beyond the grid folded into its last step.
    """
    k = np.arange(S.size, dtype=np.float64)
    m = float(S.sum())
    v = max(float((2.0 * k + 1.0) @ S) - m * m, 0.0)
    pmf = np.zeros(S.size)
    pmf[1:] = S[:-1] - S[1:]
    pmf[-1] += S[-1]
    return m, v, np.clip(pmf, 0.0, None)


def _negbin_mix_var(q: float, k: int, m: float) -> float:
    d = k - q
    return m * m / d - m + q * (1.0 - q) * m * m / (d * d)


def _chain(k: int, p: float, alpha_head: tuple[float, ...]) -> DiscretePH:
    T = np.zeros((k, k))
    idx = np.arange(k)
    T[idx, idx] = 1.0 - p
    T[idx[:-1], idx[:-1] + 1] = p
    alpha = np.zeros(k)
    alpha[: len(alpha_head)] = alpha_head
    return DiscretePH(alpha, T)


def _moment_dph(m: float, v: float, K: int) -> tuple[DiscretePH, str]:
    """A DPH with at most ``K`` phases matching mean ``m >= 1`` and variance ``v`` (steps), where it can.

    Families (each an acyclic DPH in Bobbio–Horváth–Telek's canonical form):

    * ``v >= m**2 - m`` (at least as variable as a geometric): one geometric phase, or a
      two-phase mixture of geometrics with balanced means (a geometric mixed with an
      immediate step when ``m`` is too small for balanced means);
    * otherwise a chain of ``k`` phases with one common advance probability ``p``, started
      in phase 1 or 2 (a mixture of negative binomials of orders ``k`` and ``k - 1``, the
      discrete analogue of Tijms' Erlang mixture), with the smallest ``k`` whose
      variance range ``[m**2/k - m, m**2/(k-1) - m]`` holds ``v``;
    * if even ``K`` phases are too variable (``v < m**2/K - m``), the discrete Erlang
      with ``p = K/m``, which has the least variance of any ``K``-phase DPH with mean
      ``m > K`` (Telek 2000); its variance error is reported.
    """
    if m <= 1.0 + 1e-12:
        return DiscretePH.geometric(1.0), ""
    geo_var = m * m - m
    if K == 1 or abs(v - geo_var) <= 1e-9 * max(geo_var, 1.0):
        note = "" if abs(v - geo_var) <= 1e-9 * max(geo_var, 1.0) else "one phase: only the mean is matched"
        return DiscretePH.geometric(1.0 / m), note
    if v > geo_var:
        c = m * m / (2.0 * (v + m * m + m))  # w (1 - w) for balanced means
        w = 0.5 * (1.0 + math.sqrt(max(0.0, 1.0 - 4.0 * c)))
        p1, p2 = 2.0 * w / m, 2.0 * (1.0 - w) / m
        if p1 <= 1.0:
            return DiscretePH(np.array([w, 1.0 - w]), np.diag([1.0 - p1, 1.0 - p2])), ""

        # fall back: with probability w fire at step 1, else a geometric with mean (m - w)/(1 - w)
        def excess(wt: float) -> float:
            return 2.0 * (m - wt) ** 2 / (1.0 - wt) - m + 2.0 * wt - (v + m * m)

        wt = scipy.optimize.brentq(excess, 0.0, 1.0 - 1e-12)
        p2 = (1.0 - wt) / (m - wt)
        return DiscretePH(np.array([wt, 1.0 - wt]), np.diag([0.0, 1.0 - p2])), ""
    k_star = max(2, math.ceil(m * m / (v + m) - 1e-12))
    if k_star > K:
        p = K / m
        note = f"variance below the {K}-phase minimum {m * m / K - m:.6g} steps^2 (target {v:.6g})"
        return _chain(K, p, (1.0,)), note
    k = k_star
    q_lo = max(0.0, k - m)
    note = ""
    if _negbin_mix_var(q_lo, k, m) >= v:
        q = q_lo
        if _negbin_mix_var(q_lo, k, m) > v * (1.0 + 1e-9) + 1e-12:
            note = f"variance below the least reachable with mean {m:.6g} steps"
    elif _negbin_mix_var(1.0, k, m) <= v:
        q = 1.0
    else:
        q = scipy.optimize.brentq(lambda x: _negbin_mix_var(x, k, m) - v, q_lo, 1.0, xtol=1e-14)
    p = min(1.0, (k - q) / m)
    return _chain(k, p, (1.0 - q, q)), note


def _cf1_pmf(alpha: np.ndarray, p: np.ndarray, n_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Batched pmf of bidiagonal chains (``alpha``, ``p`` shaped ``(B, K)``): ``pmf (B, n_max)`` and survival."""
    v = alpha.copy()
    out = np.empty((alpha.shape[0], n_max))
    stay = 1.0 - p
    for n in range(n_max):
        out[:, n] = v[:, -1] * p[:, -1]
        moved = v[:, :-1] * p[:, :-1]
        v = v * stay
        v[:, 1:] += moved
    return out, v.sum(axis=1)


def _ml_refine(pmf: np.ndarray, start: DiscretePH, K: int) -> DiscretePH:
    """Maximum-likelihood refinement of a ``K``-phase canonical (bidiagonal) DPH on a target pmf.

    The target is censored after 2000 steps or where its tail falls below ``1e-8``
    (the remaining mass enters as a survival term). Parameters are softmax weights
    for ``alpha`` and logits for the advance probabilities; gradients are batched
    forward differences. L-BFGS-B runs from each of: the moment fit, the discrete
    Erlang, a scaled deterministic mixture and, for ``K >= 6``, the refined fit with
    ``K // 2`` phases (so more phases never fit worse); the most likely is kept.
    """
    target = pmf[1:]
    n_cap = min(target.size, 2000, int(np.searchsorted(np.cumsum(target), 1.0 - 1e-8)) + 2)
    tail = float(target[n_cap:].sum())
    target = target[:n_cap]
    n = np.arange(1, n_cap + 1)
    mean = float(n @ target) + tail * n_cap
    starts: list[tuple[np.ndarray, np.ndarray]] = []
    # 1. the moment fit, if it is a bidiagonal chain, padded in front with near-deterministic phases
    k0 = start.n_phases
    diag = np.diag(start.T)
    if k0 <= K and np.allclose(start.T, np.diag(diag) + np.diag(np.diag(start.T, 1), 1)):
        starts.append(
            (np.concatenate([np.full(K - k0, 1e-4), start.alpha]), np.concatenate([np.full(K - k0, 0.999), 1.0 - diag]))
        )
    # 2. a scaled deterministic mixture: every phase advances with one p; starting in phase j
    #    takes about (K - j + 1)/p steps, so alpha is the target binned by that
    q_steps = int(np.searchsorted(np.cumsum(target), 0.999 * (1.0 - tail))) + 1
    p_mix = min(0.999, K / max(q_steps, 1))
    need = np.clip(np.ceil(n * p_mix - 1e-9).astype(np.int64), 1, K)
    a_mix = np.bincount(K - need, weights=target, minlength=K) + 1e-4
    starts.append((a_mix, np.full(K, p_mix)))
    # 3. the discrete Erlang with the target mean
    a_erl = np.full(K, 1e-4)
    a_erl[0] = 1.0
    starts.append((a_erl, np.full(K, min(0.999, K / max(mean, 1.0)))))
    # 4. the maximum-likelihood chain with half the phases, padded in front (so that more
    #    phases never fit worse than half as many)
    if K >= 6:
        half = _ml_refine(pmf, start, K // 2)
        pad = K - half.n_phases
        h_p = np.concatenate([1.0 - np.diag(half.T)[:-1], [half.exit[-1]]])
        starts.append((np.concatenate([np.full(pad, 1e-6), half.alpha]), np.concatenate([np.full(pad, 0.999), h_p])))

    def pack(a: np.ndarray, pr: np.ndarray) -> np.ndarray:
        a = a / a.sum()
        return np.concatenate([np.log(np.clip(a, 1e-12, None)), scipy.special.logit(np.clip(pr, 1e-6, 1.0 - 1e-6))])

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = x[..., :K]
        a = np.exp(a - a.max(axis=-1, keepdims=True))
        a = a / a.sum(axis=-1, keepdims=True)
        return a, scipy.special.expit(x[..., K:])

    def nll(xs: np.ndarray) -> np.ndarray:
        a, p = unpack(xs)
        fit, surv = _cf1_pmf(a, p, n_cap)
        out = -(np.log(np.clip(fit, 1e-300, None)) @ target)
        if tail > 0.0:
            out -= tail * np.log(np.clip(surv, 1e-300, None))
        return out

    eps = 1e-6

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        batch = np.vstack([x, x + eps * np.eye(x.size)])
        vals = nll(batch)
        return float(vals[0]), (vals[1:] - vals[0]) / eps

    best_x, best_f = None, math.inf
    for a_s, p_s in starts:
        x0 = pack(a_s, p_s)
        f0 = float(nll(x0[None, :])[0])
        res = scipy.optimize.minimize(fun, x0, jac=True, method="L-BFGS-B", options={"maxiter": 200})
        for x, f in ((x0, f0), (res.x, float(res.fun))):
            if f < best_f:
                best_x, best_f = x, f
    if best_x is None:
        raise ModelError("the maximum-likelihood fit had no start point")
    a, p = unpack(best_x)
    return _chain_general(a, p)


def _chain_general(alpha: np.ndarray, p: np.ndarray) -> DiscretePH:
    k = alpha.size
    T = np.zeros((k, k))
    idx = np.arange(k)
    T[idx, idx] = 1.0 - p
    T[idx[:-1], idx[:-1] + 1] = p[:-1]
    return DiscretePH(alpha, T)


def fit_dph(
    delay: Delay,
    dt: float,
    *,
    max_phases: int | None = None,
    quantile: float = 0.999,
    tail: str = "geometric",
    rounding: str = "up",
    refine: bool = False,
) -> PhaseFit:
    """Fit a discrete phase-type chain to a delay on the ``dt`` grid.

    The exact discretisation rounds the delay up to whole steps, ``N = ceil(X / dt)``
    (at least 1): ``P(N = n) = F(n dt) - F((n-1) dt)``, cut at the step ``n_max`` of the
    ``quantile``. It is represented as the chain ``1 -> 2 -> ... -> n_max`` in which
    phase ``i`` fires with hazard ``h_i = P(N = i) / P(N >= i)`` and otherwise moves on:
    exact for a deterministic delay (``d/dt`` phases that fire only at the last), and
    exact on the grid for any delay up to the cut tail (``ks <= 1 - F((n_max - 1) dt)``,
    about ``1 - quantile``). The tail beyond the cut is either

    * ``tail="geometric"`` (the default): the last phase loops with hazard
      ``1 / E[N - n_max + 1 | N >= n_max]``, which keeps the mean of ``N`` and costs no
      phases; a stretch of constant hazard before it is merged into the loop, so an
      exponential delay comes out as one exact geometric phase; or
    * ``tail="fold"``: the tail mass is folded into the last phase, which then fires for
      sure (shorter than the truth by the tail's excess).

    When that chain has more than ``max_phases`` phases, a reduced DPH with at most
    ``max_phases`` phases is fitted instead by matching the mean and variance of ``N``
    (see :func:`_moment_dph`; method ``dph-moments``), and with ``refine=True`` then
    refined by maximum likelihood on the discretised pmf (method ``dph-ml``).

    Args:
        delay: the delay.
        dt: the step in seconds.
        max_phases: the most phases allowed, or ``None`` for the exact chain however long.
        quantile: where the exact chain's support is cut, in ``(0, 1]``.
        tail: ``"geometric"`` or ``"fold"``, how the exact chain treats the cut tail.
        rounding: ``"up"`` (``N = ceil(X/dt)``: the event never fires early, the mean
            grows by about half a step) or ``"nearest"`` (``N = max(1, round(X/dt))``:
            no such bias; the grid boundaries are ``(n + 1/2) dt``).
        refine: refine a reduced fit by maximum likelihood (slower: seconds).

    Returns:
        The fit.

    Raises:
        ModelError: if ``delay`` is not a Delay, ``dt`` is not a positive number,
            ``quantile`` is not in ``(0, 1]`` or its quantile is infinite, ``tail`` or
            ``rounding`` is unknown,
            ``max_phases`` is not a positive integer, or the exact chain would need more
            than ``MAX_EXACT_PHASES`` phases and ``max_phases`` is ``None``.
    """
    delay = _check_delay(delay)
    dt = _check_dt(dt)
    if isinstance(quantile, bool) or not isinstance(quantile, int | float) or not (0.0 < quantile <= 1.0):
        raise ModelError(f"fit_dph: quantile must be in (0, 1], got {quantile!r}")
    if max_phases is not None and (
        isinstance(max_phases, bool) or not isinstance(max_phases, int | np.integer) or max_phases < 1
    ):
        raise ModelError(f"fit_dph: max_phases must be a positive integer or None, got {max_phases!r}")
    if tail not in ("geometric", "fold"):
        raise ModelError(f"fit_dph: tail must be 'geometric' or 'fold', got {tail!r}")
    if rounding not in ROUNDING_SHIFT:
        raise ModelError(f"fit_dph: rounding must be 'up' or 'nearest', got {rounding!r}")
    shift = ROUNDING_SHIFT[rounding]
    n_max = _steps_for_quantile(delay, float(quantile), dt, "fit_dph", shift)
    S = _grid_survival(delay, dt, shift)
    m, v, pmf = _discrete_moments(S)
    if tail == "geometric":
        hazards, loop = _geometric_tail_hazards(S, n_max)
    else:
        hazards, loop = np.empty(n_max), False
    n_exact = hazards.size
    if max_phases is None or n_exact <= max_phases:
        if n_exact > MAX_EXACT_PHASES:
            raise ModelError(
                f"fit_dph: the exact chain of {delay.describe()} at dt={dt} s needs {n_exact} phases "
                f"(more than {MAX_EXACT_PHASES}); pass max_phases or use a coarser dt"
            )
        if tail == "geometric":
            exact = DiscretePH.from_hazards(hazards, loop_last=loop)
        else:
            exact = _hazard_chain(_discretised_pmf(delay, dt, n_max, shift))
        return _make_fit(delay, exact, dt, "dph-exact", rounding=rounding)
    ph, note = _moment_dph(m, v, int(max_phases))
    method = "dph-moments"
    if refine:
        ph = _ml_refine(pmf, ph, int(max_phases))
        method = "dph-ml"
    return _make_fit(delay, ph, dt, method, note, rounding)
