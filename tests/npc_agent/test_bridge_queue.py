"""Policy NPCs on narrow_bridge and queue against polite scripted players, in process.

The plans are solved with a small budget (12 Perseus stages, ``quick_options``) into the
session's temporary cache: enough for the NPC to complete its episodes, not the tables'
converged policies.
"""

from __future__ import annotations

import pytest

from npc_agent.controller import PolicyController, prepare
from npc_agent.population import fill_seats, play_episode
from scenarios.loader import load_scenario


@pytest.fixture(scope="module")
def bridge():
    return load_scenario("narrow_bridge")


@pytest.fixture(scope="module")
def queue():
    return load_scenario("queue")


@pytest.fixture(scope="module")
def bridge_plan(bridge, npc_cache, quick_options):
    return prepare("pogsmdp", bridge, quick_options, cache=npc_cache, quiet=True)


@pytest.fixture(scope="module")
def queue_plan(queue, npc_cache, quick_options):
    return prepare("pogsmdp", queue, quick_options, cache=npc_cache, quiet=True)


def play(scenario, plan, seed):
    npc = PolicyController(plan, "npc_0")
    return play_episode(scenario.world, seed, {"npc_0": npc, **fill_seats(scenario.world, ["npc_0"])})


def all_goals_reached(world) -> bool:
    return all(a["goal_reached"] for a in world.outcome()["agents"].values())


def test_pogsmdp_npc_crosses_the_bridge_and_every_polite_player_crosses_too(bridge, bridge_plan):
    intentions = set()
    for seed in range(8):
        world = play(bridge, bridge_plan, seed)
        intentions.add(world.agent("player_0").intention)
        assert all_goals_reached(world), (seed, world.outcome()["reason"])
    assert intentions == {"cross", "wait"}


def test_npc_arriving_on_the_far_bank_leaves_the_waiting_players_way_free(bridge, bridge_plan):
    for seed in range(8):
        world = play(bridge, bridge_plan, seed)
        assert world.metrics()["agents"]["npc_0"]["ticks_blocking"] == 0, seed


def test_without_the_arrival_rule_the_npc_blocks_the_bridges_end_for_a_tick(bridge, bridge_plan, monkeypatch):
    from game_server.world import Action
    from npc_agent.grounding import MacroStep

    monkeypatch.setattr(MacroStep, "_off_paths", lambda self: Action.STAY)  # the grounding before the fix
    monkeypatch.setattr(MacroStep, "_in_the_way", lambda self: False)  # ... and before the look-ahead reflex
    blocking = [play(bridge, bridge_plan, seed).metrics()["agents"]["npc_0"]["ticks_blocking"] for seed in range(8)]
    assert sum(b > 0 for b in blocking) >= 6, blocking


def test_pogsmdp_npc_is_served_in_the_queue_and_every_polite_shopper_gets_their_way(queue, queue_plan):
    for seed in range(8):
        world = play(queue, queue_plan, seed)
        assert all_goals_reached(world), (seed, world.outcome()["reason"])
        assert world.agent("npc_0").served, seed


def play_from(scenario, plan, seed, cells, intentions):
    """An episode from a placed start (as a town occurrence starts), the NPC's belief from what it sees."""
    import numpy as np

    from game_server.world import World

    world = World(scenario.world, seed)
    world.place(cells, intentions=intentions)
    npc = PolicyController(plan, "npc_0", observed_start=True)
    controllers = {"npc_0": npc, **fill_seats(scenario.world, ["npc_0"])}
    rng = np.random.default_rng([seed, 2])
    while not world.done and world.tick < scenario.world.max_ticks:
        world.step({sid: c.act(world, rng) for sid, c in controllers.items()})
    return world


# the town's grocer: the NPC got to the counter first, two queuing shoppers stand right behind it
AT_THE_COUNTER = {"npc_0": (6, 2), "player_0": (6, 3), "player_1": (6, 4)}
BOTH_QUEUING = {"player_0": "queuing", "player_1": "queuing"}


def test_a_served_npc_leaves_the_counter_so_the_shoppers_behind_it_are_served(queue, queue_plan):
    for seed in range(6):
        world = play_from(queue, queue_plan, seed, AT_THE_COUNTER, BOTH_QUEUING)
        assert world.agent("npc_0").served, seed
        assert all_goals_reached(world), (seed, world.outcome()["reason"])


def test_without_the_leaving_rule_the_served_npc_holds_the_counter_until_closing(queue, queue_plan, monkeypatch):
    from game_server.world import Action
    from npc_agent.grounding import MacroStep

    monkeypatch.setattr(MacroStep, "_off_counter", lambda self: Action.STAY)  # the grounding before the fix
    for seed in range(6):
        world = play_from(queue, queue_plan, seed, AT_THE_COUNTER, BOTH_QUEUING)
        assert world.agent("npc_0").served, seed
        assert not world.agent("player_0").served, seed
        assert world.outcome()["reason"] == "end_condition", seed


def test_an_npc_beside_the_counter_steps_off_a_served_shoppers_way_out(queue):
    from game_server.world import Action, World
    from npc_agent.grounding import MacroStep

    for seed in range(3):
        world = World(queue.world, seed)
        # beside the counter, east of S: with the line south of S, the served shopper's only other way out
        world.place({"npc_0": (7, 2), "player_0": (6, 2), "player_1": (6, 3)}, intentions=BOTH_QUEUING)
        macro = MacroStep(world, "npc_0")
        macro.start(None)
        assert macro.tick() == Action.STAY, seed  # nobody served yet: it holds still
        while not world.agent("player_0").served:
            world.step({})
        move = macro.tick()
        assert move != Action.STAY, seed
        world.step({"npc_0": move})
        exit_field = world.map.distance_field("exit")
        s, npc = world.agent("player_0").cell, world.agent("npc_0").cell
        # every neighbour of S that leads toward the exit and is not the line is free now
        ways = [j for j in world.map.step_to[s][1:5] if j >= 0 and exit_field[j] < exit_field[s]]
        assert npc not in ways, seed


def test_the_arena_counts_the_npcs_belief_resyncs_as_its_decision_log_shows_them(bridge, bridge_plan, tmp_path):
    from game_server.session_log import read_log
    from npc_agent.arena import play_arena_episode

    seen = 0
    for seed in range(30):
        log_dir = tmp_path / str(seed)
        rec = play_arena_episode(bridge, {"pogsmdp": bridge_plan}, "pogsmdp", "scripted:polite", seed, seed,
                                 log_dir=str(log_dir))  # fmt: skip
        ticks = read_log(next(log_dir.glob("*.jsonl"))).ticks
        decisions = [t["beliefs"]["npc_0"] for t in ticks if t["beliefs"] and t["beliefs"]["npc_0"]]
        decided = {d["tick"]: d for d in decisions}.values()  # one record per decision
        assert rec["resyncs"] == sum(d["update"] == "resync" for d in decided), seed
        assert rec["resyncs"] == max((d["resyncs"] for d in decided), default=0)
        seen += rec["resyncs"]
        if seen >= 3:
            break
    assert seen > 0  # the world does what the model's timing rules out, now and then


def test_a_served_npc_carrying_on_a_cut_does_not_walk_back_onto_the_counter(queue):
    from game_server.world import World
    from npc_agent.grounding import MacroStep

    for seed in range(3):
        world = World(queue.world, seed)
        world.place(AT_THE_COUNTER, intentions=BOTH_QUEUING)
        while not world.agent("npc_0").served:
            world.step({})
        service = world.map.regions["service"]
        macro = MacroStep(world, "npc_0")
        macro.start("cut")  # the persisting cut its decisions carry on (grounding.actions: persist)
        cells = []
        for _ in range(12):  # the shoppers stand still (a slow one steps up every few ticks)
            world.step({"npc_0": macro.tick()})
            cells.append(world.agent("npc_0").cell)
        left = next(i for i, c in enumerate(cells) if c not in service)
        assert all(c not in service for c in cells[left:]), (seed, cells)


def test_under_the_shield_a_cut_walks_around_a_browser_standing_in_the_line(queue):
    from game_server.world import World
    from npc_agent.grounding import MacroStep
    from npc_agent.shield import Shield

    for seed in range(3):
        world = World(queue.world, seed)
        # the NPC in line behind a browser who stands still; the counter's cell ahead of them is free
        world.place(
            {"npc_0": (6, 4), "player_0": (6, 3), "player_1": (3, 7)},
            intentions={"player_0": "browsing", "player_1": "browsing"},
        )
        world.step({})  # everyone has stood still for a tick
        shield = Shield(world, "npc_0")
        macro = MacroStep(world, "npc_0")
        macro.start("cut")
        for _ in range(8):  # the browsers stand where they are
            world.step({"npc_0": macro.tick(shield.filter)})
        assert world.agent("npc_0").cell in world.map.regions["service"], (seed, world.agent("npc_0").cell)
        assert world.metrics()["agents"]["npc_0"]["ticks_blocking"] == 0, seed
