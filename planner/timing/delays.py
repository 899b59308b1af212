"""Delay distributions: how long until a timed event of a POGSMDP fires.

Every delay is a frozen, slotted dataclass whose fields are its parameters, with times
in seconds (floats). All of them answer the same questions:

* :meth:`Delay.mean`, :meth:`Delay.var`, :meth:`Delay.scv` (squared coefficient of
  variation ``var / mean**2``) and :meth:`Delay.moment` (raw moment ``E[X**k]``);
* :meth:`Delay.cdf`, :meth:`Delay.sf` (survival) and :meth:`Delay.quantile`,
  vectorised over numpy arrays;
* :meth:`Delay.sample`, drawing through an explicit ``numpy.random.Generator``;
* :meth:`Delay.describe`, one line for reports.

Parameters are checked when a delay is built; a bad one raises
:class:`planner.core.errors.ModelError` naming the distribution, the parameter and its value.
Scenario files describe delays as small mappings (``{"dist": "uniform", "low": 2.0,
"high": 5.0}``, already in seconds); :func:`delay_from_spec` turns one into a delay and
raises :class:`DelaySpecError` (a ``ModelError`` that carries the offending ``key``) on a
malformed one.

Every delay is a non-negative random variable with a positive mean.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy import stats

from planner.core.errors import ModelError
from planner.timing.phase_type import ContinuousPH

__all__ = [
    "Mixture",
    "erlang_mixture",
    "mixture_from_spec",
    "phase_type_of",
    "DELAY_KINDS",
    "Delay",
    "DelaySpecError",
    "Deterministic",
    "Empirical",
    "Erlang",
    "Exponential",
    "Gamma",
    "LogNormal",
    "Uniform",
    "Weibull",
    "delay_from_spec",
]


class DelaySpecError(ModelError):
    """A delay mapping from a scenario is malformed.

    Attributes:
        key: the mapping key at fault (``"dist"`` for a missing or unknown kind), so that a
            loader can point at the line that holds it.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


# --------------------------------------------------------------------------- validation
def _number(kind: str, name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ModelError(f"{kind} delay: {name} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ModelError(f"{kind} delay: {name} must be finite, got {value!r}")
    return x


def _positive(kind: str, name: str, value: object) -> float:
    x = _number(kind, name, value)
    if x <= 0.0:
        raise ModelError(f"{kind} delay: {name} must be > 0, got {value!r}")
    return x


def _non_negative(kind: str, name: str, value: object) -> float:
    x = _number(kind, name, value)
    if x < 0.0:
        raise ModelError(f"{kind} delay: {name} must be >= 0, got {value!r}")
    return x


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


# --------------------------------------------------------------------------- base
@dataclass(frozen=True, slots=True)
class Delay:
    """Base of all delay distributions (not instantiated itself).

    Subclasses implement :meth:`mean`, :meth:`var`, :meth:`moment`, :meth:`cdf`,
    :meth:`quantile`, :meth:`sample` and :meth:`describe`; most delegate to a frozen
    ``scipy.stats`` distribution through :meth:`_rv`.
    """

    #: The ``dist`` name used in scenario mappings.
    kind: ClassVar[str] = "delay"

    def _rv(self) -> stats.rv_continuous:  # pragma: no cover - overridden
        raise NotImplementedError

    def mean(self) -> float:
        """Return the mean delay in seconds."""
        return float(self._rv().mean())

    def var(self) -> float:
        """Return the variance of the delay in seconds squared."""
        return float(self._rv().var())

    def scv(self) -> float:
        """Return the squared coefficient of variation ``var / mean**2``."""
        m = self.mean()
        return self.var() / (m * m)

    def moment(self, k: int) -> float:
        """Return the raw moment ``E[X**k]`` in seconds to the ``k``.

        Args:
            k: the order, ``k >= 1``.

        Raises:
            ModelError: if ``k`` is not an integer >= 1.
        """
        _check_order(k)
        return float(self._rv().moment(k))

    def cdf(self, t: object) -> np.ndarray:
        """Return ``P(X <= t)`` for each time ``t`` (seconds), as an array of ``t``'s shape."""
        return np.asarray(self._rv().cdf(np.asarray(t, dtype=np.float64)), dtype=np.float64)

    def sf(self, t: object) -> np.ndarray:
        """Return the survival ``P(X > t)`` for each ``t``, accurate in the far tail (scipy's ``sf``)."""
        return np.asarray(self._rv().sf(np.asarray(t, dtype=np.float64)), dtype=np.float64)

    def quantile(self, p: object) -> np.ndarray:
        """Return the smallest ``t`` with ``P(X <= t) >= p`` for each ``p`` in ``[0, 1]``.

        Raises:
            ModelError: if some ``p`` is outside ``[0, 1]``.
        """
        q = _check_probabilities(p)
        return np.asarray(self._rv().ppf(q), dtype=np.float64)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] = 1) -> np.ndarray:
        """Draw delays (seconds).

        Args:
            rng: the generator to draw from (the only source of randomness).
            size: the shape of the result.

        Returns:
            An array of shape ``size``.
        """
        return np.asarray(self._rv().rvs(size=size, random_state=rng), dtype=np.float64)

    def describe(self) -> str:  # pragma: no cover - overridden
        """Return a one-line human description with mean and coefficient of variation."""
        raise NotImplementedError

    def _summary(self) -> str:
        return f"mean {_fmt(self.mean())} s, cv {_fmt(math.sqrt(max(self.scv(), 0.0)))}"


def _check_order(k: object) -> None:
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ModelError(f"moment order must be an integer >= 1, got {k!r}")


def _check_probabilities(p: object) -> np.ndarray:
    q = np.asarray(p, dtype=np.float64)
    if np.any(~np.isfinite(q)) or np.any(q < 0.0) or np.any(q > 1.0):
        raise ModelError(f"quantile probabilities must lie in [0, 1], got {p!r}")
    return q


# --------------------------------------------------------------------------- kinds
@dataclass(frozen=True, slots=True)
class Deterministic(Delay):
    """A fixed delay of ``value`` seconds (``value > 0``): a lift door's timer."""

    value: float
    kind: ClassVar[str] = "deterministic"

    def __post_init__(self) -> None:
        _set(self, "value", _positive(self.kind, "value", self.value))

    def mean(self) -> float:
        """Return ``value``."""
        return self.value

    def var(self) -> float:
        """Return 0."""
        return 0.0

    def moment(self, k: int) -> float:
        """Return ``value**k``.

        Raises:
            ModelError: if ``k`` is not an integer >= 1.
        """
        _check_order(k)
        return self.value**k

    def cdf(self, t: object) -> np.ndarray:
        """Return 1 where ``t >= value``, else 0."""
        return (np.asarray(t, dtype=np.float64) >= self.value).astype(np.float64)

    def sf(self, t: object) -> np.ndarray:
        """Return 1 where ``t < value``, else 0."""
        return 1.0 - self.cdf(t)

    def quantile(self, p: object) -> np.ndarray:
        """Return ``value`` for every ``p``.

        Raises:
            ModelError: if some ``p`` is outside ``[0, 1]``.
        """
        q = _check_probabilities(p)
        return np.full(q.shape, self.value)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] = 1) -> np.ndarray:
        """Return an array of shape ``size`` filled with ``value`` (``rng`` is unused)."""
        return np.full(size, self.value)

    def describe(self) -> str:
        """Return e.g. ``"deterministic 8 s"``."""
        return f"deterministic {_fmt(self.value)} s"


@dataclass(frozen=True, slots=True, init=False)
class Exponential(Delay):
    """An exponential delay with the given ``mean`` (seconds, ``> 0``): memoryless.

    Built as ``Exponential(mean)``; the field is ``mean_s`` because ``mean()`` is the method.
    """

    mean_s: float
    kind: ClassVar[str] = "exponential"

    def __init__(self, mean: float) -> None:
        _set(self, "mean_s", _positive(self.kind, "mean", mean))

    def _rv(self) -> stats.rv_continuous:
        return stats.expon(scale=self.mean_s)

    def mean(self) -> float:
        """Return the mean."""
        return self.mean_s

    def var(self) -> float:
        """Return ``mean**2``."""
        return self.mean_s**2

    def describe(self) -> str:
        """Return e.g. ``"exponential, mean 3 s"``."""
        return f"exponential, mean {_fmt(self.mean_s)} s"


@dataclass(frozen=True, slots=True)
class Uniform(Delay):
    """A delay uniform on ``[low, high]`` seconds (``0 <= low < high``)."""

    low: float
    high: float
    kind: ClassVar[str] = "uniform"

    def __post_init__(self) -> None:
        low = _non_negative(self.kind, "low", self.low)
        high = _positive(self.kind, "high", self.high)
        if high <= low:
            raise ModelError(f"uniform delay: high must be > low, got low={self.low!r}, high={self.high!r}")
        _set(self, "low", low)
        _set(self, "high", high)

    def _rv(self) -> stats.rv_continuous:
        return stats.uniform(loc=self.low, scale=self.high - self.low)

    def mean(self) -> float:
        """Return ``(low + high) / 2``."""
        return 0.5 * (self.low + self.high)

    def var(self) -> float:
        """Return ``(high - low)**2 / 12``."""
        return (self.high - self.low) ** 2 / 12.0

    def describe(self) -> str:
        """Return e.g. ``"uniform 2-5 s (mean 3.5 s, cv 0.2474)"``."""
        return f"uniform {_fmt(self.low)}-{_fmt(self.high)} s ({self._summary()})"


@dataclass(frozen=True, slots=True, init=False)
class Erlang(Delay):
    """The sum of ``k`` exponential stages (``k >= 1`` an integer) with total ``mean`` seconds.

    Built as ``Erlang(k, mean)``; the field is ``mean_s`` because ``mean()`` is the method.
    """

    k: int
    mean_s: float
    kind: ClassVar[str] = "erlang"

    def __init__(self, k: int, mean: float) -> None:
        kk = _positive(self.kind, "k", k)
        if kk != int(kk):
            raise ModelError(f"erlang delay: k must be a whole number of stages, got {k!r}")
        _set(self, "k", int(kk))
        _set(self, "mean_s", _positive(self.kind, "mean", mean))

    def _rv(self) -> stats.rv_continuous:
        return stats.gamma(a=self.k, scale=self.mean_s / self.k)

    def mean(self) -> float:
        """Return the mean."""
        return self.mean_s

    def var(self) -> float:
        """Return ``mean**2 / k``."""
        return self.mean_s**2 / self.k

    def describe(self) -> str:
        """Return e.g. ``"erlang-3, mean 6 s"``."""
        return f"erlang-{self.k}, mean {_fmt(self.mean_s)} s"


@dataclass(frozen=True, slots=True)
class _ShapeScale(Delay):
    """A delay with a ``shape`` and a ``scale`` (seconds), both ``> 0`` (gamma, Weibull)."""

    shape: float
    scale: float

    def __post_init__(self) -> None:
        _set(self, "shape", _positive(self.kind, "shape", self.shape))
        _set(self, "scale", _positive(self.kind, "scale", self.scale))

    def describe(self) -> str:
        """Return e.g. ``"gamma(shape=2, scale=1.5 s) (mean 3 s, cv 0.7071)"``."""
        return f"{self.kind}(shape={_fmt(self.shape)}, scale={_fmt(self.scale)} s) ({self._summary()})"


@dataclass(frozen=True, slots=True)
class Gamma(_ShapeScale):
    """A gamma delay with ``shape`` and ``scale`` (seconds), both ``> 0``; mean ``shape * scale``."""

    kind: ClassVar[str] = "gamma"

    def _rv(self) -> stats.rv_continuous:
        return stats.gamma(a=self.shape, scale=self.scale)


@dataclass(frozen=True, slots=True)
class Weibull(_ShapeScale):
    """A Weibull delay with ``shape`` and ``scale`` (seconds), both ``> 0``.

    ``describe()`` gives e.g. ``"weibull(shape=2, scale=4 s) (mean 3.545 s, cv 0.5227)"``.
    """

    kind: ClassVar[str] = "weibull"

    def _rv(self) -> stats.rv_continuous:
        return stats.weibull_min(c=self.shape, scale=self.scale)


@dataclass(frozen=True, slots=True)
class LogNormal(Delay):
    """A log-normal delay: ``log(X)`` is normal with mean ``mu`` (log-seconds) and std ``sigma > 0``."""

    mu: float
    sigma: float
    kind: ClassVar[str] = "lognormal"

    def __post_init__(self) -> None:
        _set(self, "mu", _number(self.kind, "mu", self.mu))
        _set(self, "sigma", _positive(self.kind, "sigma", self.sigma))

    @classmethod
    def from_mean_cv(cls, mean: float, cv: float) -> LogNormal:
        """Build the log-normal delay with the given mean (seconds) and coefficient of variation.

        Args:
            mean: the mean delay, ``> 0``.
            cv: the coefficient of variation (std / mean), ``> 0``.

        Returns:
            ``LogNormal(mu, sigma)`` with ``sigma**2 = log(1 + cv**2)`` and
            ``mu = log(mean) - sigma**2 / 2``.

        Raises:
            ModelError: if ``mean`` or ``cv`` is not a positive finite number.
        """
        m = _positive(cls.kind, "mean", mean)
        c = _positive(cls.kind, "cv", cv)
        s2 = math.log1p(c * c)
        return cls(mu=math.log(m) - 0.5 * s2, sigma=math.sqrt(s2))

    def _rv(self) -> stats.rv_continuous:
        return stats.lognorm(s=self.sigma, scale=math.exp(self.mu))

    def mean(self) -> float:
        """Return ``exp(mu + sigma**2 / 2)``."""
        return math.exp(self.mu + 0.5 * self.sigma**2)

    def var(self) -> float:
        """Return ``(exp(sigma**2) - 1) * exp(2 mu + sigma**2)``."""
        s2 = self.sigma**2
        return math.expm1(s2) * math.exp(2.0 * self.mu + s2)

    def moment(self, k: int) -> float:
        """Return ``exp(k mu + k**2 sigma**2 / 2)``.

        Raises:
            ModelError: if ``k`` is not an integer >= 1.
        """
        _check_order(k)
        return math.exp(k * self.mu + 0.5 * (k * self.sigma) ** 2)

    def describe(self) -> str:
        """Return e.g. ``"lognormal(mu=1, sigma=0.5) (mean 3.08 s, cv 0.533)"``."""
        return f"lognormal(mu={_fmt(self.mu)}, sigma={_fmt(self.sigma)}) ({self._summary()})"


@dataclass(frozen=True, slots=True)
class Empirical(Delay):
    """The empirical distribution of observed delays (seconds): each sample has equal weight.

    ``samples`` must be non-empty, finite and non-negative, with a positive mean. It is
    stored sorted.
    """

    samples: tuple[float, ...]
    kind: ClassVar[str] = "empirical"

    def __post_init__(self) -> None:
        try:
            raw = tuple(self.samples)
        except TypeError:
            raise ModelError(f"empirical delay: samples must be a sequence of numbers, got {self.samples!r}") from None
        if not raw:
            raise ModelError("empirical delay: samples must not be empty")
        values = [_non_negative(self.kind, f"samples[{i}]", v) for i, v in enumerate(raw)]
        if max(values) <= 0.0:
            raise ModelError("empirical delay: samples must not all be 0 (the mean delay must be > 0)")
        _set(self, "samples", tuple(sorted(values)))

    def _array(self) -> np.ndarray:
        return np.asarray(self.samples, dtype=np.float64)

    def mean(self) -> float:
        """Return the sample mean."""
        return float(self._array().mean())

    def var(self) -> float:
        """Return the variance of the empirical distribution (divisor ``n``, not ``n - 1``)."""
        return float(self._array().var())

    def moment(self, k: int) -> float:
        """Return the mean of ``samples**k``.

        Raises:
            ModelError: if ``k`` is not an integer >= 1.
        """
        _check_order(k)
        return float(np.mean(self._array() ** k))

    def cdf(self, t: object) -> np.ndarray:
        """Return the fraction of samples ``<= t``."""
        x = self._array()
        return np.searchsorted(x, np.asarray(t, dtype=np.float64), side="right") / x.size

    def sf(self, t: object) -> np.ndarray:
        """Return the fraction of samples ``> t``."""
        return 1.0 - self.cdf(t)

    def quantile(self, p: object) -> np.ndarray:
        """Return the smallest sample whose empirical CDF is ``>= p`` (the inverse CDF).

        Raises:
            ModelError: if some ``p`` is outside ``[0, 1]``.
        """
        q = _check_probabilities(p)
        x = self._array()
        idx = np.clip(np.ceil(q * x.size - 1e-12).astype(np.int64) - 1, 0, x.size - 1)
        return x[idx]

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] = 1) -> np.ndarray:
        """Draw with replacement from ``samples``."""
        return rng.choice(self._array(), size=size, replace=True)

    def describe(self) -> str:
        """Return e.g. ``"empirical, 40 samples 1.2-7.5 s (mean 3 s, cv 0.4)"``."""
        return (
            f"empirical, {len(self.samples)} samples {_fmt(self.samples[0])}-{_fmt(self.samples[-1])} s "
            f"({self._summary()})"
        )


@dataclass(frozen=True, slots=True)
class Mixture(Delay):
    """A finite mixture of delays: with probability ``weights[i]`` a draw of ``components[i]``.

    The one mixture kind: a population's types (70 % brisk, 30 % hesitant), the
    unmodelled-delay component (:mod:`planner.timing.delay_mixture`) and the phase-type
    delays of a fit (a mixture of Erlangs, :func:`erlang_mixture`) are all mixtures.
    Every question is answered from the components (moments, CDF and survival are
    weighted sums, the quantile is found by bisection on the CDF). When every component
    is phase-type (an exponential, an Erlang or such a mixture) the mixture is too:
    :meth:`phase_type` is its chain, which the compiler uses as it is.

    Attributes:
        weights: the components' probabilities (non-negative, summing to 1).
        components: the component delays.
    """

    weights: tuple[float, ...]
    components: tuple[Delay, ...]
    kind: ClassVar[str] = "mixture"

    def __post_init__(self) -> None:
        if len(self.weights) != len(self.components) or not self.components:
            raise ModelError(
                f"mixture delay: {len(self.weights)} weights for {len(self.components)} components (need as many, >= 1)"
            )
        for c in self.components:
            if not isinstance(c, Delay):
                raise ModelError(f"mixture delay: component {c!r} is not a delay")
        w = []
        for x in self.weights:
            if isinstance(x, bool) or not isinstance(x, int | float | np.number) or not math.isfinite(x) or x < 0:
                raise ModelError(f"mixture delay: weights must be non-negative numbers, got {x!r}")
            w.append(float(x))
        if abs(sum(w) - 1.0) > 1e-6:
            raise ModelError(f"mixture delay: weights must sum to 1, got {sum(w):g}")
        object.__setattr__(self, "weights", tuple(x / sum(w) for x in w))
        object.__setattr__(self, "components", tuple(self.components))

    def mean(self) -> float:
        """Return the weighted mean of the components' means."""
        return float(sum(w * c.mean() for w, c in zip(self.weights, self.components, strict=True)))

    def moment(self, k: int) -> float:
        """Return ``E[X**k]``, the weighted sum of the components' moments.

        Raises:
            ModelError: if ``k`` is not an integer >= 1.
        """
        _check_order(k)
        return float(sum(w * c.moment(k) for w, c in zip(self.weights, self.components, strict=True)))

    def var(self) -> float:
        """Return ``E[X**2] - E[X]**2``."""
        m = self.mean()
        return max(0.0, self.moment(2) - m * m)

    def cdf(self, t: object) -> np.ndarray:
        """Return ``P(X <= t)``: the weighted sum of the components' CDFs."""
        tt = np.asarray(t, dtype=np.float64)
        return sum((w * c.cdf(tt) for w, c in zip(self.weights, self.components, strict=True)), np.zeros(tt.shape))

    def sf(self, t: object) -> np.ndarray:
        """Return ``P(X > t)``: the weighted sum of the components' survivals (accurate in the tail)."""
        tt = np.asarray(t, dtype=np.float64)
        return sum((w * c.sf(tt) for w, c in zip(self.weights, self.components, strict=True)), np.zeros(tt.shape))

    def quantile(self, p: object) -> np.ndarray:
        """Return the smallest ``t`` with ``P(X <= t) >= p``, by bisection between the components' quantiles.

        Raises:
            ModelError: if some ``p`` is outside ``[0, 1]``.
        """
        q = _check_probabilities(p)
        flat = q.reshape(-1)
        out = np.empty(flat.shape)
        for i, pi in enumerate(flat):
            qs = [float(np.asarray(c.quantile(pi)).reshape(-1)[0]) for c in self.components]
            lo, hi = min(qs), max(qs)
            if not math.isfinite(hi) or lo == hi:
                out[i] = hi
                continue
            for _ in range(80):  # the CDF is monotone: the answer lies between the components' quantiles
                mid = 0.5 * (lo + hi)
                if float(self.cdf(mid)) >= pi:
                    hi = mid
                else:
                    lo = mid
            out[i] = hi
        return out.reshape(q.shape)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] = 1) -> np.ndarray:
        """Draw delays: a component by weight, then its delay (both from ``rng``)."""
        shape = (size,) if isinstance(size, int) else tuple(size)
        n = int(np.prod(shape)) if shape else 1
        pick = rng.choice(len(self.components), size=n, p=np.asarray(self.weights))
        out = np.empty(n)
        for j, c in enumerate(self.components):
            idx = np.flatnonzero(pick == j)
            if idx.size:
                out[idx] = np.asarray(c.sample(rng, int(idx.size)), dtype=np.float64).reshape(-1)
        return out.reshape(shape)

    @property
    def n_phases(self) -> int | None:
        """Phases of its chain (:meth:`phase_type`), or ``None`` if some component is not phase-type."""
        ph = phase_type_of(self)
        return None if ph is None else ph.n_phases

    def phase_type(self) -> ContinuousPH:
        """The mixture's continuous phase-type chain: its components' chains side by side, each entered
        with its weight.

        Raises:
            ModelError: if some component is not phase-type.
        """
        ph = phase_type_of(self)
        if ph is None:
            raise ModelError(
                f"{self.describe()} is not phase-type: a component is not an exponential, erlang or mixture"
            )
        return ph

    def describe(self) -> str:
        """Return e.g. ``"mixture of 0.7 uniform 1-4 s + 0.3 lognormal ... (mean 3 s, cv 0.9)"``."""
        parts = " + ".join(f"{_fmt(w)} {c.describe()}" for w, c in zip(self.weights, self.components, strict=True))
        return f"mixture of {parts} ({self._summary()})"


def phase_type_of(delay: Delay) -> ContinuousPH | None:
    """The continuous phase-type chain of ``delay``, or ``None`` if it is not phase-type.

    An exponential is one phase, an Erlang-``k`` a chain of ``k`` phases at rate
    ``k / mean``, a :class:`Mixture` of phase-type components their chains side by side
    (entered by the weights); every other delay is not phase-type.
    """
    if isinstance(delay, Exponential):
        return ContinuousPH(np.ones(1), np.array([[-1.0 / delay.mean()]]))
    if isinstance(delay, Erlang):
        k, rate = delay.k, delay.k / delay.mean_s
        S = np.diag(np.full(k, -rate)) + np.diag(np.full(k - 1, rate), 1)
        alpha = np.zeros(k)
        alpha[0] = 1.0
        return ContinuousPH(alpha, S)
    if isinstance(delay, Mixture):
        parts: list[ContinuousPH] = []
        for c in delay.components:
            ph = phase_type_of(c)
            if ph is None:
                return None
            parts.append(ph)
        K = sum(ph.n_phases for ph in parts)
        alpha, S, i = np.zeros(K), np.zeros((K, K)), 0
        for w, ph in zip(delay.weights, parts, strict=True):
            n = ph.n_phases
            alpha[i : i + n] = w * np.asarray(ph.alpha)
            S[i : i + n, i : i + n] = ph.S
            i += n
        return ContinuousPH(alpha, S)
    return None


def erlang_mixture(weights: object, k: object, means: object) -> Mixture:
    """The mixture of Erlang branches (a hyper-Erlang, phase-type delay): with probability
    ``weights[j]`` an Erlang with ``k[j]`` stages and mean ``means[j]`` seconds.

    What a phase-type fit gives (:func:`planner.timing.survival.fit_delay`) and what the
    spec ``{dist: erlang_mixture, weights, k, means}`` of older files loads as: the same
    :class:`Mixture` as ``{dist: mixture, weights, of: [{dist: erlang, k, mean}, ...]}``.

    Raises:
        ModelError: if the three are not lists of one non-empty length, a weight is
            negative or they do not sum to 1, a ``k`` is not a whole number ``>= 1`` or a
            mean is not positive (naming which).
    """
    lists = {}
    for name, raw in (("weights", weights), ("k", k), ("means", means)):
        if isinstance(raw, str | bytes | Mapping) or not hasattr(raw, "__iter__"):
            raise ModelError(f"erlang_mixture delay: {name} must be a list of numbers, got {raw!r}")
        lists[name] = list(raw)
    sizes = {name: len(v) for name, v in lists.items()}
    if len(set(sizes.values())) != 1 or sizes["weights"] == 0:
        raise ModelError(
            "erlang_mixture delay: weights, k and means must be non-empty lists of the same length, "
            f"got lengths {sizes}"
        )
    parts = []
    for i, (kk, m) in enumerate(zip(lists["k"], lists["means"], strict=True)):
        try:
            parts.append(Erlang(kk, m))
        except ModelError as exc:
            key = "k" if "k must" in str(exc) or ": k " in str(exc) else "means"
            raise ModelError(f"erlang_mixture delay: {key}[{i}]: {exc}") from None
    w = [_non_negative("erlang_mixture", f"weights[{i}]", v) for i, v in enumerate(lists["weights"])]
    if abs(sum(w) - 1.0) > 1e-6:
        raise ModelError(f"erlang_mixture delay: weights must sum to 1, got {sum(w)!r}")
    return Mixture(tuple(w), tuple(parts))


def _erlang_mixture_from_spec(spec: Mapping[str, object]) -> Mixture:
    """``{dist: erlang_mixture, weights, k, means}`` (seconds) as :func:`erlang_mixture`.

    Raises:
        DelaySpecError: for a missing or unexpected key or a bad value (``key`` names it).
    """
    keys = ("weights", "k", "means")
    for key in spec:
        if key != "dist" and key not in keys:
            raise DelaySpecError(
                str(key), f"delay spec for 'erlang_mixture': unexpected key {key!r}; it takes {', '.join(keys)}"
            )
    for key in keys:
        if key not in spec:
            raise DelaySpecError(
                key, f"delay spec for 'erlang_mixture': missing key {key!r}; it takes {', '.join(keys)}"
            )
    try:
        return erlang_mixture(spec["weights"], spec["k"], spec["means"])
    except ModelError as exc:
        msg = str(exc)
        key = next((k for k in keys if f": {k} " in msg or f": {k}[" in msg), "weights")
        raise DelaySpecError(key, f"delay spec for 'erlang_mixture': {exc}") from None


def mixture_from_spec(spec: Mapping[str, object], build: object = None) -> Mixture:
    """Build a mixture from ``{"dist": "mixture", "weights": [...], "of": [SPEC, ...]}``.

    Args:
        spec: the mapping (times already in seconds).
        build: the function that builds a component from its spec (default
            :func:`delay_from_spec`); a component that is already a :class:`Delay` is taken
            as it is.

    Raises:
        DelaySpecError: if a key is missing or unexpected, ``weights`` and ``of`` are not
            lists of the same length, a weight is not positive or they do not sum to 1, or
            a component is invalid (``key`` is ``"of"`` then).
    """
    for k in spec:
        if k not in ("dist", "weights", "of"):
            raise DelaySpecError(str(k), f"delay spec for 'mixture': unexpected key {k!r}; it takes weights, of")
    for k in ("weights", "of"):
        if k not in spec:
            raise DelaySpecError(k, f"delay spec for 'mixture': missing key {k!r}; it takes weights, of")
    weights, of = spec["weights"], spec["of"]
    if not isinstance(weights, Sequence) or isinstance(weights, str):
        raise DelaySpecError("weights", f"delay spec for 'mixture': weights must be a list, got {weights!r}")
    if not isinstance(of, Sequence) or isinstance(of, str) or len(of) != len(weights) or not of:
        raise DelaySpecError("of", "delay spec for 'mixture': of must be a non-empty list of delays, one per weight")
    build = build or delay_from_spec
    parts = []
    for i, sub in enumerate(of):
        try:
            parts.append(sub if isinstance(sub, Delay) else build(sub))  # type: ignore[operator]
        except ModelError as exc:
            raise DelaySpecError("of", f"delay spec for 'mixture': component {i}: {exc}") from None
    try:
        return Mixture(tuple(weights), tuple(parts))
    except ModelError as exc:
        raise DelaySpecError("weights", str(exc)) from None


# --------------------------------------------------------------------------- specs
#: ``dist`` name -> (class, required keys in constructor order).
DELAY_KINDS: dict[str, tuple[type[Delay], tuple[str, ...]]] = {
    "deterministic": (Deterministic, ("value",)),
    "exponential": (Exponential, ("mean",)),
    "uniform": (Uniform, ("low", "high")),
    "erlang": (Erlang, ("k", "mean")),
    "gamma": (Gamma, ("shape", "scale")),
    "weibull": (Weibull, ("shape", "scale")),
    "lognormal": (LogNormal, ("mu", "sigma")),
    "empirical": (Empirical, ("samples",)),
}


#: Kinds built from other delays: ``dist`` -> ``builder(spec)``. ``erlang_mixture`` is the older
#: spelling of a mixture of Erlangs (files that use it keep loading, as the same :class:`Mixture`).
EXTRA_KINDS: dict[str, Callable[[Mapping[str, object]], Delay]] = {
    "mixture": mixture_from_spec,
    "erlang_mixture": _erlang_mixture_from_spec,
}


def delay_from_spec(spec: Mapping[str, object]) -> Delay:
    """Build a delay from a scenario mapping such as ``{"dist": "uniform", "low": 2, "high": 5}``.

    Times are seconds (the scenario loader converts ticks first). Accepted keys per
    ``dist``: ``deterministic``: value; ``exponential``: mean; ``uniform``: low, high;
    ``erlang``: k, mean; ``gamma``: shape, scale; ``weibull``: shape, scale;
    ``lognormal``: mu, sigma *or* mean, cv; ``empirical``: samples (a list);
    ``mixture``: weights, of (a list of delay specs); ``erlang_mixture``: weights, k,
    means (three lists of one length), the same :class:`Mixture` of Erlangs written short.

    Args:
        spec: the mapping.

    Returns:
        The delay.

    Raises:
        DelaySpecError: if ``spec`` is not a mapping, ``dist`` is missing or unknown, a
            required key is missing, a key is not one the kind accepts, or a value is
            invalid for its parameter; ``key`` names the key at fault.
    """
    if not isinstance(spec, Mapping):
        raise DelaySpecError("dist", f"delay spec must be a mapping with a 'dist' key, got {spec!r}")
    if "dist" not in spec:
        raise DelaySpecError("dist", f"delay spec has no 'dist' key (one of {', '.join(DELAY_KINDS)}): {dict(spec)!r}")
    dist = spec["dist"]
    if not isinstance(dist, str) or (dist.lower() not in DELAY_KINDS and dist.lower() not in EXTRA_KINDS):
        known = ", ".join([*DELAY_KINDS, *EXTRA_KINDS])
        raise DelaySpecError("dist", f"delay spec: unknown dist {dist!r}; expected one of {known}")
    dist = dist.lower()
    if dist in EXTRA_KINDS:  # a kind built from other delays: a mixture
        return EXTRA_KINDS[dist](spec)
    cls, keys = DELAY_KINDS[dist]
    given = [k for k in spec if k != "dist"]
    if dist == "lognormal" and ("mean" in spec or "cv" in spec):
        keys = ("mean", "cv")
    for k in given:
        if k not in keys:
            raise DelaySpecError(str(k), f"delay spec for {dist!r}: unexpected key {k!r}; it takes {', '.join(keys)}")
    for k in keys:
        if k not in spec:
            raise DelaySpecError(k, f"delay spec for {dist!r}: missing key {k!r}; it takes {', '.join(keys)}")
    values = [spec[k] for k in keys]
    try:
        if dist == "lognormal" and keys == ("mean", "cv"):
            return LogNormal.from_mean_cv(*values)  # type: ignore[arg-type]
        if dist == "empirical":
            samples = values[0]
            if isinstance(samples, str | bytes | Mapping) or not hasattr(samples, "__iter__"):
                raise ModelError(f"empirical delay: samples must be a list of numbers, got {samples!r}")
            return Empirical(tuple(samples))
        return cls(*values)
    except DelaySpecError:
        raise
    except ModelError as exc:
        msg = str(exc)
        key = next((k for k in keys if f": {k} " in msg or f": {k}[" in msg), keys[0])
        raise DelaySpecError(key, f"delay spec for {dist!r}: {exc}") from None
