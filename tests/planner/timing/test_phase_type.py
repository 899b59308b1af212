"""Phase-type chains and the fits that stand in for delays."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from planner.core.errors import ModelError
from planner.timing.delays import Deterministic, Empirical, Erlang, Exponential, Gamma, LogNormal, Uniform, Weibull
from planner.timing.ph_cph import fit_cph
from planner.timing.ph_fit import PhaseFit, fit_dph, memoryless
from planner.timing.phase_type import ContinuousPH, DiscretePH

CONTINUOUS = [
    Uniform(2.0, 5.0),
    LogNormal.from_mean_cv(3.0, 0.5),
    Weibull(2.0, 4.0),
    Gamma(2.0, 1.5),
    Exponential(3.0),
    Erlang(3, 2.0),
]
ALL = [Deterministic(8.0), *CONTINUOUS, Empirical((1.0, 2.0, 3.0, 3.5))]


def _grid_pmf(delay, dt, n):
    F = delay.cdf((np.arange(n + 1) + 1e-9) * dt)
    return np.diff(F)


# --------------------------------------------------------------------------- DiscretePH
def test_discrete_ph_moments_match_its_pmf():
    ph = DiscretePH(np.array([0.3, 0.7]), np.array([[0.5, 0.3], [0.0, 0.8]]))
    n = np.arange(0, 400)
    pmf = ph.pmf(n)
    assert pmf[0] == 0.0
    assert pmf.sum() == pytest.approx(1.0)
    assert ph.mean() == pytest.approx(pmf @ n)
    assert ph.var() == pytest.approx(pmf @ n**2 - (pmf @ n) ** 2)
    assert ph.cdf(n)[-1] == pytest.approx(1.0)
    assert np.allclose(np.cumsum(pmf), ph.cdf(n))


def test_discrete_ph_samples_follow_its_pmf():
    ph = fit_dph(Gamma(2.0, 1.5), 0.5).ph
    x = ph.sample(np.random.default_rng(3), 20000)
    assert x.min() >= 1
    counts = np.bincount(x, minlength=x.max() + 1)[1:]
    expected = ph.pmf(np.arange(1, x.max() + 1)) * x.size
    keep = expected > 5
    obs, exp = counts[keep], expected[keep]
    if expected[~keep].sum() > 0:
        obs, exp = np.append(obs, counts[~keep].sum()), np.append(exp, expected[~keep].sum())
    assert stats.chisquare(obs, exp * obs.sum() / exp.sum()).pvalue > 0.001
    # and the KS statistic against the discrete CDF is within sampling noise
    grid = np.arange(1, x.max() + 1)
    emp = np.searchsorted(np.sort(x), grid, side="right") / x.size
    assert np.max(np.abs(emp - ph.cdf(grid))) < 1.63 / np.sqrt(x.size)


def test_discrete_ph_sampling_is_deterministic_for_a_seed():
    ph = fit_dph(Weibull(2.0, 4.0), 0.25, max_phases=5).ph
    assert np.array_equal(ph.sample(np.random.default_rng(9), 50), ph.sample(np.random.default_rng(9), 50))


def test_discrete_ph_to_dict_round_trips_through_json():
    ph = fit_dph(Uniform(2.0, 5.0), 0.5).ph
    data = json.loads(json.dumps(ph.to_dict()))
    back = DiscretePH.from_dict(data)
    assert data["n_phases"] == ph.n_phases
    assert np.allclose(back.T, ph.T) and np.allclose(back.alpha, ph.alpha)
    assert data["mean_steps"] == pytest.approx(ph.mean())


@pytest.mark.parametrize(
    ("alpha", "T", "words"),
    [
        ([0.5, 0.4], [[0.5, 0.0], [0.0, 0.5]], "sums to"),
        ([1.0, 0.0], [[0.5, 0.6], [0.0, 0.5]], "row 0"),
        ([1.0, 0.0], [[0.5, -0.1], [0.0, 0.5]], "negative"),
        ([1.0, 0.0], [[0.0, 1.0], [1.0, 0.0]], "never absorbs"),
        ([1.0], [[0.5, 0.0]], "shape"),
    ],
)
def test_invalid_discrete_ph_is_a_model_error(alpha, T, words):
    with pytest.raises(ModelError, match=words):
        DiscretePH(np.array(alpha), np.array(T))


# --------------------------------------------------------------------------- fit_dph
def test_exact_dph_of_deterministic_8s_at_1s_fires_at_step_8():
    fit = fit_dph(Deterministic(8.0), 1.0)
    assert fit.n_phases == 8
    assert fit.method == "dph-exact"
    pmf = fit.ph.pmf(np.arange(0, 12))
    assert pmf[8] == pytest.approx(1.0)
    assert pmf.sum() == pytest.approx(1.0)
    assert np.all(fit.ph.exit[:-1] == 0.0) and fit.ph.exit[-1] == 1.0
    assert fit.mean_error == 0.0 and fit.var_error == 0.0 and fit.ks == 0.0


def test_exact_dph_handles_delays_on_floating_point_grid_points():
    fit = fit_dph(Deterministic(1.1), 0.1)
    assert fit.n_phases == 11
    assert fit.ph.pmf(11) == pytest.approx(1.0)


def test_exact_dph_of_uniform_matches_the_discretised_pmf():
    d, dt = Uniform(2.0, 5.0), 0.25
    fit = fit_dph(d, dt, quantile=1.0)
    n = fit.n_phases
    assert n == 20
    assert np.allclose(fit.ph.pmf(np.arange(1, n + 1)), _grid_pmf(d, dt, n), atol=1e-12)
    assert fit.ks == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("delay", ALL, ids=lambda d: d.kind)
def test_exact_dph_cdf_on_its_own_grid_is_within_the_truncated_tail(delay):
    fit = fit_dph(delay, 0.25, quantile=0.999)
    assert fit.ks <= 1e-3 + 1e-9
    # rounding up to whole steps costs at most one step of mean
    assert 0.0 <= fit.fit_mean - delay.mean() <= 0.25 + 1e-9


def test_exact_dph_of_an_exponential_is_one_exact_geometric_phase():
    d, dt = Exponential(3.0), 0.25
    fit = fit_dph(d, dt)
    assert fit.n_phases == 1
    assert fit.ph.exit[0] == pytest.approx(1.0 - np.exp(-dt / 3.0), rel=1e-9)
    assert fit.ks < 1e-9


@pytest.mark.parametrize("delay", CONTINUOUS, ids=lambda d: d.kind)
def test_rounding_to_the_nearest_step_removes_the_half_step_bias(delay):
    up = fit_dph(delay, 0.25)
    nearest = fit_dph(delay, 0.25, rounding="nearest")
    assert abs(nearest.mean_error) < 0.005 < up.mean_error
    assert nearest.ks < 1e-3
    assert nearest.report()["rounding"] == "nearest"


def test_nearest_rounding_pmf_uses_half_step_boundaries():
    d, dt = Uniform(2.0, 5.0), 0.25
    fit = fit_dph(d, dt, rounding="nearest")
    n = np.arange(1, fit.n_phases + 1)
    expected = d.cdf((n + 0.5) * dt + 1e-12) - d.cdf((n - 0.5) * dt + 1e-12)
    expected[0] = d.cdf(1.5 * dt)
    assert np.allclose(fit.ph.pmf(n), expected, atol=1e-12)
    assert fit_dph(Deterministic(8.0), 1.0, rounding="nearest").ph.pmf(8) == pytest.approx(1.0)


def test_long_exponential_delay_is_still_one_phase():
    fit = fit_dph(Exponential(1000.0), 0.25)  # 27 000 steps before the 0.999 quantile
    assert fit.n_phases == 1
    assert fit.ks < 1e-8


@pytest.mark.parametrize("delay", CONTINUOUS, ids=lambda d: d.kind)
def test_geometric_tail_keeps_the_mean_of_the_discretised_delay(delay):
    dt = 0.25
    n = np.arange(0, 200_000)
    mean_steps = float(np.sum(1.0 - delay.cdf((n + 1e-9) * dt)))  # E[N] = sum P(N > n)
    fit = fit_dph(delay, dt, quantile=0.99)
    assert fit.ph.mean() == pytest.approx(mean_steps, rel=1e-6)


def test_folded_tail_fires_for_sure_at_the_cut():
    d = LogNormal.from_mean_cv(3.0, 0.5)
    fold = fit_dph(d, 0.25, tail="fold")
    assert fold.ph.exit[-1] == 1.0
    assert fold.ks <= 1e-3 + 1e-9
    geo = fit_dph(d, 0.25)
    assert geo.ks < fold.ks
    assert abs(geo.mean_error) < abs(fold.mean_error) + 0.05


@pytest.mark.parametrize("delay", CONTINUOUS, ids=lambda d: d.kind)
def test_reduced_dph_matches_discretised_mean_and_variance_when_reachable(delay):
    dt = 0.25
    exact = fit_dph(delay, dt, quantile=1.0 - 1e-12)
    fit = fit_dph(delay, dt, max_phases=6)
    assert fit.method == ("dph-exact" if isinstance(delay, Exponential) else "dph-moments")
    assert fit.n_phases <= 6
    if not fit.note:
        assert fit.fit_mean == pytest.approx(exact.fit_mean, rel=1e-6)
        assert fit.fit_var == pytest.approx(exact.fit_var, rel=1e-6)


def test_reduced_dph_of_a_deterministic_delay_is_the_least_variable_erlang():
    fit = fit_dph(Deterministic(10.0), 1.0, max_phases=4)
    assert fit.n_phases == 4
    assert fit.fit_mean == pytest.approx(10.0)
    assert fit.ph.var() == pytest.approx(100.0 / 4 - 10.0)  # Telek's minimum m^2/K - m
    assert "variance" in fit.note


def test_more_phases_fit_a_lognormal_better():
    d = LogNormal.from_mean_cv(3.0, 0.3)
    ks = [fit_dph(d, 0.25, max_phases=k).ks for k in (2, 8, 32)]
    assert ks[0] > ks[1] > ks[2]


def test_ml_refinement_does_not_lose_likelihood():
    d, dt = Weibull(2.0, 4.0), 0.5
    mm = fit_dph(d, dt, max_phases=4)
    ml = fit_dph(d, dt, max_phases=4, refine=True)
    assert ml.method == "dph-ml" and ml.n_phases == 4
    target = _grid_pmf(d, dt, 200)
    n = np.arange(1, 201)

    def loglik(ph):
        return float(target @ np.log(np.clip(ph.pmf(n), 1e-300, None)))

    assert loglik(ml.ph) >= loglik(mm.ph) - 1e-9


# --------------------------------------------------------------------------- fit_cph
@pytest.mark.parametrize("delay", [*CONTINUOUS, Empirical((1.0, 2.0, 3.0, 3.5))], ids=lambda d: d.kind)
def test_two_moment_cph_matches_mean_and_scv(delay):
    fit = fit_cph(delay, 2)
    assert fit.cph.mean() == pytest.approx(delay.mean(), rel=1e-6)
    assert fit.cph.scv() == pytest.approx(delay.scv(), rel=1e-6)
    assert fit.ph is None and fit.ks is None


def test_two_moment_cph_picks_the_family_by_scv():
    assert fit_cph(Gamma(0.5, 2.0), 2).method == "cph-coxian2"
    assert fit_cph(Uniform(2.0, 5.0), 2).method == "cph-erlang-mixture"
    assert fit_cph(Erlang(4, 2.0), 2).n_phases == 4


def test_exponential_is_one_phase_exactly():
    fit = fit_cph(Exponential(3.0), 2)
    assert fit.n_phases == 1
    assert fit.cph.S[0, 0] == pytest.approx(-1.0 / 3.0)
    assert fit_cph(Exponential(3.0), 3).n_phases == 1


@pytest.mark.parametrize(
    "delay",
    [*CONTINUOUS, LogNormal.from_mean_cv(3.0, 1.5), Weibull(0.7, 3.0), Empirical((1.0, 2.0, 3.0, 3.5))],
    ids=lambda d: d.describe(),
)
def test_three_moment_ec_fit_matches_three_moments(delay):
    fit = fit_cph(delay, 3)
    assert fit.method in ("cph-ec", "cph-exponential")
    for k in (1, 2, 3):
        assert fit.cph.moment(k) == pytest.approx(delay.moment(k), rel=1e-6)


def test_ec_uses_no_mass_at_zero_above_the_erlang_line():
    fit = fit_cph(LogNormal.from_mean_cv(3.0, 0.45), 3)
    assert fit.cph.zero_mass == 0.0
    assert fit.note == ""


def test_nearly_deterministic_cph_is_capped_and_says_so():
    fit = fit_cph(Deterministic(3.0), 2, max_phases=20)
    assert fit.n_phases == 20
    assert "variance" in fit.note
    assert fit.mean_error == pytest.approx(0.0, abs=1e-12)


def test_cph_at_dt_measures_error_on_the_grid():
    fit = fit_cph(Gamma(2.0, 1.5), 2)
    g = fit.at(0.25)
    assert isinstance(g, PhaseFit) and g.dt == 0.25 and g.ph is not None
    assert g.ks < 1e-6  # a gamma with shape 2 is an Erlang-2: the Coxian fit is exact
    assert fit_cph(Gamma(2.0, 1.5), 2, dt=0.25).ks == pytest.approx(g.ks)


def test_discrete_fit_is_tied_to_its_step():
    fit = fit_dph(Uniform(2.0, 5.0), 0.25)
    assert fit.at(0.25) is fit
    with pytest.raises(ModelError, match="dt"):
        fit.at(0.5)


# --------------------------------------------------------------------------- ContinuousPH
def test_exact_uniformization_gives_the_grid_cdf_and_mean():
    cph = fit_cph(Weibull(2.0, 4.0), 2).cph
    dt = 0.25
    ph = cph.uniformize(dt)
    n = np.arange(0, 200)
    assert np.allclose(ph.cdf(n), cph.cdf(n * dt), atol=1e-10)
    # E[N] = sum_n P(N > n) with N = ceil(X/dt)
    assert ph.mean() == pytest.approx(np.sum(1.0 - cph.cdf(n * dt)), rel=1e-8)
    # and by simulation of the continuous chain
    x = cph.sample(np.random.default_rng(5), 40000)
    assert np.mean(np.ceil(x / dt)) == pytest.approx(ph.mean(), rel=0.01)


def test_first_order_uniformization_preserves_the_mean_exactly():
    cph = fit_cph(Gamma(2.0, 1.5), 2).cph
    dt = 0.1
    ph = cph.uniformize(dt, method="first-order")
    assert ph.mean() * dt == pytest.approx(cph.mean(), rel=1e-10)
    assert ph.var() * dt * dt == pytest.approx(cph.var() - dt * cph.mean(), rel=1e-8)


def test_first_order_uniformization_refuses_a_coarse_step():
    cph = fit_cph(Erlang(4, 1.0), 2).cph  # rate 4 per second
    with pytest.raises(ModelError, match="first-order"):
        cph.uniformize(0.5, method="first-order")


def test_mass_at_zero_fires_at_the_first_step():
    cph = ContinuousPH(np.array([0.8]), np.array([[-1.0]]))
    ph = cph.uniformize(0.5)
    assert ph.n_phases == 2
    assert ph.pmf(1) == pytest.approx(0.2 + 0.8 * (1.0 - np.exp(-0.5)))


@pytest.mark.parametrize("delay", [Gamma(0.5, 4.0), LogNormal.from_mean_cv(3.0, 0.5)], ids=lambda d: d.kind)
def test_continuous_ph_samples_follow_its_cdf(delay):
    cph = fit_cph(delay, 3).cph
    x = cph.sample(np.random.default_rng(11), 500)
    assert stats.kstest(x, cph.cdf).pvalue > 0.001


@pytest.mark.parametrize(
    ("alpha", "S", "words"),
    [
        ([1.0], [[1.0]], "must be < 0"),
        ([1.0, 0.0], [[-1.0, 2.0], [0.0, -1.0]], "sums to"),
        ([1.0, 0.0], [[-1.0, -0.5], [0.0, -1.0]], "negative rate"),
        ([0.7, 0.7], [[-1.0, 0.0], [0.0, -1.0]], "alpha sums"),
    ],
)
def test_invalid_continuous_ph_is_a_model_error(alpha, S, words):
    with pytest.raises(ModelError, match=words):
        ContinuousPH(np.array(alpha), np.array(S))


# --------------------------------------------------------------------------- memoryless
@pytest.mark.parametrize("delay", ALL, ids=lambda d: d.kind)
def test_memoryless_has_the_same_mean(delay):
    fit = memoryless(delay, 0.25)
    assert fit.n_phases == 1
    assert fit.fit_mean == pytest.approx(delay.mean(), rel=1e-12)


def test_memoryless_of_a_delay_shorter_than_a_step_fires_at_once():
    fit = memoryless(Deterministic(0.1), 0.25)
    assert fit.ph.exit[0] == 1.0


# --------------------------------------------------------------------------- reports and errors
def test_report_is_json_ready():
    for fit in (
        fit_dph(Uniform(2.0, 5.0), 0.25),
        fit_cph(Weibull(2.0, 4.0), 3, dt=0.25),
        memoryless(Exponential(2.0), 1.0),
    ):
        rep = json.loads(json.dumps(fit.report()))
        assert {"method", "n_phases", "mean_error", "var_error", "ks", "dt"} <= set(rep)


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda: fit_dph(Uniform(2.0, 5.0), 0.0), "dt"),
        (lambda: fit_dph(Uniform(2.0, 5.0), -1.0), "dt"),
        (lambda: fit_dph(Uniform(2.0, 5.0), 0.25, max_phases=0), "max_phases"),
        (lambda: fit_dph(Uniform(2.0, 5.0), 0.25, quantile=1.5), "quantile"),
        (lambda: fit_dph(Uniform(2.0, 5.0), 0.25, tail="cut"), "tail"),
        (lambda: fit_dph(Uniform(2.0, 5.0), 0.25, rounding="down"), "rounding"),
        (lambda: fit_dph(Exponential(1.0), 0.25, quantile=1.0), "quantile"),
        (lambda: fit_dph(Deterministic(1e6), 1e-3), "phases"),
        (lambda: fit_dph(3.0, 0.25), "Delay"),
        (lambda: fit_cph(Uniform(2.0, 5.0), 4), "moments"),
        (lambda: fit_cph(Uniform(2.0, 5.0), 2, max_phases=1), "max_phases"),
        (lambda: memoryless(Uniform(2.0, 5.0), float("inf")), "dt"),
        (lambda: ContinuousPH(np.ones(1), -np.ones((1, 1))).uniformize(0.0), "dt"),
        (lambda: ContinuousPH(np.ones(1), -np.ones((1, 1))).uniformize(1.0, method="euler"), "method"),
    ],
)
def test_bad_arguments_raise_model_error(call, words):
    with pytest.raises(ModelError, match=words):
        call()


# --------------------------------------------------------------------------- properties
@settings(max_examples=25, deadline=None)
@given(
    mean=st.floats(0.3, 30.0),
    cv=st.floats(0.05, 1.5),
    k=st.integers(1, 12),
    kind=st.sampled_from(["lognormal", "gamma"]),
)
def test_reduced_dph_keeps_the_mean_and_matches_the_variance_unless_it_says_why(mean, cv, k, kind):
    delay = LogNormal.from_mean_cv(mean, cv) if kind == "lognormal" else Gamma(1.0 / cv**2, mean * cv**2)
    dt = 0.5
    fit = fit_dph(delay, dt, max_phases=k)
    # moments of N = ceil(X/dt) from its survival P(N > n) = P(X > n dt), P(N > 0) = 1
    top = int(delay.quantile(1.0 - 1e-13) / dt) + 2
    n = np.arange(top)
    surv = delay.sf((n + 1e-9) * dt)
    surv[0] = 1.0
    m = surv.sum()
    v = (2 * n + 1) @ surv - m * m
    assert fit.n_phases <= k
    assert fit.ph.mean() == pytest.approx(m, rel=1e-6)
    if not fit.note and fit.method == "dph-moments" and k > 1:
        assert fit.ph.var() == pytest.approx(v, rel=1e-5, abs=1e-9)


@pytest.mark.parametrize(
    "ph",
    [
        DiscretePH.geometric(1e-5),  # a mean of 100 000 steps: simulated by its jump chain
        DiscretePH(np.array([0.3, 0.7]), np.array([[0.5, 0.3], [0.1, 0.8]])),  # a cycle between phases
    ],
    ids=["long-geometric", "cyclic"],
)
def test_discrete_ph_sample_moments_match_for_long_and_cyclic_chains(ph):
    x = ph.sample(np.random.default_rng(4), 20000)
    sd = np.sqrt(ph.var())
    assert abs(x.mean() - ph.mean()) < 4.0 * sd / np.sqrt(x.size)
    assert x.std() == pytest.approx(sd, rel=0.05)
