"""The candidate families of :mod:`planner.timing.survival` and their censored likelihoods.

Each family is a :class:`Family`: a parametrisation by an unconstrained vector ``theta``
(logs of positive parameters, logits of weights), the log-density and log-survival
at ``theta``, a starting point, the mean, and how ``theta`` reads as named parameters.
:func:`fit_family` maximises the right-censored log-likelihood

    ``l(theta) = sum_{observed} log f(x_i; theta) + sum_{censored} log S(c_i; theta)``

by Nelder–Mead from the family's start (the exponential in closed form; the phase-type
family by EM over structures, :mod:`planner.timing.ph_em`; the empirical family is the
Kaplan–Meier curve itself, see :class:`EmpiricalCurve`). Nothing here knows of
scenarios or logs: inputs are arrays of seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special, stats

from planner.timing.ph_em import censored_loglik, compress, em_erlang_mixture, structures

__all__ = [
    "FAMILIES",
    "PARAMETRIC",
    "EmpiricalCurve",
    "Family",
    "FamilyFit",
    "fit_empirical",
    "fit_family",
    "fit_phase_type",
    "fit_structure",
    "phase_type_family",
]


@dataclass(frozen=True, slots=True)
class Family:
    """A parametric family in an unconstrained parametrisation ``theta``.

    Attributes:
        name: the family's name (``DelayFit.family``).
        logpdf: ``(x, theta) -> log f(x)`` for observed delays ``x > 0``.
        logsf: ``(c, theta) -> log S(c)`` for censoring times ``c >= 0``.
        start: ``(observed, censored) -> theta0``, a starting point.
        mean: ``theta -> E[X]`` in seconds.
        params: ``theta -> {name: value}`` (the DelayFit's ``params``).
        total: ``(theta, observed, censored, lower) -> log-likelihood`` where the family has a
            more robust one than summing ``logpdf`` and ``logsf``, else ``None``.
    """

    name: str
    logpdf: Callable[[np.ndarray, np.ndarray], np.ndarray]
    logsf: Callable[[np.ndarray, np.ndarray], np.ndarray]
    start: Callable[[np.ndarray, np.ndarray], np.ndarray]
    mean: Callable[[np.ndarray], float]
    params: Callable[[np.ndarray], dict[str, float | list[float]]]
    total: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None], float] | None = None

    def loglik(
        self, theta: np.ndarray, observed: np.ndarray, censored: np.ndarray, lower: np.ndarray | None = None
    ) -> float:
        """The censored log-likelihood at ``theta`` (``-inf`` where it is not finite).

        With ``lower``, observed delay ``i`` is only known to lie in ``(lower[i], observed[i]]``
        and contributes ``log(S(lower) - S(observed))`` instead of ``log f(observed)``.
        """
        try:
            with np.errstate(all="ignore"):
                if self.total is not None:
                    total = self.total(theta, observed, censored, lower)
                else:
                    total = 0.0
                    if observed.size:
                        x, lo, nx = compress(observed, lower)
                        dens = self.logpdf(x, theta) if lo is None else self._log_interval(theta, lo, x)
                        total = float(nx @ dens)
                    if censored.size:
                        c, _, nc = compress(censored)
                        total += float(nc @ self.logsf(c, theta))
        except (OverflowError, ValueError, ZeroDivisionError):  # parameters far outside the data's range
            return -math.inf
        return total if math.isfinite(total) else -math.inf

    def _log_interval(self, theta: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``log(S(a) - S(b))``, or ``log f(mid) + log(b - a)`` where the difference underflows."""
        la, lb = self.logsf(a, theta), self.logsf(b, theta)
        out = la + np.log1p(-np.exp(lb - la))
        narrow = ~np.isfinite(out)
        if np.any(narrow):
            mid = 0.5 * (a + b)
            out = np.where(narrow, self.logpdf(mid, theta) + np.log(np.maximum(b - a, 1e-300)), out)
        return out


@dataclass(frozen=True, slots=True)
class FamilyFit:
    """A maximum-likelihood fit of one family: where it is and how high.

    Attributes:
        family: the family (its likelihood is what the uncertainty is computed from).
        theta: the unconstrained parameters at the maximum.
        loglik: the censored log-likelihood there.
        n_params: the number of free parameters (for AIC).
    """

    family: Family
    theta: np.ndarray
    loglik: float
    n_params: int


# --------------------------------------------------------------------------- parametric
def _log_mean_start(x: np.ndarray, c: np.ndarray) -> float:
    """The exponential's MLE mean, ``sum(durations) / n_observed``."""
    return math.log(max((float(x.sum()) + float(c.sum())) / max(x.size, 1), 1e-12))


def _exp_logpdf(x: np.ndarray, th: np.ndarray) -> np.ndarray:
    return -th[0] - x / math.exp(th[0])


def _exp_logsf(c: np.ndarray, th: np.ndarray) -> np.ndarray:
    return -c / math.exp(th[0])


def _logn_logpdf(x: np.ndarray, th: np.ndarray) -> np.ndarray:
    lx = np.log(x)
    return stats.norm.logpdf(lx, th[0], math.exp(th[1])) - lx


def _logn_logsf(c: np.ndarray, th: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return stats.norm.logsf(np.log(c), th[0], math.exp(th[1]))


def _logn_start(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    lx = np.log(x)
    sd = float(lx.std()) if x.size > 1 else 0.5
    return np.array([float(lx.mean()), math.log(max(sd, 1e-3))])


def _logn_params(th: np.ndarray) -> dict[str, float | list[float]]:
    mu, sigma = float(th[0]), math.exp(th[1])
    return {"mu": mu, "sigma": sigma}


def _logn_mean(th: np.ndarray) -> float:
    return math.exp(th[0] + 0.5 * math.exp(2.0 * th[1]))


def _gamma_logpdf(x: np.ndarray, th: np.ndarray) -> np.ndarray:
    a, s = math.exp(th[0]), math.exp(th[1])
    return (a - 1.0) * np.log(x) - x / s - special.gammaln(a) - a * th[1]


def _gamma_logsf(c: np.ndarray, th: np.ndarray) -> np.ndarray:
    return stats.gamma.logsf(c, a=math.exp(th[0]), scale=math.exp(th[1]))


def _moments_start(x: np.ndarray) -> tuple[float, float]:
    m = float(x.mean())
    cv = float(x.std() / m) if x.size > 1 and m > 0 else 1.0
    return max(m, 1e-12), min(max(cv, 0.05), 10.0)


def _gamma_start(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    m, cv = _moments_start(x)
    a = 1.0 / (cv * cv)
    return np.array([math.log(a), math.log(m / a)])


def _shape_scale(th: np.ndarray) -> dict[str, float | list[float]]:
    return {"shape": math.exp(th[0]), "scale": math.exp(th[1])}


def _weib_logpdf(x: np.ndarray, th: np.ndarray) -> np.ndarray:
    k, lam = math.exp(th[0]), math.exp(th[1])
    z = x / lam
    return th[0] - th[1] + (k - 1.0) * np.log(z) - z**k


def _weib_logsf(c: np.ndarray, th: np.ndarray) -> np.ndarray:
    return -((c / math.exp(th[1])) ** math.exp(th[0]))


def _weib_start(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    m, cv = _moments_start(x)
    k = min(max(cv**-1.086, 0.1), 50.0)  # Justus' approximation
    return np.array([math.log(k), math.log(m / math.gamma(1.0 + 1.0 / k))])


PARAMETRIC: dict[str, Family] = {
    "exponential": Family(
        "exponential",
        _exp_logpdf,
        _exp_logsf,
        lambda x, c: np.array([_log_mean_start(x, c)]),
        lambda th: math.exp(th[0]),
        lambda th: {"mean": math.exp(th[0])},
    ),
    "lognormal": Family("lognormal", _logn_logpdf, _logn_logsf, _logn_start, _logn_mean, _logn_params),
    "gamma": Family(
        "gamma",
        _gamma_logpdf,
        _gamma_logsf,
        _gamma_start,
        lambda th: math.exp(th[0] + th[1]),
        _shape_scale,
    ),
    "weibull": Family(
        "weibull",
        _weib_logpdf,
        _weib_logsf,
        _weib_start,
        lambda th: math.exp(th[1]) * math.gamma(1.0 + math.exp(-th[0])),
        _shape_scale,
    ),
}


def fit_family(
    family: Family, observed: np.ndarray, censored: np.ndarray, lower: np.ndarray | None = None
) -> FamilyFit | None:
    """Maximise a parametric family's censored log-likelihood.

    The exponential is closed-form (mean = total time / number observed); the others
    start at the family's moment estimate from the observed delays and are polished by
    Nelder–Mead in the unconstrained parameters.

    Args:
        family: one of :data:`PARAMETRIC`.
        observed: observed delays (seconds, ``> 0``).
        censored: censoring times (seconds, ``>= 0``).
        lower: lower bounds of interval-observed delays (see :meth:`Family.loglik`), or ``None``.

    Returns:
        The fit, or ``None`` if the likelihood has no finite maximum (for example all
        observed delays equal, where a two-parameter family degenerates).
    """
    theta0 = family.start(observed, censored)
    if family.name == "exponential" and lower is None:
        ll = family.loglik(theta0, observed, censored)
        return FamilyFit(family, theta0, ll, 1) if math.isfinite(ll) else None

    def nll(th: np.ndarray) -> float:
        ll = family.loglik(th, observed, censored, lower)
        return -ll if math.isfinite(ll) else 1e300

    best = optimize.minimize(
        nll, theta0, method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-11, "maxiter": 4000}
    )
    best = optimize.minimize(
        nll, best.x, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000}
    )
    theta = np.asarray(best.x, dtype=np.float64)
    ll = family.loglik(theta, observed, censored, lower)
    if not math.isfinite(ll) or np.any(np.abs(theta) > 50.0):
        return None
    try:
        mean = family.mean(theta)
    except (OverflowError, ValueError, ZeroDivisionError):
        return None
    if not (math.isfinite(mean) and mean > 0.0):
        return None
    return FamilyFit(family, theta, ll, theta.size)


# --------------------------------------------------------------------------- phase type
def _softmax_weights(th: np.ndarray, m: int) -> np.ndarray:
    z = np.concatenate([[0.0], th[: m - 1]])
    z = np.exp(z - z.max())
    return z / z.sum()


def phase_type_family(k: tuple[int, ...]) -> Family:
    """The Erlang mixture of structure ``k`` as a :class:`Family`.

    ``theta`` holds ``M - 1`` weight logits (the first branch's is 0) then ``M`` log
    stage rates.
    """
    m = len(k)
    kk = np.asarray(k, dtype=np.float64)

    def split(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _softmax_weights(th, m), np.exp(th[m - 1 :])

    def logpdf(x: np.ndarray, th: np.ndarray) -> np.ndarray:
        w, lam = split(th)
        return np.log((w * stats.gamma.pdf(x[:, None], a=kk, scale=1.0 / lam)).sum(axis=1))

    def logsf(c: np.ndarray, th: np.ndarray) -> np.ndarray:
        w, lam = split(th)
        return np.log((w * special.gammaincc(kk, lam * c[:, None])).sum(axis=1))

    def mean(th: np.ndarray) -> float:
        w, lam = split(th)
        return float(np.dot(w, kk / lam))

    def params(th: np.ndarray) -> dict[str, float | list[float]]:
        w, lam = split(th)
        return {"weights": [float(v) for v in w], "k": [float(v) for v in k], "means": [float(v) for v in kk / lam]}

    def start(x: np.ndarray, c: np.ndarray) -> np.ndarray:  # pragma: no cover - EM supplies theta
        raise NotImplementedError

    def total(th: np.ndarray, observed: np.ndarray, censored: np.ndarray, lower: np.ndarray | None) -> float:
        w, lam = split(th)
        return censored_loglik(observed, censored, kk, w, lam, lower)  # log domain: safe in far tails

    return Family("phase_type", logpdf, logsf, start, mean, params, total)


def _theta_of(fit_w: tuple[float, ...], fit_rates: tuple[float, ...]) -> np.ndarray:
    w = np.maximum(np.asarray(fit_w), 1e-300)
    return np.concatenate([np.log(w[1:] / w[0]), np.log(np.asarray(fit_rates))])


def fit_structure(
    observed: np.ndarray, censored: np.ndarray, k: tuple[int, ...], lower: np.ndarray | None = None
) -> FamilyFit:
    """The Erlang mixture of structure ``k`` fitted by EM.

    ``n_params = 3 M - 1`` for ``M`` branches: ``M - 1`` weights, ``M`` rates and the
    ``M`` stage counts, which are chosen from the data too (a single Erlang counts as
    two parameters, like the gamma it is a special case of). Counting the stage counts
    keeps the search over structures from beating the nested exponential on
    exponential data by chance.
    """
    em = em_erlang_mixture(observed, censored, k, max_iter=300, tol=1e-8, lower=lower)
    return FamilyFit(phase_type_family(k), _theta_of(em.weights, em.rates), em.loglik, 3 * len(k) - 1)


def fit_phase_type(
    observed: np.ndarray,
    censored: np.ndarray,
    *,
    max_phases: int = 8,
    max_branches: int = 2,
    min_phases: int = 1,
    score: Callable[[FamilyFit], float] | None = None,
    lower: np.ndarray | None = None,
) -> FamilyFit:
    """Fit Erlang mixtures by EM for every structure and keep the best by ``score``.

    Args:
        observed: observed delays (seconds, ``> 0``; at least one).
        censored: censoring times (seconds, ``>= 0``).
        max_phases: the most phases in all of a structure.
        max_branches: the most branches.
        min_phases: the fewest phases (2 leaves out the single exponential phase, when
            the exponential family is a candidate of its own).
        score: higher is better; by default minus AIC, ``2 * loglik - 2 * n_params``.
        lower: lower bounds of interval-observed delays, or ``None``.

    Returns:
        The best structure's fit (``n_params = 3 M - 1``, see :func:`fit_structure`).
    """
    best: FamilyFit | None = None
    best_score = -math.inf
    for k in structures(max_phases, max_branches):
        if sum(k) < min_phases:
            continue
        fit = fit_structure(observed, censored, k, lower)
        if not math.isfinite(fit.loglik):
            continue
        s = score(fit) if score is not None else 2.0 * fit.loglik - 2.0 * fit.n_params
        if s > best_score:
            best, best_score = fit, s
    if best is None:
        raise ValueError("fit_phase_type: no structure has a finite likelihood")
    return best


# --------------------------------------------------------------------------- empirical
@dataclass(frozen=True, slots=True)
class EmpiricalCurve:
    """The Kaplan–Meier curve as a distribution: piecewise linear, then a tail.

    ``S`` falls linearly from ``surv[i-1]`` at ``times[i-1]`` to ``surv[i]`` at
    ``times[i]`` (``times[0] = 0``, ``surv[0] = 1``; the knots are made by
    :func:`fit_empirical`, each KM jump spread over a window around its event time), so
    it has a density. If the curve ends above 0 (the longest delays were censored), the
    remaining mass ``surv[-1]`` leaves exponentially with the sample's exponential mean
    ``tail_mean``.
    """

    times: np.ndarray
    surv: np.ndarray
    tail_mean: float

    def sf(self, t: np.ndarray) -> np.ndarray:
        """Survival at each ``t`` (seconds)."""
        t = np.asarray(t, dtype=np.float64)
        inside = np.interp(t, self.times, self.surv)
        tail = self.surv[-1] * np.exp(-(t - self.times[-1]) / self.tail_mean)
        return np.where(t <= self.times[-1], inside, tail)

    def logpdf(self, x: np.ndarray) -> np.ndarray:
        """Log-density at each observed ``x`` (``-inf`` past the end when no tail is left)."""
        x = np.asarray(x, dtype=np.float64)
        i = np.clip(np.searchsorted(self.times, x, side="left"), 1, self.times.size - 1)
        dens = (self.surv[i - 1] - self.surv[i]) / (self.times[i] - self.times[i - 1])
        tail = self.surv[-1] / self.tail_mean * np.exp(-(x - self.times[-1]) / self.tail_mean)
        with np.errstate(divide="ignore"):
            return np.log(np.where(x <= self.times[-1], dens, tail))

    def mean(self) -> float:
        """``integral of S``: trapezoids under the curve plus the tail's ``surv[-1] * tail_mean``."""
        area = float(np.sum(0.5 * (self.surv[1:] + self.surv[:-1]) * np.diff(self.times)))
        return area + float(self.surv[-1]) * self.tail_mean

    def quantiles(self, count: int) -> np.ndarray:
        """``count`` equally weighted points at the levels ``(i + 1/2) / count`` of the curve."""
        levels = (np.arange(count) + 0.5) / count
        target = 1.0 - levels
        # inside the curve: invert the linear pieces (surv is non-increasing)
        s_rev, t_rev = self.surv[::-1], self.times[::-1]
        inside = np.interp(target, s_rev, t_rev)
        end = float(self.surv[-1])
        with np.errstate(divide="ignore", invalid="ignore"):
            tail = self.times[-1] + self.tail_mean * np.log(end / np.maximum(target, 1e-300))
        return np.where(target >= end, inside, tail)

    def loglik(self, observed: np.ndarray, censored: np.ndarray, lower: np.ndarray | None = None) -> float:
        """The censored log-likelihood of a sample under the curve (``lower``: see :meth:`Family.loglik`)."""
        with np.errstate(divide="ignore"):
            if lower is None:
                obs = float(np.sum(self.logpdf(observed)))
            else:
                obs = float(np.sum(np.log(np.clip(self.sf(lower) - self.sf(observed), 0.0, None))))
            total = obs + float(np.sum(np.log(self.sf(censored))))
        return total if math.isfinite(total) else -math.inf


def fit_empirical(
    km_times: np.ndarray, km_surv: np.ndarray, tail_mean: float, resolution: float = 0.0
) -> EmpiricalCurve:
    """The :class:`EmpiricalCurve` of a Kaplan–Meier curve (event times and survival after each).

    Without a ``resolution``, the KM jump at ``t_i`` is spread evenly over the window
    between the midpoints to its neighbours (the first window as wide on the left as on
    the right, from 0 at the least; the last as wide on the right as on the left), so the
    curve keeps the KM curve's mean instead of moving every jump half a gap earlier.
    With a ``resolution`` ``r > 0`` (delays logged to the tick: the delay behind an event
    time ``t_i`` lies in ``(t_i - r, t_i]``), the jump is spread over that window.
    """
    t = np.asarray(km_times, dtype=np.float64)
    sv = np.asarray(km_surv, dtype=np.float64)
    if resolution > 0.0:
        xs, ys = [0.0], [1.0]
        prev = 1.0
        for ti, si in zip(t, sv, strict=True):
            start = max(float(ti) - resolution, xs[-1])
            if start > xs[-1] + 1e-12 * max(1.0, float(ti)):
                xs.append(start)
                ys.append(prev)
            xs.append(max(float(ti), xs[-1] + 1e-12))
            ys.append(float(si))
            prev = float(si)
        return EmpiricalCurve(np.array(xs), np.array(ys), max(float(tail_mean), 1e-12))
    if t.size == 1:
        half = 0.5 * max(float(t[0]), 1e-12)
        knots = np.array([t[0] - half, t[0] + half])
    else:
        mids = 0.5 * (t[1:] + t[:-1])
        knots = np.concatenate([[t[0] - (mids[0] - t[0])], mids, [t[-1] + (t[-1] - mids[-1])]])
    knots[0] = max(float(knots[0]), 0.0)
    surv = np.concatenate([[1.0], sv])
    if knots[0] > 0.0:
        knots = np.concatenate([[0.0], knots])
        surv = np.concatenate([[1.0], surv])
    if knots[1] <= knots[0]:  # a zero-width first window (an event at time 0)
        knots[1] = knots[0] + 1e-12
    return EmpiricalCurve(knots, surv, max(float(tail_mean), 1e-12))


#: Every family :func:`planner.timing.survival.fit_candidates` tries by default.
FAMILIES: tuple[str, ...] = ("empirical", "exponential", "lognormal", "gamma", "weibull", "phase_type")
