"""Phases per event versus states, fit error, solve time and policy value.

For each scenario (default: the elevator and the narrow bridge) the POGSMDP is
compiled (phase-type clocks, hidden intention) with at most K phases per event
clock, K in 1, 2, 4, 8, 16 and exact (``max_phases=None``), then solved with a time
limit. Each row gives the reachable states, the largest KS distance of any event's
fit (and each event's phases), compile and solve seconds, the solver's value at
the start belief in its own model, and the policy's average (undiscounted) reward
over 1000 episodes in the *exact* timed world (the compilation with exact chains),
which is what the approximation costs in the end.

    .venv/bin/python bench/phase_tradeoff.py                     # both scenarios
    .venv/bin/python bench/phase_tradeoff.py --scenarios elevator --time-limit 10 --json

Prints a markdown table; writes ``out/phase_tradeoff.png`` (states and value against
phases); progress on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

__all__ = ["main"]

PHASES: tuple[int | None, ...] = (1, 2, 4, 8, 16, None)


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for name in names:
        rs = [r for r in rows if r["scenario"] == name]
        xs = [r["max_phases"] if r["max_phases"] is not None else 2 * max(x["max_phases"] or 1 for x in rs) for r in rs]
        axes[0].plot(xs, [r["states"] for r in rs], "o-", label=name)
        axes[1].plot(xs, [r["ks_max"] for r in rs], "o-", label=name)
        axes[2].plot(xs, [r["world_value"] for r in rs], "o-", label=name)
    for ax, title in zip(
        axes, ["reachable states", "largest KS distance of a fit", "reward in the exact world"], strict=True
    ):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("max phases per event (rightmost: exact)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].set_yscale("log")
    axes[0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Print the table (and write the PNG); returns 0."""
    from planner.core.simulate import evaluate
    from planner.pogsmdp.compile import compile_model
    from planner.solvers import get_solver
    from scenarios.loader import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="elevator,narrow_bridge")
    ap.add_argument("--solver", default="perseus")
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--png", default="out/phase_tradeoff.png")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows: list[dict] = []
    for name in args.scenarios.split(","):
        sc = load_scenario(name, with_world=False)
        model = sc.model
        world = compile_model(model, time_model="phase", intent="hidden", max_phases=None).pomdp
        steps = int(model.horizon or 100)
        for k in PHASES:
            print(f"{name}: max_phases {k}: compiling ...", file=sys.stderr, flush=True)
            c = compile_model(model, time_model="phase", intent="hidden", max_phases=k)
            ev = c.report["events"]
            t0 = time.perf_counter()
            res = get_solver(args.solver).solve(c.pomdp, args.time_limit, 1e-3)
            solve_s = time.perf_counter() - t0
            sim = evaluate(
                res.policy,
                c.pomdp,
                world=world,
                episodes=args.episodes,
                steps=steps,
                seed=args.seed,
                discounted=False,
                on_zero="keep",
            )
            kss = [e.get("ks") for e in ev.values() if e.get("ks") is not None]
            row = {
                "scenario": name,
                "max_phases": k,
                "states": c.report["states"],
                "phases": {n: e.get("phases") for n, e in ev.items()},
                "ks": {n: e.get("ks") for n, e in ev.items()},
                "ks_max": max(kss) if kss else 0.0,
                "compile_seconds": c.report["seconds"],
                "solve_seconds": solve_s,
                "solver_value": res.value_lower,
                "world_value": sim.mean,
                "world_ci95": list(sim.ci95),
                "zero_probability_updates": sim.zero_probability_events,
            }
            rows.append(row)
            print(
                f"{name}: max_phases {k}: {row['states']} states, KS {row['ks_max']:.3f}, "
                f"solve {solve_s:.1f} s, world {sim.mean:.2f}",
                file=sys.stderr,
                flush=True,
            )
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(
            "| scenario | max phases | phases per event | states | max KS | compile s | solve s "
            "| V(b0) own model (discounted) | reward in exact world, undiscounted (95% CI) |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            ph = ", ".join(f"{n} {p}" for n, p in r["phases"].items())
            lo, hi = r["world_ci95"]
            print(
                f"| {r['scenario']} | {r['max_phases'] if r['max_phases'] is not None else 'exact'} | {ph} | "
                f"{r['states']} | {r['ks_max']:.3f} | {r['compile_seconds']:.2f} | {r['solve_seconds']:.1f} | "
                f"{r['solver_value']:.2f} | {r['world_value']:.2f} [{lo:.2f}, {hi:.2f}] |"
            )
    if args.png:
        _plot(rows, Path(args.png))
        print(f"wrote {args.png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
