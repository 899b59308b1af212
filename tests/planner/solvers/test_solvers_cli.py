"""``comity solve`` prints the bounds, writes policies and reports bad input with file and line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from comity.cli import main
from planner.io.policy_file import read_alpha

SHARED = Path(__file__).resolve().parents[3] / "models"
TIGER = SHARED / "benchmarks" / "Tiger.pomdp"


@pytest.fixture
def tiger_file() -> Path:
    return TIGER


def test_solve_json_has_the_documented_fields(tiger_file, capsys, tmp_path):
    out = tmp_path / "tiger.alpha"
    code = main(
        ["solve", str(tiger_file), "--time-limit", "10", "--precision", "0.01", "--json", "--policy-out", str(out)]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "solver",
        "states",
        "actions",
        "observations",
        "value_lower",
        "value_upper",
        "seconds",
        "alpha_vectors",
    ):
        assert key in data
    assert data["solver"] == "sarsop"
    assert (data["states"], data["actions"], data["observations"]) == (2, 3, 2)
    assert data["value_lower"] <= 19.372 <= data["value_upper"]
    assert len(read_alpha(out)) == data["alpha_vectors"]


def test_solver_without_upper_bound_prints_null(tiger_file, capsys):
    assert main(["solve", str(tiger_file), "--solver", "perseus", "--time-limit", "2", "--json", "--quiet"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["solver"] == "perseus" and data["value_upper"] is None


def test_progress_goes_to_stderr_and_summary_to_stdout(tiger_file, capsys):
    assert main(["solve", str(tiger_file), "--solver", "qmdp", "--time-limit", "2"]) == 0
    cap = capsys.readouterr()
    assert "value at the initial belief: lower" in cap.out
    assert "qmdp" in cap.err


def test_malformed_file_reports_file_line_column_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.pomdp"
    bad.write_text("discount: 0.9\nvalues: reward\nstates: 2\nactions: a\nobservations: o\nT: a\nnot numbers\n")
    assert main(["solve", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"comity solve: error: {bad}:")
    assert "Traceback" not in err


def test_unknown_solver_exits_2_listing_the_known_ones(tiger_file, capsys):
    assert main(["solve", str(tiger_file), "--solver", "nope"]) == 2
    assert "unknown solver 'nope' (known: vi, qmdp" in capsys.readouterr().err


def test_undiscounted_model_with_a_discounted_solver_exits_2(tmp_path, capsys):
    m = tmp_path / "chain.pomdp"
    m.write_text(
        "discount: 1.0\nvalues: reward\nstates: 2\nactions: a\nobservations: o\n"
        "T: a\n0 1\n0 1\nO: a\nuniform\nR: a : 0 : * : * -1\n"
    )
    assert main(["solve", str(m), "--solver", "sarsop"]) == 2
    assert "needs a discount below 1" in capsys.readouterr().err


def test_solve_runs_as_a_subprocess(tiger_file):
    proc = subprocess.run(
        [sys.executable, "-m", "comity", "solve", str(tiger_file), "--solver", "fib", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["solver"] == "fib"


def test_seed_option_reaches_the_solver(tiger_file, capsys, monkeypatch):
    import planner.solvers

    seen = []
    real = planner.solvers.get_solver

    def spy(name, **options):
        seen.append((name, options))
        return real(name, **options)

    monkeypatch.setattr(planner.solvers, "get_solver", spy)
    assert main(["solve", str(tiger_file), "--solver", "perseus", "--seed", "7", "--time-limit", "2", "--quiet"]) == 0
    assert seen == [("perseus", {"seed": 7})]


def test_same_seed_gives_the_same_policy(tiger_file, tmp_path, capsys):
    outs = []
    for k in range(2):
        out = tmp_path / f"p{k}.alpha"
        args = ["solve", str(tiger_file), "--solver", "pbvi", "--seed", "3", "--precision", "0.01", "--quiet"]
        assert main([*args, "--policy-out", str(out)]) == 0
        outs.append(out.read_text())
    assert outs[0] == outs[1]


def test_seed_for_a_deterministic_solver_exits_2(tiger_file, capsys):
    assert main(["solve", str(tiger_file), "--solver", "qmdp", "--seed", "1"]) == 2
    assert "comity solve: error: --seed: solver 'qmdp' takes no seed" in capsys.readouterr().err


def test_process_start_counts_only_for_a_process_started_as_comity_solve(monkeypatch):
    from comity.commands import solve

    assert solve._process_seconds() == 0.0  # pytest's process: argv is not ``comity solve``
    monkeypatch.setattr("sys.argv", ["comity", "solve", "m.pomdp"])
    age = solve._process_seconds()
    assert 0.0 < age < 24 * 3600


def test_a_start_that_used_up_the_limit_is_said(tiger_file, capsys, monkeypatch):
    from comity.commands import solve

    # as if the interpreter, the imports and the parse had taken 5 s of a 1 s limit
    monkeypatch.setattr(solve, "_process_seconds", lambda: 5.0)
    assert main(["solve", str(tiger_file), "--time-limit", "1", "--json", "--quiet"]) == 0
    out = capsys.readouterr()
    data = json.loads(out.out)
    assert data["start_over_limit"] is True
    assert "took 5.00 s of --time-limit 1" in out.err
    assert data["value_lower"] <= 19.372 <= data["value_upper"]


def test_a_start_within_the_limit_is_not_flagged(tiger_file, capsys, monkeypatch):
    from comity.commands import solve

    monkeypatch.setattr(solve, "_process_seconds", lambda: 0.2)
    assert main(["solve", str(tiger_file), "--time-limit", "2", "--json", "--quiet"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["start_over_limit"] is False
    assert "warning" not in out.err
