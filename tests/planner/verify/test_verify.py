"""Social verification: an NPC's policy joins the world and a person's best response is compared with their model."""

from __future__ import annotations

import json

import numpy as np
import pytest

from comity.cli import main
from planner.core.policy import AlphaVectorPolicy
from planner.io.policy_file import write_alpha
from planner.pogsmdp.compile import compile_model
from planner.verify.check import VerificationError, verify
from planner.verify.harm import reference_value
from scenarios.loader import load_scenario_text

#: A doorway: a timed door, a passenger who gets off (or not) after a while unless
#: the NPC stands in the way, an NPC that wants in. Small enough to reason about.
DOORWAY = """
name: doorway
model:
  step: 1 s
  discount: 0.95
  horizon: 20
  variables:
    door: {values: [open, closed], initial: open}
    npc: {values: [outside, doorway, inside], initial: outside}
    passenger: {values: [inside, outside], initial: inside}
    intent: {values: [exit, stay], initial: {exit: 0.5, stay: 0.5}, hidden: true}
  actions:
    wait: {}
    move:
      effects:
        - when: npc == outside
          outcomes: [{p: 0.5, set: {npc: doorway}}]
        - when: npc == doorway
          outcomes: [{p: 0.5, set: {npc: inside}}]
  events:
    door_closes:
      when: door == open
      after: 6 s
      set: {door: closed}
      priority: 1
    passenger_exits:
      agent: passenger
      when: door == open and intent == exit and passenger == inside and npc == outside
      after: {dist: uniform, low: 2 s, high: 3 s}
      set: {passenger: outside}
      priority: 2
  observations:
    cue:
      symbols: [gone, px, ps]
      cases:
        - {when: passenger == outside, p: {gone: 1}}
        - {when: intent == exit, p: {px: 0.8, ps: 0.2}}
        - {p: {px: 0.2, ps: 0.8}}
  agents:
    npc: {kind: npc, goal: npc == inside, success: 60, failure: -60}
    passenger:
      kind: person
      goal: (intent == exit and passenger == outside) or (intent == stay and passenger == inside)
      success: 40
      failure: -40
  terminal: door == closed
"""

#: No person's behaviour is modelled: nothing to verify.
LONELY = """
name: lonely
model:
  variables:
    x: {values: [a, b], initial: a}
  actions:
    go: {set: {x: b}}
  agents:
    npc: {kind: npc, goal: x == b, success: 1, failure: 0}
  terminal: x == b
"""


def _model(text: str = DOORWAY):
    return load_scenario_text(text, "doorway.yaml", with_world=False).model


@pytest.fixture(scope="module")
def doorway():
    m = _model()
    c = compile_model(m, intent="observable")
    return m, c


def _constant(c, action: str) -> AlphaVectorPolicy:
    a = c.pomdp.actions.index(action)
    return AlphaVectorPolicy(np.zeros((1, c.pomdp.n_states)), np.array([a]), tuple(c.pomdp.actions))


def _yielding(c) -> AlphaVectorPolicy:
    """Move once the passenger is out or is known to stay; wait otherwise."""
    sv = c.states.state_values
    intent, pas = c.states.variable_index("intent"), c.states.variable_index("passenger")
    free = ((sv[:, intent] == 1) | (sv[:, pas] == 1)).astype(float)
    alphas = np.stack([np.full(c.pomdp.n_states, 0.5), free])
    acts = np.array([c.pomdp.actions.index("wait"), c.pomdp.actions.index("move")])
    return AlphaVectorPolicy(alphas, acts, tuple(c.pomdp.actions))


def test_npc_blocking_the_doorway_makes_the_exiting_passenger_rush_and_is_not_acceptable(doorway):
    m, c = doorway
    rep = verify(m, _constant(c, "move"), c)
    assert rep.person == "passenger"
    assert not rep.acceptable
    assert rep.gain > rep.epsilon
    assert rep.person_value_best > rep.person_value_modelled
    worst = rep.deviations[0]
    assert worst.state["intent"] == "exit" and worst.state["passenger"] == "inside"
    assert worst.state["npc"] == "outside"
    assert (worst.modelled, worst.best) == ("idle", "passenger_exits")
    assert worst.regret > 0


def test_npc_that_yields_to_the_passenger_is_acceptable(doorway):
    m, c = doorway
    rep = verify(m, _yielding(c), c)
    assert rep.acceptable
    assert rep.agreement == pytest.approx(1.0)
    assert abs(rep.gain) < 1e-6
    assert rep.deviations == ()


def test_npc_that_never_moves_is_acceptable_to_the_passenger(doorway):
    m, c = doorway
    rep = verify(m, _constant(c, "wait"), c)
    assert rep.acceptable and rep.agreement == pytest.approx(1.0)


@pytest.mark.parametrize("action", ["move", "wait"])
def test_agreement_weights_sum_to_one(doorway, action):
    m, c = doorway
    rep = verify(m, _constant(c, action) if action == "move" else _yielding(c), c, top=10_000)
    assert 0.0 <= rep.agreement <= 1.0
    # each deviation's weight is occupancy x disagreement: together they are what agreement misses
    assert sum(d.weight for d in rep.deviations) == pytest.approx(1.0 - rep.agreement, abs=1e-9)


def test_thresholds_decide_the_verdict(doorway):
    m, c = doorway
    rep = verify(m, _constant(c, "move"), c, agreement_threshold=0.0, epsilon=1e9, harm_threshold=1e9)
    assert rep.acceptable
    rep = verify(m, _yielding(c), c, agreement_threshold=1.0 + 1e-9)
    assert not rep.acceptable


def test_hidden_intent_policy_is_verified_in_the_exact_timed_world(doorway):
    m, _ = doorway
    c = compile_model(m)  # hidden intention: the NPC's belief is a real filter
    rep = verify(m, _constant(c, "move"), c)
    assert not rep.acceptable
    assert rep.npc_beliefs >= 1 and rep.joint_states > 0


def test_gate_mode_lets_the_person_only_hold_back(doorway):
    m, c = doorway
    # nothing to gain by holding back from an NPC that barges in: the person cannot hurry
    rep = verify(m, _constant(c, "move"), c, mode="gate", harm_threshold=None)
    assert rep.mode == "gate" and rep.choices == ("hold", "passenger_exits")
    assert rep.acceptable and abs(rep.gain) < 1e-9
    with pytest.raises(VerificationError, match="unknown mode"):
        verify(m, _constant(c, "move"), c, mode="rush")


def test_coarser_belief_merging_keeps_the_verdicts(doorway):
    m, _ = doorway
    c = compile_model(m)
    for key, decimals in (("joint", 2), ("marginals", 3)):
        rep = verify(m, _constant(c, "move"), c, belief_key=key, belief_decimals=decimals)
        assert not rep.acceptable
    with pytest.raises(VerificationError, match="unknown belief key"):
        verify(m, _constant(c, "move"), c, belief_key="alpha")


def test_merging_beliefs_by_the_policys_alpha_vector_keeps_the_verdicts_and_reports_the_approximation(doorway):
    m, _ = doorway
    c = compile_model(m)
    exact = verify(m, _yielding(c), c, belief_key="joint")
    for pol in (_constant(c, "move"), _yielding(c)):
        ref = verify(m, pol, c, belief_key="joint")
        rep = verify(m, pol, c, belief_key="policy")
        assert rep.acceptable == ref.acceptable
        assert rep.npc_beliefs <= ref.npc_beliefs
        a = rep.approximation
        assert a["key"] == "policy" and a["decimals"] == 1
        assert a["same_action"] == 1.0  # the merged belief's own action is the node's, by construction
        assert 0.0 <= a["next_action_agreement"] <= 1.0 and a["merges"] <= a["updates"]
    assert rep.npc_beliefs < exact.npc_beliefs  # the yielding NPC's beliefs collapse onto its two vectors
    assert any("alpha vector" in n for n in rep.notes)


def test_belief_key_auto_is_exact_for_small_npc_models(doorway):
    m, c = doorway
    rep = verify(m, _yielding(c), c)
    assert rep.approximation["key"] == "joint" and rep.approximation["decimals"] == 6


def test_an_npc_that_blocks_is_harmful_even_when_the_person_can_do_nothing_better(doorway):
    m, c = doorway
    rep = verify(m, _constant(c, "move"), c, mode="gate")
    assert abs(rep.gain) < 1e-9 and rep.agreement == pytest.approx(1.0)  # no incentive to deviate
    assert rep.harm is not None and rep.harm > rep.harm_threshold
    assert rep.person_value_reference == pytest.approx(rep.person_value_modelled + rep.harm)
    assert not rep.acceptable


def test_an_npc_that_only_waits_does_no_harm_against_the_inert_reference(doorway):
    m, c = doorway
    rep = verify(m, _constant(c, "wait"), c)  # 'wait' has no effect: the NPC is as good as absent
    assert rep.harm == pytest.approx(0.0, abs=1e-9)
    assert rep.person_value_reference == pytest.approx(reference_value(m, "passenger", 1.0, "inert", horizon=20))
    yielding = verify(m, _yielding(c), c)
    assert yielding.acceptable and yielding.harm < yielding.harm_threshold


def test_the_informed_reference_is_the_fully_observable_npc(doorway):
    m, c = doorway
    # the doorway's MDP NPC boards once the passenger is out or known to stay: the passenger loses nothing
    informed = reference_value(m, "passenger", 1.0, "informed", horizon=20)
    assert informed == pytest.approx(reference_value(m, "passenger", 1.0, "inert", horizon=20), abs=1e-6)
    rep = verify(m, _constant(c, "move"), c, mode="gate", harm_reference="informed")
    assert rep.harm == pytest.approx(informed - rep.person_value_modelled) and not rep.acceptable
    with pytest.raises(VerificationError, match="unknown harm reference"):
        verify(m, _constant(c, "move"), c, harm_reference="kind")


def test_the_harm_criterion_can_be_turned_off(doorway):
    m, c = doorway
    rep = verify(m, _constant(c, "move"), c, mode="gate", harm_threshold=None)
    assert rep.harm is None and rep.person_value_reference is None and rep.acceptable


def test_a_memoryless_npc_is_verified_in_the_timed_world(doorway):
    m, _ = doorway
    c = compile_model(m, time_model="memoryless")  # the NPC's belief lives in a model without clocks
    rep = verify(m, _constant(c, "move"), c)
    assert not rep.acceptable and rep.joint_states > 0
    # a one-phase world (the door may close any step) changes the numbers, not the method
    coarse = verify(m, _constant(c, "move"), c, world_max_phases=1)
    assert coarse.joint_states != rep.joint_states and 0.0 <= coarse.agreement <= 1.0


@pytest.mark.parametrize("key", ["joint", "policy"])
def test_verification_is_deterministic(doorway, key):
    m, _ = doorway
    c = compile_model(m)
    a = verify(m, _yielding(c), c, belief_key=key).to_dict()
    b = verify(m, _yielding(c), c, belief_key=key).to_dict()
    a.pop("seconds"), b.pop("seconds")
    assert a == b


def test_a_model_without_modelled_people_is_vacuously_acceptable():
    m = _model(LONELY)
    c = compile_model(m)
    rep = verify(m, _constant(c, "go"), c)
    assert rep.acceptable and rep.person is None
    assert "nothing to verify" in rep.notes[0]


def test_unknown_person_is_an_error(doorway):
    m, c = doorway
    with pytest.raises(VerificationError, match="no event belongs to 'ghost'.*passenger"):
        verify(m, _constant(c, "move"), c, person="ghost")


def test_policy_of_the_wrong_size_is_an_error(doorway):
    m, c = doorway
    bad = AlphaVectorPolicy(np.zeros((1, 3)), np.array([0]))
    with pytest.raises(VerificationError, match="3 states"):
        verify(m, bad, c)


def test_too_many_joint_states_is_an_error(doorway):
    m, c = doorway
    with pytest.raises(VerificationError, match="more than 5 joint"):
        verify(m, _constant(c, "move"), c, max_states=5)


# ----------------------------------------------------------------------------- CLI
def test_cli_verdict_as_json_with_a_policy_file(tmp_path, capsys):
    path = tmp_path / "doorway.yaml"
    path.write_text(DOORWAY)
    m = _model()
    c = compile_model(m)
    pol = tmp_path / "move.alpha"
    write_alpha(_constant(c, "move"), pol)
    code = main(["verify", str(path), "--policy", str(pol), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    assert out["acceptable"] is False and out["person"] == "passenger"
    assert out["deviations"][0]["best"] == "passenger_exits"


def _sarsop_xml(policy) -> str:
    """``policy`` written as SARSOP writes a ``.policy`` file."""
    k, n = policy.alphas.shape
    rows = "".join(
        f'<Vector action="{int(a)}" obsValue="0">{" ".join(repr(float(v)) for v in row)} </Vector>\n'
        for a, row in zip(policy.alpha_actions, policy.alphas, strict=True)
    )
    return (
        '<?xml version="1.0" encoding="ISO-8859-1"?>\n<Policy version="0.1" type="value" model="m">\n'
        f'<AlphaVector vectorLength="{n}" numObsValue="1" numVectors="{k}">\n{rows}</AlphaVector>\n</Policy>\n'
    )


def test_cli_takes_a_sarsop_policy_file_with_the_same_verdict_as_the_alpha_file(tmp_path, capsys):
    path = tmp_path / "doorway.yaml"
    path.write_text(DOORWAY)
    c = compile_model(_model())
    for action, verdict in (("move", 1), ("wait", 0)):
        policy = _constant(c, action)
        alpha, xml = tmp_path / f"{action}.alpha", tmp_path / f"{action}.policy"
        write_alpha(policy, alpha)
        xml.write_text(_sarsop_xml(policy))
        assert main(["verify", str(path), "--policy", str(alpha), "--json"]) == verdict
        from_alpha = json.loads(capsys.readouterr().out)
        assert main(["verify", str(path), "--policy", str(xml), "--json"]) == verdict
        from_xml = json.loads(capsys.readouterr().out)
        assert from_xml["acceptable"] == from_alpha["acceptable"]
        assert from_xml["deviations"] == from_alpha["deviations"]


def test_cli_quiet_writes_nothing_on_stderr(tmp_path, capsys):
    path = tmp_path / "doorway.yaml"
    path.write_text(DOORWAY)
    pol = tmp_path / "wait.alpha"
    write_alpha(_constant(compile_model(_model()), "wait"), pol)
    assert main(["verify", str(path), "--policy", str(pol), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "ACCEPTABLE" in captured.out


def test_cli_harm_decides_the_gate_verdict_unless_turned_off(tmp_path, capsys):
    path = tmp_path / "doorway.yaml"
    path.write_text(DOORWAY)
    pol = tmp_path / "move.alpha"
    write_alpha(_constant(compile_model(_model()), "move"), pol)
    assert main(["verify", str(path), "--policy", str(pol), "--mode", "gate"]) == 1
    assert "harm " in capsys.readouterr().out
    assert main(["verify", str(path), "--policy", str(pol), "--mode", "gate", "--no-harm", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["harm"] is None and out["acceptable"] is True


def test_cli_prints_the_verdict_and_exit_status_zero_when_acceptable(tmp_path, capsys):
    path = tmp_path / "doorway.yaml"
    path.write_text(DOORWAY)
    c = compile_model(_model())
    pol = tmp_path / "wait.alpha"
    write_alpha(_constant(c, "wait"), pol)
    assert main(["verify", str(path), "--policy", str(pol)]) == 0
    assert "ACCEPTABLE to passenger" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "nonsense"], "expected KEY=VALUE"),
        (["--person", "ghost"], "no event belongs to 'ghost'"),
        (["--policy", "missing.alpha"], "missing.alpha"),
        (["--agreement", "2"], "--agreement must be in [0, 1]"),
    ],
)
def test_cli_bad_input_exits_2_with_a_located_message(tmp_path, capsys, argv, message):
    path = tmp_path / "doorway.yaml"
    path.write_text(DOORWAY)
    wait = tmp_path / "wait.alpha"
    write_alpha(_constant(compile_model(_model()), "wait"), wait)
    extra = argv if "--policy" in argv else ["--policy", str(wait), *argv]
    code = main(["verify", str(path), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("comity verify: error:") and message in err
    assert "Traceback" not in err
