"""Issue 12's experiment: NPCs with authored, oracle and fitted people models against populations.

For each cell (scenario configuration x population) it plays paired episodes (the same
world seeds for every controller) of:

* ``authored``   the POGSMDP NPC planning with the scenario's own model;
* ``unmodelled`` the same with the heavy-tailed unmodelled-delay component mixed into
  every person delay (``--unmodelled``, :mod:`planner.timing.delay_mixture`);
* ``oracle``     the POGSMDP NPC planning with the oracle people model of the population
  (:func:`npc_agent.population_oracle.oracle_people_model`: the distributions the
  population really draws from);
* ``fit30``, ``fit100``, ``fit300``  the POGSMDP NPC planning with a people model fitted
  by ``comity fit`` from 30, 100 and 300 logged episodes of that population, logged on
  seeds disjoint from the evaluation's (checked). Until ``comity fit`` is on main these
  columns say ``not run`` and the learning curve shows only the references;
* ``reactive``   the hand-written rule.

It prints a table per cell (joint success, reward, modelled return where the arena
records it, NPC-initiated bumps, choke ticks and resyncs per episode) and the paired
tests (McNemar exact on joint success, p < 0.01 marked ``*``) of oracle and fitted
against authored and reactive; it writes ``out/people_experiment.json`` and the
learning curve ``out/people_experiment.png`` (joint success and modelled return against
the episodes used for the fit, authored and oracle as references).

Usage::

    nice python bench/people_experiment.py --quick            # a few minutes
    nice python bench/people_experiment.py --cells elevator_0.1,elevator_0.4 --episodes 300
    nice python bench/people_experiment.py                    # everything (hours on 2 cores)

Times: solves use ``--time-limit`` seconds each (cached on disk, so a rerun is fast).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from npc_agent.arena import ArenaConfig, episode_seed, prepare_plans, run_arena  # noqa: E402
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


def fit_available() -> bool:
    """Whether ``comity fit`` exists on this tree (helper M's branch, once merged)."""
    try:
        import comity.commands.fit  # noqa: F401
    except ImportError:
        return False
    return True


def apply_model(scenario: Any, pm_path: Path) -> Any:
    """The scenario planning with the people model at ``pm_path`` (its world unchanged).

    Raises:
        scenarios.errors.ScenarioError: if the file is not a valid people model of the scenario.
    """
    from scenarios.people_model import apply_people_model, load_people_model

    return apply_people_model(scenario, load_people_model(str(pm_path)))


def _same_delays(a: Any, b: Any) -> bool:
    """Whether two scenarios' models have the same events with equal delays."""
    da = {e.name: e.delay for e in a.model.events}
    db = {e.name: e.delay for e in b.model.events}
    return da == db


def _mean(xs: list[Any]) -> float:
    v = [float(x) for x in xs if x is not None]
    return sum(v) / len(v) if v else math.nan


def _summary(recs: list[dict[str, Any]]) -> dict[str, float]:
    return {
        "n": len(recs),
        "joint": _mean([r["joint_success"] for r in recs]),
        "reward": _mean([r["team_reward"] for r in recs]),
        "modelled_return": _mean([r.get("modelled_return") for r in recs]),
        "bumps": _mean([r.get("npc_bumps") for r in recs]),
        "choke": _mean([r.get("choke_ticks") for r in recs]),
        "resyncs": _mean([r.get("resyncs") for r in recs]),
    }


def _arena(sc: Any, kind: str, plans: dict, players: str, episodes: int, seed: int, label: str, **kw: Any) -> list:
    cfg = ArenaConfig(scenario=sc.name, npcs=(kind,), players=players, episodes=episodes, seed=seed, **kw)
    recs = run_arena(cfg, scenario=sc, plans=plans, progress=False)
    for r in recs:
        r["kind"] = label
    return recs


def _fit(sc: Any, players: str, n: int, seed: int, workdir: Path) -> Path | None:
    """Log ``n`` episodes (reactive NPC) on disjoint seeds and run ``comity fit``; the file, or None."""
    logs = workdir / f"logs_{n}"
    if logs.exists():
        shutil.rmtree(logs)
    _arena(sc, "reactive", {}, players, n, seed + LOG_SEED_OFFSET, "log", log_dir=str(logs))
    out = workdir / f"fit_{n}.yaml"
    cmd = [sys.executable, "-m", "comity", "fit", str(logs), "--scenario", sc.path, "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if res.returncode != 0:
        print(f"  comity fit failed ({res.returncode}): {res.stderr.strip()[:300]}", file=sys.stderr)
        return None
    return out


def run_cell(cell: str, population: str, args: argparse.Namespace, workdir: Path) -> dict[str, Any]:
    """Every controller of one cell; returns its summaries and tests."""
    name, overrides = CELLS[cell]
    sc = load_scenario(name, overrides)
    pop = load_population(population)
    pop.check(sc.world)
    opts = PlanOptions(time_limit=args.time_limit)
    quiet = not args.verbose
    eval_seeds = {episode_seed(args.seed, i) for i in range(args.episodes)}
    log_seeds = {episode_seed(args.seed + LOG_SEED_OFFSET, i) for i in range(max(FIT_SIZES))}
    if eval_seeds & log_seeds:  # pragma: no cover - SeedSequence collisions are astronomically rare
        raise RuntimeError("logging and evaluation seeds overlap")
    t0 = time.perf_counter()
    records: list[dict[str, Any]] = []
    ep = args.episodes

    def policy(label: str, model_sc: Any, o: PlanOptions = opts) -> None:
        plans = prepare_plans(model_sc, ("pogsmdp",), o, quiet=quiet)
        records.extend(_arena(sc, "pogsmdp", plans, population, ep, args.seed, label))

    policy("authored", sc)
    if args.unmodelled > 0:
        policy("unmodelled", sc, replace(opts, unmodelled=args.unmodelled))
    oracle_path = workdir / f"oracle_{cell}_{population}.yaml"
    oracle = oracle_people_model(pop, sc)
    oracle_path.write_text(yaml.safe_dump(oracle, sort_keys=False), encoding="utf-8")
    oracle_sc = apply_model(sc, oracle_path)
    if _same_delays(oracle_sc, sc):
        # the population draws what the model says (or nothing the model times): the oracle model is the
        # authored one, and solving it again would only add the solver's own variance where it does not converge
        records.extend(dict(r, kind="oracle") for r in records if r["kind"] == "authored")
    else:
        policy("oracle", oracle_sc)
    fitted: dict[str, str] = {}
    for n in args.fit_sizes:
        label = f"fit{n}"
        if not fit_available():
            fitted[label] = "not run: comity fit is not on this tree yet"
            continue
        path = _fit(sc, population, n, args.seed, workdir)
        if path is None:
            fitted[label] = "comity fit failed"
            continue
        policy(label, apply_model(sc, path))
        fitted[label] = "run"
    records.extend(_arena(sc, "reactive", {}, population, ep, args.seed, "reactive"))
    kinds = list(dict.fromkeys(r["kind"] for r in records))
    summaries = {k: _summary([r for r in records if r["kind"] == k]) for k in kinds}
    tests = [
        {
            "a": t["a"],
            "b": t["b"],
            "joint": t["joint_success"],
            "reward_diff": t["reward_diff"],
            "wilcoxon_p": t["wilcoxon_p"],
        }
        for t in paired_tests(records)
        if {t["a"], t["b"]} & {"authored", "reactive"}
    ]
    return {
        "cell": cell,
        "population": population,
        "episodes": ep,
        "seed": args.seed,
        "summaries": summaries,
        "tests": tests,
        "fitted": fitted,
        "oracle_events": yaml.safe_load(oracle_path.read_text(encoding="utf-8"))["events"],
        "seconds": time.perf_counter() - t0,
    }


def _fmt(x: float, pct: bool = False) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{100 * x:.1f}" if pct else f"{x:.2f}"


def print_cell(res: dict[str, Any]) -> None:
    """The cell's table and tests on stdout."""
    print(f"\n{res['cell']} vs {res['population']} ({res['episodes']} paired episodes, seed {res['seed']}, "
          f"{res['seconds']:.0f} s)")  # fmt: skip
    head = f"  {'controller':<11} {'joint %':>8} {'reward':>8} {'modelled':>9} {'bumps':>6} {'choke':>6} {'resyncs':>8}"
    print(head)
    for k, s in res["summaries"].items():
        print(f"  {k:<11} {_fmt(s['joint'], True):>8} {_fmt(s['reward']):>8} {_fmt(s['modelled_return']):>9} "
              f"{_fmt(s['bumps']):>6} {_fmt(s['choke']):>6} {_fmt(s['resyncs']):>8}")  # fmt: skip
    for label, status in res["fitted"].items():
        if status != "run":
            print(f"  {label:<11} {status}")
    for t in res["tests"]:
        j = t["joint"]
        star = "*" if j["p"] < ALPHA else " "
        print(f"  {t['a']} vs {t['b']}: joint {j['a_only']}/{j['b_only']} McNemar p={j['p']:.3g}{star}  "
              f"reward {t['reward_diff']:+.1f} (Wilcoxon p={t['wilcoxon_p']:.3g})")  # fmt: skip


def replot(json_path: Path) -> None:
    """Redraw the PNG beside a results JSON written by :func:`main`."""
    plot(json.loads(json_path.read_text(encoding="utf-8")), json_path.with_suffix(".png"))


def plot(results: list[dict[str, Any]], path: Path) -> None:
    """The learning curves: joint success and modelled return against fit episodes, one colour per cell and
    population (authored and oracle as horizontal references)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, metric, title in ((axes[0], "joint", "joint success"), (axes[1], "modelled_return", "modelled return")):
        for i, res in enumerate(results):
            s = res["summaries"]
            color = f"C{i % 10}"
            label = f"{res['cell']} / {res['population']}"
            xs = [n for n in FIT_SIZES if f"fit{n}" in s]
            if xs:
                ax.plot(xs, [s[f"fit{n}"][metric] for n in xs], "o-", color=color, label=f"{label} fitted")
            for ref, style in (("authored", ":"), ("oracle", "--")):
                if ref in s and math.isfinite(s[ref][metric]):
                    ax.axhline(s[ref][metric], color=color, linestyle=style, linewidth=1.2, label=f"{label} {ref}")
        ax.set_xscale("log")
        ax.set_xlim(20, 450)
        ax.minorticks_off()
        ax.set_xticks(list(FIT_SIZES), [str(n) for n in FIT_SIZES])
        ax.set_xlabel("logged episodes used for the fit")
        ax.set_title(f"{title} (dotted: authored, dashed: oracle)")
    if not any(f"fit{n}" in r["summaries"] for r in results for n in FIT_SIZES):
        axes[0].text(0.5, 0.5, "fitted models not run yet\n(comity fit is not on this tree)", ha="center",
                     va="center", transform=axes[0].transAxes)  # fmt: skip
    handles, _ = axes[0].get_legend_handles_labels()
    if handles:
        axes[0].legend(fontsize=6, loc="lower right", ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the experiment; 0 on success, 2 on bad options."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="elevator only, 40 episodes, 5 s solves, fit sizes 30, 100")
    ap.add_argument("--cells", default=",".join(CELLS), help=f"comma-separated cells (of: {', '.join(CELLS)})")
    ap.add_argument("--populations", default=",".join(POPULATIONS), help="comma-separated populations")
    ap.add_argument("--episodes", type=int, default=300, help="paired evaluation episodes per controller (300)")
    ap.add_argument("--seed", type=int, default=12, help="the evaluation run's seed (12)")
    ap.add_argument("--time-limit", type=float, default=30.0, help="solver seconds per policy (30)")
    ap.add_argument("--unmodelled", type=float, default=0.05, help="weight of the unmodelled column (0: none)")
    ap.add_argument("--out", default=str(ROOT / "out" / "people_experiment"), help="output stem (.json, .png)")
    ap.add_argument("--verbose", action="store_true", help="solver progress on stderr")
    args = ap.parse_args(argv)
    args.fit_sizes = FIT_SIZES
    if args.quick:
        args.cells = "elevator_0.1,elevator_0.4"
        args.episodes = min(args.episodes, 40)
        args.time_limit = min(args.time_limit, 5.0)
        args.fit_sizes = (30, 100)
    cells = [c.strip() for c in args.cells.split(",") if c.strip()]
    pops = [p.strip() for p in args.populations.split(",") if p.strip()]
    for c in cells:
        if c not in CELLS:
            print(f"people_experiment: unknown cell {c!r} (one of: {', '.join(CELLS)})", file=sys.stderr)
            return 2
    if args.episodes < 1:
        print("people_experiment: --episodes must be at least 1", file=sys.stderr)
        return 2
    fit = "available" if fit_available() else "NOT on this tree"
    print(f"people experiment: cells {', '.join(cells)}; populations {', '.join(pops)}; {args.episodes} episodes; "
          f"solver {args.time_limit:g} s; comity fit {fit}")  # fmt: skip
    results = []
    stem = Path(args.out)
    stem.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="people_experiment_") as tmp:
        for c in cells:
            for p in pops:
                res = run_cell(c, p, args, Path(tmp))
                print_cell(res)
                results.append(res)
                sys.stdout.flush()  # the JSON so far after every cell: a long run interrupted keeps its cells
                stem.with_suffix(".json").write_text(json.dumps(results, indent=1, default=str), encoding="utf-8")
    plot(results, stem.with_suffix(".png"))
    print(f"\nwrote {stem.with_suffix('.json')} and {stem.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
