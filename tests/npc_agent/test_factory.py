"""The NPC kinds by name through game_server.controllers' registry (entry points), built for a context."""

from __future__ import annotations

import numpy as np
import pytest

from game_server.controllers import Controller, ControllerContext, build_controller, controller_kinds
from game_server.env import parallel_env
from game_server.world import Action, World
from npc_agent.controller import PlanOptions, PolicyController, ReactiveController
from npc_agent.factory import npc_controller, parse_name, plan_for
from scenarios.loader import load_scenario
from scenarios.people_model import apply_people_model, load_people_model_text


def _name(kind: str, o: PlanOptions) -> str:
    return (
        f"{kind}:solver={o.solver},time_limit={o.time_limit},precision={o.precision},max_iterations={o.max_iterations}"
    )


@pytest.fixture(scope="module")
def planned(elevator_04, elevator_plans, plan_options, npc_cache):
    """The session's plans, made the process's plans for their key (as serve's warm-up does)."""
    for kind in ("pogsmdp", "pomdp", "mdp"):
        assert plan_for(kind, elevator_04, plan_options, cache=npc_cache, quiet=True) is not None
    return elevator_04


def test_every_npc_kind_is_an_entry_point_kind():
    assert {"pogsmdp", "pomdp", "mdp", "reactive", "scripted"} <= set(controller_kinds())


def test_a_policy_name_builds_a_controller_for_the_scenario_in_its_context(planned, plan_options):
    for kind in ("pogsmdp", "pomdp", "mdp"):
        npc = build_controller(_name(kind, plan_options), ControllerContext("npc_0", planned))
        assert isinstance(npc, PolicyController) and isinstance(npc, Controller)
        assert npc.plan.content_hash == planned.content_hash and npc.plan.options == plan_options
        npc.act(World(planned.world, 0), np.random.default_rng(0))
        assert npc.belief()["kind"] == kind


def test_two_builds_of_one_name_share_one_plan(planned, plan_options):
    a = build_controller(_name("pogsmdp", plan_options), ControllerContext("npc_0", planned))
    b = build_controller(_name("pogsmdp", plan_options), ControllerContext("npc_0", planned))
    assert a is not b and a.plan is b.plan


def test_a_policy_kind_without_a_scenario_in_its_context_is_refused_naming_the_seat():
    with pytest.raises(ValueError, match="seat 'npc_0'.*needs the scenario it plays"):
        build_controller("pogsmdp", ControllerContext("npc_0"))


PEOPLE = """people_model: 1
scenario: elevator
events:
  passenger_exits: {dist: lognormal, mean: 5 s, cv: 0.7}
"""


def test_a_people_model_reaches_the_plan_through_the_scenario_in_the_context(elevator_04, plan_options, npc_cache):
    fitted = apply_people_model(elevator_04, load_people_model_text(PEOPLE, "people.yaml"))
    assert fitted.content_hash != elevator_04.content_hash
    plan_for("pogsmdp", fitted, plan_options, cache=npc_cache, quiet=True)
    npc = build_controller(_name("pogsmdp", plan_options), ControllerContext("npc_0", fitted))
    assert npc.plan.content_hash == fitted.content_hash


def test_the_arena_hands_its_prepared_plans_to_a_bare_kind(elevator_04, elevator_plans):
    npc = npc_controller("pomdp", ControllerContext("npc_0", elevator_04), elevator_plans)
    assert npc.plan is elevator_plans["pomdp"]


def test_the_env_plays_a_policy_npc_by_name(planned, plan_options):
    env = parallel_env(planned, scripted={"npc_0": _name("pogsmdp", plan_options)})
    assert env.possible_agents == ["player_0"] and env.scenario is planned
    for seed in range(40):
        env.reset(seed=seed)
        if env.world.agent("player_0").intention == "stay":
            break
    while env.agents:
        env.step({"player_0": int(Action.STAY)})
    agents = env.world.outcome()["agents"]
    assert agents["npc_0"]["goal_reached"] and agents["player_0"]["goal_reached"]


def test_the_env_from_a_bare_world_spec_cannot_name_a_policy_npc(elevator_04):
    with pytest.raises(ValueError, match="needs the scenario"):
        parallel_env(elevator_04.world, scripted={"npc_0": "pogsmdp"})


def test_reactive_names_build_the_convention_with_a_preset(elevator_04):
    npc = build_controller("reactive:hesitant", ControllerContext("npc_0", elevator_04))
    assert isinstance(npc, ReactiveController)
    npc.act(World(elevator_04.world, 1), np.random.default_rng(0))
    assert npc.inner.params.hesitation == 2.0


def test_names_parse_into_kind_options_and_preset():
    assert parse_name("pogsmdp") == ("pogsmdp", None, None)
    kind, opts, _ = parse_name("mdp:solver=sarsop,time_limit=2.5,max_phases=3,courtesy=false")
    assert (kind, opts) == ("mdp", PlanOptions(solver="sarsop", time_limit=2.5, max_phases=3, courtesy=False))
    assert parse_name("reactive") == ("reactive", None, "scripted:polite")


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("pogsmdp:time_limit=fast", "time_limit='fast' is not a valid float"),
        ("pogsmdp:colour=red", "'colour=red' is not KEY=VALUE"),
        ("pogsmdp:time_limit", "is not KEY=VALUE"),
        ("telepath", "unknown NPC controller 'telepath'"),
    ],
)
def test_bad_names_are_refused_with_what_is_wrong(name, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        parse_name(name)


def test_an_unknown_reactive_preset_is_refused_at_once():
    with pytest.raises(ValueError, match="grumpy"):
        build_controller("reactive:grumpy", ControllerContext("npc_0"))


def test_the_arena_plays_the_plans_it_is_given_even_from_another_model(elevator_plans):
    from npc_agent.arena import play_arena_episode

    world_scenario = load_scenario("elevator", {"noise": "0.2"})  # the plans are the noise-0.4 model's
    rec = play_arena_episode(world_scenario, elevator_plans, "pogsmdp", "scripted:polite", 0, 5)
    assert rec["decisions"] > 0 and rec["resyncs"] >= 0
