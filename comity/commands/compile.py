"""``comity compile``: compile a scenario's POGSMDP into a POMDP.

Loads and validates the scenario (``--set`` overrides its parameters), compiles it
with the chosen time model and intent mode, prints a summary (states, actions,
observations, seconds, per-event phase-type fit) and, with ``--out``, writes the
model as a Cassandra ``.pomdp`` file. ``--check`` validates the scenario only.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from comity.commands._scenario_args import (
    ScenarioArgumentError,
    add_max_phases_argument,
    add_people_model_argument,
    add_scenario_arguments,
    check_max_phases,
    command_error,
    load_scenario_args,
)

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

HELP = "compile a scenario into a .pomdp file"
DESCRIPTION = (
    "Compile a scenario (a shipped name such as 'elevator' or a YAML path) into a POMDP: "
    "--time-model phase keeps each event's clock as phase-type phases (the POGSMDP), memoryless "
    "makes every event a geometric delay with the same mean (the plain POMDP); --intent observable "
    "reveals the hidden variables (the MDP). Prints the state count and each event's fit error."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity compile``'s options to ``parser``."""
    add_scenario_arguments(parser)
    add_people_model_argument(parser)
    parser.add_argument(
        "--time-model",
        choices=("phase", "memoryless", "cph"),
        default="phase",
        help="how event delays are represented (default phase)",
    )
    parser.add_argument(
        "--intent",
        choices=("hidden", "observable", "full"),
        default="hidden",
        help="hidden variables stay hidden (default), are observed, or the whole state is observed",
    )
    add_max_phases_argument(parser)
    parser.add_argument("--dt", type=float, metavar="SECONDS", help="time step (default: the scenario's step)")
    parser.add_argument("--out", metavar="FILE.pomdp", help="write the compiled model here")
    parser.add_argument(
        "--max-states",
        type=int,
        default=2_000_000,
        metavar="N",
        help="fail if more than N states are reachable (default 2,000,000; a bound on memory)",
    )
    parser.add_argument("--check", action="store_true", help="only load and validate the scenario")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def _error(msg: str) -> int:
    return command_error("compile", msg)


def _summary(report: dict[str, Any]) -> str:
    lines = [
        f"{report['model']}: {report['states']} states, {report['actions']} actions, "
        f"{report['observations']} observations, {report['transitions']} transitions "
        f"(time model {report['time_model']}, intent {report['intent']}, dt {report['dt']:g} s) "
        f"in {report['seconds']:.2f} s"
    ]
    for name, fit in report["events"].items():
        err = fit.get("mean_error")
        ks = fit.get("ks")
        lines.append(
            f"  event {name}: {fit.get('delay', '?')} -> {fit.get('phases')} phase(s) by {fit.get('method')}, "
            f"mean error {'n/a' if err is None else f'{100 * err:+.1f}%'}" + ("" if ks is None else f", KS {ks:.3f}")
        )
    if report.get("out"):
        lines.append(f"wrote {report['out']}")
    return "\n".join(lines)


def _abstraction_info(scenario: Any) -> dict[str, Any] | None:
    """The world-to-model abstraction's summary (``None`` without a world or an abstraction)."""
    ab = scenario.world.grounding.abstraction if scenario.world is not None else None
    if ab is None:
        return None
    return {
        "determined": list(ab.determined),
        "undetermined": {r.variable: r.undetermined for r in ab.readings if r.undetermined is not None},
    }


def run(args: argparse.Namespace) -> int:
    """Run ``comity compile``. Returns 0, 1 if the model cannot be written, 2 on bad input."""
    from planner.core.errors import PlannerError
    from planner.pogsmdp.compile import compile_model

    if args.dt is not None and not args.dt > 0:
        return _error(f"--dt must be positive, got {args.dt}")
    try:
        check_max_phases(args.max_phases)
        # the world sections are validated by --check; compiling needs the model only
        scenario = load_scenario_args(args, with_world=args.check)
    except ScenarioArgumentError as e:
        return _error(str(e))
    if args.check:
        m = scenario.model
        info = {
            "scenario": scenario.name,
            "path": scenario.path,
            "content_hash": scenario.content_hash,
            "valid": True,
            "parameters": dict(scenario.parameters),
            "variables": len(m.variables),
            "actions": len(m.actions),
            "events": len(m.events),
            "world": scenario.world is not None,
            "abstraction": _abstraction_info(scenario),
            "people_model": scenario.people_model,
        }
        if args.json:
            print(json.dumps(info, indent=2, default=str))
        else:
            print(
                f"{scenario.path}: ok ({info['variables']} variables, {info['actions']} actions, "
                f"{info['events']} events{', with a world' if info['world'] else ''})"
            )
            ab = info["abstraction"]
            if ab is not None:
                und = ", ".join(f"{v} ({why})" for v, why in ab["undetermined"].items())
                print(
                    f"  abstraction: {len(ab['determined'])} of {info['variables']} variables read from the world"
                    + (f"; undetermined: {und}" if und else "")
                )
            if scenario.people_model is not None:
                print(f"  people model: {scenario.people_model['path']}")
        return 0

    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        if time.perf_counter() - t0 > 1.0:
            print(f"comity compile: {msg}", file=sys.stderr, flush=True)

    try:
        compiled = compile_model(
            scenario.model,
            dt=args.dt,
            time_model=args.time_model,
            intent=args.intent,
            max_phases=args.max_phases,
            max_states=args.max_states,
            progress=progress,
        )
    except PlannerError as e:
        return _error(f"{scenario.path}: {e}")
    report = dict(compiled.report)
    report["scenario"] = scenario.name
    report["content_hash"] = scenario.content_hash
    report["people_model"] = scenario.people_model
    report["parameters"] = dict(scenario.parameters)
    if args.out:
        try:
            from planner.io.pomdp_writer import write_pomdp
        except ImportError:  # pragma: no cover - only before the writer exists
            return _error("writing .pomdp files is not available in this install")
        try:
            write_pomdp(compiled.pomdp, args.out)
        except (OSError, PlannerError) as e:
            command_error("compile", f"cannot write {args.out}: {e}")
            return 1
        report["out"] = args.out
    if args.json:
        print(json.dumps(report, indent=2, default=str))
    else:
        print(_summary(report))
    return 0
