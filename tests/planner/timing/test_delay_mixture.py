"""Mixture delays and the unmodelled-delay component: the delay syntax, the compiler, the belief."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.errors import ModelError
from planner.timing.delay_mixture import Mixture, model_with_unmodelled, unmodelled_delay, with_unmodelled
from planner.timing.delays import DelaySpecError, LogNormal, Uniform, delay_from_spec
from planner.timing.ph_fit import fit_dph
from scenarios.errors import ScenarioError
from scenarios.loader import load_scenario, load_scenario_text

MIX = {"dist": "mixture", "weights": [0.7, 0.3], "of": [
    {"dist": "uniform", "low": 0.5, "high": 2.0}, {"dist": "lognormal", "mean": 5.0, "cv": 0.7}]}  # fmt: skip


def test_a_mixture_answers_like_its_components_weighted():
    m = delay_from_spec(MIX)
    u, ln = Uniform(0.5, 2.0), LogNormal.from_mean_cv(5.0, 0.7)
    t = np.array([0.3, 1.0, 3.0, 10.0])
    assert np.allclose(m.cdf(t), 0.7 * u.cdf(t) + 0.3 * ln.cdf(t))
    assert np.allclose(m.sf(t), 1 - m.cdf(t))
    assert m.mean() == pytest.approx(0.7 * 1.25 + 0.3 * 5.0)
    q = m.quantile([0.1, 0.5, 0.9, 0.999])
    assert np.allclose(m.cdf(q), [0.1, 0.5, 0.9, 0.999], atol=1e-6)
    x = m.sample(np.random.default_rng(0), 40000)
    assert x.mean() == pytest.approx(m.mean(), rel=0.03) and np.mean(x <= 2.0) == pytest.approx(m.cdf(2.0), abs=0.01)
    assert "mixture of 0.7 uniform" in m.describe()


def test_a_mixture_compiles_to_phases_like_any_delay():
    fit = fit_dph(delay_from_spec(MIX), 1.0)
    assert fit.method == "dph-exact" and fit.ks < 1e-3


@pytest.mark.parametrize(
    "spec, key",
    [
        ({"dist": "mixture", "weights": [0.5], "of": []}, "of"),
        ({"dist": "mixture", "weights": [0.5, 0.6], "of": [{"dist": "exponential", "mean": 1}] * 2}, "weights"),
        ({"dist": "mixture", "weights": [1.0], "of": [{"dist": "uniform", "low": 3, "high": 1}]}, "of"),
        ({"dist": "mixture", "weights": [1.0]}, "of"),
        ({"dist": "mixture", "weights": [1.0], "of": [{"dist": "exponential", "mean": 1}], "k": 2}, "k"),
    ],
)
def test_bad_mixture_specs_name_the_key(spec, key):
    with pytest.raises(DelaySpecError) as e:
        delay_from_spec(spec)
    assert e.value.key == key


def _elevator_with(after: str) -> str:
    text = (Path(__file__).resolve().parents[3] / "scenarios" / "data" / "elevator.yaml").read_text()
    old = 'after: {dist: uniform, low: "${exit_low}", high: "${exit_high}"}'
    assert old in text
    return text.replace(old, after)


def test_scenarios_write_mixtures_in_the_delay_syntax_with_located_errors():
    sc = load_scenario_text(_elevator_with("after: {dist: mixture, weights: [0.7, 0.3], of: [1 s, {dist: uniform, "
                                           "low: 2 s, high: 8 s}]}"), "lift.yaml")  # fmt: skip
    d = next(e.delay for e in sc.model.events if e.name == "passenger_exits")
    assert isinstance(d, Mixture) and d.mean() == pytest.approx(0.7 * 1 + 0.3 * 5)
    bad = _elevator_with("after: {dist: mixture, weights: [0.7, 0.3], of: [1 s, {dist: uniform, low: 8 s, high: 2 s}]}")
    with pytest.raises(ScenarioError, match=r"lift.yaml:\d+:\d+: model.events.passenger_exits.after.of"):
        load_scenario_text(bad, "lift.yaml")


def test_the_unmodelled_component_gives_every_late_exit_some_probability():
    authored = Uniform(1.0, 4.0)
    mixed = with_unmodelled(authored, 0.05)
    assert float(authored.sf(6.0)) == 0.0 and float(mixed.sf(6.0)) > 0.01
    assert mixed.mean() == pytest.approx(0.95 * 2.5 + 0.05 * 2 * 2.5)
    assert unmodelled_delay(authored).mean() == pytest.approx(5.0)
    assert with_unmodelled(authored, 0.0) is authored
    with pytest.raises(ModelError, match=r"\[0, 1\)"):
        with_unmodelled(authored, 1.0)


def test_only_person_events_get_the_component():
    sc = load_scenario("elevator")
    m = model_with_unmodelled(sc.model, 0.05)
    delays = {e.name: e.delay for e in m.events}
    assert isinstance(delays["passenger_exits"], Mixture)
    assert delays["door_closes"] is next(e.delay for e in sc.model.events if e.name == "door_closes")
