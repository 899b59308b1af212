"""EM for Erlang mixtures on censored data: monotone, exact on its own family, right about censoring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.timing.delays import LogNormal, erlang_mixture
from planner.timing.ph_em import censored_loglik, em_erlang_mixture, structures


def sample(delay, n: int, censor_mean: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = delay.sample(rng, n)
    c = rng.exponential(censor_mean, n)
    return x[x <= c], c[x > c]


def test_structures_are_every_partition_within_the_bounds():
    s = structures(4, 2)
    assert s == [(1,), (2,), (1, 1), (3,), (1, 2), (4,), (1, 3), (2, 2)]
    assert all(sum(k) <= 6 and len(k) <= 3 for k in structures(6, 3))
    assert len(structures(6, 3)) == len(set(structures(6, 3)))
    with pytest.raises(ValueError, match="must be >= 1"):
        structures(0, 2)


@pytest.mark.parametrize("k", [(1,), (3,), (1, 4), (2, 2), (1, 2, 5)])
def test_the_likelihood_never_decreases_from_one_iteration_to_the_next(k):
    obs, cen = sample(LogNormal.from_mean_cv(4.0, 1.1), 600, 5.0, seed=len(k) + sum(k))
    assert cen.size > 100
    fit = em_erlang_mixture(obs, cen, k, max_iter=400, tol=0.0)
    trace = np.array(fit.trace)
    assert trace.size == fit.iterations + 1
    assert np.all(np.diff(trace) >= -1e-9 * np.abs(trace[:-1]))
    assert trace[-1] > trace[0]
    # the reported likelihood is the likelihood of the reported parameters
    ll = censored_loglik(obs, cen, np.array(fit.k, float), np.array(fit.weights), np.array(fit.rates))
    assert math.isclose(ll, fit.loglik, rel_tol=1e-12)


def test_em_recovers_an_erlang_mixture_from_censored_data():
    true = erlang_mixture([0.35, 0.65], [2, 5], [1.5, 7.0])
    obs, cen = sample(true, 3000, 10.0, seed=4)
    fit = em_erlang_mixture(obs, cen, (2, 5))
    assert fit.converged
    d = obs.size
    tol = 4.0 / math.sqrt(d)
    assert abs(fit.weights[0] - 0.35) < 2 * tol
    assert abs(fit.means[0] - 1.5) < 1.5 * 4 * tol and abs(fit.means[1] - 7.0) < 7.0 * 2 * tol
    assert abs(fit.mean - true.mean()) < 4.0 * math.sqrt(true.var() / d)


def test_ignoring_censoring_biases_em_and_handling_it_does_not():
    true = erlang_mixture([1.0], [3], [6.0])
    obs, cen = sample(true, 2000, 5.0, seed=8)
    aware = em_erlang_mixture(obs, cen, (3,))
    naive = em_erlang_mixture(np.concatenate([obs, np.maximum(cen, 1e-9)]), np.empty(0), (3,))
    se = math.sqrt(true.var() / obs.size)
    assert abs(aware.mean - 6.0) < 4 * se
    assert 6.0 - naive.mean > 10 * se


def test_far_tail_censoring_stays_finite():
    obs = np.array([1.0, 1.2, 0.8, 1.1])
    cen = np.array([400.0, 900.0])  # hundreds of means past the data
    fit = em_erlang_mixture(obs, cen, (1, 4))
    assert all(math.isfinite(v) for v in (*fit.weights, *fit.rates, fit.loglik))
    assert np.all(np.diff(fit.trace) >= -1e-9 * np.abs(np.array(fit.trace[:-1])))


def test_em_rejects_bad_input():
    with pytest.raises(ValueError, match="at least one observed"):
        em_erlang_mixture(np.empty(0), np.array([1.0]), (1,))
    with pytest.raises(ValueError, match="must be > 0"):
        em_erlang_mixture(np.array([0.0, 1.0]), np.empty(0), (1,))
    with pytest.raises(ValueError, match="stage counts"):
        em_erlang_mixture(np.array([1.0]), np.empty(0), ())


def test_interval_observed_delays_keep_the_likelihood_monotone_and_the_mean_right():
    true = erlang_mixture([0.3, 0.7], [1, 4], [1.0, 6.0])
    rng = np.random.default_rng(12)
    x = true.sample(rng, 3000)
    upper = np.maximum(1.0, np.ceil(x))  # logged to the second
    fit = em_erlang_mixture(upper, np.empty(0), (1, 4), lower=upper - 1.0, tol=0.0, max_iter=200)
    trace = np.array(fit.trace)
    assert np.all(np.diff(trace) >= -1e-9 * np.abs(trace[:-1]))
    se = math.sqrt(true.var() / x.size)
    assert abs(fit.mean - true.mean()) < 4 * se
    blind = em_erlang_mixture(upper, np.empty(0), (1, 4))
    assert blind.mean - true.mean() > 0.3  # about half a second too long


def test_compress_counts_distinct_pairs():
    from planner.timing.ph_em import compress

    v, lo, n = compress(np.array([2.0, 1.0, 2.0, 2.0]), np.array([1.0, 0.0, 1.0, 1.5]))
    assert v.tolist() == [1.0, 2.0, 2.0] and lo.tolist() == [0.0, 1.0, 1.5] and n.tolist() == [1, 2, 1]
