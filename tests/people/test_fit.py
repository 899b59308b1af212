"""comity fit: logs -> people model, through the abstraction and the survival library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from comity.cli import main
from game_server.abstract_log import read_abstract_trajectory
from npc_agent.people_fit import event_spells
from scenarios.loader import load_scenario
from scenarios.people_model import apply_people_model, load_people_model
from tests.people.conftest import play_logs


def test_spells_are_censored_where_the_event_was_disabled_or_the_episode_ended(logs_root: Path) -> None:
    sc = load_scenario("elevator")
    ev = sc.model.event("passenger_exits")
    seen_fired = seen_censored = False
    for p in sorted(play_logs(logs_root, "elevator", "scripted:hesitant", 30).glob("*.jsonl")):
        t = read_abstract_trajectory(p)
        d, o = event_spells(t, sc.model, ev)
        if t.intentions["player_0"] == "stay":
            assert d == []  # never enabled: the passenger rides on
        for dur, fired in zip(d, o, strict=True):
            assert 0 <= dur <= t.ticks / t.tick_hz
            seen_fired |= fired
            seen_censored |= not fired
    assert seen_fired and seen_censored


def test_fit_writes_a_people_model_the_commands_plan_with(
    logs_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    logs = play_logs(logs_root, "elevator", "scripted:hesitant", 30)
    out = tmp_path / "people.yaml"
    plot = tmp_path / "fit.png"
    assert main(["fit", str(logs), "--scenario", "elevator", "--out", str(out), "--plot", str(plot), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    ev = rep["fit"]["events"]["passenger_exits"]
    assert ev["status"] == "fitted" and ev["n"] >= 5 and ev["phases"] >= 1
    assert ev["family"] in ("empirical", "exponential", "lognormal", "gamma", "weibull", "phase_type")
    # hesitant passengers take longer than the authored uniform 1-4 s (mean 2.5 s)
    assert ev["mean"] > 2.5
    n_exit = rep["fit"]["priors"]["intent"]["counts"]["exit"]
    assert rep["priors"]["intent"]["exit"] == pytest.approx((n_exit + 1) / (30 + 2), abs=1e-5)
    conf = rep["observations"]["cue"]["confusion"]
    assert sum(conf["exit"].values()) == pytest.approx(1.0)
    assert plot.stat().st_size > 0
    pm = load_people_model(out)
    sc = apply_people_model(load_scenario("elevator"), pm)
    assert sc.model.event("passenger_exits").delay.mean() == pytest.approx(ev["mean"], rel=1e-3)
    assert main(["compile", "elevator", "--people-model", str(out)]) == 0


def test_too_few_firings_keep_the_authored_delay(logs_root: Path, tmp_path: Path, capsys) -> None:
    logs = sorted(play_logs(logs_root, "elevator", "scripted:hesitant", 30).glob("*.jsonl"))[:3]
    out = tmp_path / "people.yaml"
    assert main(["fit", *map(str, logs), "--scenario", "elevator", "--out", str(out), "--min-observed", "5"]) == 0
    text = capsys.readouterr().out
    assert "event passenger_exits: kept the authored delay uniform" in text
    doc = yaml.safe_load(out.read_text(encoding="utf-8"))
    assert doc["events"] == {}
    assert doc["fit"]["events"]["passenger_exits"]["status"] == "authored"
    sc = apply_people_model(load_scenario("elevator"), load_people_model(out))
    assert sc.model.event("passenger_exits").delay == load_scenario("elevator").model.event("passenger_exits").delay


def test_logs_of_another_scenario_are_a_clear_error(logs_root: Path, capsys) -> None:
    logs = play_logs(logs_root, "narrow_bridge", "scripted:polite", 2)
    assert main(["fit", str(logs), "--scenario", "elevator", "--out", "unused.yaml"]) == 2
    err = capsys.readouterr().err
    assert "a log of scenario 'narrow_bridge', not 'elevator'" in err and "Traceback" not in err


def test_logs_of_another_content_hash_are_a_clear_error(logs_root: Path, tmp_path: Path, capsys) -> None:
    a = sorted(play_logs(logs_root, "elevator", "scripted:polite", 8).glob("*.jsonl"))[0]
    d = tmp_path / "noisy"
    from npc_agent.arena import ArenaConfig, run_arena

    run_arena(ArenaConfig("elevator", npcs=("reactive",), episodes=1, overrides={"noise": "0.4"}, log_dir=str(d)),
              progress=False)  # fmt: skip
    b = next(d.glob("*.jsonl"))
    assert main(["fit", str(a), str(b), "--scenario", "elevator", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "fit the logs of one scenario version at a time" in capsys.readouterr().err


def test_no_logs_and_broken_logs_are_clear_errors(tmp_path: Path, capsys) -> None:
    assert main(["fit", str(tmp_path), "--scenario", "elevator"]) == 2
    assert "no session logs" in capsys.readouterr().err
    bad = tmp_path / "x.jsonl"
    bad.write_text('{"kind": "tick"}\n', encoding="utf-8")
    assert main(["fit", str(bad), "--scenario", "elevator"]) == 2
    assert f"{bad}:1: not a session log" in capsys.readouterr().err


def test_modelled_return_separates_controllers_that_tie_on_goals() -> None:
    """narrow_bridge: every controller crosses (the world's reward ties); the modelled return does not."""
    from npc_agent.arena import ArenaConfig, run_arena
    from npc_agent.arena_stats import summarize

    recs = run_arena(ArenaConfig("narrow_bridge", npcs=("pogsmdp", "reactive"), episodes=12, seed=0), progress=False)
    s = summarize(recs)
    t = s["tests"][0]
    assert t["reward_diff"] == 0
    assert t["modelled_diff"] != 0
    assert set(t["modelled_agents"]) == {"npc", "player"}
    assert all(np.isfinite(r["modelled_return"]) for r in recs)


def test_logs_without_the_truth_a_prior_needs_are_a_clear_error(tmp_path: Path, capsys) -> None:
    from npc_agent.arena import ArenaConfig, run_arena
    from tests.people.test_abstraction import _elevator_with

    f = tmp_path / "elevator.yaml"
    f.write_text(
        _elevator_with(
            "  abstraction:\n"
            "    door: [{when: {door_open: true}, value: open}, {value: closed}]\n"
            "    robot: [{when: {npc_in_cabin: true}, value: inside}, {value: outside}]\n"
            "    passenger: [{when: {passenger_in_cabin: false, passenger_in_doorway: false}, value: outside},"
            " {value: inside}]\n"
            "    intent: {undetermined: a world without intentions in its logs}\n"
        ),
        encoding="utf-8",
    )
    d = tmp_path / "logs"
    run_arena(ArenaConfig(str(f), npcs=("reactive",), episodes=2, log_dir=str(d)), progress=False)
    assert main(["fit", str(d), "--scenario", str(f), "--out", str(tmp_path / "x.yaml")]) == 2
    err = capsys.readouterr().err
    assert "carries no true value of 'intent'" in err and "its prior cannot be fitted" in err


def test_a_sample_the_library_cannot_fit_keeps_the_authored_delay(logs_root: Path, tmp_path: Path, capsys) -> None:
    """On the bridge every crossing takes exactly as long (a fixed walk): the fit must not crash."""
    logs = play_logs(logs_root, "narrow_bridge", "scripted:polite", 6)
    out = tmp_path / "bridge.yaml"
    assert main(["fit", str(logs), "--scenario", "narrow_bridge", "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    ev = rep["fit"]["events"]["player_crosses"]
    assert ev["status"] in ("fitted", "authored") and ev["n"] >= 5
    assert rep["fit"]["events"]["player_backs_off"]["status"] == "authored"  # polite players never meet face to face
    apply_people_model(load_scenario("narrow_bridge"), load_people_model(out))
