"""``comity npc``: run an NPC controller as its own process, connected to a server.

The controller is prepared first (compile and solve, cached on disk), then it says
``hello`` with ``role: npc`` and plays the NPC's seat until the episode ends. The
outcome (and with ``--json`` every decision: belief marginals, action, value) goes
to stdout; progress to stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from comity.commands._scenario_args import add_people_model_argument, command_error

__all__ = ["HELP", "add_arguments", "run"]

HELP = "run an NPC controller as its own process, connected to a server"
DESCRIPTION = (
    "Connect to a comity server as the NPC (hello with role npc) and play its seat with a controller: "
    "pogsmdp, pomdp, mdp or reactive. The scenario must be the server's (same name and --set values)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity npc``'s options to ``parser``."""
    parser.add_argument("url", metavar="ws://HOST:PORT", help="the server")
    parser.add_argument(
        "--scenario", default="elevator", metavar="NAME", help="the server's scenario (default elevator)"
    )
    parser.add_argument(
        "--policy", default="pogsmdp", metavar="KIND", help="pogsmdp, pomdp, mdp or reactive (default pogsmdp)"
    )
    parser.add_argument("--set", action="append", default=[], metavar="K=V", help="override a scenario parameter")
    parser.add_argument("--name", default="NPC", help="display name (default NPC)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the NPC's observation noise (default 0)")
    parser.add_argument("--solver", default="perseus", metavar="NAME", help="solver (default perseus)")
    parser.add_argument("--time-limit", type=float, default=30.0, metavar="S", help="solver seconds (default 30)")
    parser.add_argument("--json", action="store_true", help="print the outcome and decisions as JSON")
    add_people_model_argument(parser)
    parser.add_argument(
        "--secret",
        default=None,
        metavar="SECRET",
        help="the server's NPC secret, printed by comity serve (default: $COMITY_NPC_SECRET)",
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=None,
        metavar="S",
        help="how long to wait for a free NPC seat (a person joining) before giving up (default: until one comes)",
    )


def _error(msg: str) -> int:
    return command_error("npc", msg)


def run(args: argparse.Namespace) -> int:
    """Run ``comity npc``. Returns 0 when the episode ended, 1 if the connection closed first, 2 on bad input."""
    from comity.commands._scenario_args import ScenarioArgumentError, load_scenario_args
    from game_server.controllers import ControllerContext, build_controller
    from human_client.connection import url_problem
    from npc_agent.controller import KINDS
    from npc_agent.remote import RemoteNPC
    from planner.core.errors import PlannerError

    problem = url_problem(args.url)
    if problem is not None:
        return _error(problem)
    if args.policy not in KINDS:
        return _error(f"--policy: unknown controller {args.policy!r} (one of: {', '.join(KINDS)})")
    try:
        sc = load_scenario_args(args, with_world=True, attr="set")
    except ScenarioArgumentError as exc:
        return _error(str(exc))
    if sc.world is None:
        return _error(f"scenario {sc.name!r} has no map/world section")
    npc_seat = next((s for s, seat in sc.world.seats.items() if seat.role == "npc"), None)
    if npc_seat is None:
        return _error(f"scenario {sc.name!r} has no NPC seat")
    name = args.policy
    if args.policy != "reactive":
        name = f"{args.policy}:solver={args.solver},time_limit={args.time_limit}"
    try:
        controller = build_controller(name, ControllerContext(npc_seat, sc))  # compiles and solves (cached)
    except (ValueError, PlannerError) as exc:
        return _error(str(exc))
    secret = args.secret or os.environ.get("COMITY_NPC_SECRET") or None

    def waiting(why: str) -> None:
        print(f"comity npc: waiting for a seat ({why}); it comes when a person joins", file=sys.stderr)

    client = RemoteNPC(
        args.url,
        sc,
        controller,
        name=args.name,
        seed=args.seed,
        secret=secret,
        kind=args.policy,
        seat_wait_s=args.wait,
        on_wait=waiting,
    )
    print(f"comity npc: connecting to {args.url} as the {args.policy} NPC", file=sys.stderr)
    try:
        end = client.run_sync()
    except ValueError as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"cannot connect to {args.url}: {exc}")
    except Exception as exc:  # websockets' handshake errors
        return _error(f"cannot talk to {args.url}: {exc}")
    if end is None and client.ended_tick is None:
        print("comity npc: the connection closed before the episode ended", file=sys.stderr)
        return 1
    outcome = end.outcome if end is not None else None
    metrics = end.metrics if end is not None else None
    me = (outcome or {}).get("agents", {}).get(npc_seat, {})
    if args.json:
        print(
            json.dumps(
                {"ended_tick": client.ended_tick, "outcome": outcome, "metrics": metrics, "decisions": client.decisions}
            )
        )
    else:
        result = (
            "no episode_end received"
            if end is None
            else f"NPC goal {'reached' if me.get('goal_reached') else 'missed'}, reward {me.get('reward')}"
        )
        print(
            f"episode over at tick {client.ended_tick}: {result}; "
            f"{len(client.decisions)} decisions over {client.frames} states"
        )
    return 0
