"""The solver benchmark's helpers: the C++ SARSOP's output and policy read right, targets timed."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np

from bench.solvers_ref import bound_check, find_pomdpsol, read_sarsop_policy, run_pomdpsol, time_to

TABLE = """
SARSOP initializing ...
-------------------------------------------------------------------------------
 Time   |#Trial |#Backup |LBound    |UBound    |Precision  |#Alphas |#Beliefs
-------------------------------------------------------------------------------
 0.06    0       0        0.0285683  1.03367    1.0051      5        1
 0.5     10      250      0.180791   0.953377   0.772586    227      108
 1.09    16      409      0.213898   0.946172   0.732274    350      170
-------------------------------------------------------------------------------

SARSOP finishing ...
  Target precision reached
"""


def _fake_pomdpsol(tmp_path: Path) -> Path:
    out = tmp_path / "table.txt"
    out.write_text(TABLE)
    exe = tmp_path / "pomdpsol"
    exe.write_text(f"#!/bin/sh\ncat {out}\n")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    return exe


def test_progress_rows_become_a_history_and_convergence_is_noticed(tmp_path):
    hist, note = run_pomdpsol(_fake_pomdpsol(tmp_path), tmp_path / "m.pomdp", 1.0, tmp_path / "o.policy")
    assert hist == [(0.06, 0.0285683, 1.03367), (0.5, 0.180791, 0.953377), (1.09, 0.213898, 0.946172)]
    assert note == "converged"
    assert time_to(hist, 0.18) == 0.5
    assert time_to(hist, 0.3) is None


def test_a_solver_that_prints_no_table_gives_an_error_note(tmp_path):
    exe = tmp_path / "pomdpsol"
    exe.write_text("#!/bin/sh\necho 'ERROR: cannot read the model'\n")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    hist, note = run_pomdpsol(exe, tmp_path / "m.pomdp", 1.0, tmp_path / "o.policy")
    assert hist == []
    assert "cannot read the model" in note


def test_find_pomdpsol_takes_a_file_or_its_folder_and_is_none_without_one(tmp_path, monkeypatch):
    exe = _fake_pomdpsol(tmp_path)
    assert find_pomdpsol(str(exe)) == exe
    assert find_pomdpsol(str(tmp_path)) == exe
    assert find_pomdpsol(str(tmp_path / "nothing")) is None
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    assert find_pomdpsol(None) is None
    monkeypatch.setenv("PATH", str(tmp_path) + os.pathsep + os.environ["PATH"])
    assert find_pomdpsol(None) == exe


def test_policy_file_vectors_and_actions(tmp_path):
    p = tmp_path / "o.policy"
    p.write_text(
        '<?xml version="1.0" encoding="ISO-8859-1"?>\n<Policy version="0.1" type="value">\n'
        '<AlphaVector vectorLength="2" numObsValue="1" numVectors="2">\n'
        '<Vector action="0" obsValue="0">-0.98 1.18 </Vector>\n'
        '<Vector action="2" obsValue="0">3.5 -10.5 </Vector>\n</AlphaVector> </Policy>\n'
    )
    alphas, acts = read_sarsop_policy(p)
    np.testing.assert_array_equal(alphas, [[-0.98, 1.18], [3.5, -10.5]])
    assert acts.tolist() == [0, 2]


def test_bound_check_flags_a_bound_above_the_simulated_value_and_its_margin():
    assert bound_check(10.0, 9.0, 1.5) == "ok"
    assert bound_check(15.55, 8.1, 1.0) == "BUG"
