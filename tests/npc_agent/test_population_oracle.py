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
    Exponential,
    Gamma,
    LogNormal,
    Uniform,
    delay_from_spec,
    erlang_mixture,
)
from scenarios.loader import load_scenario
from tests.npc_agent.test_population_file import LOGNORMAL


def _samples(spec):
    assert spec["dist"] == "empirical"
    return [float(x.split()[0]) for x in spec["samples"]]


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
        erlang_mixture((0.3, 0.7), (1, 4), (1.0, 6.0)),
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
    # the hesitation (rounded up to ticks, from the start) and the walk: 3 moves to the door during it, 2 out
    support = {p: (min(_samples(e["passenger_exits"])), max(_samples(e["passenger_exits"]))) for p, e in ev.items()}
    assert support["polite"] == (1.75, 4.5)  # U(1, 4) s, then 0.5 s out
    assert support["hesitant"] == pytest.approx((2.75, 8.5), abs=0.25)  # U(2, 8) s, then out
    assert support["rude"] == (1.25, 1.25)  # no hesitation: the walk alone, 5 moves
    pm = oracle_people_model(parse_population(LOGNORMAL, "mix.yaml"), sc)
    d = delay_from_spec(_seconds(pm["events"]["passenger_exits"]))
    assert isinstance(d, Mixture) and d.weights == pytest.approx((0.7, 0.3))
    assert 0.7 * 1.0 + 0.3 * 5.0 + 0.5 < d.mean() < 0.7 * 1.0 + 0.3 * 5.0 + 1.0
    assert pm["people_model"] == 1 and pm["scenario"] == "elevator" and pm["content_hash"] == sc.content_hash
    assert pm["priors"] == {"intent": {"exit": 0.5, "stay": 0.5}} and pm["fit"]["oracle"] is True


def test_events_the_population_does_not_draw_keep_the_authored_delay(tmp_path):
    sc = load_scenario("narrow_bridge")
    pm = oracle_people_model(load_population("hesitant"), sc)
    assert pm["events"] == {}
    assert any("player_arrives: authored delay kept" in n for n in pm["fit"]["notes"])
    queue = oracle_people_model(load_population("polite"), load_scenario("queue"))
    assert queue["events"]["wanders_off_1"] == {"dist": "uniform", "low": "4 s", "high": "30 s"}
    path = write_oracle(load_population("hesitant"), load_scenario("elevator"), tmp_path / "o" / "pm.yaml")
    assert yaml.safe_load(path.read_text())["population"] == "hesitant"


@pytest.mark.parametrize("population", ["slow", "hesitant", "polite", "brisk_hesitant"])
def test_the_oracle_delay_of_getting_off_includes_the_walk_at_the_types_speed(population):
    """Monte Carlo in the world: the tick a scripted passenger who gets off is out of the lift and
    the doorway (what the abstraction reads as ``passenger_exits``) has the oracle's distribution,
    walk included; a slow passenger's differs from the authored model's."""
    from game_server.world import Action, World
    from npc_agent.scripted import make_controller

    sc = load_scenario("elevator")
    d = delay_from_spec(_seconds(oracle_people_model(load_population(population), sc)["events"]["passenger_exits"]))
    spec = sc.world
    out = []
    for seed in range(800):
        world = World(spec, seed)
        if world.agent("player_0").intention != "exit":
            continue
        c = make_controller(population, "player_0")
        rng = np.random.default_rng([seed, 2, 1])
        seen = None
        while not world.done and seen is None:
            world.step({"player_0": c.act(world, rng), "npc_0": Action.STAY})
            cell = world.agent("player_0").cell
            if cell not in world.map.regions["cabin"] and cell not in world.map.regions["doorway"]:
                seen = world.tick / world.tick_hz
        out.append(seen if seen is not None else np.inf)
    seconds = np.asarray(out)
    for t in (2.0, 3.0, 4.0, 5.0, 6.0, 7.0):  # all below the door's 8 s: uncensored
        assert np.mean(seconds <= t + 1e-9) == pytest.approx(float(d.cdf(t + 1e-9)), abs=0.08), t
    if population == "slow":
        authored = {e.name: e.delay for e in sc.model.events}["passenger_exits"]
        assert d.mean() > authored.mean() + 1.0  # its walk: a move every third tick
