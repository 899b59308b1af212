"""Delay distributions: moments, CDFs, quantiles, sampling, parameter errors, scenario specs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from planner.core.errors import ModelError
from planner.timing.delays import (
    DelaySpecError,
    Deterministic,
    Empirical,
    Erlang,
    Exponential,
    Gamma,
    LogNormal,
    Uniform,
    Weibull,
    delay_from_spec,
    erlang_mixture,
)

CONTINUOUS = [
    Exponential(3.0),
    Uniform(2.0, 5.0),
    Erlang(3, 6.0),
    Gamma(2.0, 1.5),
    Weibull(2.0, 4.0),
    LogNormal.from_mean_cv(3.0, 0.5),
    erlang_mixture([0.3, 0.7], [1, 4], [1.0, 6.0]),
]
ALL = [Deterministic(8.0), *CONTINUOUS, Empirical((1.0, 2.0, 3.0, 3.5))]


def test_closed_form_moments_of_each_kind():
    assert Deterministic(8.0).mean() == 8.0 and Deterministic(8.0).var() == 0.0
    assert Exponential(3.0).var() == pytest.approx(9.0)
    assert Uniform(2.0, 5.0).mean() == pytest.approx(3.5)
    assert Uniform(2.0, 5.0).var() == pytest.approx(0.75)
    assert Erlang(3, 6.0).scv() == pytest.approx(1.0 / 3.0)
    assert Gamma(2.0, 1.5).mean() == pytest.approx(3.0)
    assert Weibull(2.0, 4.0).mean() == pytest.approx(4.0 * math.gamma(1.5))
    assert Empirical((1.0, 2.0, 3.0, 3.5)).mean() == pytest.approx(2.375)


def test_lognormal_from_mean_cv_has_that_mean_and_cv():
    d = LogNormal.from_mean_cv(3.0, 0.5)
    assert d.mean() == pytest.approx(3.0)
    assert d.scv() == pytest.approx(0.25)


@pytest.mark.parametrize("delay", ALL, ids=lambda d: d.kind)
def test_moments_agree_with_numerical_integration_of_the_cdf(delay):
    # E[X] = int (1 - F), E[X^2] = int 2 t (1 - F)
    top = float(delay.quantile(1.0 - 1e-12)) * 1.01 + 1.0
    t = np.linspace(0.0, top, 400_001)
    surv = 1.0 - delay.cdf(t)
    assert np.trapezoid(surv, t) == pytest.approx(delay.mean(), rel=1e-3)
    assert np.trapezoid(2.0 * t * surv, t) == pytest.approx(delay.moment(2), rel=1e-3)
    assert delay.moment(2) == pytest.approx(delay.var() + delay.mean() ** 2, rel=1e-9)


@pytest.mark.parametrize("delay", ALL, ids=lambda d: d.kind)
def test_quantile_inverts_cdf(delay):
    p = np.array([0.1, 0.5, 0.9, 0.999])
    q = delay.quantile(p)
    assert np.all(delay.cdf(q) >= p - 1e-9)
    assert q.shape == p.shape


@pytest.mark.parametrize("delay", ALL, ids=lambda d: d.kind)
def test_survival_complements_the_cdf(delay):
    t = np.linspace(0.0, 2.0 * delay.mean(), 50)
    assert np.allclose(delay.sf(t) + delay.cdf(t), 1.0)


def test_cdf_is_vectorised_and_keeps_shape():
    c = Uniform(2.0, 5.0).cdf(np.array([[1.0, 2.0], [3.5, 9.0]]))
    assert c.shape == (2, 2)
    assert c.tolist() == [[0.0, 0.0], [0.5, 1.0]]


def test_deterministic_fires_exactly_at_its_value():
    d = Deterministic(8.0)
    assert d.cdf([7.999, 8.0]).tolist() == [0.0, 1.0]
    assert np.all(d.sample(np.random.default_rng(0), 5) == 8.0)


@pytest.mark.parametrize("delay", CONTINUOUS, ids=lambda d: d.kind)
def test_samples_follow_the_cdf_kolmogorov_smirnov(delay):
    x = delay.sample(np.random.default_rng(12345), 4000)
    assert stats.kstest(x, delay.cdf).pvalue > 0.001


def test_empirical_samples_are_drawn_from_the_data():
    d = Empirical((3.0, 1.0, 2.0))
    assert d.samples == (1.0, 2.0, 3.0)
    x = d.sample(np.random.default_rng(1), 3000)
    assert set(np.unique(x)) == {1.0, 2.0, 3.0}
    assert np.mean(x) == pytest.approx(2.0, abs=0.05)


@pytest.mark.parametrize("delay", ALL, ids=lambda d: d.kind)
def test_sampling_is_deterministic_for_a_seed(delay):
    a = delay.sample(np.random.default_rng(7), 10)
    b = delay.sample(np.random.default_rng(7), 10)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("delay", ALL, ids=lambda d: d.kind)
def test_describe_names_the_kind(delay):
    assert delay.kind in delay.describe()


@pytest.mark.parametrize(
    ("build", "words"),
    [
        (lambda: Deterministic(0.0), ["deterministic", "value", "0.0"]),
        (lambda: Exponential(-1.0), ["exponential", "mean", "-1.0"]),
        (lambda: Uniform(5.0, 2.0), ["uniform", "high", "low"]),
        (lambda: Uniform(-1.0, 2.0), ["uniform", "low", "-1.0"]),
        (lambda: Erlang(2.5, 3.0), ["erlang", "k", "2.5"]),
        (lambda: Erlang(0, 3.0), ["erlang", "k"]),
        (lambda: Gamma(2.0, 0.0), ["gamma", "scale"]),
        (lambda: Weibull(-2.0, 1.0), ["weibull", "shape", "-2.0"]),
        (lambda: LogNormal(0.0, 0.0), ["lognormal", "sigma"]),
        (lambda: LogNormal.from_mean_cv(3.0, -0.5), ["lognormal", "cv", "-0.5"]),
        (lambda: Empirical(()), ["empirical", "empty"]),
        (lambda: Empirical((1.0, -2.0)), ["empirical", "samples[1]", "-2.0"]),
        (lambda: Exponential(float("nan")), ["exponential", "mean", "finite"]),
        (lambda: Exponential("3"), ["exponential", "mean", "number"]),
    ],
)
def test_invalid_parameters_raise_model_error_naming_them(build, words):
    with pytest.raises(ModelError) as err:
        build()
    for w in words:
        assert w in str(err.value)


def test_quantile_outside_unit_interval_is_an_error():
    with pytest.raises(ModelError, match="quantile"):
        Uniform(1.0, 2.0).quantile(1.5)


def test_delay_from_spec_builds_each_kind():
    assert delay_from_spec({"dist": "uniform", "low": 2.0, "high": 5.0}) == Uniform(2.0, 5.0)
    assert delay_from_spec({"dist": "deterministic", "value": 8}) == Deterministic(8.0)
    assert delay_from_spec({"dist": "exponential", "mean": 3}) == Exponential(3.0)
    assert delay_from_spec({"dist": "erlang", "k": 3, "mean": 6}) == Erlang(3, 6.0)
    assert delay_from_spec({"dist": "gamma", "shape": 2, "scale": 1.5}) == Gamma(2.0, 1.5)
    assert delay_from_spec({"dist": "weibull", "shape": 2, "scale": 4}) == Weibull(2.0, 4.0)
    assert delay_from_spec({"dist": "lognormal", "mu": 1.0, "sigma": 0.5}) == LogNormal(1.0, 0.5)
    assert delay_from_spec({"dist": "lognormal", "mean": 3.0, "cv": 0.5}).mean() == pytest.approx(3.0)
    assert delay_from_spec({"dist": "empirical", "samples": [2, 1]}) == Empirical((1.0, 2.0))


@pytest.mark.parametrize(
    ("spec", "key"),
    [
        ({"low": 2.0}, "dist"),
        ({"dist": "normal", "mean": 2.0}, "dist"),
        ({"dist": "uniform", "low": 2.0}, "high"),
        ({"dist": "uniform", "low": 2.0, "high": 5.0, "hihg": 6.0}, "hihg"),
        ({"dist": "uniform", "low": 5.0, "high": 2.0}, "high"),
        ({"dist": "erlang", "k": 2.5, "mean": 3.0}, "k"),
        ({"dist": "exponential", "mean": "soon"}, "mean"),
        ({"dist": "lognormal", "mean": 3.0, "cv": 0.0}, "cv"),
        ({"dist": "empirical", "samples": "1,2"}, "samples"),
        ({"dist": "empirical", "samples": [1.0, -1.0]}, "samples"),
    ],
)
def test_bad_spec_raises_error_naming_the_key(spec, key):
    with pytest.raises(DelaySpecError) as err:
        delay_from_spec(spec)
    assert err.value.key == key
    assert repr(key) in str(err.value) or key in str(err.value)
    assert isinstance(err.value, ModelError)


def test_delays_are_frozen_and_hashable():
    d = Uniform(2.0, 5.0)
    with pytest.raises(AttributeError):
        d.low = 1.0  # type: ignore[misc]
    assert hash(d) == hash(Uniform(2.0, 5.0))
