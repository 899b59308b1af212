"""Solver benchmark: the value each solver reaches at the initial belief after 1, 10 and 60 s.

Run ``.venv/bin/python bench/solvers.py`` (``--quick``: 1 and 10 s only, fewer models).
For each model it runs every Comity solver once with the largest time limit and reads
its anytime history at each time, then the Python peers of the ``bench`` extra side by
side, each in a subprocess that is stopped when its time is up:

* pomdp-toolkit's PBVI (its SSEA expansion, Pineau et al.'s), Perseus and HSVI
  (``expansions`` grown run by run; a run counts for a time column if it finished
  within that time; lower bounds, from alpha vectors);
* pomdp-py's POMCP, planning from the initial belief for that long (its root value is a
  Monte Carlo estimate, not a bound).

Peers run up to 10 s (their 60 s column reads ``(cap)``: pomdp-toolkit re-solves from
scratch for each size, which costs too much there); ``ip`` runs on models of at most 6
states.

Times are CPU seconds of the solving process by default (``time.perf_counter`` is
replaced by ``time.process_time``, BLAS runs one thread), so that the figures mean "one
core of this machine" even while others use it; ``--wall`` measures wall-clock time.
POMCP's planning time is pomdp-py's own wall-clock timer either way.

Cells read ``lower/upper`` (``lower`` alone when a solver has no upper bound); ``-``
means the solver had nothing yet at that time, ``n/a`` that it does not apply.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

# One core: the machine is shared, so the solvers' clocks are this process's CPU time
# (see --wall) and BLAS gets one thread. Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
MODELS = [
    ("Tiger", "benchmarks/Tiger.pomdp"),
    ("tiger-2", "models/teleporting-tiger-2.pomdp"),
    ("tiger-6", "models/teleporting-tiger-6.pomdp"),
    ("elev-10", "models/elevator-noise10.pomdp"),
    ("elev-20", "models/elevator-noise20.pomdp"),
    ("elev-30", "models/elevator-noise30.pomdp"),
    ("elev-40", "models/elevator-noise40.pomdp"),
    ("Hallway", "benchmarks/Hallway.pomdp"),
    ("Hallway2", "benchmarks/Hallway2.pomdp"),
    ("Tag", "benchmarks/TagAvoid.pomdp"),
]
QUICK_MODELS = ("Tiger", "tiger-6", "elev-40", "Hallway2", "Tag")
OURS = ("vi", "qmdp", "fib", "pbvi", "perseus", "sarsop", "ip")
PEERS = ("toolkit-pbvi", "toolkit-perseus", "toolkit-hsvi", "pomdp-py-pomcp")
#: pomdp-toolkit needs a dense S x A x S x O reward table: skip models where it is huge.
TOOLKIT_MAX_ENTRIES = 5_000_000
_WALL = False
#: The exact solver is run on the smallest models only (it cannot finish elsewhere).
IP_MAX_STATES = 6
#: Peers get at most this long (their doubling runs are slow); later columns read "(cap)".
PEER_MAX_BUDGET = 10.0


def _fmt(lo: float | None, hi: float | None) -> str:
    if lo is None:
        return "-"
    s = f"{lo:.4g}" if math.isfinite(lo) else "-inf"
    if hi is not None:
        s += f"/{hi:.4g}"
    return s


def _at(history: list[tuple[float, float, float | None]], t: float) -> tuple[float | None, float | None]:
    best = (None, None)
    for sec, lo, hi in history:
        if sec <= t + 1e-9:
            best = (lo, hi)
    return best


def run_ours(path: Path, name: str, budgets: tuple[float, ...]) -> list[str]:
    from planner.core.errors import PlannerError
    from planner.io.pomdp_reader import read_pomdp
    from planner.solvers import get_solver

    m = read_pomdp(path)
    if name == "ip" and m.n_states > IP_MAX_STATES:
        return ["n/a"] * len(budgets)
    t0 = time.perf_counter()
    try:
        r = get_solver(name).solve(m, time_limit=max(budgets), precision=1e-3)
    except PlannerError:
        return ["n/a"] * len(budgets)
    wall = time.perf_counter() - t0
    # The history's clock starts after loading; add the startup the solver does not see.
    hist = [(h[0], h[1], h[2]) for h in r.history] or [(wall, r.value_lower, r.value_upper)]
    hist[-1] = (min(hist[-1][0], wall), r.value_lower, r.value_upper)
    return [_fmt(*_at(hist, b)) for b in budgets]


# ---------------------------------------------------------------------------- peers
def _toolkit_model(m):  # pragma: no cover - needs pomdp-toolkit
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        from pomdp_toolkit import POMDP as TKPOMDP

    S, A, Z = m.n_states, m.n_actions, m.n_observations
    T = np.stack([m.T[a].toarray() for a in range(A)], axis=1)  # (S, A, S)
    O = np.stack([m.O[a].toarray() for a in range(A)], axis=1)  # (S', A, O)
    R = np.broadcast_to(m.R.T[:, :, None, None], (S, A, S, Z))
    return TKPOMDP(
        states=S,
        actions=A,
        observations=Z,
        observation_table=O,
        transition_table=T,
        reward_table=R,
        start_probabilities=m.initial,
    )


def peer_worker(peer: str, path: str, budget: float) -> None:  # pragma: no cover - subprocess
    """Run one peer on one model, printing ``{"t": seconds, "value": v}`` lines as it goes."""
    import contextlib
    import io
    import warnings

    warnings.filterwarnings("ignore")
    from planner.io.pomdp_reader import read_pomdp

    m = read_pomdp(path)
    if peer.startswith("toolkit-"):
        with contextlib.redirect_stdout(io.StringIO()):
            from pomdp_toolkit import Belief
            from pomdp_toolkit.solvers import HSVI, PBVI_SSEA, Perseus
        model = _toolkit_model(m)
        cls = {"toolkit-pbvi": PBVI_SSEA, "toolkit-perseus": Perseus, "toolkit-hsvi": HSVI}[peer]
        b0 = Belief(model, m.initial)
        k = 1
        t_start = time.perf_counter()
        while time.perf_counter() - t_start < budget:
            t0 = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                vf, _ = cls.solve(
                    model,
                    expansions=k,
                    gamma=m.discount,
                    initial_belief=b0,
                    print_progress=False,
                    print_stats=False,
                    rng=np.random.default_rng(0),
                )
            v, _ = vf.evaluate_at(b0)
            print(json.dumps({"t": time.perf_counter() - t0, "value": float(v), "k": k}), flush=True)
            k = k + 1 if peer == "toolkit-pbvi" else 2 * k
    else:
        _pomcp(m, budget)


def _pomcp(m, budget: float) -> None:  # pragma: no cover - needs pomdp-py
    import pomdp_py

    rng = np.random.default_rng(0)
    S, A, Z = m.n_states, m.n_actions, m.n_observations
    # rows renormalised: files may miss 1 by up to 1e-5, numpy's sampler does not allow it
    Td = [(t / t.sum(axis=1, keepdims=True)) for t in (m.T[a].toarray() for a in range(A))]
    Od = [(o / o.sum(axis=1, keepdims=True)) for o in (m.O[a].toarray() for a in range(A))]
    b0 = m.initial / m.initial.sum()
    acts = [pomdp_py.SimpleAction(str(a)) for a in range(A)]

    class Trans(pomdp_py.TransitionModel):
        def sample(self, state, action):
            a = int(action.name)
            return pomdp_py.SimpleState(int(rng.choice(S, p=Td[a][state.data])))

    class Obs(pomdp_py.ObservationModel):
        def sample(self, next_state, action):
            a = int(action.name)
            return pomdp_py.SimpleObservation(int(rng.choice(Z, p=Od[a][next_state.data])))

    class Rew(pomdp_py.RewardModel):
        def sample(self, state, action, next_state):
            return float(m.R[int(action.name), state.data])

    class Pol(pomdp_py.RolloutPolicy):
        def sample(self, state):
            return acts[int(rng.integers(A))]

        def rollout(self, state, history=None):
            return self.sample(state)

        def get_all_actions(self, state=None, history=None):
            return acts

    particles = [pomdp_py.SimpleState(int(s)) for s in rng.choice(S, size=2000, p=b0)]
    for b in sorted({1.0, 10.0} | {budget}):
        if b > budget:
            break
        agent = pomdp_py.Agent(pomdp_py.Particles(particles), Pol(), Trans(), Obs(), Rew())
        planner = pomdp_py.POMCP(
            max_depth=60,
            discount_factor=m.discount,
            planning_time=b,
            exploration_const=float(m.R.max() - m.R.min()),
            rollout_policy=agent.policy_model,
        )
        t0 = time.perf_counter()
        planner.plan(agent)
        v = max(agent.tree[a].value for a in acts if agent.tree[a] is not None)
        print(json.dumps({"t": min(b, time.perf_counter() - t0), "value": float(v)}), flush=True)


def run_peer(peer: str, path: Path, budgets: tuple[float, ...]) -> list[str]:
    capped = [b for b in budgets if b <= PEER_MAX_BUDGET]
    return run_peer_budgets(peer, path, tuple(capped)) + ["(cap)"] * (len(budgets) - len(capped))


def run_peer_budgets(peer: str, path: Path, budgets: tuple[float, ...]) -> list[str]:
    budget = max(budgets)
    if peer.startswith("toolkit-"):
        from planner.io.pomdp_reader import read_pomdp

        m = read_pomdp(path)
        if m.n_states**2 * m.n_actions * m.n_observations > TOOLKIT_MAX_ENTRIES:
            return ["n/a"] * len(budgets)
    cmd = [sys.executable, __file__, "--peer-worker", peer, str(path), str(budget)]
    if _WALL:
        cmd.append("--wall")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        out, _ = proc.communicate(timeout=budget * (1.5 if _WALL else 6.0) + 30)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    runs = []
    for line in out.splitlines():
        try:
            runs.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    if not runs and proc.returncode not in (0, None, -9):
        return ["error"] * len(budgets)
    cells = []
    for b in budgets:
        ok = [r["value"] for r in runs if r["t"] <= b + 1e-9]
        cells.append(f"{ok[-1]:.4g}" if ok else "-")
    return cells


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table. Returns 0."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1 and 10 s only, on a subset of the models")
    p.add_argument("--no-peers", action="store_true", help="skip the Python peers")
    p.add_argument("--solvers", nargs="*", help="only these Comity solvers")
    p.add_argument("--models", nargs="*", help="only these models (names as in the table)")
    p.add_argument("--wall", action="store_true", help="wall-clock time limits instead of CPU time")
    p.add_argument("--peer-worker", nargs=3, metavar=("PEER", "MODEL", "BUDGET"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if not args.wall:
        time.perf_counter = time.process_time  # the solvers read time.perf_counter
    if args.peer_worker:
        peer, path, budget = args.peer_worker
        peer_worker(peer, path, float(budget))
        return 0
    global _WALL
    _WALL = args.wall
    budgets = (1.0, 10.0) if args.quick else (1.0, 10.0, 60.0)
    models = [(n, SHARED / r) for n, r in MODELS if (not args.quick or n in QUICK_MODELS)]
    if args.models:
        models = [(n, pth) for n, pth in models if n in args.models]
    peers = () if args.no_peers else PEERS
    head = f"{'model':<10} {'solver':<16}" + "".join(f"{f'after {b:g} s':>22}" for b in budgets)
    clock = "wall-clock seconds" if args.wall else "CPU seconds, one core"
    print(f"value at the initial belief, lower/upper bound, after {clock}")
    print("(toolkit-*: pomdp-toolkit lower bound; pomdp-py-pomcp: POMCP root value estimate, not a bound)")
    print(head)
    print("-" * len(head))
    for mname, path in models:
        if not path.exists():
            print(f"{mname:<10} (missing {path})")
            continue
        for sname in args.solvers or OURS:
            cells = run_ours(path, sname, budgets)
            print(f"{mname:<10} {sname:<16}" + "".join(f"{c:>22}" for c in cells), flush=True)
        for peer in peers:
            cells = run_peer(peer, path, budgets)
            print(f"{mname:<10} {peer:<16}" + "".join(f"{c:>22}" for c in cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
