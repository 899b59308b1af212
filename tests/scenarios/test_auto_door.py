"""The automatic door (auto_door): it compiles and checks, its policy verifies, its world plays as the model says."""

from __future__ import annotations

from comity.cli import main
from game_server.world import World
from game_server.world.abstraction import Abstractor
from npc_agent.controller import ReactiveController
from npc_agent.population import fill_seats, play_episode
from planner.pogsmdp.compile import compile_model
from planner.solvers import get_solver
from planner.verify.check import verify
from scenarios.loader import load_scenario


def test_auto_door_compiles_and_checks_with_its_world_and_abstraction(capsys) -> None:
    assert main(["compile", "--check", "auto_door"]) == 0
    out = capsys.readouterr().out
    assert "with a world" in out and "4 of 4 variables read from the world" in out


def test_auto_doors_solved_policy_is_acceptable_to_the_person() -> None:
    sc = load_scenario("auto_door")
    compiled = compile_model(sc.model)
    policy = get_solver("perseus", seed=0, max_iterations=25).solve(compiled.pomdp, 600, 1e-2).policy
    report = verify(sc.model, policy, compiled)
    assert report.acceptable, report.to_dict()


def test_the_door_cycles_and_polite_people_and_the_reactive_npc_all_reach_their_goals() -> None:
    sc = load_scenario("auto_door")
    spec = sc.world
    for seed in range(10):
        ctl = {"npc_0": ReactiveController("npc_0"), **fill_seats(spec, ["npc_0"])}
        world = play_episode(spec, seed, ctl)
        assert world.end_reason == "goals", (seed, world.end_reason)
        assert all(a["goal_reached"] for a in world.outcome()["agents"].values())
    # the model's variables read from the world at the start are the model's initial state
    w = World(spec, 3)
    truth = Abstractor(w).state()
    assert {k: truth[k] for k in ("door", "robot", "person")} == {
        "door": "closed",
        "robot": "outside",
        "person": "inside",
    }
    states = []
    for _ in range(40):
        w.step({})
        states.append(w.objects["house_door"].state)
    changes = [b for a, b in zip(states, states[1:], strict=False) if a != b]
    assert changes[:3] == ["open", "closed", "open"]  # it opens, holds, closes and opens again on its own
