"""What ``bench/solvers.py`` needs besides the solvers: models, the C++ SARSOP, simulation checks.

* :func:`bench_model` finds or makes a model file: the shipped benchmarks and seed
  models, RockSample(n, k) written by the project's generator, the compiled queue
  scenario written by the compiler (both under ``out/bench_models/``);
* :func:`find_pomdpsol` and :func:`run_pomdpsol` run the reference C++ SARSOP
  (``pomdpsol``, benchmarks only: never part of the project) and read its progress
  table as an anytime history;
* :func:`read_sarsop_policy` reads the policy file it writes;
* :func:`simulated_value` estimates a policy's value at the initial belief by
  simulation, and :func:`bound_check` says whether a claimed lower bound survives it;
* :func:`time_to` reads the first time a history reaches a target.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

__all__ = [
    "bench_model",
    "bound_check",
    "find_pomdpsol",
    "read_sarsop_policy",
    "run_pomdpsol",
    "simulated_value",
    "time_to",
]

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT / "models"  # the shipped benchmarks (models/benchmarks) and seed models (models/seed)
GENERATED = ROOT / "out" / "bench_models"

History = list[tuple[float, float, float | None]]


def bench_model(rel: str) -> Path:
    """The file of a benchmark model, generating it first where it is made here.

    Args:
        rel: ``benchmarks/NAME.pomdp`` or ``seed/NAME.pomdp`` (under the repository's ``models/``),
            ``rocksample:N:K`` (the generator, rock layout seed 0) or
            ``scenario:NAME:KEY=VALUE,...`` (a shipped scenario compiled with phase-type
            clocks).

    Returns:
        The path (which may not exist for a file that is missing).
    """
    if rel.startswith("rocksample:"):
        _, n, k = rel.split(":")
        out = GENERATED / f"rocksample_{n}_{k}.pomdp"
        if not out.exists():
            from planner.generators.rocksample import rocksample
            from planner.io.pomdp_writer import write_pomdp

            out.parent.mkdir(parents=True, exist_ok=True)
            write_pomdp(rocksample(int(n), int(k), rng=np.random.default_rng(0)), out)
        return out
    if rel.startswith("scenario:"):
        _, name, sets = rel.split(":")
        overrides = dict(kv.split("=", 1) for kv in sets.split(",") if kv)
        tag = "_".join(f"{k}{v}" for k, v in overrides.items())
        out = GENERATED / f"{name}_{tag}.pomdp"
        if not out.exists():
            from planner.io.pomdp_writer import write_pomdp
            from planner.pogsmdp.compile import compile_model
            from scenarios.loader import load_scenario

            out.parent.mkdir(parents=True, exist_ok=True)
            model = load_scenario(name, overrides, with_world=False).model
            write_pomdp(compile_model(model, time_model="phase").pomdp, out)
        return out
    return SHARED / rel  # bench/solvers.py --models-dir replaces SHARED


def find_pomdpsol(option: str | None) -> Path | None:
    """The C++ SARSOP solver: ``--sarsop PATH`` if given, else ``pomdpsol`` on ``PATH``.

    Args:
        option: the ``--sarsop`` value (a file, or a folder holding ``pomdpsol``), or ``None``.

    Returns:
        The executable, or ``None`` where there is none.
    """
    if option:
        p = Path(option)
        if p.is_dir():
            p = p / "pomdpsol"
        return p if p.is_file() else None
    found = shutil.which("pomdpsol")
    return Path(found) if found else None


_ROW = re.compile(r"^\s*([0-9.]+)\s+(\d+)\s+(\d+)\s+(-?[0-9.eE+-]+)\s+(-?[0-9.eE+-]+)\s")


def run_pomdpsol(exe: Path, model: Path, budget: float, policy_out: Path) -> tuple[History, str]:
    """Run ``pomdpsol MODEL --timeout BUDGET`` and read its progress rows.

    ``pomdpsol``'s ``--timeout`` and its ``Time`` column count CPU seconds after
    loading the model; the rows are printed every few dozen backups.

    Args:
        exe: the ``pomdpsol`` executable.
        model: the ``.pomdp`` file (``values: reward``; it mishandles ``cost``).
        budget: the timeout in seconds.
        policy_out: where it writes its policy.

    Returns:
        ``(history, note)``: ``[(seconds, lower, upper), ...]`` and ``"converged"`` when
        it stopped on precision, ``""`` otherwise, or an error message with an empty
        history.
    """
    policy_out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [str(exe), str(model), "--timeout", f"{budget:g}", "--output", str(policy_out)]
    try:
        # --timeout counts CPU seconds: on a loaded machine (or under nice) the wall clock runs far ahead
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=budget * 60 + 300)
    except subprocess.TimeoutExpired:
        return [], "timed out"
    hist: History = []
    for line in proc.stdout.splitlines():
        m = _ROW.match(line)
        if m:
            hist.append((float(m.group(1)), float(m.group(4)), float(m.group(5))))
    if not hist:
        tail = (proc.stdout + proc.stderr).strip().splitlines()[-1:] or ["no output"]
        return [], f"pomdpsol failed: {tail[0][:80]}"
    note = "converged" if "target precision reached" in proc.stdout.lower() else ""
    return hist, note


def read_sarsop_policy(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The alpha vectors ``(K, S)`` and their actions ``(K,)`` of a ``pomdpsol`` policy file.

    Raises:
        ValueError: if the file holds no vectors.
    """
    root = ET.parse(path).getroot()
    vecs, acts = [], []
    for v in root.iter("Vector"):
        acts.append(int(v.get("action")))
        vecs.append(np.array(v.text.split(), dtype=np.float64))
    if not vecs:
        raise ValueError(f"{path}: no <Vector> in the policy file")
    return np.vstack(vecs), np.array(acts, dtype=np.int64)


def simulated_value(policy, model, episodes: int = 400, seed: int = 0) -> tuple[float, float]:
    """Mean discounted return of ``policy`` from the initial belief, and its error margin.

    Episodes run until the discounted tail ``discount**H * max|R| / (1 - discount)`` is
    below 0.01 (at most 400 steps), or stop at an absorbing state.

    Returns:
        ``(mean, margin)``: the margin is three standard errors plus that tail.
    """
    from planner.core.simulate import evaluate

    g = model.discount
    rmax = float(np.max(np.abs(model.R))) or 1.0
    H = int(min(400, max(10, np.ceil(np.log(0.01 * (1 - g) / rmax) / np.log(g)))))
    r = evaluate(policy, model, episodes=episodes, steps=H, seed=seed, rewards="expected", on_zero="reset")
    tail = g**H * rmax / (1 - g)
    return float(r.mean), float(3 * r.stderr + tail)


def bound_check(lower: float, mean: float, margin: float) -> str:
    """``"ok"`` if the claimed ``lower`` bound is within ``margin`` of the simulated ``mean``, else ``"BUG"``."""
    return "ok" if lower <= mean + margin else "BUG"


def time_to(history: History, target: float) -> float | None:
    """The first time at which the history's lower bound reaches ``target`` (``None``: never)."""
    for sec, lo, _ in history:
        if lo is not None and lo >= target:
            return sec
    return None
