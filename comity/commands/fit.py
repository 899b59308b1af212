"""``comity fit``: fit a people model from session logs.

Reads session logs (arena, ``serve``, ``play``) of one scenario through its
world-to-model abstraction and writes a people-model file (:mod:`scenarios.people_model`):
fitted delays of the person-owned events (right-censored where the event was disabled
first or the episode ended), hidden priors and cue confusions. Events with too few
observed firings keep the scenario's authored delay, and the report says which.
The work is :func:`npc_agent.people_fit.fit_people_model`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from comity.commands._scenario_args import command_error

__all__ = ["DESCRIPTION", "HELP", "add_arguments", "run"]

HELP = "fit a people model (person-event delays, priors, cue confusion) from session logs"
DESCRIPTION = (
    "Read session logs of one scenario through its abstraction (grounding.abstraction), measure every "
    "person-owned event's delay from enabled to fired (right-censored where it was disabled first or the "
    "episode ended), fit each with the survival library (empirical, exponential, lognormal, gamma, Weibull, "
    "phase-type by EM), estimate hidden priors and cue confusions, and write a people model for "
    "--people-model. Events with too few observed firings keep the authored delay."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity fit``'s options to ``parser``."""
    parser.add_argument("logs", nargs="+", metavar="LOGS", help="session logs (.jsonl) or directories of them")
    parser.add_argument("--scenario", required=True, metavar="S", help="the scenario's name (or its YAML file)")
    parser.add_argument("--out", default="people.yaml", metavar="FILE", help="the people model (default people.yaml)")
    parser.add_argument(
        "--min-observed",
        type=int,
        default=5,
        metavar="N",
        help="fewest observed firings to fit an event from (default 5; fewer keeps the authored delay)",
    )
    parser.add_argument("--select", choices=("aic", "heldout"), default="aic", help="how the family is chosen")
    parser.add_argument("--seed", type=int, default=0, help="seed of the held-out split (default 0)")
    parser.add_argument("--json", action="store_true", help="print the people model and its report as JSON")
    parser.add_argument("--plot", metavar="FILE.png", help="plot each event's Kaplan-Meier curve against its fit")


def _error(msg: str) -> int:
    return command_error("fit", msg)


def _clean(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if hasattr(x, "item"):
        return x.item()
    return x


def run(args: argparse.Namespace) -> int:
    """Run ``comity fit``. Returns 0, 1 if the output cannot be written, 2 on bad input."""
    from pathlib import Path

    import yaml

    from npc_agent.people_fit import FitError, fit_people_model, fit_summary
    from scenarios.errors import ScenarioError
    from scenarios.loader import load_scenario

    if args.min_observed < 2:
        return _error(f"--min-observed must be at least 2, got {args.min_observed}")
    scenario_path = None
    name = args.scenario
    if Path(args.scenario).is_file():
        try:
            name = load_scenario(args.scenario, with_world=False).name
        except ScenarioError as e:
            return _error(str(e))
        scenario_path = args.scenario
    try:
        res = fit_people_model(
            args.logs,
            name,
            scenario_path=scenario_path,
            min_observed=args.min_observed,
            select=args.select,
            seed=args.seed,
        )
    except FitError as e:
        return _error(str(e))
    doc = _clean(res.document)
    try:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(
            "# written by comity fit; --people-model FILE plans with it\n" + yaml.safe_dump(doc, sort_keys=False),
            encoding="utf-8",
        )
    except OSError as e:
        print(f"comity fit: error: cannot write {args.out}: {e}", file=sys.stderr)
        return 1
    if args.plot:
        from npc_agent.people_fit_plot import plot_fits

        try:
            plot_fits(res, args.plot, title=f"{name}: Kaplan-Meier vs fit")
        except OSError as e:
            return _error(f"--plot {args.plot}: {e}")
    if args.json:
        print(json.dumps({"out": args.out, **doc}))
    else:
        print(fit_summary(doc))
        for n in res.notes:
            print(f"note: {n}")
        print(f"wrote {args.out}")
    return 0
