"""Reproduce the seed's Fig. 6, 11 and 12 (teleporting tiger, elevator POMDP, elevator MDP).

    .venv/bin/python bench/seed_figures.py [--only fig6|fig11|fig12] [--episodes 1000]
        [--steps 500] [--seed 0] [--time-limit 30] [--json out/seed_figures.json]

Every number in docs/RESULTS.md, section "Planner core: the seed's figures", comes
from this script (the defaults are the commands given there). Progress goes to
stderr; the tables to stdout; all figures also to the JSON file.

* Fig. 6: each teleporting tiger model (2 states: time folded into a memoryless
  switch; 6 states: the coin flip's phase in the state) is solved with PBVI (as the
  seed did) and with the best solver here; each policy is simulated 1000 trials x
  500 steps, discounted, in its own model. The 2-state policy is also run in the
  6-state world, the real dynamics, which is the comparison the figure is about.
* Fig. 11: each elevator policy (noise 10-40%) simulated 1000 trials on each
  elevator model, undiscounted reward per trial; the diagonal also exactly.
* Fig. 12: the fully observable elevator MDP split by the passenger's intention
  (start conditioned on exit or stay), solved exactly by undiscounted value
  iteration, and its optimal policies simulated 1000 trials each.
"""

from __future__ import annotations

import os

# One BLAS thread: the (episodes x states) @ (states x vectors) products are small and
# OpenBLAS threads thrash on a shared 2-core machine (10x slower under load).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from planner.core.policy import AlphaVectorPolicy
from planner.core.pomdp import POMDP
from planner.core.simulate import EvaluationResult, absorbing_states, evaluate, exact_value

__all__ = ["condition_on_intention", "fully_observable", "main"]

MODELS = Path(__file__).resolve().parents[1] / "models" / "seed"
NOISES = (10, 20, 30, 40)
#: Tried in order for "the best solver here".
BEST_SOLVERS = ("sarsop", "perseus", "pbvi", "fib")


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def load(name: str) -> POMDP:
    from planner.io.pomdp_reader import read_pomdp

    return read_pomdp(MODELS / name)


def available_solvers() -> list[str]:
    from planner.solvers import SOLVERS

    return list(SOLVERS)


#: Options per solver, set from the command line (``--pbvi-seed``).
SOLVER_OPTIONS: dict[str, dict] = {}


def solve(model: POMDP, name: str, time_limit: float) -> dict:
    """Solve and describe the result; the policy is under key ``policy``."""
    from planner.solvers import get_solver

    opts = SOLVER_OPTIONS.get(name, {})
    log(f"solving {model.meta.get('file', model)} with {name} {opts} ({time_limit:.0f} s limit)")
    res = get_solver(name, **opts).solve(model, time_limit=time_limit, precision=1e-3)
    return {
        "solver": name,
        "options": opts,
        "seconds": round(res.seconds, 2),
        "vectors": len(res.policy),
        "value_lower": res.value_lower,
        "value_upper": res.value_upper,
        "converged": res.converged,
        "policy": res.policy,
    }


def summary(res: EvaluationResult) -> dict:
    d = res.to_dict()
    return {k: d[k] for k in ("episodes", "steps", "seed", "discounted", "mean", "std", "ci95", "mean_steps")}


def public(sol: dict) -> dict:
    return {k: v for k, v in sol.items() if k != "policy"}


def best_solver() -> str:
    have = available_solvers()
    for name in BEST_SOLVERS:
        if name in have:
            return name
    return "qmdp"


# ---------------------------------------------------------------------- Fig. 6
def fig6(args: argparse.Namespace) -> dict:
    tt2 = load("teleporting-tiger-2.pomdp")
    tt6 = load("teleporting-tiger-6.pomdp")
    solvers = [s for s in dict.fromkeys(("pbvi", best_solver())) if s in available_solvers()]
    rows = []
    paired = []
    for sname in solvers:
        policies = {}
        for label, model in (("2 state", tt2), ("6 state", tt6)):
            sol = solve(model, sname, args.time_limit)
            policies[label] = sol["policy"]
            worlds = [("own model", model)] + ([("6-state world", tt6)] if model is tt2 else [])
            for wlabel, world in worlds:
                log(f"fig6: {label} {sname} policy in {wlabel}")
                res = evaluate(
                    sol["policy"],
                    model,
                    world=None if world is model else world,
                    episodes=args.episodes,
                    steps=args.steps,
                    seed=args.seed,
                )
                # No exact value here: listening runs are unbounded, so the policy reaches
                # infinitely many beliefs. The solver's V(b0) is the check instead.
                rows.append({"model": label, "world": wlabel, **public(sol), **summary(res)})
        if args.big_episodes:
            paired.append(_paired_tiger(args, sname, policies, tt2, tt6))
    return {
        "rows": rows,
        "paired": paired,
        "seed_reported": {"2 state": [1.123, 37.199], "6 state": [10.232, 35.398]},
    }


def _paired_tiger(args: argparse.Namespace, sname: str, policies: dict, tt2: POMDP, tt6: POMDP) -> dict:
    """Both policies in the 6-state world with common random numbers, many episodes."""
    n = args.big_episodes
    log(f"fig6: {sname} policies, {n} episodes each, paired in the 6-state world")
    kw = {"episodes": n, "steps": args.steps, "seed": args.seed}
    own2 = evaluate(policies["2 state"], tt2, **kw)
    in6_2 = evaluate(policies["2 state"], tt2, world=tt6, **kw)
    in6_6 = evaluate(policies["6 state"], tt6, **kw)
    diff = in6_6.returns - in6_2.returns
    half = 1.96 * diff.std(ddof=1) / np.sqrt(n)
    return {
        "solver": sname,
        "episodes": n,
        "2 state in own model": summary(own2),
        "2 state in 6-state world": summary(in6_2),
        "6 state in 6-state world": summary(in6_6),
        "difference 6 minus 2 (paired)": {"mean": float(diff.mean()), "ci95": [diff.mean() - half, diff.mean() + half]},
    }


def print_fig6(f: dict) -> None:
    print(
        "\nFig. 6: teleporting tiger, discounted reward, "
        f"{f['rows'][0]['episodes']} trials x {f['rows'][0]['steps']} steps"
    )
    print("| policy | solver | solve s | vectors | solver V(b0) lower / upper | run in | mean | std | 95% CI |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in f["rows"]:
        up = "-" if r["value_upper"] is None else f"{r['value_upper']:.3f}"
        print(
            f"| {r['model']} | {r['solver']} | {r['seconds']:.1f} | {r['vectors']} | {r['value_lower']:.3f} / {up} | "
            f"{r['world']} | {r['mean']:.3f} | {r['std']:.3f} | [{r['ci95'][0]:.3f}, {r['ci95'][1]:.3f}] |"
        )
    print("seed: 2 state 1.123 (std 37.199), 6 state 10.232 (std 35.398)")
    for p in f["paired"]:
        print(f"\n{p['solver']} policies, {p['episodes']} trials x {f['rows'][0]['steps']} steps, same seed")
        print("| policy | run in | mean | std | 95% CI |")
        print("| --- | --- | --- | --- | --- |")
        for key in ("2 state in own model", "2 state in 6-state world", "6 state in 6-state world"):
            r = p[key]
            pol, world = key.split(" in ")
            print(f"| {pol} | {world} | {r['mean']:.3f} | {r['std']:.3f} | [{r['ci95'][0]:.3f}, {r['ci95'][1]:.3f}] |")
        d = p["difference 6 minus 2 (paired)"]
        print(
            f"6-state minus 2-state policy in the 6-state world: {d['mean']:.3f}, 95% CI "
            f"[{d['ci95'][0]:.3f}, {d['ci95'][1]:.3f}]"
        )


# ---------------------------------------------------------------------- Fig. 11
def fig11(args: argparse.Namespace) -> dict:
    models = {n: load(f"elevator-noise{n}.pomdp") for n in NOISES}
    solvers = [s for s in dict.fromkeys(("pbvi", best_solver())) if s in available_solvers()]
    out: dict = {"solvers": {}}
    for sname in solvers:
        table = {}
        sols = {}
        for n in NOISES:
            sol = solve(models[n], sname, args.time_limit)
            sols[n] = public(sol)
            row = {}
            for m in NOISES:
                log(f"fig11: {sname} policy {n}% on model {m}%")
                res = evaluate(
                    sol["policy"],
                    models[n],
                    world=None if m == n else models[m],
                    episodes=args.episodes,
                    steps=args.steps,
                    seed=args.seed,
                    discounted=False,
                )
                row[m] = summary(res)
            # Check against the solver: the discounted return in its own model should
            # match the policy's value estimate at b0.
            disc = evaluate(sol["policy"], models[n], episodes=args.episodes, steps=args.steps, seed=args.seed)
            row[n]["discounted_check"] = summary(disc)
            table[n] = row
        out["solvers"][sname] = {"solutions": sols, "table": table}
    out["seed_reported"] = {
        10: [70.6, 66.8, 64.6, 59.8],
        20: [70.6, 66.8, 64.6, 59.8],
        30: [70.6, 67.1, 64.6, 59.8],
        40: [70.6, 67.1, 64.6, 60.3],
    }
    return out


def print_fig11(f: dict) -> None:
    for sname, d in f["solvers"].items():
        t = d["table"]
        any_row = next(iter(t.values()))
        ep = any_row[NOISES[0]]["episodes"]
        print(f"\nFig. 11 ({sname} policies): undiscounted reward per trial, {ep} trials; mean (std)")
        head = " | ".join(f"{m}%" for m in NOISES)
        print(f"| policy \\ model | {head} | solver V(b0), disc. | simulated disc. (own model) |")
        print("| --- " * (len(NOISES) + 3) + "|")
        for n, row in t.items():
            cells = " | ".join(f"{row[m]['mean']:.1f} ({row[m]['std']:.1f})" for m in NOISES)
            chk = row[n]["discounted_check"]
            ci = f"[{chk['ci95'][0]:.2f}, {chk['ci95'][1]:.2f}]"
            print(f"| {n}% | {cells} | {d['solutions'][n]['value_lower']:.3f} | {chk['mean']:.2f} {ci} |")
    print("seed: rows 10-40% all 70.6 | 66.8-67.1 | 64.6 | 59.8-60.3")


# ---------------------------------------------------------------------- Fig. 12
def condition_on_intention(model: POMDP, branch: str, start: str = "arriving") -> POMDP:
    """The part of the elevator model where the passenger has one intention.

    The start state's transitions are conditioned on going to ``branch`` (its
    self-loop and the ``branch`` entry are kept and renormalised; the other branch is
    dropped), and only the states reachable from the start are kept.

    Args:
        model: the elevator model.
        branch: the first state of the intention's part (``DoRoPiPGx`` or ``DoRoPiPGs``).
        start: the start state.

    Returns:
        The sub-model, with its start state as the initial belief.
    """
    s0, sb = model.state_index(start), model.state_index(branch)
    T = []
    for t in model.T:
        d = t.toarray()
        row = np.zeros(model.n_states)
        row[s0], row[sb] = d[s0, s0], d[s0, sb]
        d[s0] = row / row.sum()
        T.append(d)
    reach = np.zeros(model.n_states, dtype=bool)
    reach[s0] = True
    while True:
        nxt = reach | (sum(d for d in T)[reach].sum(axis=0) > 0)
        if (nxt == reach).all():
            break
        reach = nxt
    keep = np.flatnonzero(reach)
    init = np.zeros(keep.size)
    init[list(keep).index(s0)] = 1.0
    Rd = None
    if model.R_detail is not None:
        Z = model.n_observations
        cols = (keep[:, None] * Z + np.arange(Z)[None, :]).ravel()
        Rd = [sp.csr_array(r[keep][:, cols]) for r in model.R_detail]
    return POMDP.create(
        [model.states[i] for i in keep],
        model.actions,
        model.observations,
        [d[np.ix_(keep, keep)] for d in T],
        [o.toarray()[keep] for o in model.O],
        model.R[:, keep],
        model.discount,
        initial=init,
        R_detail=Rd,
        meta={"conditioned_on": branch},
    )


def fully_observable(model: POMDP) -> POMDP:
    """The same model with the state itself as the observation (an MDP as a POMDP).

    Rewards that depend on the next state are kept (averaged over the old observation).
    """
    S = model.n_states
    Rd = None
    if model.R_detail is not None:
        Z = model.n_observations
        Rd = []
        for a in range(model.n_actions):
            r = model.R_detail[a].toarray().reshape(S, S, Z)
            o = model.O[a].toarray()  # (S2, Z)
            r_ss = (r * o[None, :, :]).sum(axis=2)  # r(s, a, s2)
            full = np.zeros((S, S * S))
            full[:, np.arange(S) * S + np.arange(S)] = r_ss
            Rd.append(full)
    return POMDP.create(
        model.states,
        model.actions,
        model.states,
        model.T,
        [np.eye(S)] * model.n_actions,
        model.R,
        model.discount,
        initial=model.initial,
        R_detail=Rd,
    )


def fig12(args: argparse.Namespace) -> dict:
    from planner.solvers.mdp import value_iteration

    m = load("elevator-noise10.pomdp")
    V, _ = value_iteration(m, discount=1.0, epsilon=1e-12)
    out: dict = {
        "full_model_values": {
            "DoRoPiPGx": float(V[m.state_index("DoRoPiPGx")]),
            "DoRoPiPGs": float(V[m.state_index("DoRoPiPGs")]),
        },
        "parts": {},
    }
    for label, branch in (("exit", "DoRoPiPGx"), ("stay", "DoRoPiPGs")):
        sub = condition_on_intention(m, branch)
        Vs, Qs = value_iteration(sub, discount=1.0, epsilon=1e-12)
        mdp = fully_observable(sub)
        pol = AlphaVectorPolicy(Qs, np.arange(sub.n_actions), sub.actions)
        log(f"fig12: simulating the {label} MDP policy")
        res = evaluate(pol, mdp, episodes=args.episodes, steps=args.steps, seed=args.seed, discounted=False)
        live = ~absorbing_states(sub)
        plan = {sub.states[s]: sub.actions[int(np.argmax(Qs[:, s]))] for s in np.flatnonzero(live)}
        out["parts"][label] = {
            "states": len(sub.states),
            "exact": float(Vs[sub.state_index("arriving")]),
            "policy_exact": exact_value(pol, mdp, discount=1.0),
            "policy": plan,
            **summary(res),
        }
    ex, st = out["parts"]["exit"], out["parts"]["stay"]
    out["combined_exact"] = 0.5 * (ex["exact"] + st["exact"])
    out["combined_simulated"] = 0.5 * (ex["mean"] + st["mean"])
    out["seed_reported"] = {"exit": 61.8, "stay": 83.4, "combined": 72.6}
    return out


def print_fig12(f: dict) -> None:
    print("\nFig. 12: fully observable elevator MDP, undiscounted")
    print("| part | states | optimum (VI) | policy's exact value | simulated mean | std | 95% CI | trials |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, p in f["parts"].items():
        print(
            f"| {label} | {p['states']} | {p['exact']:.4f} | {p['policy_exact']:.4f} | {p['mean']:.2f} | "
            f"{p['std']:.2f} | [{p['ci95'][0]:.2f}, {p['ci95'][1]:.2f}] | {p['episodes']} |"
        )
    print(f"| combined | | {f['combined_exact']:.4f} | | {f['combined_simulated']:.2f} | | | |")
    for label, p in f["parts"].items():
        print(f"{label} policy: " + ", ".join(f"{s}: {a}" for s, a in p["policy"].items()))
    print("full model, undiscounted V*: " + ", ".join(f"{k} {v:.4f}" for k, v in f["full_model_values"].items()))
    print("seed: exit 61.8, stay 83.4, combined 72.6")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Reproduce the seed's Fig. 6, 11 and 12.")
    ap.add_argument("--only", choices=("fig6", "fig11", "fig12"), action="append")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=30.0, help="seconds per solve")
    ap.add_argument(
        "--big-episodes", type=int, default=20_000, help="episodes of the paired Fig. 6 comparison (0: skip)"
    )
    ap.add_argument("--json", default="out/seed_figures.json", help="where to write all figures")
    ap.add_argument(
        "--pbvi-seed",
        type=int,
        default=1,
        help="PBVI's belief-expansion seed (default 1: with seed 0 PBVI stops after one backup on the elevator)",
    )
    args = ap.parse_args(argv)
    SOLVER_OPTIONS["pbvi"] = {"seed": args.pbvi_seed}
    which = args.only or ["fig6", "fig11", "fig12"]
    t0 = time.perf_counter()
    figs: dict = {"args": {k: v for k, v in vars(args).items() if k != "json"}}
    runners = {"fig6": (fig6, print_fig6), "fig11": (fig11, print_fig11), "fig12": (fig12, print_fig12)}
    for name in which:
        run, show = runners[name]
        figs[name] = run(args)
        show(figs[name])
    figs["seconds"] = time.perf_counter() - t0
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figs, indent=2, default=str))
    log(f"wrote {path} ({figs['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
