"""Uses of the mixture delay (:class:`planner.timing.delays.Mixture`,
``{dist: mixture, weights: [0.7, 0.3], of: [DELAY, DELAY]}``; defined with the other
delay kinds and re-exported here).

A mixture delay fires after a delay drawn from component ``i`` with probability
``weights[i]``; the compiler's exact discretisation (:func:`planner.timing.ph_fit.fit_dph`)
builds its phases like any other delay's, or uses its own chain when every component is
phase-type. Uses:

* a population of people of several types (70 % brisk, 30 % hesitant) has a person
  delay that is the types' mixture: the oracle people model of a population
  (:mod:`npc_agent.population_oracle`) writes it so;
* the *unmodelled delay* component (:func:`with_unmodelled`): every person delay of a
  model mixed with a small weight of a heavy-tailed delay, so that a person who waits
  far longer than the model's delay allows (or a little shorter) has a small but
  non-zero probability under the model instead of zero: the NPC's belief does not
  collapse onto a wrong intention when people are unlike its model;
* a phase-type fit (:func:`planner.timing.delays.erlang_mixture`, a mixture of Erlangs).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from planner.core.errors import ModelError
from planner.timing.delays import Delay, LogNormal, Mixture, mixture_from_spec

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
