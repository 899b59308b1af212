"""Benchmark: arena episodes a second, per worker, and the scaling from 1 to 2 workers.

    .venv/bin/python bench/arena_speed.py [--episodes N] [--scenarios elevator,narrow_bridge,queue]

For each scenario the policy controllers are prepared first (compiled and solved,
from the on-disk cache when there), then ``N`` episodes per controller
(``pogsmdp`` and ``reactive``) are played with the local backend at 1 and 2 workers.
Prints episodes a second (wall clock, pool start-up included), world ticks a second,
and the speed-up; also checks that both runs gave identical records.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

from npc_agent.arena import ArenaConfig, prepare_plans, run_arena
from npc_agent.controller import PlanOptions
from scenarios.loader import load_scenario

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=60, help="episodes per controller (default 60)")
    ap.add_argument("--scenarios", default="elevator,narrow_bridge,queue")
    args = ap.parse_args(argv)
    npcs = ("pogsmdp", "reactive")
    print(
        f"{'scenario':14s} {'workers':>7s} {'episodes':>8s} {'seconds':>8s} "
        f"{'ep/s':>7s} {'ticks/s':>8s} {'speed-up':>8s}"
    )
    for name in args.scenarios.split(","):
        sc = load_scenario(name)
        plans = prepare_plans(sc, npcs, PlanOptions(), quiet=True)
        base = None
        first = None
        for w in (1, 2):
            cfg = ArenaConfig(scenario=name, npcs=npcs, episodes=args.episodes, seed=0, workers=w)
            t0 = time.perf_counter()
            recs = run_arena(cfg, scenario=sc, plans=plans, progress=False)
            dt = time.perf_counter() - t0
            ticks = sum(r["seconds"] for r in recs) * sc.tick_hz
            eps = len(recs) / dt
            base = base or eps
            if first is None:
                first = recs
            elif recs != first:
                print(f"  {name}: records differ between 1 and {w} workers!")
            print(f"{name:14s} {w:7d} {len(recs):8d} {dt:8.2f} {eps:7.1f} {ticks / dt:8.0f} {eps / base:8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
