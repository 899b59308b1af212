"""``comity solve``: solve a ``.pomdp`` file and report the value bounds at the start.

Progress goes to stderr (iteration, time, bounds, vectors); the summary (or, with
``--json``, one JSON object) goes to stdout. ``--policy-out`` writes the alpha vectors
in pomdp-solve's ``.alpha`` format.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import sys
import time

__all__ = ["HELP", "add_arguments", "run"]

HELP = "solve a POMDP file, print the value bounds, write a .alpha policy"
DESCRIPTION = (
    "Solve a Cassandra .pomdp model with one of the planner's solvers and print the lower and upper "
    "bounds of the optimal value at the initial belief. Progress is shown on stderr."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity solve``'s options to ``parser``."""
    from planner.solvers import SOLVERS

    parser.add_argument("model", metavar="MODEL.pomdp", help="the model to solve")
    parser.add_argument(
        "--solver", default="sarsop", metavar="NAME", help=f"one of {', '.join(SOLVERS)} (default sarsop)"
    )
    parser.add_argument("--time-limit", type=float, default=60.0, metavar="S", help="seconds (default 60)")
    parser.add_argument(
        "--precision", type=float, default=1e-3, metavar="E", help="stop once upper - lower < E (default 1e-3)"
    )
    parser.add_argument(
        "--seed", type=int, metavar="N", help="seed of a randomised solver (pbvi, perseus, sarsop, ip; default 0)"
    )
    parser.add_argument("--policy-out", metavar="FILE.alpha", help="write the policy's alpha vectors here")
    parser.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def _error(msg: str) -> int:
    print(f"comity solve: error: {msg}", file=sys.stderr)
    return 2


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _process_seconds() -> float:
    """Wall-clock seconds since this process started, if it was started as ``comity solve``.

    Linux gives the start in clock ticks since boot (``/proc/self/stat``, field 22),
    on the clock ``CLOCK_BOOTTIME`` counts. A process that runs :func:`run` in some
    other way (a test calling ``main``, a script) gets 0.0, as does a system that does
    not say.
    """
    if sys.argv[1:2] != ["solve"]:
        return 0.0
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        start = int(fields[19]) / os.sysconf("SC_CLK_TCK")
        return max(0.0, time.clock_gettime(time.CLOCK_BOOTTIME) - start)
    except (OSError, ValueError, IndexError, AttributeError):
        return 0.0


#: Share of ``--time-limit`` kept back for what follows the solve (pruning, the policy
#: file, the summary), and seconds kept back for the interpreter's exit (it frees
#: numpy's and scipy's modules: about 0.06 s measured here).
_RESERVE = 0.03
_EXIT_SECONDS = 0.06


def run(args: argparse.Namespace) -> int:
    """Run ``comity solve``. Returns 0, or 2 on bad input (with a message on stderr)."""
    from planner.core.errors import PlannerError
    from planner.io.pomdp_reader import read_pomdp
    from planner.solvers import get_solver

    if not args.time_limit > 0:
        return _error(f"--time-limit must be positive, got {args.time_limit}")
    if not args.precision > 0:
        return _error(f"--precision must be positive, got {args.precision}")
    options = {}
    if args.seed is not None:
        from planner.solvers import SOLVERS

        cls = SOLVERS.get(args.solver)
        if cls is not None and "seed" not in inspect.signature(cls).parameters:
            return _error(f"--seed: solver {args.solver!r} takes no seed (it is deterministic)")
        options["seed"] = args.seed
    try:
        solver = get_solver(args.solver, **options)
    except PlannerError as e:
        return _error(str(e))
    try:
        model = read_pomdp(args.model)
    except PlannerError as e:
        return _error(str(e))

    def progress(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    # --time-limit counts from the process start: start-up and parsing come out of it.
    start, start_cpu = _process_seconds(), time.process_time()
    left = args.time_limit * (1.0 - _RESERVE) - _EXIT_SECONDS - start
    over = left < 0.01 * args.time_limit
    budget = 0.01 * args.time_limit if over else left
    if over:
        # Said even with --quiet: the result is not what the limit asked for.
        print(
            f"comity solve: warning: the start (interpreter, imports and parsing {args.model}) took "
            f"{start:.2f} s of --time-limit {args.time_limit:g}; solving for {budget:.3g} s only "
            "(the bounds are little more than the start-up bounds)",
            file=sys.stderr,
            flush=True,
        )
    try:
        result = solver.solve(model, time_limit=budget, precision=args.precision, progress=progress)
    except PlannerError as e:
        return _error(f"{args.model}: {e}")
    if args.policy_out:
        from planner.io.policy_file import write_alpha

        try:
            write_alpha(result.policy, args.policy_out)
        except OSError as e:
            return _error(f"{args.policy_out}: cannot write: {e.strerror or e}")
    out = {
        "model": args.model,
        "solver": result.solver,
        "states": model.n_states,
        "actions": model.n_actions,
        "observations": model.n_observations,
        "discount": model.discount,
        "value_lower": _num(result.value_lower),
        "value_upper": _num(result.value_upper),
        "seconds": round(result.seconds, 3),
        "iterations": result.iterations,
        "converged": result.converged,
        "alpha_vectors": len(result.policy),
        "policy_out": args.policy_out,
        "start_seconds": round(start, 3),
        "start_cpu_seconds": round(start_cpu, 3),
        "first_backup_seconds": None if result.setup_seconds is None else round(start + result.setup_seconds, 3),
        "start_over_limit": over,
    }
    if args.json:
        print(json.dumps(out))
        return 0
    lo, hi = out["value_lower"], out["value_upper"]
    print(f"{args.model}: {model.n_states} states, {model.n_actions} actions, {model.n_observations} observations")
    print(
        f"solver {result.solver}: {result.seconds:.2f}s, {result.iterations} iterations, {len(result.policy)} vectors"
    )
    bounds = f"lower {lo:.6g}" if lo is not None else "lower none"
    bounds += f", upper {hi:.6g}" if hi is not None else ", upper none"
    if lo is not None and hi is not None:
        bounds += f", gap {hi - lo:.4g}"
    print(f"value at the initial belief: {bounds}" + (" (converged)" if result.converged else ""))
    if over:
        print(f"the start took {start:.2f} s of the {args.time_limit:g} s limit: solved for {budget:.3g} s only")
    if args.policy_out:
        print(f"policy written to {args.policy_out}")
    return 0
