"""Scripted players follow each scenario's conventions (and the rude ones break them)."""

from __future__ import annotations

import numpy as np
import pytest

from game_server.world import Action, World
from game_server.world.testing import shipped_world_spec
from npc_agent.population import fill_seats, play_episode
from npc_agent.scripted import PRESETS, ScriptedParams, ScriptedPlayer, make_controller


@pytest.fixture(scope="module")
def elevator():
    return shipped_world_spec("elevator")


@pytest.fixture(scope="module")
def bridge():
    return shipped_world_spec("narrow_bridge")


@pytest.fixture(scope="module")
def queue():
    return shipped_world_spec("queue")


def seeds_with(spec, seat: str, intention: str, n: int = 20) -> list[int]:
    out = []
    seed = 0
    while len(out) < n:
        if World(spec, seed).agent(seat).intention == intention:
            out.append(seed)
        seed += 1
    return out


def run(spec, seed, presets=None):
    return play_episode(spec, seed, fill_seats(spec, presets=presets))


def test_npc_waits_while_passenger_exits(elevator):
    for seed in seeds_with(elevator, "player_0", "exit"):
        w = World(elevator, seed)
        ctl = fill_seats(elevator)
        rng = np.random.default_rng(seed)
        while not w.done:
            w.step({s: c.act(w, rng) for s, c in ctl.items()})
            p = w.agent("player_0")
            if p.cell in w.map.regions["cabin"]:
                assert not w.in_region("npc_0", "doorway"), f"seed {seed}: the robot blocked the way out"
        out = w.outcome()["agents"]
        assert out["player_0"]["goal_reached"] and out["npc_0"]["goal_reached"], seed


def test_passenger_who_rides_on_makes_room_and_robot_boards(elevator):
    for seed in seeds_with(elevator, "player_0", "stay"):
        out = run(elevator, seed).outcome()["agents"]
        assert out["player_0"]["goal_reached"] and out["npc_0"]["goal_reached"], seed


def test_rude_robot_blocks_an_exiting_passenger(elevator):
    failures = 0
    blocked = 0
    for seed in seeds_with(elevator, "player_0", "exit"):
        w = run(elevator, seed, presets={"npc_0": "scripted:rude"})
        failures += not w.outcome()["agents"]["player_0"]["goal_reached"]
        blocked += w.metrics()["agents"]["player_0"]["ticks_blocked"]
    assert failures >= 10 and blocked > 0


def test_exiting_passenger_waits_by_the_door_for_the_hesitation_delay(elevator):
    for seed in seeds_with(elevator, "player_0", "exit", 5):
        w = World(elevator, seed)
        ctl = fill_seats(elevator)
        rng = np.random.default_rng(seed)
        w.step({s: c.act(w, rng) for s, c in ctl.items()})
        hesitate = ctl["player_0"]._hesitate
        left_cabin = None
        while not w.done and left_cabin is None:
            w.step({s: c.act(w, rng) for s, c in ctl.items()})
            if not w.in_region("player_0", "cabin"):
                left_cabin = w.tick
        assert left_cabin is not None and left_cabin >= hesitate


def test_waiting_walker_lets_the_npc_cross_first(bridge):
    for seed in seeds_with(bridge, "player_0", "wait", 10):
        out = run(bridge, seed).outcome()["agents"]
        assert out["npc_0"]["goal_reached"] and out["player_0"]["goal_reached"], seed
        assert out["npc_0"]["tick_reached"] < out["player_0"]["tick_reached"]


def test_walkers_never_end_face_to_face_when_polite(bridge):
    for seed in range(20):
        w = run(bridge, seed)
        assert not w.metrics()["episode"]["deadlock"], seed
        assert all(a["goal_reached"] for a in w.outcome()["agents"].values()), seed


def test_queuing_people_are_served_before_the_npc_that_joins_behind_them(queue):
    for seed in range(30):
        w = World(queue, seed)
        ctl = fill_seats(queue)
        rng = np.random.default_rng(seed)
        order = []
        while not w.done:
            order += [e.agent for e in w.step({s: c.act(w, rng) for s, c in ctl.items()}) if e.type == "served"]
        queuing = [a for a in ("player_0", "player_1") if w.agent(a).intention == "queuing"]
        assert order[: len(queuing)] == queuing, (seed, order)
        if "npc_0" in order:
            assert order.index("npc_0") == len(queuing)


def test_browsers_wander_off(queue):
    seed = next(s for s in range(200) if World(queue, s).agent("player_0").intention == "browsing")
    w = run(queue, seed)
    assert not w.in_region("player_0", "queue_area")
    assert w.outcome()["agents"]["player_0"]["goal_reached"]


def test_same_seed_same_episode(queue):
    a, b = run(queue, 5), run(queue, 5)
    assert a.state_hash() == b.state_hash() and a.outcome() == b.outcome()


def test_slow_players_move_every_third_tick():
    c = make_controller("scripted:slow", "npc_0")
    assert c.params.speed == 3


def test_presets_and_errors():
    assert set(PRESETS) >= {"polite", "rude", "hesitant", "slow"}
    with pytest.raises(ValueError, match="unknown population"):
        make_controller("scripted:grumpy", "npc_0")
    with pytest.raises(ValueError, match="unknown convention"):
        ScriptedPlayer("npc_0", ScriptedParams(), convention="dance")
    assert make_controller("rude", "x").params.rude > 0.5


def test_noise_makes_random_moves(elevator):
    c = make_controller("scripted:polite", "npc_0", noise=1.0)
    w = World(elevator, 0)
    rng = np.random.default_rng(0)
    acts = {c.act(w, rng) for _ in range(50)}
    assert acts <= {Action.NORTH, Action.SOUTH, Action.EAST, Action.WEST} and len(acts) > 1


def test_fill_seats_leaves_taken_seats_alone(queue):
    ctl = fill_seats(queue, taken=["npc_0"], presets={"player_1": "scripted:rude"})
    assert list(ctl) == ["player_0", "player_1"]
    assert ctl["player_1"].params.rude > 0.5
    with pytest.raises(ValueError, match="unknown seat"):
        fill_seats(queue, presets={"bg_9": "scripted:polite"})


def first_move_tick(spec, seed, seat, preset):
    w = World(spec, seed)
    ctl = fill_seats(spec, presets={s: preset for s in spec.seats if s != "npc_0"})
    rng = np.random.default_rng([seed, 2])
    start = w.position(seat)
    while not w.done:
        w.step({s: c.act(w, rng) for s, c in ctl.items()})
        if w.position(seat) != start:
            return w.tick, ctl[seat].hesitation_ticks
    return None, ctl[seat].hesitation_ticks


@pytest.mark.parametrize(
    ("name", "intention"), [("narrow_bridge", "cross"), ("queue", "queuing")], ids=["bridge", "queue"]
)
def test_hesitant_people_stand_for_their_extra_hesitation_before_setting_off(name, intention):
    spec = shipped_world_spec(name)
    for seed in seeds_with(spec, "player_0", intention, 5):
        polite, none = first_move_tick(spec, seed, "player_0", "scripted:polite")
        hesitant, ticks = first_move_tick(spec, seed, "player_0", "scripted:hesitant")
        assert none == 0 and polite == 1
        assert ticks >= 1 and hesitant == ticks + 1, seed  # stands for the drawn delay, then goes


@pytest.mark.parametrize("name", ["narrow_bridge", "queue"])
def test_extra_hesitation_leaves_polite_and_rude_players_as_they_were(name):
    from pathlib import Path

    from scenarios.loader import load_scenario, load_scenario_text

    sc = load_scenario(name)
    text = Path(sc.path).read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines(keepends=True) if "extra_hesitation:" not in ln]
    without = load_scenario_text("".join(lines), sc.path).world
    assert not any("extra_hesitation" in s.scripted for s in without.seats.values())
    for preset in ("scripted:polite", "scripted:rude"):
        for seed in range(5):
            presets = {s: preset for s in sc.world.seats if s != "npc_0"}
            a = play_episode(sc.world, seed, fill_seats(sc.world, presets=presets))
            b = play_episode(without, seed, fill_seats(without, presets=presets))
            assert a.state_hash() == b.state_hash(), (preset, seed)


@pytest.mark.parametrize("people", [2, 4])
def test_people_leaving_the_shop_make_room_at_the_exit_instead_of_blocking_it(people):
    from scenarios.loader import load_scenario

    spec = load_scenario("queue", {"people": str(people)}).world
    exit_cells = set(spec.map.regions["exit"])
    for seed in range(10):
        w = World(spec, seed)
        ctl = fill_seats(spec)
        rng = np.random.default_rng([seed, 2])
        while not w.done:
            events = w.step({s: c.act(w, rng) for s, c in ctl.items()})
            assert not [e for e in events if e.type == "blocked" and tuple(e.cell) in exit_cells], (seed, w.tick)


@pytest.mark.parametrize("seed", range(4))
def test_a_browser_leaving_the_shop_walks_around_someone_standing_in_its_way(queue, seed):
    """The way out to the exit used to go around people on the exit's cells only: one standing on
    the shortest way (here the NPC, one cell west of the exit, waiting) held a browser who wandered
    off behind it for good, trying the same blocked step every tick. It is now a path around people
    (the town's path planner): a detour round whoever stands in the way."""
    w = World(queue, seed)
    w.place({"player_0": (8, 8), "npc_0": (9, 8), "player_1": (6, 3)}, intentions={"player_0": "browsing"})
    browser = ScriptedPlayer("player_0", PRESETS["polite"], population=None)
    exit_cells = set(w.map.regions["exit"])
    rng = np.random.default_rng(seed)
    out_at = None
    while not w.done and out_at is None:
        w.step({"player_0": browser.act(w, rng), "npc_0": Action.STAY, "player_1": Action.STAY})
        if w.agent("player_0").cell in exit_cells:
            out_at = w.tick
    assert out_at is not None  # out, around the NPC
    assert w.agent("npc_0").cell == w.map.index(9, 8)  # never pushed


def _board_from(elevator, seed: int, placement: dict, intentions: dict) -> World:
    w = World(elevator, seed)
    w.place(placement, intentions=intentions)
    ctl = fill_seats(elevator)
    rng = np.random.default_rng(seed)
    while not w.done:
        w.step({s: c.act(w, rng) for s, c in ctl.items()})
    return w


def test_boarder_walks_around_a_passenger_who_got_off_and_stands_on_its_way(elevator):
    """In the town the boarder is cast where it steps into the lobby, on the door's column
    ((4, 6) here); a passenger who got off cleared the doorway straight south onto (4, 5) and
    stood there. The shortest step (north, into them) was all the boarder tried until the door
    closed: 16 of the reactive NPC's 57 lift boardings in the town arena failed so."""
    w = _board_from(elevator, 0, {"npc_0": (4, 6), "player_0": (4, 5)}, {"player_0": "exit"})
    out = w.outcome()["agents"]
    assert out["npc_0"]["goal_reached"] and out["player_0"]["goal_reached"]
    assert w.agent("player_0").cell == w.map.index(4, 5)  # the passenger was not pushed: the boarder went round


@pytest.mark.parametrize("seed", range(8))
def test_boarder_on_the_doors_column_boards_after_a_passenger_gets_off(elevator, seed):
    """The town's start (the boarder at the lobby's way in, below the door; the passenger in the
    cabin, getting off): both reach their goals before the door closes."""
    w = _board_from(elevator, seed, {"npc_0": (4, 6), "player_0": (2, 1)}, {"player_0": "exit"})
    out = w.outcome()["agents"]
    assert out["npc_0"]["goal_reached"] and out["player_0"]["goal_reached"], w.end_reason
