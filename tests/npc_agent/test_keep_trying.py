"""PlanOptions.keep_trying: a wait that the model values no higher than acting gives way to acting."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

from npc_agent.cache import PolicyCache
from npc_agent.controller import TIE, PlanOptions, PolicyController, prepare
from npc_agent.factory import parse_name
from npc_agent.population_file import load_population
from npc_agent.population_oracle import oracle_people_model
from planner.core.policy import AlphaVectorPolicy
from scenarios.loader import load_scenario
from scenarios.people_model import apply_people_model, load_people_model


@pytest.fixture(scope="module")
def late_exit_plan(tmp_path_factory):
    """The elevator planning with hesitant passengers' own exit delay (2-8 s): a passenger may get
    off with the door a second from closing, when the model's robot (two 1 s steps to get in) cannot."""
    tmp = tmp_path_factory.mktemp("keep-trying")
    sc = load_scenario("elevator", {"noise": "0.1"})
    path = tmp / "oracle.yaml"
    path.write_text(yaml.safe_dump(oracle_people_model(load_population("hesitant"), sc)), encoding="utf-8")
    model = apply_people_model(sc, load_people_model(str(path)))
    return prepare("pogsmdp", model, PlanOptions(time_limit=5.0), cache=PolicyCache(tmp / "cache"), quiet=True)


def _belief_after(npc: PolicyController, labels: list[str]) -> np.ndarray:
    wait = npc._actions.index("wait")
    b = npc._pomdp.initial.copy()
    for label in labels:
        b, how = npc.update(b, wait, label)
        assert how == "update", label
    return b


def test_a_hopeless_wait_gives_way_to_trying_and_a_useful_wait_stays(late_exit_plan):
    plan = late_exit_plan
    names = plan.compiled.pomdp.actions
    wait, move = names.index("wait"), names.index("move")
    plain = PolicyController(plan, "npc_0", tracker=False)
    trying = PolicyController(replace(plan, options=replace(plan.options, keep_trying=True)), "npc_0", tracker=False)
    # 7 s of a passenger by the door, then out: the door closes within the next step
    late = _belief_after(plain, ["cue=px,position=outside"] * 6 + ["cue=ee,position=outside"])
    q = plain.lookahead(late)
    assert abs(q[wait] - q[move]) < TIE  # the model: the robot cannot get in whatever it does
    assert trying.choose(late)[0] == move  # ... so it tries: the world's robot may (it walks 4 cells a second)
    # a value function whose one vector is a wait's (it ties everything): the plain NPC waits, keep_trying moves
    flat = AlphaVectorPolicy(np.zeros((1, plan.compiled.pomdp.n_states)), np.array([wait]), tuple(names))
    assert PolicyController(replace(plan, policy=flat), "npc_0", tracker=False).choose(late)[0] == wait
    flat_trying = replace(plan, policy=flat, options=replace(plan.options, keep_trying=True))
    assert PolicyController(flat_trying, "npc_0", tracker=False).choose(late)[0] == move
    # 3 s of a passenger by the door who means to get off: waiting lets them off, moving would block them
    early = _belief_after(plain, ["cue=px,position=outside"] * 3)
    q = plain.lookahead(early)
    assert q[wait] > q[move] + 1.0
    assert trying.choose(early)[0] == plain.choose(early)[0] == wait


def test_keep_trying_is_a_controller_option_by_name():
    kind, opts, _ = parse_name("pogsmdp:keep_trying=true,time_limit=5")
    assert kind == "pogsmdp" and opts is not None and opts.keep_trying
    with pytest.raises(ValueError, match="keep_trying"):
        parse_name("pogsmdp:keep_trying=maybe")
