"""Write a generated model as a ``.pomdp`` file.

Usage: ``python -m planner.generators rocksample N K [-o FILE] [--seed SEED]``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from planner.core.errors import PlannerError
from planner.generators.rocksample import rocksample
from planner.io.pomdp_writer import write_pomdp

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, generate the model and write it.

    Args:
        argv: the arguments (default ``sys.argv[1:]``).

    Returns:
        0 on success, 2 on bad input (the error is printed to stderr).
    """
    ap = argparse.ArgumentParser(prog="python -m planner.generators", description="Write a generated POMDP.")
    sub = ap.add_subparsers(dest="model", required=True)
    rs = sub.add_parser("rocksample", help="RockSample(n, k) of Smith & Simmons (2004)")
    rs.add_argument("n", type=int, help="grid side")
    rs.add_argument("k", type=int, help="number of rocks")
    rs.add_argument("-o", "--output", help="file to write (default out/rocksample_N_K.pomdp)")
    rs.add_argument("--seed", type=int, default=0, help="seed of the rock layout when it is not the standard one")
    args = ap.parse_args(argv)
    out = args.output or f"out/rocksample_{args.n}_{args.k}.pomdp"
    try:
        m = rocksample(args.n, args.k, rng=np.random.default_rng(args.seed))
        write_pomdp(m, out)
    except (PlannerError, OSError) as e:
        print(f"python -m planner.generators: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out}: {m.n_states} states, {m.n_actions} actions, {m.n_observations} observations")
    return 0


if __name__ == "__main__":
    sys.exit(main())
