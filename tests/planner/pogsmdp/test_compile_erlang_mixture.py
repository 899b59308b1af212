"""A phase-type delay compiles as its own chain: exact at every step, no more phases than it has."""

from __future__ import annotations

import numpy as np
import pytest

from planner.pogsmdp.compile import event_chain
from planner.pogsmdp.expr import parse_condition
from planner.pogsmdp.model import Event
from planner.timing.delays import erlang_mixture

MIX = erlang_mixture([0.3, 0.7], [1, 4], [1.0, 6.0])


def event(delay) -> Event:
    return Event(name="leave", enabled=parse_condition("true", {}), delay=delay, effects=())


def chain_cdf(chain, steps: int) -> np.ndarray:
    """``P(N <= n)`` for ``n = 1..steps`` of a discrete clock chain."""
    v = chain.alpha.copy()
    out = []
    fired = 0.0
    for _ in range(steps):
        fired += float(v @ chain.exit)
        v = v @ chain.T
        out.append(fired)
    return np.array(out)


@pytest.mark.parametrize("dt", [0.25, 1.0, 3.0])
@pytest.mark.parametrize("time_model", ["phase", "cph"])
def test_the_chain_fires_by_step_n_with_the_delays_own_probability(dt, time_model):
    chain, report = event_chain(event(MIX), dt, time_model)
    assert report["method"] == "cph-exact"
    assert chain.n_phases == report["phases"] == MIX.n_phases == 5
    n = np.arange(1, 80)
    np.testing.assert_allclose(chain_cdf(chain, n.size), MIX.cdf(n * dt), atol=1e-10)
    assert report["ks"] < 1e-8  # the KS scan nudges the grid by 1e-9 of a step


def test_a_phase_cap_below_its_phases_falls_back_to_a_reduced_fit():
    chain, report = event_chain(event(MIX), 0.5, "phase", max_phases=3)
    assert report["method"].startswith("dph-")
    assert chain.n_phases <= 3


def test_the_exact_chain_is_far_smaller_than_the_grid_chain_of_a_lognormal_with_its_mean():
    from planner.timing.delays import LogNormal

    ln = LogNormal.from_mean_cv(MIX.mean(), np.sqrt(MIX.scv()))
    grid, _ = event_chain(event(ln), 0.25, "phase")
    own, _ = event_chain(event(MIX), 0.25, "phase")
    assert own.n_phases < grid.n_phases / 5
