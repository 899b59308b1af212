"""``comity compile``: the command line around the compiler."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from comity.cli import main

BROKEN = Path(__file__).parents[2] / "scenarios" / "broken"


def test_json_report_has_counts_seconds_and_fit_errors(capsys):
    assert main(["compile", "elevator", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("states", "actions", "observations", "seconds"):
        assert key in report
    assert report["events"]["door_closes"]["mean_error"] == pytest.approx(0.0)
    assert report["events"]["door_closes"]["phases"] == 8


def test_memoryless_and_observable_options_change_the_model(capsys):
    assert main(["compile", "elevator", "--time-model", "memoryless", "--json"]) == 0
    mem = json.loads(capsys.readouterr().out)
    assert main(["compile", "elevator", "--intent", "observable", "--json"]) == 0
    obs = json.loads(capsys.readouterr().out)
    assert mem["states"] < obs["states"]
    assert obs["observations"] > mem["observations"]


def test_set_overrides_a_parameter(capsys):
    assert main(["compile", "elevator", "--set", "door_time=12 s", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["events"]["door_closes"]["phases"] == 12
    assert report["parameters"]["door_time"] == "12 s"


def test_max_phases_and_dt_are_passed_to_the_fit(capsys):
    assert main(["compile", "elevator", "--max-phases", "3", "--dt", "0.5", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["dt"] == 0.5
    assert all(f["phases"] <= 3 for f in report["events"].values())


def test_out_writes_a_pomdp_file_that_reads_back(tmp_path, capsys):
    from planner.io.pomdp_reader import read_pomdp

    out = tmp_path / "tiger.pomdp"
    assert main(["compile", "teleporting_tiger", "--time-model", "memoryless", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    p = read_pomdp(out)
    assert p.n_states == 2 and p.n_actions == 3


def test_check_validates_without_compiling(capsys):
    assert main(["compile", "elevator", "--check"]) == 0
    assert "ok" in capsys.readouterr().out


def test_broken_scenario_is_an_error_naming_file_and_line(capsys):
    path = BROKEN / "bad_duration.yaml"
    assert main(["compile", str(path), "--check"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comity compile: error: ")
    assert f"{path}:12:" in err
    assert "events.door_closes.after.mean" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "noise"], "expected KEY=VALUE"),
        (["--set", "nois=1"], "no such parameter"),
        (["--max-phases", "0"], "--max-phases must be at least 1"),
        (["--dt", "-1"], "--dt must be positive"),
        (["--max-states", "5"], "more than 5 reachable states"),
    ],
)
def test_bad_options_exit_2_with_a_message(argv, message, capsys):
    assert main(["compile", "elevator", *argv]) == 2
    assert message in capsys.readouterr().err
