"""Phase-type fitting by EM on right-censored samples: mixtures of Erlang branches.

A hyper-Erlang distribution (Thümmler, Buchholz and Telek, "A novel approach for
phase-type fitting with the EM algorithm", IEEE TDSC 2006) is a mixture of ``M`` Erlang
branches; branch ``j`` has ``k_j`` stages at rate ``lam_j`` and weight ``w_j``. Its
*structure* ``(k_1, ..., k_M)`` is discrete and chosen outside EM (here: every structure
with at most ``max_branches`` branches and ``max_phases`` phases in all, compared by a
criterion in :mod:`planner.timing.survival`); for a fixed structure, EM estimates the
weights and rates.

The complete data of one observation are its branch ``J`` and its value ``X``. With
right-censoring, observation ``i`` is either a value ``x_i`` (observed) or a lower bound
``c_i`` (censored: ``X_i > c_i``), as in EMpht (Asmussen, Nerman and Olsson 1996), whose
E-step replaces a censored value by its conditional expectation given the survival.
For an Erlang branch the conditional expectations are closed-form:

* E-step, observed ``x``:  ``r_ij ∝ w_j f_j(x)``, ``E[X | J=j] = x``;
* E-step, censored ``c``:  ``r_ij ∝ w_j S_j(c)``,
  ``E[X | X > c, J=j] = (k_j / lam_j) Q(k_j + 1, lam_j c) / Q(k_j, lam_j c)``
  (``Q`` the regularised upper incomplete gamma: ``S_j(c) = Q(k_j, lam_j c)``);
* M-step: ``w_j = sum_i r_ij / n``, ``lam_j = k_j sum_i r_ij / sum_i r_ij E[X_i | J=j]``.

Delays logged at a resolution ``r`` (a tick: the world fires an event on the first tick
at or after its delay) are interval-censored: the delay lies in ``(x - r, x]``. Then

* E-step, interval ``(a, b]``: ``r_ij ∝ w_j (S_j(a) - S_j(b))``, and
  ``E[X | a < X <= b, J=j] = (k_j / lam_j) D(k_j + 1) / D(k_j)`` with
  ``D(m) = Q(m, lam_j a) - Q(m, lam_j b)``.

The complete-data log-likelihood of an Erlang branch depends on ``x`` only through ``x``
and ``log x`` (the latter without the rate), so this is an exact EM: the censored
log-likelihood ``sum log f(x_i) + sum log S(c_i)`` never decreases from one iteration
to the next (``tests/planner/timing/test_ph_em.py`` checks it on every iteration).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy import special

__all__ = ["ErlangMixtureFit", "censored_loglik", "compress", "em_erlang_mixture", "structures"]

#: Rates and weights are kept away from 0 by these floors (an empty branch stays fit-able).
_MIN_WEIGHT = 1e-12
_MIN_RATE = 1e-300


@dataclass(frozen=True, slots=True)
class ErlangMixtureFit:
    """An Erlang mixture fitted by EM.

    Attributes:
        k: stages per branch.
        weights: branch probabilities (sum 1).
        rates: stage rate per branch (per second); a branch's mean is ``k / rate``.
        loglik: the censored log-likelihood at the fit.
        trace: the log-likelihood of the start and after each iteration (``iterations + 1``
            entries; the last is ``loglik``).
        iterations: how many EM iterations (M-steps) ran.
        converged: whether the relative change fell below the tolerance.
    """

    k: tuple[int, ...]
    weights: tuple[float, ...]
    rates: tuple[float, ...]
    loglik: float
    trace: tuple[float, ...]
    iterations: int
    converged: bool

    @property
    def means(self) -> tuple[float, ...]:
        """Branch means ``k / rate`` in seconds."""
        return tuple(kj / r for kj, r in zip(self.k, self.rates, strict=True))

    @property
    def mean(self) -> float:
        """The mixture's mean in seconds."""
        return float(np.dot(self.weights, self.means))


def structures(max_phases: int, max_branches: int) -> list[tuple[int, ...]]:
    """Every hyper-Erlang structure: non-decreasing ``k`` tuples, ``sum(k) <= max_phases``.

    Args:
        max_phases: the most phases in all (``>= 1``).
        max_branches: the most branches (``>= 1``).

    Returns:
        The structures, fewest phases first.

    Raises:
        ValueError: if a bound is below 1.
    """
    if max_phases < 1 or max_branches < 1:
        raise ValueError(f"structures: max_phases and max_branches must be >= 1, got {max_phases}, {max_branches}")
    out: list[tuple[int, ...]] = []
    for m in range(1, max_branches + 1):
        for ks in itertools.combinations_with_replacement(range(1, max_phases + 1), m):
            if sum(ks) <= max_phases:
                out.append(tuple(ks))
    out.sort(key=lambda ks: (sum(ks), len(ks), ks))
    return out


def _log_pdf(x: np.ndarray, k: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``log f_j(x_i)`` for an Erlang(k_j, lam_j), shape ``(n, M)``."""
    xs = x[:, None]
    return k * np.log(lam) + special.xlogy(k - 1.0, xs) - lam * xs - special.gammaln(k)


def _log_sf(c: np.ndarray, k: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``log S_j(c_i)``, shape ``(n, M)``; computed in the log domain for far tails."""
    z = lam * c[:, None]
    q = special.gammaincc(k, z)
    with np.errstate(divide="ignore"):
        out = np.log(q)
    bad = ~np.isfinite(out)
    if np.any(bad):
        # far tail: log Q(k, z) ~ (k - 1) log z - z - gammaln(k) + log(1 + (k-1)/z)
        kb = np.broadcast_to(k, z.shape)[bad]
        zb = z[bad]
        out[bad] = (kb - 1.0) * np.log(zb) - zb - special.gammaln(kb) + np.log1p((kb - 1.0) / zb)
    return out


def compress(values: np.ndarray, lower: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Distinct values (with their lower bounds) and how often each occurs.

    Delays logged to the tick take few distinct values; every likelihood and E-step
    here is a sum over observations, so it runs over the distinct ones, weighted.

    Returns:
        ``(values, lower, counts)``; ``lower`` is ``None`` when it was.
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    lo = None if lower is None else np.asarray(lower, dtype=np.float64).reshape(-1)
    if v.size == 0:
        return v, lo, np.empty(0)
    order = np.lexsort((v,) if lo is None else (lo, v))
    vs = v[order]
    new = np.r_[True, vs[1:] != vs[:-1]]
    if lo is not None:
        ls = lo[order]
        new |= np.r_[True, ls[1:] != ls[:-1]]
    starts = np.flatnonzero(new)
    counts = np.diff(np.r_[starts, v.size]).astype(np.float64)
    return vs[starts], (None if lo is None else ls[starts]), counts


def _logsumexp_rows(a: np.ndarray) -> np.ndarray:
    """``log sum_j exp(a_ij)`` per row (plain numpy: scipy's is slow on small arrays)."""
    m = a.max(axis=1, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return (m + np.log(np.exp(a - m).sum(axis=1, keepdims=True)))[:, 0]


def _posterior(a: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, float]:
    """Row-normalised ``exp(a)`` (branch responsibilities) and ``sum_i counts_i log sum_j exp(a_ij)``."""
    norm = _logsumexp_rows(a)
    safe = np.where(np.isfinite(norm), norm, 0.0)
    r = np.exp(a - safe[:, None])
    r = np.where(np.isfinite(norm)[:, None], r, 1.0 / a.shape[1])
    return r, float(counts @ norm)


def _tail_mean(c: np.ndarray, k: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``E[X | X > c]`` for each censored ``c`` and branch, shape ``(n, M)``."""
    z = lam * c[:, None]
    num = special.gammaincc(k + 1.0, z)
    den = special.gammaincc(k, z)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(den > 1e-280, num / np.where(den > 0, den, 1.0), np.nan)
    out = (k / lam) * ratio
    # far tail: the remaining stages, about one stage past c (asymptotically memoryless)
    far = ~np.isfinite(out)
    if np.any(far):
        out[far] = (c[:, None] + np.broadcast_to(1.0 / lam, z.shape))[far]
    return np.maximum(out, c[:, None])


def _log_interval(a: np.ndarray, b: np.ndarray, k: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``log(S_j(a) - S_j(b))`` for intervals ``(a_i, b_i]``, shape ``(n, M)``."""
    la, lb = _log_sf(a, k, lam), _log_sf(b, k, lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = la + np.log1p(-np.exp(lb - la))
    # an interval too narrow for the difference: its density times its width
    narrow = ~np.isfinite(out)
    if np.any(narrow):
        mid = 0.5 * (a + b)
        width = np.broadcast_to((b - a)[:, None], out.shape)
        out[narrow] = (_log_pdf(mid, k, lam) + np.log(np.maximum(width, 1e-300)))[narrow]
    return out


def _interval_mean(a: np.ndarray, b: np.ndarray, k: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``E[X | a < X <= b]`` per interval and branch, shape ``(n, M)``."""
    za, zb = lam * a[:, None], lam * b[:, None]
    num = special.gammaincc(k + 1.0, za) - special.gammaincc(k + 1.0, zb)
    den = special.gammaincc(k, za) - special.gammaincc(k, zb)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = (k / lam) * num / den
    lo, hi = a[:, None], b[:, None]
    bad = ~np.isfinite(out) | (den <= 1e-300)
    if np.any(bad):
        out[bad] = np.broadcast_to(0.5 * (lo + hi), out.shape)[bad]
    return np.clip(out, lo, hi)


def censored_loglik(
    observed: np.ndarray,
    censored: np.ndarray,
    k: np.ndarray,
    weights: np.ndarray,
    rates: np.ndarray,
    lower: np.ndarray | None = None,
) -> float:
    """The censored log-likelihood ``sum log f(x) + sum log S(c)`` of an Erlang mixture.

    Args:
        observed: observed delays (seconds, ``> 0``).
        censored: censoring times (seconds, ``>= 0``).
        k, weights, rates: the mixture.
        lower: if given, each observed delay is only known to lie in
            ``(lower[i], observed[i]]`` and contributes ``log(S(lower) - S(observed))``.

    Returns:
        The log-likelihood (``-inf`` if some observation is impossible).
    """
    lw = np.log(np.maximum(np.asarray(weights, dtype=np.float64), _MIN_WEIGHT))
    k = np.asarray(k, dtype=np.float64)
    rates = np.asarray(rates, dtype=np.float64)
    total = 0.0
    if observed.size:
        x, lo, nx = compress(observed, lower)
        dens = _log_pdf(x, k, rates) if lo is None else _log_interval(lo, x, k, rates)
        total += float(nx @ _logsumexp_rows(lw + dens))
    if censored.size:
        c, _, nc = compress(censored)
        total += float(nc @ _logsumexp_rows(lw + _log_sf(c, k, rates)))
    return total


def _start(observed: np.ndarray, censored: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starting weights and rates: branch means at spread quantiles of all durations."""
    m = k.size
    pool = np.concatenate([observed, censored]) if observed.size < 2 else observed
    levels = (np.arange(m) + 0.5) / m
    means = np.maximum(np.quantile(pool, levels), 1e-9 * max(float(pool.max()), 1e-9))
    if m == 1:
        means = np.array([max(float(pool.mean()), 1e-12)])
    return np.full(m, 1.0 / m), k / np.maximum(means, 1e-300)


def em_erlang_mixture(
    observed: np.ndarray,
    censored: np.ndarray,
    k: tuple[int, ...],
    *,
    max_iter: int = 500,
    tol: float = 1e-8,
    start: tuple[np.ndarray, np.ndarray] | None = None,
    lower: np.ndarray | None = None,
) -> ErlangMixtureFit:
    """Fit the weights and rates of an Erlang mixture of structure ``k`` by EM.

    Args:
        observed: observed delays in seconds (``> 0``; at least one).
        censored: right-censoring times in seconds (``>= 0``; may be empty).
        k: the stages of each branch.
        max_iter: the most EM iterations.
        tol: stop when the log-likelihood gains less than ``tol * (1 + |loglik|)``.
        start: starting ``(weights, rates)``; by default branch means at quantiles of
            the observed delays.
        lower: if given, observed delay ``i`` is only known to lie in
            ``(lower[i], observed[i]]`` (delays logged to the tick), ``0 <= lower < observed``.

    Returns:
        The fit, with the log-likelihood after every iteration in ``trace``.

    Raises:
        ValueError: if there is no observed delay, some duration is negative or not
            finite, or ``k`` is empty or holds a stage count below 1.
    """
    x = np.asarray(observed, dtype=np.float64).reshape(-1)
    c = np.asarray(censored, dtype=np.float64).reshape(-1)
    if x.size == 0:
        raise ValueError("em_erlang_mixture: needs at least one observed delay")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(c))) or np.any(x <= 0) or np.any(c < 0):
        raise ValueError("em_erlang_mixture: observed delays must be > 0 and censoring times >= 0, all finite")
    if not k or min(k) < 1:
        raise ValueError(f"em_erlang_mixture: k must be a non-empty tuple of stage counts >= 1, got {k!r}")
    lo = None if lower is None else np.asarray(lower, dtype=np.float64).reshape(-1)
    if lo is not None and (lo.shape != x.shape or np.any(lo < 0) or np.any(lo >= x)):
        raise ValueError("em_erlang_mixture: lower must hold one bound per observed delay, 0 <= lower < observed")
    kk = np.asarray(k, dtype=np.float64)
    w, lam = start if start is not None else _start(x, c, kk)
    w = np.asarray(w, dtype=np.float64).copy()
    lam = np.asarray(lam, dtype=np.float64).copy()
    n = x.size + c.size
    x, lo, nx = compress(x, lo)
    c, _, nc = compress(c)
    trace: list[float] = []
    converged = False
    it = 0
    while True:
        # E-step; its normalisers are the log-likelihood of the current parameters
        lw = np.log(np.maximum(w, _MIN_WEIGHT))
        if lo is None:
            r_obs, ll_obs = _posterior(lw + _log_pdf(x, kk, lam), nx)
            mass = (r_obs * nx[:, None]).T @ x
        else:
            r_obs, ll_obs = _posterior(lw + _log_interval(lo, x, kk, lam), nx)
            mass = nx @ (r_obs * _interval_mean(lo, x, kk, lam))
        resp = nx @ r_obs
        ll = ll_obs
        if c.size:
            r_cen, ll_cen = _posterior(lw + _log_sf(c, kk, lam), nc)
            resp = resp + nc @ r_cen
            mass = mass + nc @ (r_cen * _tail_mean(c, kk, lam))
            ll += ll_cen
        if trace and abs(ll - trace[-1]) <= tol * (1.0 + abs(trace[-1])):
            trace.append(ll)
            converged = True
            break
        trace.append(ll)
        if it == max_iter:
            break
        # M-step
        it += 1
        w = np.maximum(resp / n, _MIN_WEIGHT)
        w = w / w.sum()
        lam = np.where(mass > 0, kk * resp / np.maximum(mass, 1e-300), lam)
        lam = np.maximum(lam, _MIN_RATE)
    return ErlangMixtureFit(
        k=tuple(int(v) for v in k),
        weights=tuple(float(v) for v in w),
        rates=tuple(float(v) for v in lam),
        loglik=float(trace[-1]),
        trace=tuple(trace),
        iterations=it,
        converged=converged,
    )
