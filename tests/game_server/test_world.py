"""The world's rules: movement, collisions and blocking, doors and timers, quests, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from game_server.world import Action, World, WorldError
from game_server.world.rules import resolve_moves
from planner.timing.delays import Deterministic, Uniform
from scenarios.source import parse_yaml
from scenarios.world_spec import parse_world

EVENTS = {"door_closes": Deterministic(2.0), "hesitate": Uniform(0.5, 1.0), "serve": Deterministic(1.0)}


def corridor(row: str, *, extra: str = "", seats: str | None = None, world: str = "") -> World:
    """A one-row corridor; digits 1-4 are the spawns of seats a1..a4 (goal: the far right cell R)."""
    n = sum(c.isdigit() for c in row)
    if seats is None:
        seats = "".join(
            f"    a{i}: {{role: person, spawn: s{i}, goal: {{region: right, check: end}}}}\n" for i in range(1, n + 1)
        )
    legend = "".join(f'    "{i}": {{tile: floor, spawn: s{i}}}\n' for i in range(1, n + 1))
    text = f"""
map:
  rows: |
    {"#" * len(row)}
    {row}
    {"#" * len(row)}
  legend:
    "#": wall
    ".": floor
    R: {{tile: floor, region: right}}
    D: {{tile: door, region: doorway}}
{legend}{extra}
world:
  tick_hz: 4
  max_ticks: 50
  end_on_goals: false
{world}
  seats:
{seats}
"""
    spec = parse_world(parse_yaml(text, "test.yaml"), EVENTS)
    assert spec is not None
    return World(spec, 0)


def pos(w: World, agent: str) -> tuple[int, int]:
    return w.position(agent)


def test_agent_moves_one_cell_a_tick():
    w = corridor("#1...R#")
    w.step({"a1": Action.EAST})
    assert pos(w, "a1") == (2, 1)
    w.step({"a1": "e"})
    assert pos(w, "a1") == (3, 1)
    assert w.tick == 2


def test_walls_stop_moves_as_bumps():
    w = corridor("#1...R#")
    events = w.step({"a1": "north"})
    assert pos(w, "a1") == (1, 1)
    assert [e.type for e in events] == ["bumped"]
    assert w.metrics()["agents"]["a1"]["bumps"] == 1


def test_two_agents_never_share_a_cell_when_both_want_it():
    w = corridor("#1.2.R#")
    events = w.step({"a1": "east", "a2": "west"})
    assert pos(w, "a1") != pos(w, "a2")
    blocked = [e for e in events if e.type == "blocked"]
    assert len(blocked) == 1 and blocked[0].reason == "contested"
    assert {pos(w, "a1"), pos(w, "a2")} in ({(2, 1), (3, 1)}, {(1, 1), (2, 1)})


def test_agents_cannot_swap_through_each_other():
    w = corridor("#12..R#")
    events = w.step({"a1": "east", "a2": "west"})
    assert pos(w, "a1") == (1, 1) and pos(w, "a2") == (2, 1)
    reasons = {(e.agent, e.by, e.reason) for e in events if e.type == "blocked"}
    assert reasons == {("a1", "a2", "swap"), ("a2", "a1", "swap")}


def test_a_follower_may_step_into_the_cell_its_leader_leaves():
    w = corridor("#12..R#")
    w.step({"a1": "east", "a2": "east"})
    assert pos(w, "a1") == (2, 1) and pos(w, "a2") == (3, 1)


def test_blocked_by_a_standing_agent_is_counted_for_both():
    w = corridor("#12..R#")
    for _ in range(3):
        events = w.step({"a1": "east"})
    assert pos(w, "a1") == (1, 1)
    assert events[0].to_dict() == {
        "type": "blocked",
        "tick": 3,
        "agent": "a1",
        "by": "a2",
        "cell": [2, 1],
        "reason": "occupied",
    }
    m = w.metrics()["agents"]
    assert m["a1"]["ticks_blocked"] == 3 and m["a1"]["collisions_attempted"] == 3
    assert m["a2"]["ticks_blocking"] == 3 and m["a2"]["ticks_blocked"] == 0


def test_a_chain_moves_together_behind_a_moving_leader():
    w = corridor("#123.R#")
    w.step({"a1": "east", "a2": "east", "a3": "east"})
    assert [pos(w, a) for a in ("a1", "a2", "a3")] == [(2, 1), (3, 1), (4, 1)]


def test_a_chain_stops_behind_a_standing_leader():
    w = corridor("#123.R#")
    events = w.step({"a1": "east", "a2": "east"})
    assert [pos(w, a) for a in ("a1", "a2", "a3")] == [(1, 1), (2, 1), (3, 1)]
    assert {(e.agent, e.by) for e in events if e.type == "blocked"} == {("a2", "a3"), ("a1", "a2")}


def test_contested_cells_are_won_fairly():
    wins = 0
    for seed in range(400):
        final, blocked = resolve_moves([0, 2], [1, 1], np.random.default_rng(seed))
        assert final.count(1) == 1
        wins += final[0] == 1
    assert 150 < wins < 250


def test_resolution_never_shares_cells_on_random_moves():
    rng = np.random.default_rng(1)
    w = corridor("#1.2.3.4R#")
    for _ in range(200):
        if w.done:
            break
        w.step({a: int(rng.integers(6)) for a in w.agent_ids})
        cells = [pos(w, a) for a in w.agent_ids]
        assert len(set(cells)) == len(cells)


def test_personal_space_intrusion_counts_the_mover():
    w = corridor("#1.2..R#")
    w.step({"a1": "east"})
    m = w.metrics()["agents"]
    assert m["a1"]["personal_space_intrusions"] == 1 and m["a2"]["personal_space_intrusions"] == 0


DOOR = """
  objects:
    door:
      kind: door
      cells: doorway
      states: [open, closed]
      initial: open
      timers: [{in: open, on: door_closes, to: closed}]
"""


def test_door_closes_on_its_event_delay_and_then_blocks():
    w = corridor("#1D..R#", world=DOOR)
    events = []
    for _ in range(8):  # 2 s at 4 Hz
        events += w.step({})
    changed = [e for e in events if e.type == "object_changed"]
    assert [(e.tick, e.frm, e.to, e.cause) for e in changed] == [(8, "open", "closed", "door_closes")]
    events = w.step({"a1": "east"})
    assert events[0].type == "bumped" and events[0].obstacle == "door"
    assert pos(w, "a1") == (1, 1)


def test_open_door_lets_agents_through():
    w = corridor("#1D..R#", world=DOOR)
    w.step({"a1": "east"})
    assert pos(w, "a1") == (2, 1)


def test_end_condition_ends_the_episode_and_judges_goals():
    w = corridor("#1D..R#", world=DOOR + "  end: [{object: door, state: closed}]\n")
    while not w.done:
        w.step({"a1": "east"})
    assert w.end_reason == "end_condition" and w.tick == 8
    assert w.outcome()["agents"]["a1"]["goal_reached"] is True
    with pytest.raises(WorldError, match="episode ended"):
        w.step({})


INTENT_SEATS = """    a1:
      role: person
      spawn: s1
      intention: plan
      goals:
        go: {text: "Go right", region: right, check: reach}
        stay: {text: "Stay put", region: left, check: end}
      reward: {reached: 40, failed: -40}
"""
INTENT_WORLD = """  intentions:
    plan: {prior: {go: 0.25, stay: 0.75}}
"""


_INTENT_SPEC: list = []


def intent_world(seed: int) -> World:
    if _INTENT_SPEC:
        return World(_INTENT_SPEC[0], seed)
    text = f"""
map:
  rows: |
    #######
    #1...R#
    #######
  legend:
    "#": wall
    ".": floor
    R: {{tile: floor, region: right}}
    "1": {{tile: floor, spawn: s1, region: left}}
world:
  max_ticks: 20
{INTENT_WORLD}  seats:
{INTENT_SEATS}"""
    spec = parse_world(parse_yaml(text, "t.yaml"), EVENTS)
    _INTENT_SPEC.append(spec)
    return World(spec, seed)


def test_intentions_follow_their_prior_and_are_recorded_in_the_outcome():
    goals = [intent_world(s).outcome()["agents"]["a1"]["intention"] for s in range(2000)]
    share = goals.count("go") / len(goals)
    assert 0.22 < share < 0.28


def test_quest_tells_the_person_their_own_goal():
    w = intent_world(3)
    q = w.quest("a1")
    assert q["goal"] == w.agent("a1").intention
    assert q["text"] in ("Go right", "Stay put")


def test_reach_goal_ends_the_episode_with_its_reward():
    for seed in range(50):
        w = intent_world(seed)
        if w.agent("a1").intention == "go":
            break
    while not w.done:
        w.step({"a1": "east"})
    out = w.outcome()
    assert out["reason"] == "goals" and out["agents"]["a1"]["tick_reached"] == 4
    assert out["agents"]["a1"]["reward"] == 40.0


def test_unknown_agent_or_action_names_them():
    w = corridor("#1...R#")
    with pytest.raises(WorldError, match="unknown agent 'ghost'"):
        w.step({"ghost": "east"})
    with pytest.raises(WorldError, match="unknown action 'fly' for agent 'a1'"):
        w.step({"a1": "fly"})
    with pytest.raises(WorldError, match="unknown action 9"):
        w.step({"a1": 9})
    assert isinstance(WorldError("x"), ValueError)


def test_chat_and_emote_come_out_in_the_next_step():
    w = corridor("#1...R#")
    w.say("a1", "after you")
    w.emote("a1", "waves")
    events = w.step({})
    assert [e.to_dict() for e in events] == [
        {"type": "chat", "tick": 1, "agent": "a1", "text": "after you"},
        {"type": "emote", "tick": 1, "agent": "a1", "text": "waves"},
    ]
    with pytest.raises(WorldError):
        w.say("nobody", "hi")


def test_snapshot_is_json_and_lists_entities_and_objects():
    w = corridor("#1D..R#", world=DOOR)
    snap = json.loads(json.dumps(w.snapshot()))
    assert snap["tick"] == 0
    assert snap["entities"] == [{"id": "a1", "name": "a1", "role": "person", "pos": [1, 1], "glyph": "P"}]
    assert snap["objects"][0]["id"] == "door" and snap["objects"][0]["state"] == "open"
    assert w.map_rows() == ["#######", "#.+...#", "#######"]


def test_seats_give_display_names_and_reject_unknown_seats():
    w = corridor("#1...R#")
    w2 = World(w.spec, 0, seats={"a1": "alice"})
    assert w2.snapshot()["entities"][0]["name"] == "alice"
    with pytest.raises(WorldError, match="unknown seat"):
        World(w.spec, 0, seats={"zz": "bob"})


def test_same_seed_and_actions_give_the_same_state_hash_every_tick():
    def run(seed: int) -> list[str]:
        w = corridor("#1.2.3.4R#", world=DOOR.replace("cells: doorway", "cells: right"))
        w = World(w.spec, seed)
        rng = np.random.default_rng(5)
        hashes = []
        while not w.done:
            w.step({a: int(rng.integers(6)) for a in w.agent_ids})
            hashes.append(w.state_hash())
        return hashes

    assert run(11) == run(11)
    assert run(11) != run(12)


def test_observing_does_not_change_the_trajectory():
    from game_server.world.testing import shipped_world_spec

    spec = shipped_world_spec("elevator")
    a, b = World(spec, 4), World(spec, 4)
    for _ in range(10):
        b.observe_symbol("npc_0")
        a.step({"npc_0": "east"})
        b.step({"npc_0": "east"})
        assert a.snapshot() == b.snapshot()
        assert a.rng.bit_generator.state == b.rng.bit_generator.state


def test_interact_switches_an_object_next_to_the_agent():
    gate = """
  objects:
    door:
      kind: door
      cells: doorway
      states: [closed, open]
      initial: closed
      interact: {closed: open}
"""
    w = corridor("#1D..R#", world=gate)
    assert w.step({"a1": "east"})[0].type == "bumped"
    events = w.step({"a1": "interact"})
    assert [(e.type, e.to) for e in events if e.type == "object_changed"] == [("object_changed", "open")]
    w.step({"a1": "east"})
    assert pos(w, "a1") == (2, 1)
    assert w.step({"a1": "interact"})[0].type == "interacted"  # nothing left to switch


def test_deadlock_is_declared_when_blocked_agents_cannot_progress():
    text = """
map:
  rows: |
    ######
    #1..2#
    ######
  legend:
    "#": wall
    ".": floor
    "1": {tile: floor, spawn: s1, region: west}
    "2": {tile: floor, spawn: s2, region: east}
world:
  tick_hz: 4
  deadlock_seconds: 1
  seats:
    a1: {role: person, spawn: s1, goal: {region: east}}
    a2: {role: person, spawn: s2, goal: {region: west}}
"""
    w = World(parse_world(parse_yaml(text, "d.yaml"), EVENTS), 0)
    w.step({"a1": "east", "a2": "west"})  # both step in; then they face each other
    while not w.done:
        w.step({"a1": "east", "a2": "west"})
    assert w.end_reason == "deadlock" and w.metrics()["episode"]["deadlock"]
    assert w.tick <= 8


def test_pace_feature_counts_recent_moves():
    w = corridor("#1....R#")
    g = w.grounder
    from scenarios.world_grounding import FeatureSpec

    pace = g._compile(FeatureSpec("pace", "moves_in", ticks=4))
    for a in ("east", "stay", "east", "east"):
        w.step({"a1": a})
    assert pace(0) == 3.0
    for _ in range(4):
        w.step({})
    assert pace(0) == 0.0


def test_observation_noise_follows_the_declared_probability():
    from game_server.world.testing import shipped_world_spec

    spec = shipped_world_spec("elevator")
    noise = spec.grounding.channels[0].noise[0].p
    w = next(World(spec, s) for s in range(20) if World(spec, s).agent("player_0").intention == "stay")
    assert w.grounder.true_symbols(0)["cue"] == "ps"
    reads = [w.observe("npc_0")["cue"] for _ in range(4000)]
    assert set(reads) == {"ps", "px"}
    assert abs(reads.count("px") / len(reads) - noise) < 0.02
    assert w.observe_symbol("npc_0") in ("cue=ps,position=outside", "cue=px,position=outside")


def test_a_rejected_step_changes_nothing():
    w = corridor("#1...R#")
    w.say("a1", "hello")
    before = w.state_hash()
    with pytest.raises(WorldError):
        w.step({"a1": "east", "nobody": "west"})
    assert w.state_hash() == before and w.tick == 0
    assert [e.type for e in w.step({})] == ["chat"]
