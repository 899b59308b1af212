"""Side-by-side A/B of two ``sarsop`` option sets: trials, sawtooth queries and CPU seconds to the end.

Run ``.venv/bin/python bench/sarsop_ab.py --a '{"reuse_upper": false}' --b '{}' --models tiger-2 "RS(4,4)"``
(options as JSON; ``--stage-share 0`` makes both runs deterministic: trials only).
Each model runs A then B, ``--reps`` times, on the CPU clock of this process (BLAS on
one thread), with the machine's load printed on every row: compare ratios within a run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

__all__ = ["main"]

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> int:
    """Print one row per run. Returns 0."""
    from solvers import MODELS
    from solvers_ref import bench_model

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", default="{}", help="options of run A (JSON)")
    p.add_argument("--b", default="{}", help="options of run B (JSON)")
    p.add_argument("--models", nargs="+", default=["tiger-2", "RS(4,4)", "elev-40"])
    p.add_argument("--stage-share", type=float, help="stage_share for both (0: trials only, deterministic)")
    p.add_argument("--time-limit", type=float, default=40.0)
    p.add_argument("--reps", type=int, default=1)
    args = p.parse_args(argv)
    known = dict(MODELS)
    unknown = [m for m in args.models if m not in known]
    if unknown:
        p.error(f"unknown models {unknown} (known: {', '.join(known)})")
    time.perf_counter = time.process_time  # the solver's clock: this process's CPU time
    from planner.io.pomdp_reader import read_pomdp
    from planner.solvers import get_solver
    from planner.solvers.bounds import Sawtooth

    calls = [0]
    query = Sawtooth.query_raw

    def counted(self: Sawtooth, *a: object) -> object:
        calls[0] += 1
        return query(self, *a)  # type: ignore[arg-type]

    Sawtooth.query_raw = counted  # type: ignore[method-assign]
    sets = {"A": json.loads(args.a), "B": json.loads(args.b)}
    if args.stage_share is not None:
        for opts in sets.values():
            opts["stage_share"] = args.stage_share
    print(f"A = {sets['A']}, B = {sets['B']}; time limit {args.time_limit:g} CPU s")
    print(f"{'model':<10} {'run':<4} {'trials':>7} {'queries':>8} {'CPU s':>7} {'lower/upper':>22}  {'':5} load")
    for name in args.models:
        model = read_pomdp(bench_model(known[name]))
        for _ in range(args.reps):
            for tag, opts in sets.items():
                calls[0] = 0
                r = get_solver("sarsop", **opts).solve(model, time_limit=args.time_limit)
                bounds = f"{r.value_lower:.5f}/{r.value_upper:.5f}"
                print(
                    f"{name:<10} {tag:<4} {r.iterations:>7} {calls[0]:>8} {r.history[-1][0]:>7.2f} {bounds:>22}  "
                    f"{'conv' if r.converged else '':5} {os.getloadavg()[0]:.2f}",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
