"""Benchmark: one NPC decision (belief update + alpha-vector action selection) vs model size.

    .venv/bin/python bench/npc_decision.py [--quick]

Per model: the compiled scenarios (elevator, narrow_bridge, queue with 1-3 people,
POGSMDP compilation) and random sparse models of 10,000 and 30,000 states (8
successors a state); ``K`` alpha vectors (random: the cost depends on ``K`` and ``S``,
not on the values). A decision is :meth:`PolicyController.update` (sparse
``T[a]^T b``, times the observation column, normalised) then
:meth:`PolicyController.choose` (``alphas @ b``, argmax). Observations are drawn from
the model along a random walk so the beliefs are realistic. Goal: under 1 ms at
10,000 states.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from npc_agent.controller import Plan, PlanOptions, PolicyController  # noqa: E402
from planner.core.policy import AlphaVectorPolicy  # noqa: E402
from planner.pogsmdp.compile import Compiled, StateSpace, compile_model  # noqa: E402
from scenarios.loader import load_scenario  # noqa: E402

__all__ = ["main", "time_decisions"]


def _plan(compiled: Compiled, K: int, kind: str = "pogsmdp") -> Plan:
    rng = np.random.default_rng(0)
    S = compiled.pomdp.n_states
    pol = AlphaVectorPolicy(rng.normal(size=(K, S)), rng.integers(compiled.pomdp.n_actions, size=K))
    report = {"dt": 1.0, "states": S}
    return Plan(kind, "bench", "-", compiled, pol, report, PlanOptions(), {})


def time_decisions(compiled: Compiled, K: int, n: int, seed: int = 0) -> dict[str, float]:
    """Median microseconds of update, choose and both (and the 95th percentile of both), over ``n`` decisions."""
    plan = _plan(compiled, K)
    ctl = PolicyController(plan, "npc_0", tracker=False)
    P = compiled.pomdp
    rng = np.random.default_rng(seed)
    labels = list(P.observations)
    b = P.initial.copy()
    s = int(rng.choice(P.n_states, p=b))
    ups = np.empty(n)
    chs = np.empty(n)
    for i in range(n):
        a = int(rng.integers(P.n_actions))
        row = P.T[a][[s], :].toarray().ravel()
        s = int(rng.choice(P.n_states, p=row / row.sum()))
        orow = P.O[a][[s], :].toarray().ravel()
        o = int(rng.choice(len(labels), p=orow / orow.sum()))
        t0 = time.perf_counter()
        b, how = ctl.update(b, a, labels[o])
        t1 = time.perf_counter()
        ctl.choose(b)
        t2 = time.perf_counter()
        ups[i] = t1 - t0
        chs[i] = t2 - t1
        if compiled.states.terminal[s]:
            b = P.initial.copy()
            s = int(rng.choice(P.n_states, p=b))
    both = ups + chs
    return {
        "update_us": 1e6 * float(np.median(ups)),
        "choose_us": 1e6 * float(np.median(chs)),
        "decision_us": 1e6 * float(np.median(both)),
        "p95_us": 1e6 * float(np.percentile(both, 95)),
    }


def _random(S: int) -> Compiled:
    from simulate import random_sparse_model  # bench/simulate.py

    # no POGSMDP behind it: one variable whose value is the state, no clocks, nothing terminal
    states = StateSpace(
        variables=("state",),
        values=(tuple(str(i) for i in range(S)),),
        hidden=(),
        state_values=np.arange(S, dtype=np.int64)[:, None],
        clocks=(),
        state_clocks=np.zeros((S, 0), dtype=np.int64),
        terminal=np.zeros(S, dtype=bool),
        time_model="phase",
        intent="hidden",
        dt=1.0,
    )
    return Compiled(pomdp=random_sparse_model(S), states=states, report={"states": S})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer models and decisions")
    args = ap.parse_args(argv)
    n = 200 if args.quick else 1000
    models: list[tuple[str, Compiled]] = []
    for name, ov in [("elevator", {}), ("narrow_bridge", {}), ("queue people=1", {"people": "1"}), ("queue", {})]:
        sc = load_scenario(name.split()[0], ov, with_world=False)
        models.append((name, compile_model(sc.model)))
    if not args.quick:
        sc = load_scenario("queue", {"people": "3"}, with_world=False)
        models.append(("queue people=3", compile_model(sc.model)))
    models.append(("random 10k", _random(10_000)))
    if not args.quick:
        models.append(("random 30k", _random(30_000)))
    print("median microseconds per decision (p95: 95th percentile of the decision)")
    print(
        f"{'model':18s} {'states':>7s} {'K':>4s} {'update us':>10s} {'choose us':>10s} "
        f"{'decision us':>12s} {'p95 us':>8s}"
    )
    for name, c in models:
        for K in (20, 200):
            r = time_decisions(c, K, n)
            S = c.pomdp.n_states
            print(
                f"{name:18s} {S:7d} {K:4d} {r['update_us']:10.1f} {r['choose_us']:10.1f} "
                f"{r['decision_us']:12.1f} {r['p95_us']:8.1f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
