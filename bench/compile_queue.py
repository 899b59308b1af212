"""How the compiled queue scenario grows with the number of people.

Compiles ``scenarios/data/queue.yaml`` (model only) for 1..N people, with phase-type
clocks and memoryless, and prints states, transitions, seconds and peak memory
growth per size. The goal: 100,000 reachable states in under 30 s and 4 GB.

    .venv/bin/python bench/compile_queue.py            # 1..5 people
    .venv/bin/python bench/compile_queue.py --max-people 6 --json
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time

from planner.pogsmdp.compile import compile_model
from scenarios.loader import load_scenario

__all__ = ["main"]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> int:
    """Print the table; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-people", type=int, default=5)
    ap.add_argument("--time-models", default="phase,memoryless")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    if not args.json:
        print(f"{'people':>6} {'time model':>10} {'states':>9} {'transitions':>12} {'seconds':>8} {'peak MB':>8}")
    for n in range(1, args.max_people + 1):
        model = load_scenario("queue", {"people": str(n)}, with_world=False).model
        for tm in args.time_models.split(","):
            t0 = time.perf_counter()
            c = compile_model(model, time_model=tm)
            secs = time.perf_counter() - t0
            row = {
                "people": n,
                "time_model": tm,
                "states": c.report["states"],
                "transitions": c.report["transitions"],
                "seconds": round(secs, 3),
                "peak_mb": round(_rss_mb(), 1),
            }
            rows.append(row)
            if not args.json:
                print(
                    f"{n:>6} {tm:>10} {row['states']:>9} {row['transitions']:>12} "
                    f"{row['seconds']:>8.2f} {row['peak_mb']:>8.0f}",
                    flush=True,
                )
            del c
    if args.json:
        print(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
