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
sys.path.insert(0, str(ROOT / "bench"))
import solvers_ref  # noqa: E402
from solvers_ref import (  # noqa: E402
    bench_model,
    bound_check,
    find_pomdpsol,
    read_sarsop_policy,
    run_pomdpsol,
    simulated_value,
    time_to,
)

MODELS = [
    ("Tiger", "benchmarks/Tiger.pomdp"),
    ("tiger-2", "seed/teleporting-tiger-2.pomdp"),
    ("tiger-6", "seed/teleporting-tiger-6.pomdp"),
    ("elev-10", "seed/elevator-noise10.pomdp"),
    ("elev-20", "seed/elevator-noise20.pomdp"),
    ("elev-30", "seed/elevator-noise30.pomdp"),
    ("elev-40", "seed/elevator-noise40.pomdp"),
    ("Hallway", "benchmarks/Hallway.pomdp"),
    ("Hallway2", "benchmarks/Hallway2.pomdp"),
    ("Tag", "benchmarks/TagAvoid.pomdp"),
    ("RS(4,4)", "rocksample:4:4"),
    ("RS(5,5)", "rocksample:5:5"),
    ("RS(7,8)", "rocksample:7:8"),
    ("queue-3", "scenario:queue:people=3"),
]
#: (model file name, solver) -> the seconds at which it stopped on precision.
CONVERGED: dict[tuple[str, str], float] = {}
#: Time-to-target goals (issue 15): the first time each solver's lower bound reaches them.
TARGETS = {"Tag": (-6.5, -6.3), "Hallway2": (0.30, 0.35), "RS(5,5)": (20.0,)}
QUICK_MODELS = ("Tiger", "tiger-2", "elev-40", "Hallway", "Hallway2", "Tag", "RS(4,4)", "RS(5,5)", "RS(7,8)", "queue-3")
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


def run_ours(path: Path, name: str, budgets: tuple[float, ...]):
    """Run one Comity solver once for the largest budget.

    Returns:
        ``(cells, history, result, model)``; ``result`` is ``None`` where the solver
        does not apply.
    """
    from planner.core.errors import PlannerError
    from planner.io.pomdp_reader import read_pomdp
    from planner.solvers import get_solver

    m = read_pomdp(path)
    if name == "ip" and m.n_states > IP_MAX_STATES:
        return ["n/a"] * len(budgets), [], None, m
    t0 = time.perf_counter()
    try:
        r = get_solver(name).solve(m, time_limit=max(budgets), precision=1e-3)
    except PlannerError:
        return ["n/a"] * len(budgets), [], None, m
    wall = time.perf_counter() - t0
    # The history's clock starts after loading; add the startup the solver does not see.
    hist = [(h[0], h[1], h[2]) for h in r.history] or [(wall, r.value_lower, r.value_upper)]
    hist[-1] = (min(hist[-1][0], wall), r.value_lower, r.value_upper)
    cells = [_fmt(*_at(hist, b)) for b in budgets]
    if r.converged:
        t = hist[-1][0]
        cells = [c if b < t else f"{_fmt(*hist[-1][1:])} (conv)" for c, b in zip(cells, budgets, strict=True)]
        CONVERGED[(path.name, name)] = t
    return cells, hist, r, m


def run_cpp(exe: Path, path: Path, mname: str, budgets: tuple[float, ...]):
    """Run the C++ SARSOP once for the largest budget; ``(cells, history, policy or None, note)``."""
    from planner.core.policy import AlphaVectorPolicy

    out = ROOT / "out" / "bench_sarsop" / f"{mname.replace('(', '').replace(')', '').replace(',', '_')}.policy"
    hist, note = run_pomdpsol(exe, path, max(budgets), out)
    if not hist:
        return [note] * len(budgets), [], None, note
    if note == "converged":
        CONVERGED[(path.name, "SARSOP C++")] = hist[-1][0]
    policy = None
    try:
        alphas, acts = read_sarsop_policy(out)
        policy = AlphaVectorPolicy(alphas, acts)
    except (OSError, ValueError) as e:
        note = f"policy unreadable: {e}"
    cells = [_fmt(*_at(hist, b)) for b in budgets]
    if note == "converged":
        t = hist[-1][0]
        cells = [c if b < t else f"{_fmt(*hist[-1][1:])} (conv)" for c, b in zip(cells, budgets, strict=True)]
    return cells, hist, policy, note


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


def run_process(path: Path, limit: float) -> dict:
    """Run ``comity solve PATH --time-limit LIMIT --json`` as a user would; its JSON plus ``wall``.

    ``wall`` is the wall-clock time of the whole process (interpreter start to exit),
    measured from here; ``start_seconds``/``first_backup_seconds`` are the process's own
    wall-clock readings since its start, ``start_cpu_seconds`` its CPU time at the solve.
    """
    exe = Path(sys.executable).with_name("comity")
    cmd = [str(exe), "solve", str(path), "--time-limit", f"{limit:g}", "--json", "--quiet"]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=20 * limit + 120)
    wall = time.monotonic() - t0
    try:
        out = json.loads(proc.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        out = {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1]}
    out["wall"] = wall
    return out


def _process_row(mname: str, limit: float, r: dict) -> str:
    if "error" in r:
        return f"{mname:<10} {limit:>6g}  error: {r['error']}"
    fb = r.get("first_backup_seconds")
    ok = "ok" if r["wall"] <= 1.1 * limit else "OVER"
    return (
        f"{mname:<10} {limit:>6g} {r['start_seconds']:>10.3f} {r['start_cpu_seconds']:>10.3f} "
        f"{'-' if fb is None else f'{fb:.3f}':>13} {r['wall']:>9.2f} {r['wall'] / limit:>8.2f}  {ok}"
        f"  {_fmt(r['value_lower'], r['value_upper'])}"
    )


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load {one:.2f} (1 min) {five:.2f} (5 min) on {os.cpu_count()} cores"


#: Solvers whose lower bound is the best blind policy's value while their policy acts on
#: the belief-weighted Q: the bound is one of the optimum, not of the policy they return.
BLIND_LOWER = ("vi", "qmdp", "fib")


def _check_row(mname: str, sname: str, lower: float, policy, model, episodes: int) -> str:
    mean, margin = simulated_value(policy, model, episodes=episodes)
    verdict = bound_check(lower, mean, margin)
    if sname in BLIND_LOWER:
        verdict += " (blind bound of the optimum; the policy is Q-greedy, not bounded by it)"
    return f"{mname:<10} {sname:<16} {lower:>14.5g} {mean:>14.5g} {margin:>10.3g}  {verdict}"


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark tables. Returns 0."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1 and 10 s only, on a subset of the models")
    p.add_argument("--no-peers", action="store_true", help="skip the Python peers")
    p.add_argument("--solvers", nargs="*", help="only these Comity solvers")
    p.add_argument("--models", nargs="*", help="only these models (names as in the table)")
    p.add_argument("--wall", action="store_true", help="wall-clock time limits instead of CPU time")
    p.add_argument("--sarsop", metavar="PATH", help="the C++ SARSOP's pomdpsol (default: pomdpsol on PATH)")
    p.add_argument("--episodes", type=int, default=400, help="simulated episodes per bound check (0: none)")
    p.add_argument(
        "--models-dir",
        metavar="DIR",
        help="a folder with benchmarks/ and seed/ model files (default: the repository's models/)",
    )
    p.add_argument(
        "--process",
        nargs="*",
        type=float,
        metavar="T",
        help="also run the whole 'comity solve --time-limit T' process per model and T (default: 1)",
    )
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
    models = [(n, r) for n, r in MODELS if (not args.quick or n in QUICK_MODELS)]
    if args.models:
        unknown = set(args.models) - {n for n, _ in MODELS}
        if unknown:
            p.error(f"unknown models {sorted(unknown)} (known: {', '.join(n for n, _ in MODELS)})")
        models = [(n, r) for n, r in models if n in args.models]
    peers = () if args.no_peers else PEERS
    exe = find_pomdpsol(args.sarsop)
    if args.models_dir:
        solvers_ref.SHARED = Path(args.models_dir)
    head = f"{'model':<10} {'solver':<16}" + "".join(f"{f'after {b:g} s':>22}" for b in budgets)
    clock = "wall-clock seconds" if args.wall else "CPU seconds, one core"
    print(f"value at the initial belief, lower/upper bound, after {clock}; {_load()}")
    print("(toolkit-*: pomdp-toolkit lower bound; pomdp-py-pomcp: POMCP root value estimate, not a bound)")
    if exe is None:
        print("(SARSOP C++ column skipped: no pomdpsol found; give --sarsop PATH or put it on PATH)")
    else:
        print("(SARSOP C++: pomdpsol --timeout T, CPU seconds after loading, run right after Comity's solvers)")
    print(head)
    print("-" * len(head))
    checks: list[str] = []
    process_rows: list[str] = []
    process_limits = (1.0,) if args.process is None or args.process == [] else tuple(args.process)
    histories: dict[tuple[str, str], list] = {}
    ratios: list[str] = []
    for mname, rel in models:
        path = bench_model(rel)
        if not path.exists():
            print(f"{mname:<10} (missing {path})")
            continue
        for sname in args.solvers or OURS:
            cells, hist, res, model = run_ours(path, sname, budgets)
            histories[(mname, sname)] = hist
            print(f"{mname:<10} {sname:<16}" + "".join(f"{c:>22}" for c in cells), flush=True)
            if res is not None and args.episodes and math.isfinite(res.value_lower):
                checks.append(_check_row(mname, sname, res.value_lower, res.policy, model, args.episodes))
        if exe is not None:
            cells, hist, policy, note = run_cpp(exe, path, mname, budgets)
            histories[(mname, "SARSOP C++")] = hist
            print(f"{mname:<10} {'SARSOP C++':<16}" + "".join(f"{c:>22}" for c in cells), flush=True)
            if policy is not None and args.episodes:
                checks.append(_check_row(mname, "SARSOP C++", hist[-1][1], policy, model, args.episodes))
            ours = histories.get((mname, "sarsop"))
            if ours and hist:
                cols = []
                for b in budgets:
                    lo, ref = _at(ours, b)[0], _at(hist, b)[0]
                    cols.append("-" if lo is None or ref is None else f"{100 * (lo - ref) / max(abs(ref), 1e-9):+.1f}%")
                ratios.append(f"{mname:<10} " + "".join(f"{c:>12}" for c in cols))
        if "sarsop" in (args.solvers or OURS):
            for limit in process_limits:
                process_rows.append(_process_row(mname, limit, run_process(path, limit)))
        for peer in peers:
            cells = run_peer(peer, path, budgets)
            print(f"{mname:<10} {peer:<16}" + "".join(f"{c:>22}" for c in cells), flush=True)
        print(f"{'':<10} ({_load()})", flush=True)
    if process_rows:
        print("\nthe whole 'comity solve MODEL --time-limit T --json' process (wall-clock seconds, as a user waits):")
        print("start: process start to the solver's call (imports, parse), its CPU time beside it; first backup:")
        print("process start to sarsop's first backup; OVER: the process took more than 1.1 T")
        print(f"{'model':<10} {'T':>6} {'start':>10} {'start CPU':>10} {'first backup':>13} {'process':>9} {'/ T':>8}")
        print("\n".join(process_rows))
    if CONVERGED:
        print("\nconverged (gap below 1e-3 at b0): seconds at which each solver stopped ('-': not within the run)")
        files = {bench_model(rel).name: n for n, rel in models}
        names = sorted({k[1] for k in CONVERGED}, key=lambda x: (x == "SARSOP C++", x))
        print(f"{'model':<10}" + "".join(f"{x:>14}" for x in names))
        for f, mname in files.items():
            if any(k[0] == f for k in CONVERGED):
                row = "".join(f"{CONVERGED[(f, x)]:>14.2f}" if (f, x) in CONVERGED else f"{'-':>14}" for x in names)
                print(f"{mname:<10}" + row)
    if ratios:
        print("\nComity sarsop's lower bound against the C++ SARSOP's, (ours - theirs) / |theirs|:")
        print(f"{'model':<10} " + "".join(f"{f'{b:g} s':>12}" for b in budgets))
        print("\n".join(ratios))
    targets = [(m, t) for m, ts in TARGETS.items() for t in ts if any(k[0] == m for k in histories)]
    if targets:
        print("\ntime to target: first time the lower bound reaches it (seconds; '-': not within the run)")
        solvers = sorted({k[1] for k in histories if k[0] in TARGETS}, key=lambda x: (x == "SARSOP C++", x))
        print(f"{'model':<10} {'target':>8}" + "".join(f"{s:>14}" for s in solvers))
        for m, t in targets:
            cells = []
            for sname in solvers:
                sec = time_to(histories.get((m, sname), []), t)
                cells.append("-" if sec is None else f"{sec:.2f}")
            print(f"{m:<10} {t:>8g}" + "".join(f"{c:>14}" for c in cells))
    if checks:
        print("\nclaimed lower bound at the end against the policy's simulated discounted value")
        print("(mean of the episodes; margin = 3 standard errors + the truncated tail; BUG: the bound is contradicted)")
        print(f"{'model':<10} {'solver':<16} {'claimed lower':>14} {'simulated':>14} {'margin':>10}  check")
        print("\n".join(checks))
    print(f"\n({_load()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
