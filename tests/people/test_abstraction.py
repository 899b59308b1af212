"""The world-to-model abstraction: declared in grounding.abstraction, validated, and true to the model."""

from __future__ import annotations

from pathlib import Path

import pytest

from game_server.abstract_log import TrajectoryError, read_abstract_trajectory
from game_server.model_trajectory import support_check
from planner.pogsmdp.compile import compile_model
from scenarios.errors import ScenarioError
from scenarios.loader import DATA_DIR, list_scenarios, load_scenario, load_scenario_text
from tests.people.conftest import play_logs

#: The largest fraction of impossible steps each shipped scenario may have, with why (docs/RESULTS.md).
BOUNDS = {"elevator": 0.2, "narrow_bridge": 0.2, "queue": 0.3}


def _elevator_with(abstraction: str) -> str:
    text = (DATA_DIR / "elevator.yaml").read_text(encoding="utf-8")
    head, _, rest = text.partition("  abstraction:")
    _, _, tail = rest.partition("  observations:\n")
    return head + abstraction + "  observations:\n" + tail


def test_every_shipped_world_declares_every_model_variable() -> None:
    for name in list_scenarios():
        sc = load_scenario(name)
        if sc.world is None:
            continue
        ab = sc.world.grounding.abstraction
        assert ab is not None, name
        assert [r.variable for r in ab.readings] == list(sc.model.variable_names)


def test_undetermined_variable_is_declared_with_its_reason() -> None:
    text = _elevator_with(
        "  abstraction:\n"
        "    door: [{when: {door_open: true}, value: open}, {value: closed}]\n"
        "    robot: [{when: {npc_in_cabin: true}, value: inside}, {value: outside}]\n"
        "    passenger: [{value: inside}]\n"
        "    intent: {undetermined: the world keeps no such thing}\n"
    )
    sc = load_scenario_text(text, "elevator_x.yaml")
    ab = sc.world.grounding.abstraction
    assert ab.determined == ("door", "robot", "passenger")
    assert ab.readings[3].undetermined == "the world keeps no such thing"


@pytest.mark.parametrize(
    ("abstraction", "where", "says"),
    [
        (
            "  abstraction:\n    door: [{value: open}]\n",
            "grounding.abstraction",
            "robot, passenger, intent not declared",
        ),
        ("  abstraction:\n    doors: [{value: open}]\n", "grounding.abstraction.doors", "is not a model variable"),
        (
            "  abstraction:\n    door: [{when: {nope: true}, value: open}, {value: closed}]\n",
            "grounding.abstraction.door[0].when.nope",
            "unknown feature 'nope'",
        ),
        ("  abstraction:\n    door: [{value: ajar}]\n", "grounding.abstraction.door[0].value", "'ajar' is not a value"),
        (
            "  abstraction:\n    door: [{when: {door_open: true}, value: open}]\n",
            "grounding.abstraction.door[0]",
            "last rule must have no 'when'",
        ),
        (
            "  abstraction:\n    intent: {intention: mood}\n",
            "grounding.abstraction.intent.intention",
            "unknown intention",
        ),
    ],
)
def test_bad_abstraction_is_a_located_error(abstraction: str, where: str, says: str) -> None:
    with pytest.raises(ScenarioError) as e:
        load_scenario_text(_elevator_with(abstraction), "elevator_bad.yaml")
    assert e.value.path == where
    assert says in str(e.value)
    assert "elevator_bad.yaml:" in str(e.value) and e.value.line > 0


def test_compile_check_reports_the_abstraction(capsys: pytest.CaptureFixture[str]) -> None:
    from comity.cli import main

    assert main(["compile", "--check", "queue"]) == 0
    assert "abstraction: 6 of 6 variables read from the world" in capsys.readouterr().out


@pytest.mark.parametrize("scenario", sorted(BOUNDS))
def test_scripted_episodes_stay_within_the_compiled_support(scenario: str, logs_root: Path) -> None:
    sc = load_scenario(scenario)
    compiled = compile_model(sc.model)
    steps = bad = 0
    for p in sorted(play_logs(logs_root, scenario, "scripted:polite", 8).glob("*.jsonl")):
        t = read_abstract_trajectory(p)
        assert t.ended
        r = support_check(t, compiled, sc.model)
        steps += r.steps
        bad += r.impossible
    assert steps > 0
    assert bad / steps <= BOUNDS[scenario]


def test_a_wrong_abstraction_leaves_the_support(logs_root: Path, tmp_path: Path) -> None:
    """The check can fail: read the door backwards and most steps become impossible."""
    wrong = _elevator_with(
        "  abstraction:\n"
        "    door: [{when: {door_open: true}, value: closed}, {value: open}]\n"
        "    robot: [{when: {npc_in_cabin: true}, value: inside}, {when: {npc_in_doorway: true}, value: doorway},"
        " {value: outside}]\n"
        "    passenger: [{when: {passenger_in_cabin: false, passenger_in_doorway: false}, value: outside},"
        " {value: inside}]\n"
        "    intent: {intention: intent}\n"
    )
    f = tmp_path / "elevator.yaml"
    f.write_text(wrong, encoding="utf-8")
    sc = load_scenario(str(f))
    log = sorted(play_logs(logs_root, "elevator", "scripted:polite", 8).glob("*.jsonl"))[0]
    with pytest.raises(TrajectoryError, match="content hash"):
        read_abstract_trajectory(log, scenario_path=str(f))
    # the same world, rebuilt from the wrong file: compare the readings directly
    from game_server.world import World
    from game_server.world.abstraction import Abstractor

    w = World(sc.world, 1)
    assert Abstractor(w).state()["door"] == "closed"  # the world's door is open at the start
    compiled = compile_model(sc.model)
    assert not (compiled.pomdp.initial > 0)[compiled.states.state_values[:, 0] == 1].any()
