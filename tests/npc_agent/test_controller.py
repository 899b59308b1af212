"""NPC controllers against scripted players, in process (elevator, noise 0.4)."""

from __future__ import annotations

import numpy as np
import pytest

from game_server.controllers import ControllerContext
from game_server.world import World
from npc_agent.controller import PolicyController, ReactiveController, prepare
from npc_agent.factory import npc_controller
from npc_agent.population import fill_seats


def seeds_with(spec, intention: str, n: int) -> list[int]:
    out = []
    seed = 0
    while len(out) < n:
        if World(spec, seed).agent("player_0").intention == intention:
            out.append(seed)
        seed += 1
    return out


def play(spec, npc, seed, *, on_tick=None):
    world = World(spec, seed)
    controllers = {"npc_0": npc, **fill_seats(spec, ["npc_0"])}
    rng = np.random.default_rng([seed, 2])
    while not world.done:
        actions = {sid: c.act(world, rng) for sid, c in controllers.items()}
        if on_tick is not None:
            on_tick(world, npc)
        world.step(actions)
    return world


def total_reward(world) -> float:
    return sum(a["reward"] for a in world.outcome()["agents"].values())


@pytest.mark.parametrize("intention", ["exit", "stay"])
def test_pogsmdp_npc_boards_and_lets_the_passenger_do_as_intended(elevator_04, elevator_plans, intention):
    for seed in seeds_with(elevator_04.world, intention, 4):
        npc = PolicyController(elevator_plans["pogsmdp"], "npc_0")
        world = play(elevator_04.world, npc, seed)
        agents = world.outcome()["agents"]
        assert agents["npc_0"]["goal_reached"], (seed, intention)
        assert agents["player_0"]["goal_reached"], (seed, intention)
        assert total_reward(world) == 100.0


def test_npc_waits_while_passenger_exits(elevator_04, elevator_plans):
    for seed in seeds_with(elevator_04.world, "exit", 4):
        seen: list[tuple[bool, bool]] = []

        def watch(world, npc, seen=seen):
            p_in_cabin = world.in_region("player_0", "cabin") or world.in_region("player_0", "doorway")
            seen.append((p_in_cabin, world.in_region("npc_0", "doorway") or world.in_region("npc_0", "cabin")))

        world = play(elevator_04.world, PolicyController(elevator_plans["pogsmdp"], "npc_0"), seed, on_tick=watch)
        assert not any(p and n for p, n in seen), f"seed {seed}: the NPC entered while the passenger was inside"
        assert world.metrics()["agents"]["npc_0"]["ticks_blocking"] == 0


def test_memoryless_pomdp_npc_blocks_exiting_passengers_at_high_noise(elevator_04, npc_cache):
    """The model's fault, seen without the layers below the policy (the shield and the courtesy
    reflexes, which step a blocking NPC aside)."""
    from dataclasses import replace

    from npc_agent.controller import prepare
    from tests.npc_agent.conftest import TEST_OPTIONS

    bare = prepare("pomdp", elevator_04, replace(TEST_OPTIONS, shield=False, courtesy=False), cache=npc_cache)
    blocked = 0
    for seed in seeds_with(elevator_04.world, "exit", 4):
        world = play(elevator_04.world, PolicyController(bare, "npc_0"), seed)
        blocked += world.metrics()["agents"]["npc_0"]["ticks_blocking"] > 0
    assert blocked >= 3


def test_npc_decides_every_dt_times_tick_hz_ticks(elevator_04, elevator_plans):
    ticks = []

    def watch(world, npc):
        d = npc.last_decision
        if d is not None and d["tick"] == world.tick:
            ticks.append(world.tick)

    play(elevator_04.world, PolicyController(elevator_plans["pogsmdp"], "npc_0"), 3, on_tick=watch)
    assert ticks == list(range(0, 32, 4))  # dt 1 s at 4 Hz, door closes at 8 s


def test_last_decision_logs_intention_marginals_action_and_value(elevator_04, elevator_plans):
    npc = PolicyController(elevator_plans["pogsmdp"], "npc_0")
    play(elevator_04.world, npc, 1)
    d = npc.last_decision
    assert d is not None and npc.belief() is d
    assert set(d["intentions"]) == {"intent"}
    assert sum(d["intentions"]["intent"].values()) == pytest.approx(1.0)
    assert d["action"] in ("wait", "move", "back")
    assert isinstance(d["value"], float)
    assert set(d["goals"]) == {"player_0"}


def test_same_seed_gives_the_same_episode(elevator_04, elevator_plans):
    a = play(elevator_04.world, PolicyController(elevator_plans["pomdp"], "npc_0"), 11)
    b = play(elevator_04.world, PolicyController(elevator_plans["pomdp"], "npc_0"), 11)
    assert a.state_hash() == b.state_hash()


def test_mdp_controller_acts_at_the_most_likely_intention(elevator_plans):
    ctl = PolicyController(elevator_plans["mdp"], "npc_0")
    plan = elevator_plans["mdp"]
    b = plan.compiled.pomdp.initial.copy()
    exit_states, stay_states = plan.hidden["intent"]
    b[exit_states] *= 0.6 / b[exit_states].sum()
    b[stay_states] *= 0.4 / b[stay_states].sum()
    cond = np.zeros_like(b)
    cond[exit_states] = b[exit_states] / b[exit_states].sum()
    assert ctl.choose(b) == ctl.choose(cond)


def test_unknown_observation_label_only_predicts(elevator_plans):
    ctl = PolicyController(elevator_plans["pogsmdp"], "npc_0")
    b0 = elevator_plans["pogsmdp"].compiled.pomdp.initial
    post, how = ctl.update(b0, 0, "cue=nonsense,position=outside")
    assert how == "unknown"
    assert post.sum() == pytest.approx(1.0)


def test_second_prepare_comes_from_the_cache(elevator_04, npc_cache, elevator_plans, plan_options):
    plan = prepare("pogsmdp", elevator_04, plan_options, cache=npc_cache, quiet=True)
    assert plan.report["solve"]["cached"] is True
    assert np.array_equal(plan.policy.alphas, elevator_plans["pogsmdp"].policy.alphas)
    assert any(p.name.startswith("policy-") for p in npc_cache.root.iterdir())


def test_reactive_controller_uses_the_seat_convention(elevator_04):
    npc = npc_controller("reactive", ControllerContext("npc_0", elevator_04))
    assert isinstance(npc, ReactiveController)
    world = play(elevator_04.world, npc, 2)
    assert world.outcome()["agents"]["npc_0"]["goal_reached"]
    assert "player_0" in npc.last_decision["goals"]


def test_unknown_controller_kind_is_refused(elevator_04):
    with pytest.raises(ValueError, match="unknown NPC controller"):
        npc_controller("telepath", ControllerContext("npc_0", elevator_04))
    with pytest.raises(ValueError, match="unknown policy controller"):
        prepare("reactive", elevator_04)


def test_an_observation_the_model_rules_out_moves_the_belief_to_what_is_seen(elevator_plans):
    plan = elevator_plans["pogsmdp"]
    ctl = PolicyController(plan, "npc_0")
    wait = plan.compiled.pomdp.actions.index("wait")
    post, how = ctl.update(plan.compiled.pomdp.initial, wait, "cue=ee,position=inside")  # inside after a wait
    assert how == "resync"
    m = plan.compiled.marginals(post)
    assert m["robot"]["inside"] == pytest.approx(1.0)
    assert m["passenger"]["outside"] == pytest.approx(1.0)


def test_in_the_queue_a_wait_keeps_carrying_out_join_as_its_grounding_declares():
    from npc_agent.controller import Plan, PlanOptions
    from npc_agent.grounding import decision_rules
    from planner.core.policy import AlphaVectorPolicy
    from planner.pogsmdp.compile import compile_model
    from scenarios.loader import load_scenario

    sc = load_scenario("queue")
    compiled = compile_model(sc.model)
    S = compiled.pomdp.n_states
    pol = AlphaVectorPolicy(np.zeros((1, S)), np.zeros(1, dtype=int))
    plan = Plan("pogsmdp", sc.name, sc.content_hash, compiled, pol, {"dt": compiled.report["dt"]}, PlanOptions(),
                {}, decision_rules(compiled, sc.world.grounding.actions))  # fmt: skip
    join, wait = compiled.pomdp.actions.index("join"), compiled.pomdp.actions.index("wait")

    class JoinThenWait(PolicyController):
        def choose(self, belief):
            return (join if self.decisions == 0 else wait), 0.0

    npc = JoinThenWait(plan, "npc_0", tracker=False)
    grounded = []

    def watch(world, ctl):
        d = ctl.last_decision
        if d["tick"] == world.tick:
            grounded.append(d["grounded"])

    world = play(sc.world, npc, 0, on_tick=watch)
    assert grounded[0] == "join" and set(grounded[1:]) == {"join"}  # every wait carried out as join
    assert world.outcome()["agents"]["npc_0"]["goal_reached"]  # it walked to the line and got served


def test_an_npc_in_the_doorway_mid_step_walks_on_when_its_policy_says_so(elevator_04, elevator_plans):
    """Reaching the doorway ends the move's abstract effect; asked then, the policy moves on, so the NPC
    goes into the cabin in the same step instead of standing in the door until its next decision."""
    door = next(iter(World(elevator_04.world, 0).map.regions["doorway"]))

    def ticks_in_door(peek: bool) -> list[int]:
        out = []
        for seed in seeds_with(elevator_04.world, "exit", 6):
            npc = PolicyController(elevator_plans["pogsmdp"], "npc_0")
            if not peek:
                npc._peek = lambda: None  # the step's rest stood still, as before
            in_door: list[bool] = []
            play(elevator_04.world, npc, seed, on_tick=lambda w, n, d=in_door: d.append(w.agent("npc_0").cell == door))
            out.append(sum(in_door))
        return out

    assert max(ticks_in_door(True)) <= 1
    assert max(ticks_in_door(False)) >= 3
