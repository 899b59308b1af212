"""Issue 12's experiment: NPCs with authored, oracle and fitted people models against populations.

For each cell (scenario configuration x population) it plays paired episodes (the same
world seeds, and each seat its own generator, for every controller) of:

* ``authored``   the POGSMDP NPC planning with the scenario's own model;
* ``unmodelled`` the same with the heavy-tailed unmodelled-delay component mixed into
  every person delay (``--unmodelled``, :mod:`planner.timing.delay_mixture`);
* ``oracle``     the POGSMDP NPC planning with the oracle people model of the population
  (:func:`npc_agent.population_oracle.oracle_people_model`: the distributions the
  population really draws from, the lift passenger's walk included);
* ``fit30``, ``fit100``, ``fit300``  the POGSMDP NPC planning with a people model fitted
  by ``comity fit`` from the first 30, 100 and 300 of 300 logged episodes of that
  population (the reactive rule as the NPC), logged on seeds disjoint from the
  evaluation's (checked);
* ``reactive``   the hand-written rule as shipped, and ``reactive+shield`` the same rule
  with the policies' social safety layer below it.

Every policy NPC is shielded. It prints a table per cell (joint success, reward,
modelled return, NPC-initiated bumps, choke ticks and resyncs per episode), the
solves (iterations, converged, Perseus' lower bound and the fast informed bound above
it at the initial belief: the gap), and the paired tests (McNemar exact on joint
success, Wilcoxon signed-rank on the modelled return, p < 0.01 marked ``*``) of every
controller against authored and the two rules; it writes ``OUT.json`` and the learning
curve ``OUT.png`` (joint success and modelled return against the episodes used for the
fit, authored and oracle as references).

Resumable and reproducible: solves run to convergence (a stage cap and a time limit
never reached, Perseus' fixed seed) and are cached by the model's content hash
(:mod:`npc_agent.cache`); the logged episodes' fits and every chunk of 50 evaluation
episodes are cached under ``--cache`` by a hash of what determines them (the scenario
and people model's content hashes, the policy's cache key, the population's hash, the
seeds, and the source of the code that plays them). An interrupted run picks up where
it stopped; a rerun prints the same table.

Usage::

    nice python bench/people_experiment.py --quick            # a few minutes
    nice python bench/people_experiment.py --cells elevator_0.1,elevator_0.4
    nice python bench/people_experiment.py                    # everything (hours on 2 cores)
    nice python bench/people_experiment.py --cell-episodes narrow_bridge=100,queue=100   # docs/RESULTS.md

``--cell-episodes`` sets a cell's evaluation episodes (the rest: ``--episodes``); the chunks
of 50 episodes are cached by their index range, so a shorter run reuses a longer one's
first chunks and a longer one extends it. The learning curve has one column per cell
(joint success above, modelled return below), one colour per population.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from npc_agent.arena import SHIELDED_REACTIVE, episode_seed, play_arena_episode, prepare_plans  # noqa: E402
from npc_agent.arena_stats import paired_tests  # noqa: E402
from npc_agent.controller import PlanOptions  # noqa: E402
from npc_agent.population_file import load_population  # noqa: E402
from npc_agent.population_oracle import oracle_people_model  # noqa: E402
from scenarios.loader import load_scenario  # noqa: E402

#: name -> (scenario, overrides)
CELLS = {
    "elevator_0.1": ("elevator", {"noise": "0.1"}),
    "elevator_0.4": ("elevator", {"noise": "0.4"}),
    "narrow_bridge": ("narrow_bridge", {}),
    "queue": ("queue", {}),
}
POPULATIONS = ("polite", "hesitant", "slow", "brisk_hesitant")
FIT_SIZES = (30, 100, 300)
#: The seed offset of the logging runs: their world seeds are checked disjoint from the evaluation's.
LOG_SEED_OFFSET = 1_000_003
ALPHA = 0.01
CHUNK = 50
#: The rules the policies are compared with, and the reference every column is tested against.
RULES = ("reactive", SHIELDED_REACTIVE)
#: Source files whose code decides an episode: part of every cached chunk's key. (The compiled model
#: and the policy are cached by the model's content hash, as everywhere: :mod:`npc_agent.cache`.)
CODE = (
    "npc_agent/arena.py",
    "npc_agent/controller.py",
    "npc_agent/grounding.py",
    "npc_agent/shield.py",
    "npc_agent/scripted.py",
    "npc_agent/population.py",
    "npc_agent/population_file.py",
    "npc_agent/factory.py",
    "npc_agent/tracking.py",
    "game_server/world",
    "game_server/abstract_log.py",
    "game_server/model_trajectory.py",
)
#: ... and what else decides a fit or an oracle file.
FIT_CODE = CODE + ("npc_agent/people_fit.py", "npc_agent/population_oracle.py", "planner/timing", "scenarios")


def code_hash(files: tuple[str, ...] = CODE) -> str:
    """A hash of the source in ``files`` (a changed rule re-plays the episodes it decides)."""
    h = hashlib.sha256()
    for rel in files:
        path = ROOT / rel
        found = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in found:
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _key(*parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:24]


def apply_model(scenario: Any, pm_path: Path) -> Any:
    """The scenario planning with the people model at ``pm_path`` (its world unchanged).

    Raises:
        scenarios.errors.ScenarioError: if the file is not a valid people model of the scenario.
    """
    from scenarios.people_model import apply_people_model, load_people_model

    return apply_people_model(scenario, load_people_model(str(pm_path)))


def _mean(xs: list[Any]) -> float:
    v = [float(x) for x in xs if x is not None]
    return sum(v) / len(v) if v else math.nan


def _summary(recs: list[dict[str, Any]]) -> dict[str, float]:
    return {
        "n": len(recs),
        "joint": _mean([r["joint_success"] for r in recs]),
        "npc": _mean([r["success"] for r in recs]),
        "person": _mean([r["person_success"] for r in recs]),
        "reward": _mean([r["team_reward"] for r in recs]),
        "modelled_return": _mean([r.get("modelled_return") for r in recs]),
        "bumps": _mean([r.get("npc_bumps") for r in recs]),
        "choke": _mean([r.get("choke_ticks") for r in recs]),
        "resyncs": _mean([r.get("resyncs") for r in recs]),
    }


def _slim(rec: dict[str, Any]) -> dict[str, Any]:
    """What the experiment keeps of an episode record (no per-tick series)."""
    keep = (
        "index", "seed", "success", "person_success", "joint_success", "team_reward", "modelled_return",
        "modelled", "npc_bumps", "choke_ticks", "resyncs", "npc_ticks_blocking", "profile", "people_types",
    )  # fmt: skip
    return {k: rec.get(k) for k in keep}


class Runner:
    """Plays and caches the experiment's episodes, fits and solves under one cache directory."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.cache = Path(args.cache)
        self.cache.mkdir(parents=True, exist_ok=True)
        self.code = code_hash()
        self.fit_code = code_hash(FIT_CODE)
        self.opts = PlanOptions(
            time_limit=args.time_limit, max_iterations=args.max_iterations, keep_trying=args.keep_trying
        )
        self.played = self.reused = 0
        self.cell = ""  #: the cell being played (run_cell sets it)

    def episodes(self, world_sc: Any, kind: str, plans: dict, plan_key: str, label: str, population: str,
                 pop_hash: str, model_hash: str) -> list[dict[str, Any]]:  # fmt: skip
        """The cell's paired episodes of ``kind`` (:meth:`n_episodes`; chunks cached), labelled ``label``."""
        a = self.args
        out: list[dict[str, Any]] = []
        n = self.n_episodes(world_sc)
        for start in range(0, n, CHUNK):
            stop = min(n, start + CHUNK)
            key = _key("episodes", kind, plan_key, model_hash, world_sc.content_hash, pop_hash, a.seed, start, stop,
                       self.code, *(["keep_trying"] if a.keep_trying and kind not in RULES else []))  # fmt: skip
            path = self.cache / f"episodes-{key}.json"
            if path.exists():
                chunk = json.loads(path.read_text(encoding="utf-8"))
                self.reused += len(chunk)
            else:
                chunk = [
                    _slim(play_arena_episode(world_sc, plans, kind, population, i, episode_seed(a.seed, i)))
                    for i in range(start, stop)
                ]
                self.played += len(chunk)
                tmp = path.with_suffix(".tmp")
                tmp.write_text(json.dumps(chunk), encoding="utf-8")
                tmp.replace(path)
            out.extend(dict(r, kind=label) for r in chunk)
        return out

    def n_episodes(self, world_sc: Any) -> int:
        """Evaluation episodes per controller in the cell of ``world_sc``: ``--cell-episodes`` for its
        cell, else ``--episodes``."""
        return int(self.args.cell_episodes.get(self.cell, self.args.episodes))

    def policy(self, world_sc: Any, model_sc: Any, label: str, population: str, pop_hash: str,
               opts: PlanOptions) -> tuple[list[dict[str, Any]], dict[str, Any]]:  # fmt: skip
        """The shielded POGSMDP NPC planning with ``model_sc``: its episodes and its solve report."""
        plans = prepare_plans(model_sc, ("pogsmdp",), opts, quiet=not self.args.verbose)
        plan = plans["pogsmdp"]
        solve = dict(plan.report["solve"])
        solve["fib_upper"] = fib_upper(plan.compiled.pomdp)
        solve["gap"] = solve["fib_upper"] - float(solve["value_lower"])
        recs = self.episodes(world_sc, "pogsmdp", plans, str(solve["key"]), label, population, pop_hash,
                             model_sc.content_hash)  # fmt: skip
        return recs, solve

    def fit(self, sc: Any, population: str, pop_hash: str, sizes: tuple[int, ...]) -> dict[int, Path | str]:
        """People models fitted by ``comity fit`` from the first ``n`` of ``max(sizes)`` logged episodes (cached)."""
        a = self.args
        out: dict[int, Path | str] = {}
        todo = {}
        for n in sizes:
            key = _key("fit", sc.content_hash, pop_hash, n, max(sizes), a.seed + LOG_SEED_OFFSET, self.fit_code)
            path = self.cache / f"fit-{key}.yaml"
            if path.exists():
                out[n] = path
            else:
                todo[n] = path
        if not todo:
            return out
        with tempfile.TemporaryDirectory(prefix="people_experiment_logs_") as tmp:
            logs = Path(tmp) / "all"
            total = max(sizes)
            for i in range(total):
                play_arena_episode(sc, {}, "reactive", population, i, episode_seed(a.seed + LOG_SEED_OFFSET, i),
                                   log_dir=str(logs))  # fmt: skip
            files = sorted(logs.glob("*.jsonl"))
            for n, path in todo.items():
                sub = Path(tmp) / f"first_{n}"
                sub.mkdir()
                for f in files[:n]:
                    (sub / f.name).symlink_to(f)
                cmd = [sys.executable, "-m", "comity", "fit", str(sub), "--scenario", sc.path, "--out", str(path)]
                res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
                if res.returncode != 0:
                    print(f"  comity fit failed ({res.returncode}): {res.stderr.strip()[:300]}", file=sys.stderr)
                    out[n] = f"comity fit failed: {res.stderr.strip()[:200]}"
                else:
                    out[n] = path
        return out


def fib_upper(pomdp: Any) -> float:
    """The fast informed bound's value at the initial belief (an upper bound on the optimum)."""
    from planner.solvers.bounds import fib_q
    from planner.solvers.model import prepare

    prep = prepare(pomdp)
    q = np.asarray(fib_q(prep))
    b = np.asarray(prep.initial, dtype=float)
    return float(np.max(q @ b)) if q.shape[-1] == b.shape[0] else float(np.max(b @ q))


def run_cell(cell: str, population: str, runner: Runner) -> dict[str, Any]:
    """Every controller of one cell; returns its summaries, solves and tests."""
    args = runner.args
    name, overrides = CELLS[cell]
    sc = load_scenario(name, overrides)
    pop = load_population(population)
    pop.check(sc.world)
    runner.cell = cell
    n_eval = runner.n_episodes(sc)
    eval_seeds = {episode_seed(args.seed, i) for i in range(n_eval)}
    log_seeds = {episode_seed(args.seed + LOG_SEED_OFFSET, i) for i in range(max(args.fit_sizes, default=0))}
    if eval_seeds & log_seeds:  # pragma: no cover - SeedSequence collisions are astronomically rare
        raise RuntimeError("logging and evaluation seeds overlap")
    t0 = time.perf_counter()
    records: list[dict[str, Any]] = []
    solves: dict[str, Any] = {}
    ph = pop.content_hash

    def policy(label: str, model_sc: Any, o: PlanOptions = runner.opts) -> None:
        recs, solves[label] = runner.policy(sc, model_sc, label, population, ph, o)
        records.extend(recs)

    policy("authored", sc)
    if args.unmodelled > 0:
        policy("unmodelled", sc, replace(runner.opts, unmodelled=args.unmodelled))
    oracle = oracle_people_model(pop, sc)
    oracle_path = runner.cache / f"oracle-{_key(sc.content_hash, ph, runner.fit_code)}.yaml"
    oracle_path.write_text(yaml.safe_dump(oracle, sort_keys=False), encoding="utf-8")
    policy("oracle", apply_model(sc, oracle_path))
    fitted: dict[str, str] = {}
    fits = runner.fit(sc, population, ph, tuple(args.fit_sizes)) if args.fit_sizes else {}
    for n, path in fits.items():
        label = f"fit{n}"
        if isinstance(path, str):
            fitted[label] = path
            continue
        policy(label, apply_model(sc, path))
        fitted[label] = "run"
    for rule in RULES:
        records.extend(runner.episodes(sc, rule, {}, "", rule, population, ph, sc.content_hash))
    kinds = list(dict.fromkeys(r["kind"] for r in records))
    summaries = {k: _summary([r for r in records if r["kind"] == k]) for k in kinds}
    refs = {"authored", *RULES}
    tests = [
        {
            "a": t["a"],
            "b": t["b"],
            "joint": t["joint_success"],
            "modelled_diff": t.get("modelled_diff"),
            "modelled_p": t.get("modelled_p"),
            "reward_diff": t["reward_diff"],
            "wilcoxon_p": t["wilcoxon_p"],
        }
        for t in paired_tests(records)
        if ({t["a"], t["b"]} & refs) and not {t["a"], t["b"]} <= set(RULES)
    ]
    return {
        "cell": cell,
        "population": population,
        "episodes": n_eval,
        "seed": args.seed,
        "summaries": summaries,
        "solves": solves,
        "tests": tests,
        "fitted": fitted,
        "oracle_events": sorted(oracle["events"]),
        "seconds": time.perf_counter() - t0,
    }


def _fmt(x: float | None, pct: bool = False) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{100 * x:.1f}" if pct else f"{x:.2f}"


def print_cell(res: dict[str, Any]) -> None:
    """The cell's table, solves and tests on stdout."""
    print(f"\n{res['cell']} vs {res['population']} ({res['episodes']} paired episodes, seed {res['seed']}, "
          f"{res['seconds']:.0f} s)")  # fmt: skip
    head = (f"  {'controller':<16} {'joint %':>8} {'npc %':>6} {'people %':>8} {'reward':>8} {'modelled':>9} "
            f"{'bumps':>6} {'choke':>6} {'resyncs':>8}")  # fmt: skip
    print(head)
    for k, s in res["summaries"].items():
        print(f"  {k:<16} {_fmt(s['joint'], True):>8} {_fmt(s['npc'], True):>6} {_fmt(s['person'], True):>8} "
              f"{_fmt(s['reward']):>8} {_fmt(s['modelled_return']):>9} {_fmt(s['bumps']):>6} {_fmt(s['choke']):>6} "
              f"{_fmt(s['resyncs']):>8}")  # fmt: skip
    for label, status in res["fitted"].items():
        if status != "run":
            print(f"  {label:<16} {status}")
    for label, sv in res["solves"].items():
        print(f"  solve {label:<10} {sv.get('iterations')} stages, converged {sv.get('converged')}, "
              f"lower {float(sv['value_lower']):.3f}, FIB upper {sv['fib_upper']:.3f}, gap {sv['gap']:.3f}, "
              f"{float(sv.get('seconds') or 0):.1f} s{' (cached)' if sv.get('cached') else ''}")  # fmt: skip
    for t in res["tests"]:
        j = t["joint"]
        star = "*" if j["p"] < ALPHA else " "
        mp = t.get("modelled_p")
        mstar = "*" if mp is not None and mp < ALPHA else " "
        mtxt = f"modelled {t['modelled_diff']:+.2f} (Wilcoxon p={mp:.3g}){mstar}" if mp is not None else ""
        print(f"  {t['a']} vs {t['b']}: joint {j['a_only']}/{j['b_only']} McNemar p={j['p']:.3g}{star}  {mtxt}")


def markdown(results: list[dict[str, Any]]) -> str:
    """The results as one markdown table (joint success %, modelled return; tests of fit300 and oracle)."""
    cols = ["authored", "unmodelled", "oracle", "fit30", "fit100", "fit300", "reactive", SHIELDED_REACTIVE]
    lines = [
        "| cell | population | " + " | ".join(cols) + " | fit300 vs authored | fit300 vs reactive | "
        "fit300 vs reactive+shield | fit300 - oracle |",
        "| --- | --- | " + " | ".join("---" for _ in cols) + " | --- | --- | --- | --- |",
    ]

    def test(res: dict[str, Any], a: str, b: str) -> str:
        for t in res["tests"]:
            if {t["a"], t["b"]} == {a, b}:
                j = t["joint"]
                x, y = (j["a_only"], j["b_only"]) if t["a"] == a else (j["b_only"], j["a_only"])
                star = "*" if j["p"] < ALPHA else ""
                mp = t.get("modelled_p")
                md = t.get("modelled_diff")
                md = md if t["a"] == a or md is None else -md
                m = f"; ret {md:+.1f} p={mp:.2g}{'*' if mp < ALPHA else ''}" if mp is not None else ""
                return f"{x}/{y} p={j['p']:.2g}{star}{m}"
        return "-"

    for res in results:
        s = res["summaries"]
        cells = []
        for c in cols:
            v = s.get(c)
            cells.append("-" if v is None else f"{100 * v['joint']:.1f} ({v['modelled_return']:.1f})")
        diff = "-"
        if "fit300" in s and "oracle" in s:
            diff = f"{100 * (s['fit300']['joint'] - s['oracle']['joint']):+.1f}"
        lines.append(
            f"| {res['cell'].replace('_', ' ')} | {res['population']} | " + " | ".join(cells) + " | "
            f"{test(res, 'fit300', 'authored')} | {test(res, 'fit300', 'reactive')} | "
            f"{test(res, 'fit300', SHIELDED_REACTIVE)} | {diff} |"
        )
    return "\n".join(lines)


def replot(json_path: Path) -> None:
    """Redraw the PNG beside a results JSON written by :func:`main`."""
    plot(json.loads(json_path.read_text(encoding="utf-8")), json_path.with_suffix(".png"))


def plot(results: list[dict[str, Any]], path: Path) -> None:
    """The learning curves: joint success (top row) and modelled return (bottom row) against the logged
    episodes a fit used, one column per cell and one colour per population; authored (dotted) and oracle
    (dashed) as horizontal references in the population's colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = list(dict.fromkeys(r["cell"] for r in results)) or ["-"]
    pops = list(dict.fromkeys(r["population"] for r in results))
    fig, axes = plt.subplots(2, len(cells), figsize=(3.6 * len(cells) + 1, 6.4), squeeze=False)
    any_fit = False
    for col, cell in enumerate(cells):
        for row, (metric, title) in enumerate((("joint", "joint success %"), ("modelled_return", "modelled return"))):
            ax = axes[row][col]
            scale = 100.0 if metric == "joint" else 1.0
            for res in (r for r in results if r["cell"] == cell):
                s = res["summaries"]
                color = f"C{pops.index(res['population']) % 10}"
                xs = sorted(int(k[3:]) for k in s if k.startswith("fit") and k[3:].isdigit())
                if xs:
                    any_fit = True
                    ys = [scale * s[f"fit{n}"][metric] for n in xs]
                    ax.plot(xs, ys, "o-", color=color, label=res["population"])
                for ref, style in (("authored", ":"), ("oracle", "--")):
                    if ref in s and math.isfinite(s[ref][metric]):
                        ax.axhline(scale * s[ref][metric], color=color, linestyle=style, linewidth=1.0)
            ax.set_xscale("log")
            ax.set_xlim(20, 450)
            ax.minorticks_off()
            ax.set_xticks(list(FIT_SIZES), [str(n) for n in FIT_SIZES])
            if row == 0:
                n = next((r["episodes"] for r in results if r["cell"] == cell), 0)
                ax.set_title(f"{cell.replace('_', ' ')} ({n} episodes)", fontsize=10)
            if row == 1:
                ax.set_xlabel("logged episodes used for the fit")
            if col == 0:
                ax.set_ylabel(title)
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper right", fontsize=8, title="fitted (dotted: authored, dashed: oracle)",
                   title_fontsize=8)  # fmt: skip
    if not any_fit:
        axes[0][0].text(0.5, 0.5, "no fitted models in this run", ha="center", va="center",
                        transform=axes[0][0].transAxes)  # fmt: skip
    fig.tight_layout(rect=(0, 0, 0.86, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the experiment; 0 on success, 2 on bad options."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="elevator only, 40 episodes, fit sizes 30, 100")
    ap.add_argument("--cells", default=",".join(CELLS), help=f"comma-separated cells (of: {', '.join(CELLS)})")
    ap.add_argument("--populations", default=",".join(POPULATIONS), help="comma-separated populations")
    ap.add_argument("--episodes", type=int, default=300, help="paired evaluation episodes per controller (300)")
    ap.add_argument("--cell-episodes", default="",
                    help="per-cell episodes, e.g. narrow_bridge=100,queue=100 (the rest: --episodes)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=12, help="the evaluation run's seed (12)")
    ap.add_argument("--time-limit", type=float, default=3600.0,
                    help="solver seconds per policy, a ceiling (3600: the solves stop at convergence)")  # fmt: skip
    ap.add_argument("--max-iterations", type=int, default=300, help="solver stage cap (300)")
    ap.add_argument("--unmodelled", type=float, default=0.05, help="weight of the unmodelled column (0: none)")
    ap.add_argument("--out", default=str(ROOT / "out" / "people_experiment"), help="output stem (.json, .png)")
    ap.add_argument("--cache", default=str(ROOT / "out" / "people_experiment_cache"),
                    help="cache of episode chunks, fits and oracle files")  # fmt: skip
    ap.add_argument("--fit-sizes", default=",".join(map(str, FIT_SIZES)),
                    help="logged episodes per fit, comma-separated (30,100,300; empty: no fits)")  # fmt: skip
    ap.add_argument("--keep-trying", action="store_true",
                    help="policy NPCs with PlanOptions.keep_trying (a wait no better than acting acts)")  # fmt: skip
    ap.add_argument("--verbose", action="store_true", help="solver progress on stderr")
    args = ap.parse_args(argv)
    try:
        args.fit_sizes = tuple(int(x) for x in args.fit_sizes.split(",") if x.strip())
    except ValueError:
        print(f"people_experiment: --fit-sizes {args.fit_sizes!r} is not a list of whole numbers", file=sys.stderr)
        return 2
    try:
        pairs = [x.split("=") for x in args.cell_episodes.split(",") if x.strip()]
        args.cell_episodes = {k.strip(): int(v) for k, v in pairs}
    except ValueError:
        print(f"people_experiment: --cell-episodes {args.cell_episodes!r} is not CELL=N,...", file=sys.stderr)
        return 2
    if args.quick:
        args.cells = "elevator_0.1,elevator_0.4"
        args.episodes = min(args.episodes, 40)
        args.fit_sizes = (30, 100)
    cells = [c.strip() for c in args.cells.split(",") if c.strip()]
    pops = [p.strip() for p in args.populations.split(",") if p.strip()]
    for c in cells:
        if c not in CELLS:
            print(f"people_experiment: unknown cell {c!r} (one of: {', '.join(CELLS)})", file=sys.stderr)
            return 2
    for c in args.cell_episodes:
        if c not in CELLS or args.cell_episodes[c] < 1:
            print(f"people_experiment: --cell-episodes: {c}={args.cell_episodes.get(c)} (a cell of: "
                  f"{', '.join(CELLS)}, at least 1 episode)", file=sys.stderr)  # fmt: skip
            return 2
    if args.episodes < 1:
        print("people_experiment: --episodes must be at least 1", file=sys.stderr)
        return 2
    runner = Runner(args)
    per = "".join(f", {c} {n}" for c, n in args.cell_episodes.items())
    print(f"people experiment: cells {', '.join(cells)}; populations {', '.join(pops)}; {args.episodes} episodes{per}; "
          f"solves to convergence (cap {args.max_iterations} stages, {args.time_limit:g} s); "
          f"code {runner.code}")  # fmt: skip
    results = []
    stem = Path(args.out)
    stem.parent.mkdir(parents=True, exist_ok=True)
    for c in cells:
        for p in pops:
            res = run_cell(c, p, runner)
            print_cell(res)
            results.append(res)
            sys.stdout.flush()  # the JSON so far after every cell: a long run interrupted keeps its cells
            stem.with_suffix(".json").write_text(json.dumps(results, indent=1, default=str), encoding="utf-8")
    plot(results, stem.with_suffix(".png"))
    print("\n" + markdown(results))
    print(f"\n{runner.played} episodes played, {runner.reused} from the cache")
    print(f"wrote {stem.with_suffix('.json')} and {stem.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
