"""Policy NPCs in the town: their first belief comes from what they see, and NPCs of one kind share one plan."""

from __future__ import annotations

import numpy as np
import pytest

from game_server.town import TownWorld
from game_server.world import World
from npc_agent.situated import observed_belief
from planner.pogsmdp.compile import compile_model
from scenarios.loader import load_scenario
from scenarios.town import load_town


@pytest.fixture(scope="module")
def elevator():
    sc = load_scenario("elevator")
    return sc, compile_model(sc.model)


def _marginal(compiled, belief, name):
    return compiled.marginals(belief)[name]


def test_belief_at_the_scenarios_start_is_the_models_initial_belief(elevator) -> None:
    sc, compiled = elevator
    b, how = observed_belief(compiled, World(sc.world, 1), "npc_0")
    assert how == {"from": "situation", "seen": {"door": "open", "robot": "outside", "passenger": "inside"}}
    assert np.allclose(b, compiled.pomdp.initial)


def test_belief_starts_from_the_observed_situation_not_the_fixed_start(elevator) -> None:
    sc, compiled = elevator
    w = World(sc.world, 1)
    w.place({"npc_0": (4, 3)})  # the robot already stands in the doorway when the encounter starts
    b, how = observed_belief(compiled, w, "npc_0")
    assert how["from"] == "situation-outside-start" and how["seen"]["robot"] == "doorway"
    assert _marginal(compiled, b, "robot")["doorway"] == pytest.approx(1.0)
    assert _marginal(compiled, b, "intent")["exit"] == pytest.approx(
        _marginal(compiled, compiled.pomdp.initial, "intent")["exit"]
    )
    assert not np.allclose(b, compiled.pomdp.initial)
    # the hidden intention is never read from the world, whatever was drawn
    w2 = World(sc.world, 1)
    w2.place({"npc_0": (4, 3)}, intentions={"player_0": "stay" if w.agent("player_0").intention == "exit" else "exit"})
    assert np.allclose(observed_belief(compiled, w2, "npc_0")[0], b)
    # a seat that is not the grounding's observer keeps the model's start
    assert observed_belief(compiled, w, "player_0")[1]["from"] == "model"


def test_two_town_npcs_share_one_solved_policy_and_start_from_what_they_see(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("COMITY_CACHE", str(tmp_path / "cache"))
    kind = "pogsmdp:time_limit=3,precision=0.5"  # a small cached solve: the assertions do not depend on its quality
    town = TownWorld(load_town("harbour"), 11, npcs=False)
    town.add_agent("ann", kind=kind, routine=["lift_ground", "bakery"], spawn="square")
    town.add_agent("ben", kind=kind, routine=["lift_ground", "bakery"], spawn="square")
    plans: dict[str, object] = {}
    starts: dict[str, dict] = {}
    for _ in range(600):
        town.step({})
        occ = town.occurrences().get("lift_ground")
        if occ is not None and "npc_0" in occ.drivers:
            pid = occ.who["npc_0"]
            ctl = occ.controllers["npc_0"]
            plans.setdefault(pid, ctl.plan)
            if ctl.last_decision is not None and "start" in ctl.last_decision:
                starts.setdefault(pid, ctl.last_decision["start"])
        if len(starts) == 2:
            break
    assert set(plans) == {"ann", "ben"} and plans["ann"] is plans["ben"]
    for s in starts.values():
        assert s["from"] in ("situation", "situation-outside-start")
        assert s["seen"]["robot"] == "outside" and s["seen"]["door"] == "open"
    rec = next(r for r in town.records if r.zone == "lift_ground")
    beliefs = [t["beliefs"]["npc_0"] for t in rec.ticks if t["beliefs"]]
    assert beliefs and beliefs[0]["kind"] == "pogsmdp" and "intentions" in beliefs[0]
