"""Oracle people models: what a population really draws, in the people-model format, planned with."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from npc_agent.population_file import load_population, parse_population
from npc_agent.population_oracle import delay_spec, oracle_people_model, scaled, write_oracle
from planner.timing.delay_mixture import Mixture
from planner.timing.delays import (
    Deterministic,
    Empirical,
    Erlang,
    ErlangMixture,
    Exponential,
    Gamma,
    LogNormal,
    Uniform,
    delay_from_spec,
)
from scenarios.loader import load_scenario
from tests.npc_agent.test_population_file import LOGNORMAL


def _seconds(spec):
    """A written spec back in seconds (``"2 s"`` -> 2.0), for delay_from_spec."""
    if isinstance(spec, dict):
        return {k: _seconds(v) for k, v in spec.items()}
    if isinstance(spec, list):
        return [_seconds(v) for v in spec]
    if isinstance(spec, str) and spec.endswith(" s"):
        return float(spec[:-2])
    return spec


@pytest.mark.parametrize(
    "delay",
    [
        Deterministic(2.0),
        Exponential(3.0),
        Uniform(1, 4),
        Erlang(3, 6.0),
        Gamma(2.0, 1.5),
        LogNormal.from_mean_cv(5, 0.7),
        Empirical((1.0, 2.0, 4.0)),
        Mixture((0.5, 0.5), (Uniform(1, 2), Deterministic(3.0))),
        ErlangMixture((0.3, 0.7), (1, 4), (1.0, 6.0)),
    ],  # fmt: skip
)
def test_scaling_keeps_the_family_and_the_spec_reads_back(delay):
    twice = scaled(delay, 2.0)
    assert type(twice) is type(delay)
    assert twice.mean() == pytest.approx(2 * delay.mean())
    assert twice.scv() == pytest.approx(delay.scv())
    back = delay_from_spec(_seconds(delay_spec(twice)))
    assert back.mean() == pytest.approx(twice.mean(), rel=1e-5)


def test_the_oracle_of_the_elevator_writes_what_each_population_draws():
    sc = load_scenario("elevator")
    ev = {p: oracle_people_model(load_population(p), sc)["events"] for p in ("polite", "hesitant", "rude")}
    assert ev["polite"]["passenger_exits"] == {"dist": "uniform", "low": "1 s", "high": "4 s"}
    assert ev["hesitant"]["passenger_exits"] == {"dist": "uniform", "low": "2 s", "high": "8 s"}
    assert ev["rude"]["passenger_exits"] == {"dist": "deterministic", "value": "0.25 s"}  # no hesitation: one tick
    pm = oracle_people_model(parse_population(LOGNORMAL, "mix.yaml"), sc)
    d = delay_from_spec(_seconds(pm["events"]["passenger_exits"]))
    assert isinstance(d, Mixture) and d.weights == pytest.approx((0.7, 0.3))
    assert d.mean() == pytest.approx(0.7 * 1.0 + 0.3 * 5.0, rel=1e-4)
    assert pm["people_model"] == 1 and pm["scenario"] == "elevator" and pm["content_hash"] == sc.content_hash
    assert pm["priors"] == {"intent": {"exit": 0.5, "stay": 0.5}} and pm["fit"]["oracle"] is True


def test_the_oracle_matches_the_hesitation_the_players_really_draw():
    """Monte Carlo: the scripted passenger's drawn hesitation has the oracle's distribution."""
    from game_server.world import World
    from npc_agent.scripted import make_controller

    sc = load_scenario("elevator")
    d = delay_from_spec(
        _seconds(oracle_people_model(load_population("brisk_hesitant"), sc)["events"]["passenger_exits"])
    )
    ticks = []
    for seed in range(600):
        c = make_controller("brisk_hesitant", "player_0")
        c.act(World(sc.world, seed), np.random.default_rng([seed, 2]))
        ticks.append(c.hesitation_ticks)
    seconds = np.asarray(ticks) / sc.world.tick_hz
    for t in (1.0, 2.0, 4.0, 6.0):  # the draws are rounded up to ticks: compare at tick boundaries
        assert np.mean(seconds <= t) == pytest.approx(float(d.cdf(t)), abs=0.05)


def test_events_the_population_does_not_draw_keep_the_authored_delay(tmp_path):
    sc = load_scenario("narrow_bridge")
    pm = oracle_people_model(load_population("hesitant"), sc)
    assert pm["events"] == {}
    assert any("player_arrives: authored delay kept" in n for n in pm["fit"]["notes"])
    queue = oracle_people_model(load_population("polite"), load_scenario("queue"))
    assert queue["events"]["wanders_off_1"] == {"dist": "uniform", "low": "4 s", "high": "30 s"}
    path = write_oracle(load_population("hesitant"), load_scenario("elevator"), tmp_path / "o" / "pm.yaml")
    assert yaml.safe_load(path.read_text())["population"] == "hesitant"
