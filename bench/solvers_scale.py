"""Scale check: compile a shipped scenario in memory, solve it with sarsop, report peak memory.

Run ``.venv/bin/python bench/solvers_scale.py [--scenario queue] [--set people=4]
[--time-limit 60]`` (``--set people=4 "close_time=48 s"``: 50,030 states). Prints the
compiled model's size, the compile time, the solver's bounds at the initial belief, its
wall-clock and CPU seconds and the process's peak resident memory (``ru_maxrss``), so
that "a 50,000-state compiled scenario solved within 2 GB" is one command. The time
limit is wall-clock seconds.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__all__ = ["main"]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> int:
    """Compile, solve and print one row. Returns 0."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="queue")
    p.add_argument("--set", nargs="*", default=["people=4"], metavar="KEY=VALUE")
    p.add_argument("--time-limit", type=float, default=60.0)
    args = p.parse_args(argv)
    from planner.pogsmdp.compile import compile_model
    from planner.solvers import get_solver
    from scenarios.loader import load_scenario

    overrides = dict(kv.split("=", 1) for kv in args.set)
    t0 = time.perf_counter()
    model = load_scenario(args.scenario, overrides, with_world=False).model
    pomdp = compile_model(model, time_model="phase").pomdp
    t1 = time.perf_counter()
    print(
        f"{args.scenario} {' '.join(args.set)}: {pomdp.n_states} states, {pomdp.n_actions} actions, "
        f"{pomdp.n_observations} observations; compiled in {t1 - t0:.1f} s, peak RSS {_rss_mb():.0f} MB",
        flush=True,
    )
    cpu0 = time.process_time()
    r = get_solver("sarsop").solve(pomdp, time_limit=args.time_limit, progress=lambda m: print(m, flush=True))
    print(
        f"sarsop {args.time_limit:g} s: lower {r.value_lower:.6g}, upper {r.value_upper:.6g}, "
        f"{r.iterations} trials, {len(r.policy)} vectors, {r.seconds:.1f} s wall, "
        f"{time.process_time() - cpu0:.1f} s CPU; peak RSS {_rss_mb():.0f} MB (limit 2048); "
        f"load {os.getloadavg()[0]:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
