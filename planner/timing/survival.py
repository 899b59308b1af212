"""Delays from data: fit how long a person takes, from right-censored samples.

A :class:`DelaySample` holds durations (seconds from the moment an event was enabled
to the moment it fired, or to the moment it stopped being watched) and which of them
were observed to fire; the others are right-censored (the episode ended, the event was
disabled first). This module answers, with nothing but numpy and scipy:

* :func:`kaplan_meier` — the nonparametric survival curve;
* :func:`fit_candidates` — maximum-likelihood fits of every candidate family with the
  censored log-likelihood ``sum log f(observed) + sum log S(censored)``: ``exponential``,
  ``lognormal``, ``gamma``, ``weibull``, ``phase_type`` (an Erlang mixture fitted by EM,
  its structure chosen by the same criterion, :mod:`planner.timing.ph_em`) and
  ``empirical`` (the Kaplan–Meier curve, each step spread over a window around its
  event time); each
  :class:`DelayFit` carries its log-likelihood, AIC, held-out log-likelihood (on a seeded
  split), its Kaplan–Meier distance and a 95 % interval on its mean;
* :func:`fit_delay` — the best of them by AIC or held-out log-likelihood, or
  :class:`InsufficientData` when too few delays were observed to fire.

:meth:`DelayFit.delay_spec` writes a fit in the scenario language's delay syntax (a
phase-type fit is ``{dist: mixture, weights, of: [{dist: erlang, k, mean}, ...]}``, a delay the
scenario loader, the compiler and the world's sampler all understand), and
:meth:`DelayFit.delay` builds the :mod:`planner.timing.delays` delay directly.

Contract with ``comity fit`` and the population bench (see the issue-12 notes): the
names ``DelaySample``, ``DelayFit`` (``family, params, loglik, aic, heldout_loglik, n,
n_censored, km_distance, delay_spec()``), ``kaplan_meier``, ``fit_candidates``,
``fit_delay`` and ``InsufficientData`` are as agreed. Extensions: ``DelaySample`` has an
optional ``resolution`` (default 0: exact times); ``DelayFit`` also has
``mean``, ``mean_ci``, ``n_params`` and ``delay()``, ``sf()``, ``describe()``,
``report()``; ``fit_candidates`` and ``fit_delay`` also take ``select``,
``holdout``, ``max_phases`` and ``max_branches``. One difference from the first sketch
of the contract: the phase-type spec gives branch ``means`` (durations, like every time
in the scenario language) instead of ``rates``.

Uncertainty: ``mean_ci`` is the 95 % observed-information interval of the mean (the
inverse Hessian of the censored log-likelihood at the maximum, carried to ``log mean``
by the delta method, so the interval is positive); for the empirical curve it is
Greenwood's variance of the Kaplan–Meier mean. ``None`` where the Hessian is not
positive definite (a fit on the edge of its parameter space).

Delays read from logs are known to the tick: give ``DelaySample(..., resolution=1 /
tick_hz)`` and an observed duration ``d`` enters every likelihood (and the EM) as the
interval ``(d - r, d]`` (the world fires an event on the first tick at or after its
delay), which removes the ``r / 2`` bias of reading ``d`` as exact. Zero durations
without a resolution have no log-density under the continuous families; they are moved
up to half the smallest positive duration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from planner.timing.survival_families import (
    FAMILIES,
    PARAMETRIC,
    EmpiricalCurve,
    FamilyFit,
    fit_empirical,
    fit_family,
    fit_phase_type,
    fit_structure,
)

__all__ = [
    "FAMILIES",
    "DelayFit",
    "DelaySample",
    "InsufficientData",
    "fit_candidates",
    "fit_delay",
    "kaplan_meier",
    "km_distance",
]

#: The selection criteria of :func:`fit_candidates` and :func:`fit_delay`.
SELECTIONS = ("aic", "heldout")
#: Two-sided 95 % normal quantile.
_Z95 = 1.959963984540054
#: How many equally weighted points an empirical fit's delay spec holds at most.
_EMPIRICAL_POINTS = 200


class InsufficientData(ValueError):
    """Too few delays were observed to fire for a fit.

    Attributes:
        n: the number of delays in the sample (observed and censored).
        n_observed: how many of them were observed to fire.
        min_observed: how many observed delays the fit needs.
    """

    def __init__(self, n: int, n_observed: int, min_observed: int) -> None:
        self.n = n
        self.n_observed = n_observed
        self.min_observed = min_observed
        super().__init__(
            f"too few observed delays to fit: {n_observed} of n={n} fired "
            f"({n - n_observed} censored); need at least min_observed={min_observed}"
        )


@dataclass(frozen=True, slots=True)
class DelaySample:
    """Durations of one event and whether each was observed to fire.

    Attributes:
        durations: seconds from enabled to fired (or to censoring), finite and ``>= 0``.
        observed: ``True`` where the event fired, ``False`` where the duration is
            right-censored (the delay is longer than recorded).
        resolution: the clock's resolution in seconds, ``0`` (the default) for exact
            times. With ``r > 0`` (delays read from logs in ticks, ``r = 1 / tick_hz``:
            the world fires an event on the first tick at or after its delay), an
            observed duration ``d`` says the delay lay in ``(d - r, d]`` and enters the
            likelihood as ``log(S(d - r) - S(d))``; a censored one still says ``> d``.
            Without it, such data fit a delay about ``r / 2`` too long.

    Raises:
        ValueError: if the arrays are not one-dimensional and of one length, a
            duration is negative or not finite (the message names the index), or the
            resolution is negative or not finite.
    """

    durations: np.ndarray
    observed: np.ndarray
    resolution: float = 0.0

    def __post_init__(self) -> None:
        d = np.asarray(self.durations, dtype=np.float64)
        o = np.asarray(self.observed)
        if d.ndim != 1 or o.ndim != 1 or d.shape != o.shape:
            raise ValueError(
                f"DelaySample: durations and observed must be 1-D of one length, got shapes {d.shape} and {o.shape}"
            )
        if o.dtype != np.bool_:
            if not np.all(np.isin(o, (0, 1))):
                raise ValueError("DelaySample: observed must hold booleans (True = fired, False = censored)")
            o = o.astype(bool)
        bad = np.flatnonzero(~np.isfinite(d) | (d < 0.0))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"DelaySample: durations[{i}] = {float(d[i])!r} must be a finite number of seconds >= 0")
        r = self.resolution
        if isinstance(r, bool) or not isinstance(r, int | float | np.floating) or not (0.0 <= float(r) < math.inf):
            raise ValueError(f"DelaySample: resolution must be a finite number of seconds >= 0, got {r!r}")
        object.__setattr__(self, "durations", d)
        object.__setattr__(self, "observed", o)
        object.__setattr__(self, "resolution", float(r))

    @property
    def n(self) -> int:
        """The number of delays."""
        return int(self.durations.size)

    @property
    def n_observed(self) -> int:
        """How many fired."""
        return int(self.observed.sum())

    @property
    def n_censored(self) -> int:
        """How many are right-censored."""
        return self.n - self.n_observed

    def split(self) -> tuple[np.ndarray, np.ndarray]:
        """``(observed delays, censoring times)`` with zeros moved to half the smallest positive duration."""
        d = self.durations
        positive = d[d > 0.0]
        floor = 0.5 * float(positive.min()) if positive.size else 1e-9
        if self.resolution > 0.0:
            floor = min(floor, 0.5 * self.resolution)
        x = np.maximum(d[self.observed], floor)
        return x, d[~self.observed]

    def lower(self) -> np.ndarray | None:
        """Lower bounds ``max(d - resolution, 0)`` of the observed delays of :meth:`split`, or ``None``."""
        if self.resolution <= 0.0:
            return None
        x, _ = self.split()
        return np.maximum(x - self.resolution, 0.0)

    def subset(self, index: np.ndarray) -> DelaySample:
        """The sample restricted to ``index`` (an index array or a boolean mask)."""
        return DelaySample(self.durations[index], self.observed[index], self.resolution)


# --------------------------------------------------------------------------- Kaplan–Meier
def _km_table(sample: DelaySample) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Distinct event times, survival after each, deaths and number at risk there."""
    d = sample.durations
    order = np.argsort(d, kind="stable")
    ds, os_ = d[order], sample.observed[order]
    times = np.unique(ds[os_])
    if times.size == 0:
        empty = np.empty(0)
        return empty, empty, empty, empty
    # at risk at t: durations >= t (an event and a censoring at the same t: the event first)
    at_risk = ds.size - np.searchsorted(ds, times, side="left")
    deaths = np.searchsorted(ds[os_], times, side="right") - np.searchsorted(ds[os_], times, side="left")
    surv = np.cumprod(1.0 - deaths / at_risk)
    return times, surv, deaths.astype(np.float64), at_risk.astype(np.float64)


def kaplan_meier(sample: DelaySample) -> tuple[np.ndarray, np.ndarray]:
    """The Kaplan–Meier estimate of the survival ``P(X > t)``.

    At an event time ``t_i`` with ``d_i`` events among ``n_i`` delays still at risk
    (durations ``>= t_i``; a censoring tied with an event counts as at risk),
    ``S(t_i) = prod_{j <= i} (1 - d_j / n_j)``; ``S`` is constant between event times.

    Args:
        sample: the delays.

    Returns:
        ``(times, survival)``: the distinct observed delays, increasing, and the survival
        just after each (both empty when nothing was observed).
    """
    times, surv, _, _ = _km_table(sample)
    return times, surv


def _km_mean_ci(sample: DelaySample, curve: EmpiricalCurve) -> tuple[float, float] | None:
    """Greenwood's 95 % interval on the mean of the empirical curve (on ``log mean``)."""
    times, surv, deaths, at_risk = _km_table(sample)
    if times.size < 2:
        return None
    # area under the step curve from each event time to the end, plus the tail
    pieces = np.append(np.diff(times) * surv[:-1], 0.0)
    after = np.cumsum(pieces[::-1])[::-1] + surv[-1] * curve.tail_mean
    keep = at_risk > deaths
    var = float(np.sum(after[keep] ** 2 * deaths[keep] / (at_risk[keep] * (at_risk[keep] - deaths[keep]))))
    return _log_interval(curve.mean(), math.sqrt(var) / curve.mean())


def _log_interval(mean: float, se_log: float) -> tuple[float, float] | None:
    if not (math.isfinite(se_log) and se_log >= 0.0 and mean > 0.0):
        return None
    return (mean * math.exp(-_Z95 * se_log), mean * math.exp(_Z95 * se_log))


# --------------------------------------------------------------------------- DelayFit
def _seconds(x: float) -> str:
    return f"{float(x):.10g} s"


@dataclass(frozen=True, slots=True)
class DelayFit:
    """One fitted delay distribution and how well it fits.

    Attributes:
        family: ``"empirical"``, ``"exponential"``, ``"lognormal"``, ``"gamma"``,
            ``"weibull"`` or ``"phase_type"``.
        params: the fitted parameters in seconds: exponential ``mean``; lognormal
            ``mu``, ``sigma`` (of ``log`` seconds); gamma and weibull ``shape``,
            ``scale``; phase_type ``weights``, ``k``, ``means`` (lists, one per Erlang
            branch); empirical ``samples`` (equally weighted points of the curve),
            ``times`` and ``survival`` (the curve) and ``tail_mean``.
        loglik: the censored log-likelihood on the whole sample.
        aic: ``2 n_params - 2 loglik``.
        heldout_loglik: the censored log-likelihood of the held-out part of a seeded
            split under the same family fitted to the rest, or ``None`` without a split.
        n: delays in the sample.
        n_censored: how many were censored.
        km_distance: ``sup_t |KM(t) - (1 - F(t))|`` over ``[0, last observed delay]``
            (at each event time, from both sides of the Kaplan–Meier step).
        mean: the fit's mean delay in seconds.
        mean_ci: a 95 % interval on the mean (see the module docstring), or ``None``.
        n_params: the number of free parameters (for the empirical curve, its steps).
    """

    family: str
    params: dict[str, float | list[float]]
    loglik: float
    aic: float
    heldout_loglik: float | None
    n: int
    n_censored: int
    km_distance: float
    mean: float = math.nan
    mean_ci: tuple[float, float] | None = None
    n_params: int = 0
    _curve: Any = field(default=None, repr=False, compare=False)

    def delay_spec(self) -> dict[str, Any]:
        """The fit in the scenario language's delay syntax (durations as ``"<seconds> s"``).

        Returns:
            e.g. ``{"dist": "lognormal", "mean": "5.02 s", "cv": 0.71}``,
            ``{"dist": "gamma", "shape": 2.1, "scale": "1.4 s"}``,
            ``{"dist": "mixture", "weights": [0.3, 0.7], "of": [{"dist": "erlang", "k": 1, "mean": "1 s"}, ...]}``
            or ``{"dist": "empirical", "samples": ["0.8 s", ...]}``.
        """
        p = self.params
        if self.family == "exponential":
            return {"dist": "exponential", "mean": _seconds(p["mean"])}  # type: ignore[arg-type]
        if self.family == "lognormal":
            mu, sigma = float(p["mu"]), float(p["sigma"])  # type: ignore[arg-type]
            mean = math.exp(mu + 0.5 * sigma * sigma)
            return {
                "dist": "lognormal",
                "mean": _seconds(mean),
                "cv": float(f"{math.sqrt(math.expm1(sigma * sigma)):.10g}"),
            }
        if self.family in ("gamma", "weibull"):
            return {"dist": self.family, "shape": float(f"{p['shape']:.10g}"), "scale": _seconds(p["scale"])}  # type: ignore[arg-type]
        if self.family == "phase_type":
            ks, means, weights = (cast("Sequence[float]", p[key]) for key in ("k", "means", "weights"))
            branches = zip(ks, means, strict=True)
            return {
                "dist": "mixture",
                "weights": [float(f"{w:.10g}") for w in weights],
                "of": [{"dist": "erlang", "k": int(k), "mean": _seconds(m)} for k, m in branches],
            }
        if self.family == "empirical":
            return {"dist": "empirical", "samples": [_seconds(x) for x in p["samples"]]}  # type: ignore[union-attr]
        raise ValueError(f"DelayFit.delay_spec: unknown family {self.family!r}")  # pragma: no cover

    def delay(self) -> Any:
        """The fit as a :class:`planner.timing.delays.Delay` (what the spec loads as).

        Raises:
            planner.core.errors.ModelError: if the parameters do not make a valid delay.
        """
        from planner.timing.delays import Empirical, Exponential, Gamma, LogNormal, Weibull, erlang_mixture

        p = self.params
        if self.family == "exponential":
            return Exponential(float(p["mean"]))  # type: ignore[arg-type]
        if self.family == "lognormal":
            return LogNormal(float(p["mu"]), float(p["sigma"]))  # type: ignore[arg-type]
        if self.family == "gamma":
            return Gamma(float(p["shape"]), float(p["scale"]))  # type: ignore[arg-type]
        if self.family == "weibull":
            return Weibull(float(p["shape"]), float(p["scale"]))  # type: ignore[arg-type]
        if self.family == "phase_type":
            return erlang_mixture(p["weights"], p["k"], p["means"])
        return Empirical(tuple(float(x) for x in p["samples"]))  # type: ignore[union-attr]

    def sf(self, t: object) -> np.ndarray:
        """The fitted survival ``P(X > t)`` at each ``t`` (seconds)."""
        t = np.asarray(t, dtype=np.float64)
        if self.family == "empirical" and isinstance(self._curve, EmpiricalCurve):
            return self._curve.sf(t)
        return np.asarray(self.delay().sf(t), dtype=np.float64)

    def describe(self) -> str:
        """One line: family, mean with its interval, n, censored, AIC and KM distance."""
        ci = f" (95% {self.mean_ci[0]:.3g}-{self.mean_ci[1]:.3g} s)" if self.mean_ci else ""
        return (
            f"{self.family}: mean {self.mean:.4g} s{ci}, n={self.n} ({self.n_censored} censored), "
            f"AIC {self.aic:.1f}, KM distance {self.km_distance:.3f}"
        )

    def report(self) -> dict[str, Any]:
        """A JSON-ready summary: every field, the delay spec, and the interval as a list."""
        params = {k: (list(v) if isinstance(v, list | tuple) else float(v)) for k, v in self.params.items()}
        if self.family == "empirical":
            params = {"tail_mean": params.get("tail_mean"), "points": len(self.params.get("samples", []))}  # type: ignore[arg-type,dict-item]

        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "family": self.family,
            "params": params,
            "spec": self.delay_spec(),
            "loglik": num(self.loglik),
            "aic": num(self.aic),
            "heldout_loglik": num(self.heldout_loglik),
            "n": self.n,
            "n_censored": self.n_censored,
            "km_distance": num(self.km_distance),
            "mean": num(self.mean),
            "mean_ci": list(self.mean_ci) if self.mean_ci else None,
            "n_params": self.n_params,
        }


# --------------------------------------------------------------------------- distances
def km_distance(sample: DelaySample, sf: Any) -> float:
    """``sup |KM(t) - S(t)|`` over ``[0, last event time]`` for a survival function ``sf``.

    Both curves are compared at every event time, with the Kaplan–Meier value just
    before and just after its step (the supremum of a step function against a
    continuous one is reached there). With a resolution ``r``, the value before the step
    at ``t_i`` is compared with ``S(t_i - r)``.

    Args:
        sample: the delays.
        sf: ``t -> P(X > t)``, vectorised (for example ``DelayFit.sf``).

    Returns:
        The distance, in ``[0, 1]`` (0 when nothing was observed).
    """
    times, surv = kaplan_meier(sample)
    if times.size == 0:
        return 0.0
    s = np.asarray(sf(times), dtype=np.float64)
    before = np.concatenate([[1.0], surv[:-1]])
    # with a resolution r, the step at t_i stands for delays in (t_i - r, t_i]: the value
    # before it is compared at t_i - r (between ticks the curve is not observed)
    edge = s if sample.resolution <= 0.0 else np.asarray(sf(np.maximum(times - sample.resolution, 0.0)))
    return float(max(np.max(np.abs(surv - s)), np.max(np.abs(before - edge))))


# --------------------------------------------------------------------------- fitting
@dataclass(frozen=True, slots=True)
class _Raw:
    """A family fitted to one sample, before it becomes a DelayFit."""

    family: str
    params: dict[str, float | list[float]]
    loglik: float
    n_params: int
    mean: float
    fit: FamilyFit | None
    curve: EmpiricalCurve | None
    structure: tuple[int, ...] | None = None


def _tail_mean(sample: DelaySample) -> float:
    return float(sample.durations.sum()) / max(sample.n_observed, 1)


def _fit_raw(
    family: str,
    sample: DelaySample,
    *,
    max_phases: int,
    max_branches: int,
    structure_score: Any = None,
    structure: tuple[int, ...] | None = None,
    min_phases: int = 1,
) -> _Raw | None:
    x, c = sample.split()
    lo = sample.lower()
    if family == "empirical":
        times, surv = kaplan_meier(
            DelaySample(np.concatenate([x, c]), np.r_[np.ones(x.size, bool), np.zeros(c.size, bool)])
        )
        curve = fit_empirical(times, surv, _tail_mean(sample), sample.resolution)
        count = int(min(max(sample.n_observed, 10), _EMPIRICAL_POINTS))
        params: dict[str, float | list[float]] = {
            "samples": [float(v) for v in curve.quantiles(count)],
            "times": [float(v) for v in times],
            "survival": [float(v) for v in surv],
            "tail_mean": curve.tail_mean,
        }
        steps = int(times.size) + (1 if curve.surv[-1] > 0 else 0)
        return _Raw(family, params, curve.loglik(x, c, lo), steps, curve.mean(), None, curve)
    if family == "phase_type":
        if structure is not None:
            fits = fit_structure(x, c, structure, lo)
        else:
            fits = fit_phase_type(
                x,
                c,
                max_phases=max_phases,
                max_branches=max_branches,
                min_phases=min_phases,
                score=structure_score,
                lower=lo,
            )
        fam = fits.family
        return _Raw(
            family,
            fam.params(fits.theta),
            fits.loglik,
            fits.n_params,
            fam.mean(fits.theta),
            fits,
            None,
            tuple(int(v) for v in fam.params(fits.theta)["k"]),  # type: ignore[union-attr]
        )
    if family not in PARAMETRIC:
        raise ValueError(f"unknown family {family!r}; expected one of {', '.join(FAMILIES)}")
    fit = fit_family(PARAMETRIC[family], x, c, lo)
    if fit is None:
        return None
    return _Raw(family, fit.family.params(fit.theta), fit.loglik, fit.n_params, fit.family.mean(fit.theta), fit, None)


def _heldout(raw: _Raw, test: DelaySample) -> float:
    x, c = test.split()
    lo = test.lower()
    if raw.curve is not None:
        return raw.curve.loglik(x, c, lo)
    assert raw.fit is not None
    return raw.fit.family.loglik(raw.fit.theta, x, c, lo)


def _hessian(f: Any, theta: np.ndarray) -> np.ndarray:
    """Central-difference Hessian of ``f`` at ``theta``."""
    k = theta.size
    h = 1e-4 * (1.0 + np.abs(theta))
    H = np.empty((k, k))
    f0 = f(theta)
    for i in range(k):
        for j in range(i, k):
            if i == j:
                e = np.zeros(k)
                e[i] = h[i]
                H[i, i] = (f(theta + e) - 2.0 * f0 + f(theta - e)) / (h[i] * h[i])
            else:
                ei, ej = np.zeros(k), np.zeros(k)
                ei[i], ej[j] = h[i], h[j]
                H[i, j] = H[j, i] = (
                    f(theta + ei + ej) - f(theta + ei - ej) - f(theta - ei + ej) + f(theta - ei - ej)
                ) / (4.0 * h[i] * h[j])
    return H


def _mean_ci(raw: _Raw, sample: DelaySample) -> tuple[float, float] | None:
    """The observed-information 95 % interval on the mean, on the log scale."""
    if raw.curve is not None:
        return _km_mean_ci(sample, raw.curve)
    assert raw.fit is not None
    fam, theta = raw.fit.family, raw.fit.theta
    x, c = sample.split()
    lo = sample.lower()

    def nll(th: np.ndarray) -> float:
        return -fam.loglik(th, x, c, lo)

    H = _hessian(nll, theta)
    if not np.all(np.isfinite(H)):
        return None
    try:
        np.linalg.cholesky(H)
        cov = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        return None
    h = 1e-5 * (1.0 + np.abs(theta))
    grad = np.empty(theta.size)
    for i in range(theta.size):
        e = np.zeros(theta.size)
        e[i] = h[i]
        grad[i] = (math.log(fam.mean(theta + e)) - math.log(fam.mean(theta - e))) / (2.0 * h[i])
    var = float(grad @ cov @ grad)
    return _log_interval(raw.mean, math.sqrt(var)) if var >= 0.0 else None


def _split(sample: DelaySample, rng: np.random.Generator, holdout: float) -> tuple[DelaySample, DelaySample]:
    """A seeded split keeping the censored fraction: ``holdout`` of each kind held out."""
    train, test = [], []
    for kind in (True, False):
        idx = np.flatnonzero(sample.observed == kind)
        idx = idx[rng.permutation(idx.size)]
        cut = int(round(holdout * idx.size))
        if kind and idx.size - cut < 1:
            cut = idx.size - 1
        test.append(idx[:cut])
        train.append(idx[cut:])
    return sample.subset(np.sort(np.concatenate(train))), sample.subset(np.sort(np.concatenate(test)))


def _check_args(select: str, families: Sequence[str], holdout: float) -> None:
    if select not in SELECTIONS:
        raise ValueError(f"select must be one of {', '.join(SELECTIONS)}, got {select!r}")
    unknown = [f for f in families if f not in FAMILIES]
    if unknown or not families:
        raise ValueError(f"families must be a non-empty subset of {', '.join(FAMILIES)}, got {list(families)!r}")
    if not (0.0 < holdout < 1.0):
        raise ValueError(f"holdout must be a fraction in (0, 1), got {holdout!r}")


def fit_candidates(
    sample: DelaySample,
    families: Sequence[str] = FAMILIES,
    *,
    rng: np.random.Generator | int | None = None,
    select: str = "aic",
    holdout: float = 0.3,
    max_phases: int = 8,
    max_branches: int = 2,
) -> list[DelayFit]:
    """Fit every candidate family to a censored sample, best first.

    Each family is fitted by maximum likelihood on the whole sample (the phase-type
    family for every Erlang-mixture structure with at most ``max_branches`` branches
    and ``max_phases`` phases, keeping the best by ``select``). With ``rng``, the sample
    is also split (``holdout`` of the observed and of the censored delays held out,
    drawn from ``rng``), each family is fitted to the rest and scored on the held-out
    part (``DelayFit.heldout_loglik``).

    Args:
        sample: the delays.
        families: which families to try (default all, :data:`FAMILIES`).
        rng: the generator (or seed) of the held-out split; ``None``: no split.
        select: order by ``"aic"`` (lowest first) or ``"heldout"`` (highest held-out
            log-likelihood first; needs ``rng``).
        holdout: the fraction held out.
        max_phases: the phase-type family's most phases.
        max_branches: the phase-type family's most Erlang branches.

    Returns:
        The fits, best first; a family whose likelihood has no finite maximum on this
        sample (for example a two-parameter family when all delays are equal) is left out.

    Raises:
        InsufficientData: if fewer than 2 delays were observed (or fewer than 2 would
            remain in the training part of the split).
        ValueError: if ``select``, ``families`` or ``holdout`` is invalid, or
            ``select="heldout"`` without ``rng``.
    """
    _check_args(select, families, holdout)
    if select == "heldout" and rng is None:
        raise ValueError("select='heldout' needs rng (the generator of the held-out split)")
    if sample.n_observed < 2:
        raise InsufficientData(sample.n, sample.n_observed, 2)
    gen = np.random.default_rng(rng) if rng is not None and not isinstance(rng, np.random.Generator) else rng
    split = _split(sample, gen, holdout) if gen is not None else None
    if split is not None and split[0].n_observed < 2:
        raise InsufficientData(sample.n, sample.n_observed, 2)
    opts: dict[str, Any] = {
        "max_phases": max_phases,
        "max_branches": max_branches,
        "min_phases": 2 if "exponential" in families else 1,
    }
    out: list[DelayFit] = []
    for family in families:
        held: float | None = None
        structure = None
        if split is not None:
            train, test = split
            tx, tc = test.split()
            tlo = test.lower()
            score = None
            if family == "phase_type" and select == "heldout":

                def score(fit: FamilyFit, tx: np.ndarray = tx, tc: np.ndarray = tc, tlo: Any = tlo) -> float:
                    return fit.family.loglik(fit.theta, tx, tc, tlo)

            raw_train = _fit_raw(family, train, structure_score=score, **opts)
            if raw_train is not None:
                held = _heldout(raw_train, test)
                structure = raw_train.structure if select == "heldout" else None
        raw = _fit_raw(family, sample, structure=structure, **opts)
        if raw is None:
            continue
        curve = raw.curve
        fit = DelayFit(
            family=family,
            params=raw.params,
            loglik=raw.loglik,
            aic=2.0 * raw.n_params - 2.0 * raw.loglik,
            heldout_loglik=held,
            n=sample.n,
            n_censored=sample.n_censored,
            km_distance=0.0,
            mean=raw.mean,
            mean_ci=_mean_ci(raw, sample),
            n_params=raw.n_params,
            _curve=curve,
        )
        object.__setattr__(fit, "km_distance", km_distance(sample, fit.sf))
        out.append(fit)
    if select == "aic":
        out.sort(key=lambda f: f.aic if math.isfinite(f.aic) else math.inf)
    else:
        out.sort(key=lambda f: -(f.heldout_loglik if f.heldout_loglik is not None else -math.inf))
    return out


def fit_delay(
    sample: DelaySample,
    *,
    select: str = "aic",
    min_observed: int = 5,
    rng: np.random.Generator | int | None = None,
    families: Sequence[str] = FAMILIES,
    holdout: float = 0.3,
    max_phases: int = 8,
    max_branches: int = 2,
) -> DelayFit:
    """The best-fitting delay distribution of a censored sample.

    Args:
        sample: the delays.
        select: ``"aic"`` or ``"heldout"`` (see :func:`fit_candidates`).
        min_observed: the fewest observed (uncensored) delays to fit from (``>= 2``).
        rng: the generator (or seed) of the held-out split (needed for ``"heldout"``).
        families, holdout, max_phases, max_branches: as for :func:`fit_candidates`.

    Returns:
        The best fit.

    Raises:
        InsufficientData: if fewer than ``min_observed`` delays were observed to fire
            (the error names ``n``, the observed count and ``min_observed``).
        ValueError: if an argument is invalid (see :func:`fit_candidates`), or no
            family has a finite likelihood on this sample.
    """
    if isinstance(min_observed, bool) or not isinstance(min_observed, int) or min_observed < 2:
        raise ValueError(f"min_observed must be an integer >= 2, got {min_observed!r}")
    _check_args(select, families, holdout)
    if sample.n_observed < min_observed:
        raise InsufficientData(sample.n, sample.n_observed, min_observed)
    fits = fit_candidates(
        sample, families, rng=rng, select=select, holdout=holdout, max_phases=max_phases, max_branches=max_branches
    )
    if not fits:
        raise ValueError(f"no family in {list(families)!r} has a finite likelihood on this sample (n={sample.n})")
    return fits[0]
