"""Finite mixtures of delays: ``{dist: mixture, weights: [0.7, 0.3], of: [DELAY, DELAY]}``.

A mixture delay fires after a delay drawn from component ``i`` with probability
``weights[i]``. It answers every :class:`planner.timing.delays.Delay` question from its
components (moments, CDF and survival are weighted sums; the quantile is found by
bisection on the CDF), so the compiler's exact discretisation
(:func:`planner.timing.ph_fit.fit_dph`) builds its phases like any other delay's.

Two uses:

* a population of people of several types (70 % brisk, 30 % hesitant) has a person
  delay that is the types' mixture: the oracle people model of a population
  (:mod:`npc_agent.population_oracle`) writes it so;
* the *unmodelled delay* component (:func:`with_unmodelled`): every person delay of a
  model mixed with a small weight of a heavy-tailed delay, so that a person who waits
  far longer than the model's delay allows (or a little shorter) has a small but
  non-zero probability under the model instead of zero: the NPC's belief does not
  collapse onto a wrong intention when people are unlike its model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from planner.core.errors import ModelError
from planner.timing.delays import (
    EXTRA_KINDS,
    Delay,
    DelaySpecError,
    LogNormal,
    _check_order,
    _check_probabilities,
    _fmt,
)

__all__ = [
    "UNMODELLED_CV",
    "UNMODELLED_MEAN_FACTOR",
    "Mixture",
    "mixture_from_spec",
    "model_with_unmodelled",
    "unmodelled_delay",
    "with_unmodelled",
]

#: The unmodelled component is a lognormal with this coefficient of variation (heavy right tail) ...
UNMODELLED_CV = 1.5
#: ... and a mean of this many times the mean of the delay it is mixed into.
UNMODELLED_MEAN_FACTOR = 2.0


@dataclass(frozen=True, slots=True)
class Mixture(Delay):
    """A finite mixture of delays.

    Attributes:
        weights: the components' probabilities (positive, summing to 1).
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
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x) or x <= 0:
                raise ModelError(f"mixture delay: weights must be positive numbers, got {x!r}")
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

    def describe(self) -> str:
        """Return e.g. ``"mixture of 0.7 uniform 1-4 s + 0.3 lognormal ... (mean 3 s, cv 0.9)"``."""
        parts = " + ".join(f"{_fmt(w)} {c.describe()}" for w, c in zip(self.weights, self.components, strict=True))
        return f"mixture of {parts} ({self._summary()})"


def mixture_from_spec(spec: Mapping[str, object], build: object) -> Mixture:
    """Build a mixture from ``{"dist": "mixture", "weights": [...], "of": [SPEC, ...]}``.

    Args:
        spec: the mapping (times already in seconds).
        build: the function that builds a component from its spec
            (:func:`planner.timing.delays.delay_from_spec`); a component that is already a
            :class:`Delay` is taken as it is.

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


EXTRA_KINDS["mixture"] = mixture_from_spec


def unmodelled_delay(delay: Delay) -> Delay:
    """The heavy-tailed component mixed into ``delay``: a lognormal with mean
    ``UNMODELLED_MEAN_FACTOR * delay.mean()`` and cv ``UNMODELLED_CV``."""
    return LogNormal.from_mean_cv(UNMODELLED_MEAN_FACTOR * delay.mean(), UNMODELLED_CV)


def with_unmodelled(delay: Delay, weight: float) -> Delay:
    """``delay`` mixed with its unmodelled component (:func:`unmodelled_delay`) at ``weight``.

    Args:
        delay: the modelled delay.
        weight: the unmodelled component's probability, in ``[0, 1)``; 0 returns ``delay``.

    Raises:
        ModelError: if ``weight`` is not in ``[0, 1)``.
    """
    if isinstance(weight, bool) or not isinstance(weight, int | float) or not 0.0 <= weight < 1.0:
        raise ModelError(f"unmodelled delay weight must be in [0, 1), got {weight!r}")
    if weight == 0:
        return delay
    return Mixture((1.0 - float(weight), float(weight)), (delay, unmodelled_delay(delay)))


def model_with_unmodelled(model: Any, weight: float) -> Any:
    """A copy of a POGSMDP model whose person events' delays carry the unmodelled component.

    Every event owned by a person (``event.agent`` names an agent of kind ``person``)
    gets :func:`with_unmodelled` of its delay at ``weight``; the NPC's and the
    environment's events (a door's timer) keep theirs.

    Args:
        model: a :class:`planner.pogsmdp.model.POGSMDPModel`.
        weight: the component's probability, in ``[0, 1)``.

    Raises:
        ModelError: if ``weight`` is not in ``[0, 1)``.
    """
    people = {a.name for a in model.agents if a.kind == "person"}
    events = tuple(
        replace(e, delay=with_unmodelled(e.delay, weight)) if e.agent in people and isinstance(e.delay, Delay) else e
        for e in model.events
    )
    if weight:
        with_unmodelled(LogNormal.from_mean_cv(1.0, 1.0), weight)  # checks the weight even without person events
    return replace(model, events=events)
