"""``comity simulate``: evaluate a policy by Monte Carlo simulation.

The policy (a pomdp-solve ``.alpha`` file) tracks its belief in MODEL; the episodes
run in ``--world`` (default MODEL), which must name the same actions and
observations. Prints the mean return, its standard deviation and a 95% confidence
interval; ``--json`` prints them as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["HELP", "add_arguments", "run"]

HELP = "evaluate a policy by Monte Carlo simulation"
DESCRIPTION = (
    "Simulate a .alpha policy on a .pomdp model and report the mean return, its standard deviation "
    "and 95% confidence interval. With --world the episodes run in another model with the same "
    "action and observation names (e.g. a time-blind policy in the timed world)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity simulate``'s options to ``parser``."""
    parser.add_argument("model", metavar="MODEL.pomdp", help="the model the policy tracks its belief in")
    parser.add_argument(
        "--policy", required=True, metavar="FILE", help="the policy: pomdp-solve .alpha or SARSOP .policy"
    )
    parser.add_argument("--world", metavar="OTHER.pomdp", help="run the episodes in this model instead")
    parser.add_argument("--episodes", type=int, default=1000, help="number of episodes (default 1000)")
    parser.add_argument("--steps", type=int, default=500, help="step limit per episode (default 500)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--undiscounted", action="store_true", help="sum rewards instead of discounting them")
    parser.add_argument(
        "--no-stop", action="store_true", help="keep stepping after an absorbing state (default: stop there)"
    )
    parser.add_argument(
        "--on-zero",
        choices=("raise", "keep", "reset", "resync"),
        default="raise",
        help="belief rule when the world emits an observation the model deems impossible (default raise; "
        "resync is the live NPC's rule, planner.core.belief)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def _error(msg: str) -> int:
    print(f"comity simulate: error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    """Run ``comity simulate``. Returns 0, or 2 on bad input (with a message on stderr)."""
    from planner.core.errors import PlannerError, ZeroProbabilityObservation
    from planner.core.simulate import evaluate

    try:
        from planner.io.policy_file import read_policy
        from planner.io.pomdp_reader import read_pomdp
    except ImportError as e:  # pragma: no cover - only before the file readers exist
        return _error(f"the .pomdp/.alpha readers are not available in this install ({e})")

    if args.episodes < 1:
        return _error(f"--episodes must be at least 1, got {args.episodes}")
    if args.steps < 1:
        return _error(f"--steps must be at least 1, got {args.steps}")
    try:
        model = read_pomdp(args.model)
        world = read_pomdp(args.world) if args.world else None
        policy = read_policy(args.policy)
    except OSError as e:
        return _error(f"{e.filename or ''}: {e.strerror or e}")
    except PlannerError as e:
        return _error(str(e))
    if policy.n_states != model.n_states:
        return _error(
            f"{args.policy}: the policy's vectors have {policy.n_states} entries, "
            f"{args.model} has {model.n_states} states"
        )
    if len(policy.alpha_actions) and int(policy.alpha_actions.max()) >= model.n_actions:
        return _error(
            f"{args.policy}: action index {int(policy.alpha_actions.max())} out of range, "
            f"{args.model} has {model.n_actions} actions"
        )

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    try:
        res = evaluate(
            policy,
            model,
            world=world,
            episodes=args.episodes,
            steps=args.steps,
            seed=args.seed,
            discounted=not args.undiscounted,
            stop_at_absorbing=not args.no_stop,
            on_zero=args.on_zero,
            progress=None if args.quiet else progress,
        )
    except ZeroProbabilityObservation as e:
        return _error(f"{e} (the world and the policy's model disagree; try --on-zero keep or reset)")
    except PlannerError as e:
        where = f"{args.world} vs {args.model}" if args.world else args.model
        return _error(f"{where}: {e}")
    out = res.to_dict()
    out.update(model=args.model, policy=args.policy, world=args.world or args.model)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        kind = "undiscounted" if args.undiscounted else "discounted"
        print(
            f"{kind} return over {res.n} episodes x {res.steps} steps (seed {res.seed}): "
            f"mean {res.mean:.4f}, std {res.std:.4f}, 95% CI [{res.ci95[0]:.4f}, {res.ci95[1]:.4f}], "
            f"mean steps {res.mean_steps:.1f}"
        )
        if res.zero_probability_events:
            print(f"{res.zero_probability_events} zero-probability observations ({args.on_zero})")
    return 0
