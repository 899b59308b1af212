"""People-model files: loaded with located errors, applied to the model section only."""

from __future__ import annotations

from pathlib import Path

import pytest

from scenarios.errors import ScenarioError
from scenarios.loader import load_scenario
from scenarios.people_model import apply_people_model, load_people_model, load_people_model_text

GOOD = """people_model: 1
scenario: elevator
population: hesitant
events:
  passenger_exits: {dist: lognormal, mean: 5 s, cv: 0.7}
priors:
  intent: {exit: 0.7, stay: 0.3}
observations:
  cue: {given: intent, confusion: {exit: {px: 0.8, ps: 0.2}, stay: {px: 0.3, ps: 0.7}}}
"""


def test_overlay_changes_the_plan_and_not_the_world() -> None:
    sc = load_scenario("elevator")
    pm = load_people_model_text(GOOD, "pm.yaml")
    out = apply_people_model(sc, pm)
    assert out.world is sc.world  # the scripted players draw what the scenario says
    assert out.content_hash != sc.content_hash and out.log_hash == sc.content_hash
    assert out.model.variable("intent").initial == (0.7, 0.3)
    assert out.model.event("passenger_exits").delay.mean() == pytest.approx(5.0)
    assert out.model.event("door_closes").delay == sc.model.event("door_closes").delay
    cue = out.model.observations[0]
    probs = [c.probabilities for c in cue.cases]
    assert (0.0, 0.8, 0.2, 0.0) in probs and (0.0, 0.3, 0.7, 0.0) in probs
    assert probs[0] == sc.model.observations[0].cases[0].probabilities  # door closed: ec, as authored
    assert out.people_model == {
        "path": "pm.yaml",
        "sha256": pm.sha256,
        "scenario": "elevator",
        "population": "hesitant",
    }


@pytest.mark.parametrize(
    ("text", "where", "says"),
    [
        (GOOD.replace("people_model: 1", "people_model: 2"), "people_model", "expected 'people_model: 1'"),
        (GOOD.replace("cv: 0.7", "cv: -1"), "events.passenger_exits.cv", "cv must be > 0"),
        (GOOD.replace("exit: 0.7", "exit: 0.9"), "priors.intent", "sum to 1.2"),
        (GOOD + "extra: 1\n", "extra", "unknown field"),
    ],
)
def test_bad_file_is_a_located_error(text: str, where: str, says: str) -> None:
    with pytest.raises(ScenarioError) as e:
        load_people_model_text(text, "pm.yaml")
    assert e.value.path == where and says in str(e.value) and e.value.line > 0


@pytest.mark.parametrize(
    ("text", "scenario", "where", "says"),
    [
        (GOOD, "narrow_bridge", "scenario", "is for scenario 'elevator', not 'narrow_bridge'"),
        (GOOD.replace("passenger_exits:", "door_closes:"), "elevator", "events.door_closes", "not a person's"),
        (GOOD.replace("intent: {exit", "door: {exit"), "elevator", "priors.door", "not a hidden variable"),
        (GOOD.replace("population: hesitant", "content_hash: abc"), "elevator", "content_hash", "content hash abc"),
        (GOOD.replace("{px: 0.8, ps: 0.2}", "{px: 0.8, zz: 0.2}"), "elevator", "observations.cue.confusion.exit.zz",
         "not a symbol"),
    ],
)  # fmt: skip
def test_a_file_that_does_not_fit_the_scenario_is_a_located_error(text: str, scenario: str, where: str, says: str):
    with pytest.raises(ScenarioError) as e:
        apply_people_model(load_scenario(scenario), load_people_model_text(text, "pm.yaml"))
    assert e.value.path == where and says in str(e.value)


def test_every_planning_command_takes_people_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from comity.cli import build_parser, main

    parser = build_parser()
    for cmd in (["compile", "elevator"], ["verify", "elevator"], ["arena"], ["serve"], ["play"], ["npc", "ws://x"]):
        assert parser.parse_args([*cmd, "--people-model", "p.yaml"]).people_model == "p.yaml"
    f = tmp_path / "pm.yaml"
    f.write_text(GOOD, encoding="utf-8")
    assert main(["compile", "elevator", "--people-model", str(f), "--json"]) == 0
    out = capsys.readouterr().out
    assert '"people_model"' in out and load_people_model(f).sha256 in out
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.replace("cv: 0.7", "cv: -1"), encoding="utf-8")
    assert main(["compile", "elevator", "--people-model", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:5:" in err and "Traceback" not in err


def test_arena_logs_and_json_record_the_people_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from comity.cli import main
    from game_server.replay import verify_log

    f = tmp_path / "pm.yaml"
    f.write_text(GOOD, encoding="utf-8")
    logs = tmp_path / "logs"
    args = ["arena", "--npc", "pomdp", "--episodes", "2", "--people-model", str(f), "--log-dir", str(logs), "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["people_model"]["sha256"] == load_people_model(f).sha256
    assert out["people_model"]["run_population"] == "scripted:polite"
    assert out["content_hash"] == load_scenario("elevator").content_hash != out["plan_hash"]
    log = sorted(logs.glob("*.jsonl"))[0]
    header = json.loads(log.read_text(encoding="utf-8").splitlines()[0])
    assert header["conditions"]["people_model"]["path"] == str(f)
    assert verify_log(log).ok  # replay rebuilds the scenario's own world


def test_serve_records_the_people_model_in_the_log_header(tmp_path: Path) -> None:
    from comity.commands.serve import build_server

    f = tmp_path / "pm.yaml"
    f.write_text(GOOD, encoding="utf-8")
    server = build_server(port=0, log_dir=str(tmp_path), npc="scripted", people_model=str(f))
    config = server.lobby.config
    assert config.content_hash == load_scenario("elevator").content_hash  # replay rebuilds the scenario's world
    pm = config.conditions["people_model"]
    assert pm["sha256"] == load_people_model(f).sha256 and pm["run_population"] == "people"
