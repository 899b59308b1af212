"""A scenario that writes a delay as an ``erlang_mixture`` loads, compiles exactly and its world draws from it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from game_server.world import World
from game_server.world.objects import draw_seconds
from planner.pogsmdp.compile import compile_model
from planner.timing.delays import erlang_mixture
from scenarios.errors import ScenarioError
from scenarios.loader import load_scenario_text

ELEVATOR = Path(__file__).resolve().parents[2] / "scenarios" / "data" / "elevator.yaml"
DOOR = "{dist: erlang_mixture, weights: [0.25, 0.75], k: [2, 6], means: [4 s, 24 ticks]}"
EXITS = "{dist: erlang_mixture, weights: [0.6, 0.4], k: [1, 3], means: [1500 ms, 5 s]}"


def text(door: str = DOOR, exits: str = EXITS) -> str:
    src = ELEVATOR.read_text(encoding="utf-8")
    assert "after: ${door_time}" in src and 'after: {dist: uniform, low: "${exit_low}", high: "${exit_high}"}' in src
    src = src.replace("after: ${door_time}", f"after: {door}")
    return src.replace('after: {dist: uniform, low: "${exit_low}", high: "${exit_high}"}', f"after: {exits}")


@pytest.fixture(scope="module")
def scenario():
    return load_scenario_text(text(), "elevator_ph.yaml")


def test_the_delays_load_with_their_durations_in_seconds(scenario):
    ev = {e.name: e for e in scenario.model.events}
    # 24 ticks at 4 Hz are 6 s
    assert ev["door_closes"].delay == erlang_mixture([0.25, 0.75], [2, 6], [4.0, 6.0])
    assert ev["passenger_exits"].delay == erlang_mixture([0.6, 0.4], [1, 3], [1.5, 5.0])


def test_the_scenario_compiles_each_phase_type_delay_as_its_own_chain(scenario):
    compiled = compile_model(scenario.model)
    for name, phases in (("door_closes", 8), ("passenger_exits", 4)):
        fit = compiled.report["events"][name]
        assert fit["method"] == "cph-exact", fit
        assert fit["phases"] == phases
        assert fit["ks"] < 1e-8


def test_the_world_draws_the_door_timer_from_the_mixture(scenario):
    delay = scenario.world.delays["door_closes"]
    drawn = np.array([World(scenario.world, seed).objects["lift_door"].delay_s for seed in range(600)])
    assert abs(drawn.mean() - delay.mean()) < 4.0 * math.sqrt(delay.var() / drawn.size)
    assert stats.kstest(drawn, delay.cdf).pvalue > 0.001


def test_the_sampler_draws_the_persons_delay_from_the_mixture(scenario):
    delay = scenario.world.delays["passenger_exits"]
    rng = np.random.default_rng(9)
    drawn = np.array([draw_seconds(delay, rng) for _ in range(4000)])
    assert abs(drawn.mean() - delay.mean()) < 4.0 * math.sqrt(delay.var() / drawn.size)
    assert stats.kstest(drawn, delay.cdf).pvalue > 0.001


@pytest.mark.parametrize(
    ("door", "field", "words"),
    [
        ("{dist: erlang_mixture, weights: [0.5, 0.4], k: [1, 2], means: [1 s, 2 s]}", "weights", "sum to 1"),
        ("{dist: erlang_mixture, weights: [1], k: [2], means: [3]}", "means", "duration"),
        ("{dist: erlang_mixture, weights: [0.5, 0.5], k: [1], means: [1 s, 2 s]}", "weights", "same length"),
        ("{dist: erlang_mixture, weights: [1], k: [0], means: [1 s]}", "k", ""),
    ],
)
def test_a_bad_mixture_is_an_error_naming_file_line_and_field(door, field, words):
    with pytest.raises(ScenarioError) as e:
        load_scenario_text(text(door=door), "elevator_ph.yaml")
    err = e.value
    assert err.file == "elevator_ph.yaml" and err.line > 0
    assert "door_closes" in err.path and field in err.path, str(err)
    assert words in err.message, str(err)


def test_every_fitted_delay_spec_loads_in_a_scenario_as_the_fit():
    import json

    from planner.timing.delays import Gamma
    from planner.timing.survival import DelaySample, fit_candidates

    rng = np.random.default_rng(3)
    x, c = Gamma(2.0, 1.5).sample(rng, 300), rng.exponential(6.0, 300)
    fits = fit_candidates(DelaySample(np.minimum(x, c), x <= c))
    assert len(fits) == 6
    for fit in fits:
        spec = fit.delay_spec()
        json.dumps(fit.report())  # JSON-ready
        loaded = load_scenario_text(text(exits=json.dumps(spec)), "fitted.yaml")
        delay = {e.name: e for e in loaded.model.events}["passenger_exits"].delay
        assert delay.kind == spec["dist"]
        assert math.isclose(delay.mean(), fit.delay().mean(), rel_tol=1e-8), fit.family
        assert math.isclose(delay.mean(), fit.mean, rel_tol=0.02), fit.family
