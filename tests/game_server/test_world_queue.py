"""The queue's world has one seat, spawn, goal and observation channel per person, for any ``people``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from npc_agent.population import fill_seats, play_episode
from scenarios.errors import ScenarioError
from scenarios.loader import load_scenario, load_scenario_text
from scenarios.source import parse_yaml
from scenarios.world_spec import expand_world_templates, parse_world


@pytest.mark.parametrize("people", [1, 3, 4])
def test_queue_world_has_a_seat_and_a_posture_channel_per_person(people):
    sc = load_scenario("queue", {"people": str(people)})
    w = sc.world
    persons = [f"player_{k}" for k in range(people)]
    assert list(w.seats) == ["npc_0", *persons]
    assert [w.seats[s].intention for s in persons] == [f"intent_{i}" for i in range(1, people + 1)]
    assert [w.seats[s].scripted["browse_for"] for s in persons] == [f"wanders_off_{i}" for i in range(1, people + 1)]
    assert [c.name for c in w.grounding.channels] == [o.name for o in sc.model.observations]
    assert {f.agent for f in w.grounding.features if f.agent != "self"} == set(persons)
    assert w.seats[persons[-1]].reward.reached == 40  # model_agent person_{people}


@pytest.mark.parametrize("people", [1, 3, 4])
def test_a_scripted_queue_episode_serves_the_queuing_people_and_the_npc(people):
    spec = load_scenario("queue", {"people": str(people)}).world
    world = play_episode(spec, 1, fill_seats(spec))
    out = world.outcome()
    assert world.done and out["reason"] == "goals"
    assert all(a["goal_reached"] for a in out["agents"].values())
    queuing = [s for s, a in out["agents"].items() if a["intention"] == "queuing"]
    assert queuing and all(out["agents"][s]["tick_reached"] is not None for s in queuing)
    assert list(world.observe("npc_0")) == [f"posture_{i}" for i in range(1, people + 1)]


def test_the_default_queue_keeps_its_two_people():
    w = load_scenario("queue").world
    assert list(w.seats) == ["npc_0", "player_0", "player_1"]
    assert w.map.spawns["person_1"] == ((6, 3),) and w.map.spawns["person_2"] == ((6, 4),)


TEMPLATE = """\
model:
  indices: {i: "1..2", k: [a, b]}
map:
  rows: |
    #####
    #12N#
    #####
  legend:
    "#": wall
    "1": {tile: floor, spawn: s1}
    "2": {tile: floor, spawn: s2}
    N: {tile: floor, region: home, spawn: n}
world:
  seats:
    npc_0: {role: npc, spawn: n, goal: {always: true}}
    "player_{i-1}": {role: person, spawn: "s{i}", goal: {region: home}}
grounding:
  features:
    "near_{i}": {distance: {agent: "player_{i-1}", region: home}}
"""


def test_world_templates_expand_keys_with_index_offsets():
    doc = expand_world_templates(parse_yaml(TEMPLATE, "t.yaml"))
    assert list(doc.data["world"]["seats"]) == ["npc_0", "player_0", "player_1"]
    assert doc.data["world"]["seats"]["player_1"]["spawn"] == "s2"
    assert doc.data["grounding"]["features"]["near_2"] == {"distance": {"agent": "player_1", "region": "home"}}
    assert doc.where(("world", "seats", "player_1", "spawn")) == (16, 36)  # the template's place


def test_an_error_in_a_replicated_entry_points_at_the_template():
    bad = TEMPLATE.replace('spawn: "s{i}"', 'spawn: "t{i}"')
    with pytest.raises(ScenarioError) as e:
        parse_world(parse_yaml(bad, "t.yaml"), {})
    assert (e.value.line, e.value.path) == (16, "world.seats.player_0.spawn")
    assert "missing spawn 't1'" in e.value.message


def test_an_offset_on_a_named_index_value_is_a_located_error():
    bad = TEMPLATE.replace(
        '"near_{i}": {distance: {agent: "player_{i-1}"', '"near_{k}": {distance: {agent: "player_{k-1}"'
    )
    with pytest.raises(ScenarioError) as e:
        parse_world(parse_yaml(bad, "t.yaml"), {})
    assert e.value.line == 18 and "an index offset needs a numeric index value, got 'a'" in e.value.message


def test_queue_with_more_people_than_the_map_has_places_fails_with_a_located_error():
    src = Path(load_scenario("queue").path).read_text(encoding="utf-8").replace("max: 8,", "max: 9,")
    with pytest.raises(ScenarioError) as e:
        load_scenario_text(src, "queue.yaml", {"people": "9"})
    assert e.value.path == "world.seats.player_8.spawn" and "missing spawn 'person_9'" in e.value.message


def test_a_shopper_walking_around_a_browser_to_the_counter_is_not_seen_leaving():
    """Out of the line and walking toward the counter reads as queuing (``facing_counter``), not ``away``
    (served or gone): the NPC's model took a queuing shopper who stepped around a browser for served."""
    from game_server.world import Action, World

    sc = load_scenario("queue")
    world = World(sc.world, 0)
    # the browser stands first in line; the queuing shopper has stepped out beside it
    world.place(
        {"npc_0": (1, 8), "player_0": (6, 3), "player_1": (7, 4)},
        intentions={"player_0": "browsing", "player_1": "queuing"},
    )
    me = world.agent("npc_0").index
    world.step({"player_1": Action.NORTH})  # beside the line, one step nearer the counter
    assert world.grounder.true_symbols(me)["posture_2"] == "facing_counter"
    world.step({"player_1": Action.EAST})  # beside the line, walking away from the counter
    assert world.grounder.true_symbols(me)["posture_2"] == "away"


def test_in_scripted_episodes_a_waiting_shopper_walking_toward_the_counter_never_reads_away():
    from game_server.world import World

    spec = load_scenario("queue").world
    seen = 0
    for seed in range(12):
        world = World(spec, seed)
        controllers = fill_seats(spec)
        rng = np.random.default_rng(seed)
        me = world.agent("npc_0").index
        field = world.map.distance_field("service")
        while not world.done:
            world.step({sid: c.act(world, rng) for sid, c in controllers.items()})
            for k, sid in enumerate(("player_0", "player_1")):
                a = world.agent(sid)
                if a.intention != "queuing" or a.served or a.cell == a.prev_cell:
                    continue
                if field[a.cell] < field[a.prev_cell]:
                    seen += 1
                    assert world.grounder.true_symbols(me)[f"posture_{k + 1}"] != "away", (seed, world.tick, sid)
    assert seen > 0
