"""``comity verify``: is an NPC policy socially acceptable? (the seed's section 4.2)

Loads the scenario (``--set`` overrides its parameters), compiles it (by default the
POGSMDP: phase-type clocks, hidden intention), takes the NPC's policy from
``--policy FILE.alpha`` or solves for it (cached on disk like the NPC controllers'
policies, :mod:`npc_agent.cache`), then runs :func:`planner.verify.check.verify`: the NPC's
policy becomes part of the environment, one person's modelled behaviour is replaced
by their best response under their own reward, and the two are compared. Prints the
verdict, the agreement, the person's gain from deviating and the states where they
would do otherwise. Exit status 0 when acceptable, 1 when not, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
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

__all__ = ["DESCRIPTION", "HELP", "add_arguments", "run"]

HELP = "check that an NPC policy is socially acceptable to the people it meets"
DESCRIPTION = (
    "Fix the NPC's policy into the scenario's model as if it were one of the people, replace one "
    "person's modelled behaviour by their best response under their own reward, and compare: the "
    "policy is acceptable when the modelled behaviour is a best response in most of the states "
    "that occur (--agreement) and the person gains less than --epsilon by deviating."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity verify``'s options to ``parser``."""
    from planner.verify.check import AGREEMENT_THRESHOLD, EPSILON, HARM_THRESHOLD

    add_scenario_arguments(parser)
    add_people_model_argument(parser)
    parser.add_argument(
        "--policy",
        metavar="FILE",
        help="the NPC's policy: a .alpha file or a SARSOP .policy file (default: solve for it)",
    )
    parser.add_argument("--person", metavar="NAME", help="whose behaviour to replace (default: the first person)")
    parser.add_argument(
        "--time-model", choices=("phase", "memoryless", "cph"), default="phase", help="the NPC's model (default phase)"
    )
    parser.add_argument(
        "--intent", choices=("hidden", "observable"), default="hidden", help="the NPC's model (default hidden)"
    )
    add_max_phases_argument(parser, " in the NPC's model")
    parser.add_argument("--solver", default="perseus", help="solver when no --policy is given (default perseus)")
    parser.add_argument("--time-limit", type=float, default=30.0, metavar="S", help="solver seconds (default 30)")
    parser.add_argument("--precision", type=float, default=1e-2, help="solver precision (default 0.01)")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write the policy cache")
    parser.add_argument(
        "--agreement",
        type=float,
        default=AGREEMENT_THRESHOLD,
        metavar="A",
        help=f"least occupancy-weighted agreement for 'acceptable' (default {AGREEMENT_THRESHOLD})",
    )
    parser.add_argument(
        "--epsilon",
        type=float,
        default=EPSILON,
        metavar="E",
        help=f"the person must gain less than E (their reward units) by deviating (default {EPSILON})",
    )
    parser.add_argument(
        "--harm",
        type=float,
        default=HARM_THRESHOLD,
        metavar="H",
        help=f"the NPC must cost the person less than H against the --harm-reference NPC (default {HARM_THRESHOLD})",
    )
    parser.add_argument(
        "--harm-reference",
        choices=("inert", "informed"),
        default="inert",
        help="the NPC the harm is measured against: one that does nothing (default) or the fully observable "
        "optimal NPC",
    )
    parser.add_argument("--no-harm", action="store_true", help="leave the harm criterion out of the verdict")
    parser.add_argument(
        "--mode",
        choices=("timing", "gate"),
        default="timing",
        help="timing: the person chooses when their events happen (default); gate: whether their activities go on",
    )
    parser.add_argument(
        "--world-max-phases", type=int, metavar="K", help="at most K phases per clock in the world (default exact)"
    )
    parser.add_argument(
        "--belief-decimals",
        type=int,
        metavar="D",
        help="NPC beliefs merged at D decimals (default 6; 1 with --belief-key policy)",
    )
    parser.add_argument(
        "--belief-key",
        choices=("auto", "joint", "marginals", "policy"),
        default="auto",
        help="merge NPC beliefs whose values (joint) or marginals round alike, or (policy) at which the policy "
        "picks the same alpha vector and whose variable marginals round alike; auto (default): joint for an NPC "
        "model of at most 1000 states, else policy",
    )
    parser.add_argument(
        "--max-states",
        type=int,
        default=1_000_000,
        metavar="N",
        help="fail beyond N joint states of either graph (default 1,000,000; a bound on memory, about 1.5 KB each)",
    )
    parser.add_argument("--top", type=int, default=10, metavar="N", help="deviation states to list (default 10)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress messages on stderr")


def _error(msg: str) -> int:
    return command_error("verify", msg)


def _solve(scenario: Any, compiled: Any, args: argparse.Namespace, progress: Any) -> tuple[Any, dict[str, Any]]:
    """Solve the NPC's model, through the NPC controllers' on-disk cache."""
    from npc_agent.cache import PolicyCache
    from npc_agent.controller import solve_cached

    try:
        return solve_cached(
            compiled,
            scenario,
            solver=args.solver,
            time_limit=args.time_limit,
            precision=args.precision,
            dt=None,
            max_phases=args.max_phases,
            cache=PolicyCache(enabled=not args.no_cache),
            progress=progress,
        )
    finally:
        progress.end()


def _text(rep: dict[str, Any]) -> str:
    verdict = "ACCEPTABLE" if rep["acceptable"] else "NOT ACCEPTABLE"
    lines = [f"{rep['model']}: the NPC's policy is {verdict} to {rep['person'] or 'nobody'} (mode {rep['mode']})"]
    for n in rep["notes"]:
        lines.append(f"  note: {n}")
    if rep["person"] is None:
        return "\n".join(lines)
    lines.append(
        f"  agreement {rep['agreement']:.4f} (threshold {rep['agreement_threshold']:g}); "
        f"gain from deviating {rep['gain']:.3f} (epsilon {rep['epsilon']:g})"
    )
    if rep["harm"] is not None:
        lines.append(
            f"  harm {rep['harm']:.3f} (threshold {rep['harm_threshold']:g}): {rep['person']}'s value with the "
            f"{rep['harm_reference']} NPC {rep['person_value_reference']:.3f}"
        )
    lines.append(
        f"  {rep['person']}'s value: modelled behaviour {rep['person_value_modelled']:.3f}, "
        f"best response {rep['person_value_best']:.3f}"
    )
    lines.append(
        f"  {rep['joint_states']} joint states (modelled), {rep['choice_states']} (choices), "
        f"{rep['npc_beliefs']} NPC beliefs, {rep['seconds']:.2f} s"
    )
    if rep["deviations"]:
        lines.append(f"  where {rep['person']} would do otherwise (weight, state, NPC action: modelled -> best):")
        for d in rep["deviations"]:
            st = ", ".join(f"{k}={v}" for k, v in d["state"].items())
            lines.append(
                f"    {d['weight']:.4f}  {st}; NPC {d['npc_action']}: {d['modelled']} -> {d['best']} "
                f"(regret {d['regret']:.3f})"
            )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``comity verify``. Returns 0 if acceptable, 1 if not, 2 on bad input."""
    from planner.core.errors import PlannerError
    from planner.io.policy_file import read_policy
    from planner.pogsmdp.compile import compile_model
    from planner.verify.check import verify

    if not 0.0 <= args.agreement <= 1.0:
        return _error(f"--agreement must be in [0, 1], got {args.agreement}")
    if args.belief_decimals is not None and args.belief_decimals < 1:
        return _error(f"--belief-decimals must be at least 1, got {args.belief_decimals}")
    try:
        check_max_phases(args.max_phases)
        check_max_phases(args.world_max_phases, "--world-max-phases")
        scenario = load_scenario_args(args)
    except ScenarioArgumentError as e:
        return _error(str(e))
    from npc_agent.progress import ProgressLine

    progress = ProgressLine(enabled=not args.quiet)
    try:
        compiled = compile_model(
            scenario.model, time_model=args.time_model, intent=args.intent, max_phases=args.max_phases
        )
        if args.policy:
            policy = read_policy(args.policy, compiled.pomdp.actions)
            if policy.n_states != compiled.pomdp.n_states:
                return _error(
                    f"{args.policy}: vectors over {policy.n_states} states, the compiled "
                    f"{scenario.name} model has {compiled.pomdp.n_states}"
                )
            solved: dict[str, Any] = {"file": args.policy}
        else:
            policy, solved = _solve(scenario, compiled, args, progress)
        report = verify(
            scenario.model,
            policy,
            compiled,
            person=args.person,
            mode=args.mode,
            agreement_threshold=args.agreement,
            epsilon=args.epsilon,
            harm_threshold=None if args.no_harm else args.harm,
            harm_reference=args.harm_reference,
            belief_decimals=args.belief_decimals,
            belief_key=args.belief_key,
            world_max_phases=args.world_max_phases,
            max_states=args.max_states,
            top=args.top,
            progress=progress,
        )
    except PlannerError as e:
        progress.end()
        return _error(f"{scenario.path}: {e}")
    progress.end()
    rep = report.to_dict()
    rep["scenario"] = scenario.name
    rep["parameters"] = dict(scenario.parameters)
    rep["npc_model"] = {
        "time_model": args.time_model,
        "intent": args.intent,
        "max_phases": args.max_phases,
        "states": compiled.report["states"],
    }
    rep["policy"] = solved
    if args.json:
        print(json.dumps(rep, indent=2, default=str))
    else:
        print(_text(rep))
    return 0 if report.acceptable else 1
