"""The declared grounding options (noop, timed_by, persist) on a corridor written for these tests.

The corridor's NPC sets off (``set_off``: one model step, a precondition), then the
model moves it by a timed event (``arrives``) while it cannot see where it is (its
only observation says nothing). Each option is checked on the decision rules
directly and, where it changes what the NPC does on the grid, in a world.
"""

from __future__ import annotations

import numpy as np
import pytest

from npc_agent.controller import Plan, PlanOptions, PolicyController
from npc_agent.grounding import DecisionRules, decision_rules
from npc_agent.population import play_episode
from planner.core.policy import AlphaVectorPolicy
from planner.pogsmdp.compile import compile_model
from scenarios.errors import ScenarioError
from scenarios.loader import Scenario, load_scenario_text

CORRIDOR = """\
name: corridor_options
doc: "Written for the grounding-option tests: set off (one model step), then a timed walk the NPC cannot see."
model:
  step: 1 s
  discount: 0.95
  horizon: 20
  variables:
    npc: {values: [start, walking, done], initial: start}
  actions:
    wait: {}
    set_off:
      precondition: npc == start
      set: {npc: walking}
    hurry:
      effects:
        - when: npc == start
          set: {npc: walking}
  events:
    arrives:
      when: npc == walking
      after: 6 s
      set: {npc: done}
  observations:
    blank:
      symbols: [nothing]
      cases:
        - {p: {nothing: 1}}
  agents:
    npc: {kind: npc, goal: npc == done, success: 10, failure: -10}
  terminal: npc == done
map:
  rows: |
    ############
    #S........E#
    ############
  legend:
    "#": wall
    ".": floor
    S: {tile: floor, spawn: start}
    E: {tile: floor, region: goal}
world:
  tick_hz: 2
  max_seconds: 10
  seats:
    npc_0: {role: npc, spawn: start, goal: {region: goal, check: reach}}
grounding:
  observations:
    blank:
      rules:
        - {symbol: nothing}
  actions:
    wait: stay
    set_off: SET_OFF
    hurry: HURRY
"""


def corridor(set_off: str = "{toward: goal}", hurry: str = "{toward: goal}") -> Scenario:
    return load_scenario_text(CORRIDOR.replace("SET_OFF", set_off).replace("HURRY", hurry), "corridor.yaml")


def rules_for(sc: Scenario) -> tuple[DecisionRules, dict[str, np.ndarray], dict[str, int]]:
    compiled = compile_model(sc.model)
    rules = decision_rules(compiled, sc.world.grounding.actions)
    states = compiled.pomdp.states
    S = len(states)
    at = {v: np.array([1.0 if s.startswith(f"npc={v}") else 0.0 for s in states]) for v in ("start", "walking", "done")}
    at = {v: b / b.sum() for v, b in at.items()}
    assert all(b.shape == (S,) for b in at.values())
    return rules, at, {a: i for i, a in enumerate(compiled.pomdp.actions)}


class Scripted(PolicyController):
    """A policy NPC whose decisions are a fixed list (then ``wait``): the grounding is what is under test."""

    def __init__(self, plan: Plan, first: list[str]) -> None:
        super().__init__(plan, "npc_0", tracker=False)
        self.first = [plan.compiled.pomdp.actions.index(a) for a in first]

    def choose(self, belief):
        wait = self.plan.compiled.pomdp.actions.index("wait")
        return (self.first[self.decisions] if self.decisions < len(self.first) else wait), 0.0


def play(sc: Scenario, first: list[str]) -> tuple[bool, list[str | None]]:
    compiled = compile_model(sc.model)
    S = compiled.pomdp.n_states
    pol = AlphaVectorPolicy(np.zeros((1, S)), np.zeros(1, dtype=int))
    plan = Plan("pogsmdp", sc.name, sc.content_hash, compiled, pol, {"dt": compiled.report["dt"]}, PlanOptions(),
                {}, decision_rules(compiled, sc.world.grounding.actions))  # fmt: skip
    npc = Scripted(plan, first)
    grounded: list[str | None] = []

    class Watch:
        def act(self, world, rng):
            move = npc.act(world, rng)
            if npc.last_decision["tick"] == world.tick:
                grounded.append(npc.last_decision["grounded"])
            return move

        def belief(self):
            return npc.belief()

    world = play_episode(sc.world, 0, {"npc_0": Watch()})
    return world.outcome()["agents"]["npc_0"]["goal_reached"], grounded


# ------------------------------------------------------------------------------ noop
def test_with_noop_stay_an_action_that_does_nothing_where_the_npc_is_is_standing_still():
    rules, at, a = rules_for(corridor(hurry="{toward: goal, noop: stay}"))
    g = rules.ground(a["hurry"], at["walking"], None)  # hurry does nothing once walking
    assert g.action is None and g.noop
    g = rules.ground(a["hurry"], at["start"], None)  # where it does something it is carried out
    assert g.action == "hurry" and not g.noop


def test_without_noop_stay_the_action_is_carried_out_whatever_the_model_says():
    rules, at, a = rules_for(corridor())
    g = rules.ground(a["hurry"], at["walking"], None)
    assert g.action == "hurry" and not g.noop


def test_noop_looks_at_where_most_of_the_belief_is():
    rules, at, a = rules_for(corridor(hurry="{toward: goal, noop: stay}"))
    assert rules.ground(a["hurry"], 0.6 * at["start"] + 0.4 * at["walking"], None).action == "hurry"
    assert rules.ground(a["hurry"], 0.4 * at["start"] + 0.6 * at["walking"], None).action is None


# ------------------------------------------------------------------------------ timed_by
def test_with_timed_by_a_wait_while_the_event_runs_is_carried_out_as_the_action():
    rules, at, a = rules_for(corridor(hurry="{toward: goal, noop: stay, timed_by: arrives}"))
    assert rules.ground(a["wait"], at["walking"], None).action == "hurry"  # the model's clock moves it: walk
    assert rules.ground(a["wait"], at["start"], None).action == "wait"  # the event is not enabled yet
    assert rules.ground(a["hurry"], at["walking"], None).action == "hurry"  # a no-op is idle too


def test_timed_by_walks_the_npc_to_its_goal_and_without_it_a_wait_stands_still():
    reached, grounded = play(corridor(hurry="{toward: goal, noop: stay, timed_by: arrives}"), ["hurry"])
    assert reached and grounded[0] == "hurry" and set(grounded[1:]) == {"hurry"}
    reached, grounded = play(corridor(hurry="{toward: goal, noop: stay}"), ["hurry"])
    assert not reached and set(grounded[1:]) == {"wait"}  # one step's walk, then it stood


# ------------------------------------------------------------------------------ persist
def test_with_persist_a_wait_after_the_action_goes_on_carrying_it_out():
    rules, at, a = rules_for(corridor(set_off="{toward: goal, persist: true}"))
    g = rules.ground(a["set_off"], at["start"], None)
    assert (g.action, g.persist) == ("set_off", "set_off")
    g = rules.ground(a["wait"], at["walking"], g.persist)
    assert (g.action, g.persist) == ("set_off", "set_off")
    g = rules.ground(a["hurry"], at["start"], g.persist)  # another action that does something ends it
    assert (g.action, g.persist) == ("hurry", None)


def test_persist_walks_the_blind_npc_to_its_goal_and_without_it_the_npc_stops_after_one_step():
    reached, grounded = play(corridor(set_off="{toward: goal, persist: true}"), ["set_off"])
    assert reached and set(grounded) == {"set_off"}
    reached, grounded = play(corridor(), ["set_off"])
    assert not reached and grounded[0] == "set_off" and set(grounded[1:]) == {"wait"}


# ------------------------------------------------------------------------------ bad options
@pytest.mark.parametrize(
    ("hurry", "field", "message"),
    [
        ("{toward: goal, noop: maybe}", "grounding.actions.hurry.noop", "expected one of act, stay"),
        ("{toward: goal, persist: 3}", "grounding.actions.hurry.persist", "expected true or false"),
        ("{toward: goal, timed_by: departs}", "grounding.actions.hurry.timed_by", "no model event 'departs'"),
        ("{toward: goal, away: goal}", "grounding.actions.hurry", "exactly one of do, toward, away, queue_end"),
        ("{toward: goal, colour: red}", "grounding.actions.hurry", "colour"),
    ],
)
def test_a_bad_option_is_refused_naming_file_line_and_field(hurry, field, message):
    with pytest.raises(ScenarioError) as e:
        corridor(hurry=hurry)
    text = str(e.value)
    assert "corridor.yaml" in text and field in text and message in text


def test_the_mapping_form_of_a_plain_kind_takes_options():
    sc = corridor(set_off="{do: east, persist: true}")
    g = sc.world.grounding.actions["set_off"]
    assert (g.kind, g.direction, g.persist) == ("direction", "east", True)
