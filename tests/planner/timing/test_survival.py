"""Fitting delays from right-censored samples: Kaplan–Meier, ML fits, model choice, uncertainty.

Tolerances come from the sample size: a fitted mean must lie within ``Z`` standard
errors of the truth, with the standard error of a censored mean taken as
``sd / sqrt(n_observed)`` (exact for the exponential, ``mean**2 / d``), and a fitted
survival curve within ``Z_KM / sqrt(n_observed)`` of the Kaplan–Meier curve.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.timing.delays import Delay, Exponential, Gamma, LogNormal, Weibull, erlang_mixture
from planner.timing.survival import (
    DelayFit,
    DelaySample,
    InsufficientData,
    fit_candidates,
    fit_delay,
    kaplan_meier,
    km_distance,
)

#: Standard errors allowed between a fitted mean and the truth (a seeded 4-sigma band).
Z = 4.0
#: Allowed sup distance to the KM curve, times 1/sqrt(n_observed) (DKW's 1.36 at 95 %, doubled for censoring).
Z_KM = 2.7


def censored(delay: Delay, n: int, censor_mean: float, seed: int) -> tuple[DelaySample, np.ndarray]:
    """``n`` delays right-censored by independent exponential times; also the true delays."""
    rng = np.random.default_rng(seed)
    x = delay.sample(rng, n)
    c = rng.exponential(censor_mean, n)
    return DelaySample(np.minimum(x, c), x <= c), x


def mean_tolerance(delay: Delay, sample: DelaySample) -> float:
    return Z * math.sqrt(delay.var()) / math.sqrt(sample.n_observed)


# --------------------------------------------------------------------------- the sample
def test_sample_rejects_negative_or_mismatched_durations():
    with pytest.raises(ValueError, match=r"durations\[1\] = -1.0"):
        DelaySample(np.array([1.0, -1.0]), np.array([True, True]))
    with pytest.raises(ValueError, match="one length"):
        DelaySample(np.array([1.0, 2.0]), np.array([True]))
    with pytest.raises(ValueError, match="booleans"):
        DelaySample(np.array([1.0, 2.0]), np.array([2, 1]))
    s = DelaySample([1.0, 2.0, 3.0], [1, 0, 1])
    assert (s.n, s.n_observed, s.n_censored) == (3, 2, 1)


# --------------------------------------------------------------------------- Kaplan–Meier
def test_kaplan_meier_by_hand_with_a_tie_between_an_event_and_a_censoring():
    # times 1, 2 (event), 2 (censored), 3 (censored), 4 (event)
    s = DelaySample(np.array([1.0, 2.0, 2.0, 3.0, 4.0]), np.array([True, True, False, False, True]))
    t, surv = kaplan_meier(s)
    np.testing.assert_array_equal(t, [1.0, 2.0, 4.0])
    # at 1: 5 at risk, 1 event; at 2: 4 at risk (the tied censoring is still at risk); at 4: 1 at risk
    np.testing.assert_allclose(surv, [4 / 5, 4 / 5 * 3 / 4, 0.0])


def test_kaplan_meier_without_censoring_is_one_minus_the_ecdf():
    rng = np.random.default_rng(3)
    x = rng.gamma(2.0, 1.0, 200)
    t, surv = kaplan_meier(DelaySample(x, np.ones(x.size, bool)))
    np.testing.assert_allclose(surv, 1.0 - np.searchsorted(np.sort(x), t, side="right") / x.size, atol=1e-12)


def test_kaplan_meier_follows_the_true_survival_under_censoring():
    delay = Weibull(2.0, 4.0)
    s, _ = censored(delay, 2000, 6.0, seed=5)
    assert km_distance(s, delay.sf) < Z_KM / math.sqrt(s.n_observed)


# --------------------------------------------------------------------------- recovery
FAMILY_CASES = [
    ("exponential", Exponential(4.0), {"mean": 4.0}),
    ("lognormal", LogNormal.from_mean_cv(5.0, 0.7), {"mu": LogNormal.from_mean_cv(5.0, 0.7).mu, "sigma": 0.6315}),
    ("gamma", Gamma(2.5, 2.0), {"shape": 2.5, "scale": 2.0}),
    ("weibull", Weibull(3.0, 4.0), {"shape": 3.0, "scale": 4.0}),
]


@pytest.mark.parametrize(("family", "delay", "truth"), FAMILY_CASES, ids=[c[0] for c in FAMILY_CASES])
def test_each_family_recovers_its_parameters_from_censored_data(family, delay, truth):
    s, _ = censored(delay, 1500, 1.5 * delay.mean(), seed=11)
    assert 0.25 < s.n_censored / s.n < 0.6
    fit = fit_delay(s, families=[family])
    assert fit.family == family
    assert abs(fit.mean - delay.mean()) < mean_tolerance(delay, s)
    # parameters: a relative error of Z / sqrt(d) (times the family's own spread, at most 2)
    for name, value in truth.items():
        scale = abs(value) if name != "mu" else 1.0
        assert abs(float(fit.params[name]) - value) < 2.0 * Z * scale / math.sqrt(s.n_observed), name
    assert fit.km_distance < Z_KM / math.sqrt(s.n_observed)
    # the true mean is inside the fit's interval
    assert fit.mean_ci is not None and fit.mean_ci[0] < delay.mean() < fit.mean_ci[1]


def test_phase_type_recovers_an_erlang_mixture_from_censored_data():
    delay = erlang_mixture([0.3, 0.7], [1, 4], [1.0, 6.0])
    s, _ = censored(delay, 2000, 8.0, seed=2)
    fit = fit_delay(s, families=["phase_type"], max_phases=6)
    assert fit.family == "phase_type"
    assert abs(fit.mean - delay.mean()) < mean_tolerance(delay, s)
    assert fit.km_distance < Z_KM / math.sqrt(s.n_observed)
    w, means = fit.params["weights"], fit.params["means"]
    fast = int(np.argmin(means))
    tol = Z / math.sqrt(s.n_observed)
    assert abs(w[fast] - 0.3) < 2 * tol
    assert abs(means[fast] - 1.0) < 10 * tol and abs(means[1 - fast] - 6.0) < 10 * tol * 6.0
    assert len(fit.params["k"]) == 2


def test_empirical_fit_follows_the_kaplan_meier_curve_and_recovers_the_mean():
    delay = LogNormal.from_mean_cv(3.0, 0.5)
    s, _ = censored(delay, 1500, 6.0, seed=4)
    fit = fit_delay(s, families=["empirical"])
    assert fit.family == "empirical"
    # linear between event times: within the largest Kaplan–Meier step of the steps themselves
    _, surv = kaplan_meier(s)
    assert fit.km_distance <= np.max(-np.diff(np.r_[1.0, surv])) + 1e-12
    assert abs(fit.mean - delay.mean()) < mean_tolerance(delay, s)
    # its spec's equally weighted points have the curve's mean
    assert abs(fit.delay().mean() - fit.mean) < 0.02 * fit.mean


# --------------------------------------------------------------------------- censoring
@pytest.mark.parametrize("family", ["exponential", "lognormal", "weibull", "phase_type"])
def test_censoring_is_handled_where_a_naive_fit_is_biased(family):
    delay = LogNormal.from_mean_cv(5.0, 0.6) if family != "weibull" else Weibull(2.0, 6.0)
    if family == "exponential":
        delay = Exponential(5.0)
    s, _ = censored(delay, 1200, 4.0, seed=21)
    assert s.n_censored / s.n > 0.4
    tol = mean_tolerance(delay, s)
    naive = fit_delay(DelaySample(s.durations, np.ones(s.n, bool)), families=[family], max_phases=6)
    aware = fit_delay(s, families=[family], max_phases=6)
    assert delay.mean() - naive.mean > tol  # the censored durations read as delays: far too short
    assert abs(aware.mean - delay.mean()) < tol


# --------------------------------------------------------------------------- model choice
CHOICE_CASES = [
    ("lognormal", LogNormal.from_mean_cv(5.0, 1.5)),
    ("weibull", Weibull(4.0, 5.0)),
    ("gamma", Gamma(0.4, 10.0)),
    ("phase_type", erlang_mixture([0.4, 0.6], [2, 8], [1.0, 8.0])),
]


@pytest.mark.parametrize(("family", "delay"), CHOICE_CASES, ids=[c[0] for c in CHOICE_CASES])
def test_model_choice_picks_the_true_family_on_clear_cases(family, delay):
    held = []
    for seed in (1, 2, 3):
        s, _ = censored(delay, 1000, 2.0 * delay.mean(), seed=100 + seed)
        fits = fit_candidates(s, rng=seed)
        assert fits[0].family == family  # by AIC: every time
        held.append(max(fits, key=lambda f: f.heldout_loglik).family)
    # one 30 % split scores 300 delays: a noisier criterion, right on most seeds
    assert held.count(family) >= 2, held


def test_exponential_data_prefer_the_exponential_over_its_two_parameter_extensions():
    s, _ = censored(Exponential(3.0), 1500, 6.0, seed=8)
    fits = {f.family: f for f in fit_candidates(s, ["exponential", "gamma", "weibull"])}
    # the nested families gain less than their extra parameter's AIC penalty of 2 (chi2_1 < 2 here)
    assert fits["exponential"].aic < min(fits["gamma"].aic, fits["weibull"].aic)
    assert abs(fits["gamma"].params["shape"] - 1.0) < Z / math.sqrt(s.n_observed)


def test_candidates_come_best_first_with_every_field():
    s, _ = censored(Gamma(2.0, 2.0), 400, 8.0, seed=9)
    fits = fit_candidates(s, rng=np.random.default_rng(0))
    assert {f.family for f in fits} == {"empirical", "exponential", "lognormal", "gamma", "weibull", "phase_type"}
    aics = [f.aic for f in fits]
    assert aics == sorted(aics)
    for f in fits:
        assert isinstance(f, DelayFit)
        assert (f.n, f.n_censored) == (s.n, s.n_censored)
        assert f.heldout_loglik is not None
        assert 0.0 <= f.km_distance <= 1.0
        assert math.isclose(f.aic, 2 * f.n_params - 2 * f.loglik)
    by_held = fit_candidates(s, rng=np.random.default_rng(0), select="heldout")
    held = [f.heldout_loglik for f in by_held]
    assert held == sorted(held, reverse=True)


def test_heldout_selection_is_deterministic_for_a_seed():
    s, _ = censored(LogNormal.from_mean_cv(4.0, 0.8), 300, 8.0, seed=13)
    a = fit_candidates(s, rng=7, select="heldout")
    b = fit_candidates(s, rng=7, select="heldout")
    assert [(f.family, f.heldout_loglik) for f in a] == [(f.family, f.heldout_loglik) for f in b]
    with pytest.raises(ValueError, match="needs rng"):
        fit_candidates(s, select="heldout")


# --------------------------------------------------------------------------- too few, uncertainty
def test_fit_delay_raises_insufficient_data_naming_the_counts():
    s = DelaySample(np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]), np.array([1, 1, 1, 1, 0, 0, 0], bool))
    with pytest.raises(InsufficientData, match=r"4 of n=7 fired \(3 censored\).*min_observed=5") as e:
        fit_delay(s)
    assert isinstance(e.value, ValueError)
    assert (e.value.n, e.value.n_observed, e.value.min_observed) == (7, 4, 5)
    assert fit_delay(s, min_observed=4).n == 7
    with pytest.raises(InsufficientData):
        fit_candidates(DelaySample([1.0, 2.0], [True, False]))


def test_fit_delay_rejects_bad_arguments():
    s, _ = censored(Exponential(1.0), 50, 2.0, seed=1)
    with pytest.raises(ValueError, match="select"):
        fit_delay(s, select="bic")
    with pytest.raises(ValueError, match="families"):
        fit_delay(s, families=["pareto"])
    with pytest.raises(ValueError, match="min_observed"):
        fit_delay(s, min_observed=1)


def test_the_mean_interval_is_wide_with_few_samples_and_covers_the_truth():
    delay = Exponential(4.0)
    widths = {}
    for n in (15, 500):
        s, _ = censored(delay, n, 8.0, seed=3)
        ci = fit_delay(s, families=["exponential"], min_observed=2).mean_ci
        widths[n] = ci[1] / ci[0]
    assert widths[15] > 2.0 > 1.3 > widths[500]
    # coverage over repeated small samples: 95 % nominal, binomial band for 300 repetitions
    hits = {"exponential": 0, "weibull": 0}
    reps = 300
    for seed in range(reps):
        s, _ = censored(delay, 30, 8.0, seed=1000 + seed)
        for fam in hits:
            ci = fit_delay(s, families=[fam], min_observed=2).mean_ci
            hits[fam] += bool(ci and ci[0] < delay.mean() < ci[1])
    band = 3.0 * math.sqrt(0.95 * 0.05 / reps)
    for fam, h in hits.items():
        assert h / reps > 0.95 - band, fam


def test_delay_spec_and_delay_agree_for_every_family():
    s, _ = censored(Gamma(2.0, 1.5), 300, 6.0, seed=17)
    for fit in fit_candidates(s):
        spec = fit.delay_spec()
        assert spec["dist"] in ("empirical", "exponential", "lognormal", "gamma", "weibull", "mixture")
        d = fit.delay()
        from planner.timing.delays import delay_from_spec

        if fit.family == "phase_type":  # the one mixture kind, of Erlangs; the spec loads as the delay
            assert all(c["dist"] == "erlang" for c in spec["of"])
            of = [{**c, "mean": float(c["mean"].split()[0])} for c in spec["of"]]
            loaded = delay_from_spec({**spec, "of": of})
            assert loaded.n_phases == d.n_phases and math.isclose(loaded.mean(), d.mean(), rel_tol=1e-8)
        assert math.isclose(d.mean(), fit.mean, rel_tol=0.02), fit.family
        t = np.array([0.5, 2.0, 5.0])
        assert np.max(np.abs(d.sf(t) - fit.sf(t))) < 0.02
        assert fit.report()["spec"] == spec


def test_degenerate_samples_fit_without_error():
    # every delay the same: the two-parameter families degenerate; what is left is near-deterministic
    same = fit_delay(DelaySample([2.0] * 10, [True] * 10))
    assert same.mean == pytest.approx(2.0, rel=1e-3)
    assert same.delay().var() < 0.01
    # zeros (fired the tick they were enabled), tiny and huge scales
    assert fit_delay(DelaySample([0, 0, 0.25, 0.5, 1, 2, 3], [True] * 7)).mean > 0
    for scale in (1e-4, 1e5):
        fit = fit_delay(DelaySample(scale * np.array([1.0, 2.0, 3.0, 5.0, 10.0]), [True] * 5))
        assert fit.mean == pytest.approx(4.2 * scale, rel=0.05)


def test_the_empirical_curve_keeps_the_mean_of_delays_logged_at_tick_resolution():
    rng = np.random.default_rng(6)
    x = np.ceil(rng.uniform(1.0, 3.0, 4000) * 4.0) / 4.0  # 4 Hz ticks: many ties
    fit = fit_delay(DelaySample(x, np.ones(x.size, bool)), families=["empirical"])
    assert fit.mean == pytest.approx(x.mean(), abs=0.02)
    assert fit.delay().mean() == pytest.approx(x.mean(), abs=0.02)


def test_few_heavily_censored_delays_give_a_wide_interval():
    s = DelaySample(np.arange(1.0, 21.0), np.array([True] * 5 + [False] * 15))
    fit = fit_delay(s, families=["exponential", "weibull", "gamma"])
    assert fit.mean_ci is not None and fit.mean_ci[1] / fit.mean_ci[0] > 4.0


def ticked(delay: Delay, n: int, censor_mean: float, hz: float, seed: int) -> DelaySample:
    """Delays as the world logs them: fired on tick ``max(1, ceil(x hz))``, censored at a whole tick."""
    rng = np.random.default_rng(seed)
    x = delay.sample(rng, n)
    fire = np.maximum(1.0, np.ceil(x * hz - 1e-9))
    end = np.floor(rng.exponential(censor_mean, n) * hz)
    observed = fire <= end
    return DelaySample(np.where(observed, fire, end) / hz, observed, resolution=1.0 / hz)


@pytest.mark.parametrize("family", ["lognormal", "phase_type", "empirical"])
def test_a_resolution_removes_the_half_tick_bias_of_delays_logged_in_ticks(family):
    delay = LogNormal.from_mean_cv(3.0, 0.6)
    s = ticked(delay, 3000, 6.0, hz=1.0, seed=31)
    tol = mean_tolerance(delay, s)
    exact = fit_delay(s, families=[family])
    blind = fit_delay(DelaySample(s.durations, s.observed), families=[family])
    assert abs(exact.mean - delay.mean()) < tol
    assert blind.mean - delay.mean() > tol  # read as exact times, a tick of 1 s adds about half a second
    assert exact.km_distance < Z_KM / math.sqrt(s.n_observed)


def test_model_choice_on_tick_data_picks_the_true_family_on_a_clear_case():
    delay = Weibull(3.0, 4.0)
    for seed in (0, 1):
        s = ticked(delay, 2000, 8.0, hz=4.0, seed=seed)
        fit = fit_delay(s)
        assert fit.family == "weibull"
        assert abs(fit.mean - delay.mean()) < mean_tolerance(delay, s)


def test_a_bad_resolution_is_rejected():
    with pytest.raises(ValueError, match="resolution"):
        DelaySample([1.0], [True], resolution=-0.25)
    assert DelaySample([1.0, 2.0], [True, False], 0.25).subset(np.array([1])).resolution == 0.25
