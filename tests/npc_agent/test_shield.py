"""The social safety layer: no bumping into people, no holding a choke cell someone waits to pass."""

from __future__ import annotations

import numpy as np
import pytest

from game_server.world import Action, World
from game_server.world.testing import shipped_world_spec
from npc_agent.arena import ArenaConfig, run_arena
from npc_agent.cache import PolicyCache
from npc_agent.controller import prepare
from npc_agent.population_file import shipped_populations
from npc_agent.scripted import make_controller
from npc_agent.shield import Shield, choke_cells, social_events
from scenarios.loader import load_scenario


def _cells(world, region):
    return sorted(world.map.xy(c) for c in region)


def test_choke_cells_are_the_doorway_and_the_bridge_span():
    assert _cells(World(shipped_world_spec("elevator"), 0), choke_cells(World(shipped_world_spec("elevator"), 0))) == [
        (4, 3)
    ]
    bridge = World(shipped_world_spec("narrow_bridge"), 0)
    assert set(choke_cells(bridge)) == set(bridge.map.regions["span"])
    assert choke_cells(World(shipped_world_spec("queue"), 0)) == frozenset()


def _lift_with_a_waiting_passenger():
    """An elevator world in which a hesitant passenger waits by the door and the robot stands in the doorway."""
    spec = shipped_world_spec("elevator")
    for seed in range(200):
        world = World(spec, seed)
        if world.agent("player_0").intention != "exit":
            continue
        rng = np.random.default_rng([seed, 2])
        passenger = make_controller("hesitant", "player_0")
        first = passenger.act(world, rng)
        if passenger.hesitation_ticks < 24:
            continue
        door = next(iter(world.map.regions["doorway"]))
        below = world.map.step_to[door][Action.SOUTH]
        me = world.agent("npc_0").index
        moves = {"player_0": first}
        for _ in range(12):  # the robot walks to the door and into the doorway, with no shield
            cell = world.agents[me].cell
            target = frozenset({door}) if cell in (below, door) else frozenset({below})
            moves["npc_0"] = world.grounder.descend(me, world.map.field_to(target))
            world.step(moves)
            moves = {"player_0": passenger.act(world, rng)}
        p = world.agent("player_0")
        if world.agents[me].cell == door and p.cell == world.map.step_to[door][Action.NORTH] and p.still_ticks >= 1:
            return world, door, below
    raise AssertionError("no seed gives a passenger waiting by the door")


def test_the_shield_never_steps_into_a_person_and_clears_a_choke_someone_waits_at():
    world, door, below = _lift_with_a_waiting_passenger()
    shield = Shield(world, "npc_0")
    # into the passenger: refused; standing in the doorway while they wait: step back out
    assert shield.filter(Action.NORTH) == Action.SOUTH
    assert shield.filter(Action.STAY) == Action.SOUTH
    assert social_events(world, "npc_0", {"npc_0": Action.NORTH}, choke_cells(world)) == (True, True)
    assert social_events(world, "npc_0", {"npc_0": Action.STAY}, choke_cells(world)) == (False, True)
    assert social_events(world, "npc_0", {"npc_0": Action.SOUTH}, choke_cells(world)) == (False, False)
    world.step({"npc_0": Action.SOUTH})
    assert world.agent("npc_0").cell == below
    assert Shield(world, "npc_0").filter(Action.NORTH) == Action.STAY  # do not step onto the choke they wait at
    assert Shield(world, "npc_0").filter(Action.EAST) == Action.EAST  # anything else safe goes through


@pytest.fixture(scope="module")
def quick_plans(tmp_path_factory, quick_options):
    cache = PolicyCache(tmp_path_factory.mktemp("shield-cache"))
    opts = quick_options
    out = {}
    for name in ("elevator", "narrow_bridge", "queue"):
        sc = load_scenario(name, {"noise": "0.4"} if name == "elevator" else {})
        out[name] = (sc, {"pogsmdp": prepare("pogsmdp", sc, opts, cache=cache, quiet=True)})
    return out


@pytest.mark.parametrize("population", shipped_populations())
@pytest.mark.parametrize("name", ["elevator", "narrow_bridge", "queue"])
def test_a_shielded_policy_npc_never_bumps_in_nor_holds_a_choke(quick_plans, name, population):
    sc, plans = quick_plans[name]
    cfg = ArenaConfig(scenario=name, npcs=("pogsmdp",), players=population, episodes=4, seed=7)
    for r in run_arena(cfg, scenario=sc, plans=plans, progress=False):
        assert r["npc_bumps"] == 0 and r["choke_ticks"] == 0, (name, population, r["index"])


def test_without_the_shield_the_same_npc_bumps_in(quick_plans, quick_options):
    sc, plans = quick_plans["elevator"]
    import dataclasses

    unshielded = {
        "pogsmdp": dataclasses.replace(plans["pogsmdp"], options=dataclasses.replace(quick_options, shield=False))
    }
    cfg = ArenaConfig(scenario="elevator", npcs=("pogsmdp",), players="hesitant", episodes=20, seed=3)
    recs = run_arena(cfg, scenario=sc, plans=unshielded, progress=False)
    assert sum(r["npc_bumps"] for r in recs) > 0 and sum(r["choke_ticks"] for r in recs) > 0


def test_a_refused_step_in_someones_way_becomes_a_step_aside():
    """The NPC's policy says walk in, the shield refuses (the passenger is in the doorway), and the NPC
    stands where it stopped the passenger: it steps aside, keeping its abstract position, not stays."""
    from npc_agent.grounding import MacroStep

    world, door, below = _lift_with_a_waiting_passenger()
    world.step({"npc_0": Action.SOUTH})  # out of the doorway, in front of it
    macro = MacroStep(world, "npc_0")
    macro.start("move")
    macro.tick()  # in step with the world's counters
    world.step({"player_0": Action.SOUTH})  # the passenger steps into the doorway
    world.step({"player_0": Action.SOUTH})  # ... and is stopped by the robot in front of it
    assert world.agent("player_0").cell == door and world.agent("npc_0").cell == below
    shield = Shield(world, "npc_0")
    assert shield.filter(macro.tick()) == Action.STAY  # the policy's move, refused: it would stay in the way
    macro.start("move")
    world.step({"player_0": Action.SOUTH})  # stopped once more
    aside = macro.tick(shield.filter)
    assert aside in (Action.EAST, Action.WEST, Action.SOUTH)  # any free cell of the lobby
    world.step({"npc_0": aside, "player_0": Action.SOUTH})
    assert world.agent("player_0").cell == below  # the way is free


def test_the_reactive_rule_with_the_shield_below_it_neither_bumps_nor_holds_the_door():
    from npc_agent.arena import SHIELDED_REACTIVE
    from npc_agent.arena_stats import summarize

    kinds = ("reactive", SHIELDED_REACTIVE)
    cfg = ArenaConfig(scenario="elevator", npcs=kinds, players="hesitant", episodes=20, seed=3)
    c = summarize(run_arena(cfg, progress=False))["controllers"]
    assert c["reactive"]["npc_bumps"]["mean"] > 0  # the rule as shipped walks in on a hesitant passenger
    assert c[SHIELDED_REACTIVE]["npc_bumps"]["mean"] == 0 and c[SHIELDED_REACTIVE]["choke_ticks"]["mean"] == 0


def test_a_slow_walker_standing_between_steps_is_still_on_the_way():
    """A passenger who stepped into the doorway and stands still for a tick (a slow walker) is still
    about to step out: the NPC may not take the cell in front of the door, the next step of their way."""
    world, door, below = _lift_with_a_waiting_passenger()
    world.step({"npc_0": Action.SOUTH})  # out of the doorway, in front of it
    world.step({"npc_0": Action.EAST})  # ... and aside
    world.step({"player_0": Action.SOUTH})  # the passenger steps into the doorway
    world.step({})  # ... and stands there a tick, as a slow walker does
    assert world.agent("player_0").cell == door and world.agent("player_0").still_ticks == 1
    assert Shield(world, "npc_0").filter(Action.WEST) == Action.STAY
    for _ in range(3):  # standing still long enough, they are not on their way any more
        world.step({})
    assert Shield(world, "npc_0").filter(Action.WEST) == Action.WEST
