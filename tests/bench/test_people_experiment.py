"""The people experiment's harness runs end to end on a tiny budget, writes its table, JSON and plot, and
a rerun is served from its cache with the same numbers."""

from __future__ import annotations

import json

from bench import people_experiment


def test_one_small_cell_runs_reports_and_resumes_from_its_cache(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("COMITY_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "exp"
    argv = ["--cells", "elevator_0.4", "--populations", "hesitant", "--episodes", "6", "--max-iterations", "5",
            "--fit-sizes", "8", "--out", str(out), "--cache", str(tmp_path / "exp-cache")]  # fmt: skip
    assert people_experiment.main(argv) == 0
    text = capsys.readouterr().out
    assert "elevator_0.4 vs hesitant (6 paired episodes" in text
    for label in ("authored", "unmodelled", "oracle", "fit8", "reactive", "reactive+shield"):
        assert f"  {label} " in text
    assert "solve authored" in text and "gap" in text
    res = json.loads(out.with_suffix(".json").read_text())
    assert res[0]["summaries"]["oracle"]["n"] == 6 and res[0]["summaries"]["fit8"]["n"] == 6
    assert res[0]["oracle_events"] == ["passenger_exits"]
    assert res[0]["fitted"] == {"fit8": "run"}
    assert out.with_suffix(".png").stat().st_size > 10_000
    assert "| elevator 0.4 | hesitant |" in text
    assert people_experiment.main(argv) == 0  # everything from the caches: the same summaries
    again = capsys.readouterr().out
    assert "\n0 episodes played" in again
    assert json.loads(out.with_suffix(".json").read_text())[0]["summaries"] == res[0]["summaries"]


def test_bad_options_exit_2(capsys):
    assert people_experiment.main(["--cells", "moon"]) == 2
    assert "unknown cell 'moon'" in capsys.readouterr().err
    assert people_experiment.main(["--fit-sizes", "a,b"]) == 2
