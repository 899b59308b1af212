"""The seed's first proposed experiment (section 6.2): POGSMDP vs POMDP vs MDP on the elevator.

For each observation noise level the elevator scenario is compiled three ways and
solved (the NPC controllers' plans, :func:`npc_agent.controller.prepare`, cached on
disk):

* ``pogsmdp`` — phase-type clocks, hidden intention (the POGSMDP);
* ``pomdp`` — memoryless events, hidden intention (the seed's section 5.4 POMDP);
* ``mdp`` — the policy of the observable-intention compilation, acting at the most
  likely intention of a belief tracked in the phase-type, hidden-intention model.

Each policy is run with :func:`planner.core.simulate.evaluate` against the *timed world*:
the phase-type compilation with exact chains (``max_phases=None``; the door's timer
is deterministic, so exact), 1000 episodes, undiscounted, once with the passenger
getting off (the world's initial belief conditioned on ``intent=exit``) and once
staying on. Rewards are the seed's: robot +60/-60, passenger +40/-40, added up.
The table has the form of the seed's Fig. 10 (exit / stay / combined, where
combined is the prior-weighted mean).

    .venv/bin/python bench/elevator_experiment.py                 # noise 0.1..0.4
    .venv/bin/python bench/elevator_experiment.py --json --time-limit 30

Progress goes to stderr; the PNG goes to ``out/elevator_experiment.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from planner.core.pomdp import POMDP
from planner.pogsmdp.compile import Compiled

__all__ = ["MostLikelyIntent", "main"]


class MostLikelyIntent:
    """The ``mdp`` NPC as a policy over the hidden-intent model's beliefs.

    Conditions the belief on the most likely value of every hidden variable, then
    asks the observable-intention policy (same states) for its action.
    """

    def __init__(self, policy, hidden: dict) -> None:
        self.policy = policy
        self.hidden = hidden
        self.n_states = policy.n_states

    def actions(self, beliefs: np.ndarray) -> np.ndarray:
        B = np.array(beliefs, dtype=np.float64, copy=True)
        for groups in self.hidden.values():
            mass = np.stack([B[:, g].sum(axis=1) for g in groups], axis=1)
            best = np.argmax(mass, axis=1)
            for i, g in enumerate(groups):
                B[np.ix_(best != i, g)] = 0.0
        z = B.sum(axis=1, keepdims=True)
        B = np.where(z > 0, B / np.where(z > 0, z, 1.0), beliefs)
        return self.policy.actions(B)

    def action(self, belief: np.ndarray) -> int:
        return int(self.actions(belief[None, :])[0])


def _conditioned(compiled: Compiled, variable: str, value: str) -> POMDP:
    pomdp = compiled.pomdp
    b = pomdp.initial * compiled.states.states_where(variable, value)
    return dataclasses.replace(pomdp, initial=b / b.sum())


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = ["pogsmdp", "pomdp", "mdp"]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for ax, case in zip(axes, ["exit", "stay", "combined"], strict=True):
        for k in kinds:
            pts = [(r["noise"], r[case]) for r in rows if r["kind"] == k]
            xs, ys = zip(*pts, strict=True)
            ax.plot(xs, ys, marker="o", label=k)
        ax.set_title(f"passenger {case}" if case != "combined" else "combined")
        ax.set_xlabel("observation noise")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("average reward (1000 episodes, undiscounted)")
    axes[0].legend()
    fig.suptitle("Elevator in the timed world (seed section 6.2; cf. Fig. 10)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Print the table (and write the PNG); returns 0."""
    from npc_agent.controller import PlanOptions, prepare
    from planner.core.simulate import evaluate
    from planner.pogsmdp.compile import compile_model
    from scenarios.loader import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", default="0.1,0.2,0.3,0.4")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--solver", default="perseus")
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="more scenario overrides")
    ap.add_argument("--png", default="out/elevator_experiment.png")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    extra = dict(s.split("=", 1) for s in args.set)
    opts = PlanOptions(solver=args.solver, time_limit=args.time_limit)
    rows: list[dict] = []
    for noise in [float(x) for x in args.noise.split(",")]:
        sc = load_scenario("elevator", {"noise": str(noise), **extra}, with_world=False)
        p_exit = float(sc.parameters["p_exit"])
        world = compile_model(sc.model, time_model="phase", intent="hidden", max_phases=None)
        worlds = {case: _conditioned(world, "intent", case) for case in ("exit", "stay")}
        for kind in ("pogsmdp", "pomdp", "mdp"):
            t0 = time.perf_counter()
            print(f"noise {noise:g}: {kind}: compiling and solving ...", file=sys.stderr, flush=True)
            plan = prepare(kind, sc, opts, quiet=True)
            policy = MostLikelyIntent(plan.policy, plan.hidden) if kind == "mdp" else plan.policy
            row = {
                "noise": noise,
                "kind": kind,
                "states": plan.compiled.report["states"],
                "solve_seconds": plan.report["solve"].get("seconds"),
                "vectors": plan.report["solve"].get("vectors"),
            }
            for case, w in worlds.items():
                res = evaluate(
                    policy,
                    plan.compiled.pomdp,
                    world=w,
                    episodes=args.episodes,
                    steps=args.steps,
                    seed=args.seed,
                    discounted=False,
                    on_zero="keep",
                )
                row[case] = res.mean
                row[f"{case}_ci95"] = list(res.ci95)
                row[f"{case}_zero_probability"] = res.zero_probability_events
            row["combined"] = p_exit * row["exit"] + (1 - p_exit) * row["stay"]
            rows.append(row)
            print(
                f"noise {noise:g}: {kind}: exit {row['exit']:.1f} stay {row['stay']:.1f} "
                f"({time.perf_counter() - t0:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'noise':>5} {'model':>8} {'states':>6} {'exit':>6} {'stay':>6} {'combined':>8}  exit 95% CI")
        for r in rows:
            lo, hi = r["exit_ci95"]
            print(
                f"{r['noise']:>5.0%} {r['kind']:>8} {r['states']:>6} {r['exit']:>6.1f} {r['stay']:>6.1f} "
                f"{r['combined']:>8.1f}  [{lo:.1f}, {hi:.1f}]"
            )
    if args.png:
        _plot(rows, Path(args.png))
        print(f"wrote {args.png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
