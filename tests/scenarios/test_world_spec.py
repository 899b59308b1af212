"""The map/world/grounding sections parse into frozen records; bad ones give located errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from planner.timing.delays import Deterministic, Uniform
from scenarios.errors import ScenarioError
from scenarios.loader import load_scenario, load_scenario_text
from scenarios.source import parse_yaml
from scenarios.world_spec import WorldSpec, parse_world

EVENTS = {"door_closes": Deterministic(8.0), "exits": Uniform(1.0, 4.0)}

BASE = """\
parameters: {noise: 0.2}
map:
  rows: |
    #####
    #LPL#
    ##D##
    #.N.#
    #####
  legend:
    "#": wall
    L: {tile: lift, region: cabin}
    P: {tile: lift, region: cabin, spawn: passenger}
    D: {tile: door, region: doorway}
    ".": {tile: floor, region: lobby}
    N: {tile: floor, region: lobby, spawn: robot}
world:
  tick_hz: 4
  max_seconds: 20
  objects:
    lift_door:
      kind: door
      cells: doorway
      states: [open, closed]
      timers: [{in: open, on: door_closes, to: closed}]
  end: [{object: lift_door, state: closed}]
  intentions:
    intent: {prior: {exit: 0.5, stay: 0.5}}
  seats:
    npc_0: {role: npc, spawn: robot, goal: {region: cabin, check: end}, reward: {reached: 60, failed: -60}}
    player_0:
      role: person
      spawn: passenger
      intention: intent
      goals:
        exit: {text: "Get off", region: lobby, check: end}
        stay: {text: "Ride on", region: cabin, check: end}
      scripted: {hesitation: exits}
grounding:
  features:
    door_open: {object_state: {object: lift_door, state: open}}
    near: {distance: {agent: player_0, region: doorway}}
  observations:
    rules:
      - {when: {door_open: false}, symbol: ec}
      - {when: {near: 1}, symbol: px}
      - {symbol: ps}
    noise: [{among: [px, ps], p: noise}]
  actions:
    move: {toward: cabin}
    wait: stay
"""


def parse(text: str, events=EVENTS) -> WorldSpec:
    spec = parse_world(parse_yaml(text, "s.yaml"), events)
    assert spec is not None
    return spec


def error(text: str, events=EVENTS) -> ScenarioError:
    with pytest.raises(ScenarioError) as e:
        parse_world(parse_yaml(text, "s.yaml"), events)
    return e.value


def test_sections_parse_into_frozen_records():
    s = parse(BASE)
    assert s.tick_hz == 4 and s.max_ticks == 80
    assert s.objects["lift_door"].timers[0].event == "door_closes"
    assert s.objects["lift_door"].blocking == frozenset({"closed"})
    assert list(s.seats) == ["npc_0", "player_0"]
    assert s.seats["npc_0"].reward.reached == 60
    assert s.intentions["intent"].prior == {"exit": 0.5, "stay": 0.5}
    assert s.grounding.channels[0].noise[0].p == 0.2  # the parameter's value
    assert s.grounding.actions["move"].region == "cabin"
    assert s.delays["door_closes"] is EVENTS["door_closes"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.tick_hz = 2  # type: ignore[misc]


def test_a_file_without_a_map_has_no_world():
    assert parse_world(parse_yaml("model: {}\n", "m.yaml"), {}) is None


def test_world_without_map_is_an_error():
    e = error("world: {seats: {}}\n")
    assert "a world needs a 'map' section" in e.message


def test_unknown_event_names_the_timer_and_lists_the_model_events():
    e = error(BASE, {"exits": Uniform(1.0, 4.0)})
    assert e.path == "world.objects.lift_door.timers[0].on" and e.line == 24
    assert "unknown event 'door_closes'" in e.message and "exits" in e.message


def test_prior_must_sum_to_one():
    e = error(BASE.replace("{exit: 0.5, stay: 0.5}", "{exit: 0.5, stay: 0.6}"))
    assert e.path == "world.intentions.intent.prior" and "sum to 1" in e.message


def test_missing_goal_for_an_intention_value():
    e = error(BASE.replace('        stay: {text: "Ride on", region: cabin, check: end}\n', ""))
    assert e.path == "world.seats.player_0.goals" and "no goal for intention value 'stay'" in e.message


def test_unknown_feature_in_a_rule_is_named():
    e = error(BASE.replace("{when: {near: 1}, symbol: px}", "{when: {far: 1}, symbol: px}"))
    assert e.path == "grounding.observations.rules[1].when.far" and "unknown feature 'far'" in e.message


def test_noise_parameter_must_exist():
    e = error(BASE.replace("parameters: {noise: 0.2}\n", ""))
    assert e.path == "grounding.observations.noise[0].p" and "parameter 'noise'" in e.message


def test_unknown_role_and_field_are_named():
    e = error(BASE.replace("role: npc", "role: boss"))
    assert e.path == "world.seats.npc_0.role"
    e = error(BASE.replace("  max_seconds: 20\n", "  max_seconds: 20\n  speed: 3\n"))
    assert e.path == "world.speed" and "unknown field 'speed'" in e.message


def test_last_rule_must_be_the_default():
    e = error(BASE.replace("      - {symbol: ps}\n", ""))
    assert "the last rule must have no 'when'" in e.message


def test_bad_action_grounding_is_named():
    e = error(BASE.replace("wait: stay", "wait: hover"))
    assert e.path == "grounding.actions.wait" and "hover" in e.message


def test_inline_hesitation_delay_is_accepted():
    s = parse(
        BASE.replace("scripted: {hesitation: exits}", "scripted: {hesitation: {dist: uniform, low: 1 s, high: 2 s}}")
    )
    key = s.seats["player_0"].scripted["hesitation"]
    assert s.delays[key].mean() == pytest.approx(1.5)


@pytest.mark.parametrize("name", ["elevator", "narrow_bridge", "queue"])
def test_shipped_scenarios_have_worlds_that_match_their_models(name):
    sc = load_scenario(name)
    w = sc.world
    assert isinstance(w, WorldSpec)
    assert any(s.role == "npc" for s in w.seats.values())
    # every model observation has a channel, every model action a grounding
    assert [c.name for c in w.grounding.channels] == [o.name for o in sc.model.observations]
    assert set(w.grounding.actions) == {a.name for a in sc.model.actions}
    for ev in [t.event for o in w.objects.values() for t in o.timers]:
        assert w.delays[ev] is next(e.delay for e in sc.model.events if e.name == ev)
    for seat in w.seats.values():
        assert seat.reward.reached > 0


BROKEN_WORLD = Path(__file__).parent / "broken_world"
LIFT = BROKEN_WORLD / "world_symbol_mismatch.yaml"


def load_error(text: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as e:
        load_scenario_text(text, "lift.yaml")
    return e.value


def test_a_world_symbol_the_model_does_not_declare_names_the_rule():
    expect = LIFT.read_text().splitlines()[0].removeprefix("# expect: ")
    with pytest.raises(ScenarioError) as e:
        load_scenario(LIFT)
    assert str(e.value) == f"{LIFT}:{expect}"


def test_the_world_symbols_checked_are_those_under_model_observations():
    good = LIFT.read_text().replace("{symbol: pz}", "{symbol: px}")
    assert load_scenario_text(good, "lift.yaml").world is not None
    e = load_error(good.replace("symbols: [ec, px, ps]", "symbols: [ec, ps]").replace("px: 0.5, ps: 0.5", "ps: 1"))
    assert e.path == "grounding.observations.cue.rules[1].symbol" and "'px'" in e.message


def test_a_model_observation_without_a_channel_is_named():
    good = LIFT.read_text().replace("{symbol: pz}", "{symbol: px}")
    e = load_error(
        good[: good.index("    position:\n      rules:")] + "  actions: {wait: stay, move: {toward: cabin}}\n"
    )
    assert e.path == "grounding.observations" and "no channel for the model's observation(s) position" in e.message


def test_a_grounding_without_observations_for_an_observing_model_is_an_error():
    good = LIFT.read_text().replace("{symbol: pz}", "{symbol: px}")
    start, end = good.index("  observations:\n    cue:\n      rules"), good.index("  actions: {wait")
    e = load_error(good[:start] + good[end:])
    assert e.path == "grounding" and "the model observes cue, position" in e.message


def test_one_unnamed_channel_for_a_model_with_two_observations_is_an_error():
    good = LIFT.read_text().replace("{symbol: pz}", "{symbol: px}")
    start, end = good.index("  observations:\n    cue:\n      rules"), good.index("  actions: {wait")
    unnamed = "  observations:\n    rules: [{symbol: px}]\n"
    e = load_error(good[:start] + unnamed + good[end:])
    assert e.path == "grounding.observations" and "name a channel for each of cue, position" in e.message


def test_inline_hesitation_delays_are_written_as_in_the_model():
    inline = "scripted: {hesitation: exits, extra_hesitation: {dist: lognormal, mean: 8 ticks, cv: 0.5}}"
    s = parse(BASE.replace("scripted: {hesitation: exits}", inline))
    key = s.seats["player_0"].scripted["extra_hesitation"]
    assert key == "player_0.extra_hesitation" and s.delays[key].mean() == pytest.approx(2.0)  # 8 ticks at 4 Hz
    e = error(
        BASE.replace("scripted: {hesitation: exits}", "scripted: {extra_hesitation: {dist: uniform, low: 1, high: 2}}")
    )
    assert e.path == "world.seats.player_0.scripted.extra_hesitation.low" and "add a unit" in e.message
    e = error(BASE.replace("scripted: {hesitation: exits}", "scripted: {extra_hesitation: dawdles}"))
    assert e.path == "world.seats.player_0.scripted.extra_hesitation" and "unknown event 'dawdles'" in e.message
