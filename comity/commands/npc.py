"""``comity npc``: run an NPC controller as its own process, connected to a server.

The controller is prepared first (compile and solve, cached on disk), then it says
``hello`` with ``role: npc`` and plays the NPC's seat until the episode ends. The
outcome (and with ``--json`` every decision: belief marginals, action, value) goes
to stdout; progress to stderr.

With ``--town [TOWN]`` it holds a town NPC of a client kind instead (``comity serve --town
--npc-kinds courier=remote``; ``--name`` is the NPC's id): it prepares a controller for
every zone seat the NPC can take (the town file's zones; the server's town when no file is
named), then plays each occurrence the NPC is cast into (:mod:`npc_agent.remote_town`)
until the connection closes, ``--occurrences N`` are played, or Ctrl-C; one line per
occurrence goes to stdout (``--json``: a JSON object each).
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
    "pogsmdp, pomdp, mdp or reactive. The scenario must be the server's (same name and --set values). "
    "With --town, hold a town NPC of a client kind (comity serve --town --npc-kinds NAME=remote) and play "
    "every occurrence it is cast into."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity npc``'s options to ``parser``."""
    parser.add_argument("url", metavar="ws://HOST:PORT", help="the server")
    parser.add_argument(
        "--scenario", default="elevator", metavar="NAME", help="the server's scenario (default elevator)"
    )
    parser.add_argument(
        "--policy",
        default="pogsmdp",
        metavar="KIND",
        help="pogsmdp, pomdp, mdp or reactive (default pogsmdp); may carry plan options as a controller name "
        "(pogsmdp:solver=perseus,max_iterations=8), which replace --solver and --time-limit",
    )
    parser.add_argument(
        "--town",
        nargs="?",
        const="",
        default=None,
        metavar="TOWN",
        help="the server hosts a town: hold the town NPC --name (a shipped town's name or a town file; "
        "default: the town the server names)",
    )
    parser.add_argument(
        "--occurrences",
        type=int,
        default=None,
        metavar="N",
        help="with --town: stop after N occurrences (default: until the connection closes or Ctrl-C)",
    )
    parser.add_argument("--set", action="append", default=[], metavar="K=V", help="override a scenario parameter")
    parser.add_argument("--name", default="NPC", help="display name (default NPC); with --town, the town NPC's id")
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
    base = args.policy.split(":", 1)[0]
    if base not in KINDS:
        return _error(f"--policy: unknown controller {base!r} (one of: {', '.join(KINDS)})")
    name = args.policy
    if args.policy in KINDS and args.policy != "reactive":
        name = f"{args.policy}:solver={args.solver},time_limit={args.time_limit}"
    if args.town is not None:
        return _run_town(args, name, base)
    if args.occurrences is not None:
        return _error("--occurrences: only with --town")
    try:
        sc = load_scenario_args(args, with_world=True, attr="set")
    except ScenarioArgumentError as exc:
        return _error(str(exc))
    if sc.world is None:
        return _error(f"scenario {sc.name!r} has no map/world section")
    npc_seat = next((s for s, seat in sc.world.seats.items() if seat.role == "npc"), None)
    if npc_seat is None:
        return _error(f"scenario {sc.name!r} has no NPC seat")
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
        kind=base,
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


def _run_town(args: argparse.Namespace, name: str, base: str) -> int:
    """``comity npc --town``: hold a town NPC and play its occurrences (see the module docstring)."""
    from human_client.connection import url_problem
    from npc_agent.factory import parse_name
    from npc_agent.remote_town import OccurrencePlay, RemoteTownNPC
    from planner.core.errors import PlannerError
    from scenarios.errors import ScenarioError
    from scenarios.town import load_town

    problem = url_problem(args.url)
    if problem is not None:
        return _error(problem)
    if args.name == "NPC":
        return _error("--town needs --name ID: the id of the town NPC to hold (e.g. courier)")
    if args.occurrences is not None and args.occurrences < 1:
        return _error(f"--occurrences {args.occurrences}: must be 1 or more")
    try:
        parse_name(name)
    except ValueError as exc:
        return _error(f"--policy: {exc}")
    town = None
    if args.town:
        try:
            town = load_town(args.town)
        except ScenarioError as exc:
            return _error(str(exc))
    secret = args.secret or os.environ.get("COMITY_NPC_SECRET") or None

    def progress(line: str) -> None:
        print(f"comity npc: {line}", file=sys.stderr, flush=True)

    def played(play: OccurrencePlay) -> None:
        d = play.summary()
        if args.json:
            print(json.dumps(d), flush=True)
        else:
            goal = "reached" if d["goal_reached"] else "missed"
            print(
                f"{d['zone']} #{d['number']} ({d['scenario']}, seat {d['seat']}, {d['controller']}): "
                f"{d['reason']}, goal {goal}; {d['decisions']} decisions over {d['frames']} states",
                flush=True,
            )

    client = RemoteTownNPC(
        args.url,
        args.name,
        name,
        town=town,
        secret=secret,
        kind=base,
        seed=args.seed,
        occurrences=args.occurrences,
        on_occurrence=played,
        on_prepare=progress,
    )
    try:
        if town is not None:
            client.prepare()  # before connecting: no occurrence waits for a solve
        progress(f"connecting to {args.url} to hold the town NPC {args.name!r} with {base}")
        client.run_sync()
    except KeyboardInterrupt:
        progress(f"stopped: {len(client.played)} occurrences played")
        return 0
    except (ValueError, PlannerError) as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"cannot connect to {args.url}: {exc}")
    except Exception as exc:  # websockets' handshake errors
        return _error(f"cannot talk to {args.url}: {exc}")
    if args.occurrences is not None and len(client.played) >= args.occurrences:
        progress(f"{len(client.played)} occurrences played: the town's routine walks {args.name} again")
    else:
        progress(f"the connection closed: {len(client.played)} occurrences played")
    return 0
