"""The people experiment's harness runs end to end on a tiny budget and writes its table, JSON and plot."""

from __future__ import annotations

import json

from bench import people_experiment


def test_one_small_cell_runs_and_reports(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("COMITY_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "exp"
    argv = ["--cells", "elevator_0.4", "--populations", "hesitant", "--episodes", "6", "--time-limit", "2",
            "--out", str(out)]  # fmt: skip
    assert people_experiment.main(argv) == 0
    text = capsys.readouterr().out
    assert "elevator_0.4 vs hesitant (6 paired episodes" in text
    for label in ("authored", "unmodelled", "oracle", "reactive"):
        assert f"  {label} " in text
    res = json.loads(out.with_suffix(".json").read_text())
    assert res[0]["summaries"]["oracle"]["n"] == 6
    assert res[0]["oracle_events"]["passenger_exits"]["high"] == "8 s"
    if not people_experiment.fit_available():
        assert "fit30       not run" in text
    assert out.with_suffix(".png").stat().st_size > 10_000


def test_bad_options_exit_2(capsys):
    assert people_experiment.main(["--cells", "moon"]) == 2
    assert "unknown cell 'moon'" in capsys.readouterr().err
