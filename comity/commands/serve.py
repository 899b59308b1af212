"""``comity serve``: run the game server.

Builds a :class:`game_server.server.GameServer` for a scenario: the lobby places
people into instances (one World each); seats not taken by people are driven by
the NPC controller and scripted players. This module is where the controllers are
chosen (``game_server`` never imports ``npc_agent``).
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from game_server.controllers import SeatControllers
    from scenarios.loader import Scenario

from comity.commands._scenario_args import add_people_model_argument
from comity.commands._town_serve import add_town_arguments

__all__ = ["HELP", "add_arguments", "build_server", "parse_seats", "run", "seat_controllers", "server_limits"]

HELP = "run the game server"
DESCRIPTION = (
    "Run the websocket game server for a scenario. People connect with `comity client ws://HOST:PORT`; "
    "an NPC may connect as role npc. GET /healthz answers 200. SIGINT/SIGTERM shut down gracefully "
    "(every session log gets its footer)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity serve``'s options to ``parser``."""
    parser.add_argument("--scenario", default="elevator", help="scenario name or YAML path (default elevator)")
    parser.add_argument(
        "--town",
        nargs="?",
        const="harbour",
        default=None,
        metavar="TOWN.yaml",
        help="host one persistent town instead of per-encounter instances (default town: the shipped harbour); "
        "people join and leave at any time (docs/protocol.md, 'The town')",
    )
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8765, help="TCP port; 0 picks a free one (default 8765)")
    parser.add_argument("--log-dir", default="sessions", help="where session logs go (default sessions)")
    parser.add_argument("--no-logs", action="store_true", help="write no session logs")
    parser.add_argument("--tick-hz", type=float, default=None, help="ticks a second (default: the scenario's)")
    parser.add_argument(
        "--npc",
        default="pogsmdp",
        help="who drives the NPC seat: pogsmdp (default, as in comity play; compiled and solved on first "
        "use, then cached), pomdp, mdp, reactive, scripted, or remote (wait for `comity npc` to connect)",
    )
    parser.add_argument("--quiet", action="store_true", help="do not print joins, episodes and outcomes")
    parser.add_argument(
        "--seats",
        default="",
        metavar="SEAT=KIND,...",
        help="seat kinds, e.g. player_0=human,player_1=scripted (kinds: human, npc, remote, scripted); "
        "unnamed seats: the NPC seat per --npc, the first person seat human, the rest scripted",
    )
    parser.add_argument(
        "--players",
        default="scripted:polite",
        metavar="P",
        help="the population of the scripted seats: a shipped one (polite, rude, hesitant, slow, noisy, "
        "brisk_hesitant; also as scripted:NAME) or a population.yaml (default scripted:polite)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the first instance (default 0)")
    parser.add_argument("--grace", type=float, default=30.0, help="seconds a dropped person's seat is held")
    parser.add_argument("--max-ticks", type=int, default=100_000, help="hard cap on an episode's ticks")
    parser.add_argument("--fsync-every", type=int, default=0, help="fsync session logs every N lines (0: never)")
    parser.add_argument(
        "--questionnaire",
        default="custom",
        metavar="NAME[,NAME]",
        help="instruments asked at the end: custom, godspeed, nasa_tlx or YAML paths (default custom)",
    )
    parser.add_argument(
        "--npc-secret",
        default=None,
        metavar="SECRET",
        help="the secret a remote NPC (comity npc --secret) must send to take the NPC seat "
        "(default: $COMITY_NPC_SECRET, else a new random one, printed at start)",
    )
    parser.add_argument(
        "--allow-npc-takeover",
        action="store_true",
        help="let any client take the NPC seat without the secret (only where no stranger can connect)",
    )
    parser.add_argument(
        "--max-instances-per-address",
        type=int,
        default=16,
        metavar="N",
        help="episodes one address may have waiting or running at once (0: no limit; default 16)",
    )
    parser.add_argument(
        "--hello-rate",
        type=float,
        default=2.0,
        metavar="R",
        help="hellos a second one address may send on average, 20 at once (0: no limit; default 2)",
    )
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="scenario parameter")
    add_people_model_argument(parser)
    parser.add_argument(
        "--start-on-action",
        action="store_true",
        help="an episode starts ticking only once every person seated has sent a first action "
        "(they see the scene first; comity play always does this)",
    )
    parser.add_argument(
        "--study",
        default=None,
        metavar="STUDY.yaml",
        help="run a study (conditions, counterbalancing, questionnaires; see docs/STUDY.md); "
        "its scenario, NPCs and overrides replace --scenario, --npc and --set",
    )
    add_town_arguments(parser)


def _error(msg: str) -> int:
    print(f"comity serve: error: {msg}", file=sys.stderr)
    return 2


def parse_seats(text: str, known: tuple[str, ...]) -> dict[str, str]:
    """``"player_0=human,player_1=scripted"`` -> ``{"player_0": "human", ...}``.

    Raises:
        ValueError: naming the bad entry if a seat is unknown or a kind is not one of
            human, npc, remote, scripted.
    """
    from game_server.instance import SeatKind

    out: dict[str, str] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        seat, sep, kind = part.partition("=")
        if not sep:
            raise ValueError(f"--seats: {part!r} is not SEAT=KIND")
        if seat not in known:
            raise ValueError(f"--seats: unknown seat {seat!r} (the scenario has: {', '.join(known)})")
        if kind not in {k.value for k in SeatKind}:
            raise ValueError(f"--seats: unknown kind {kind!r} for {seat} (kinds: human, npc, remote, scripted)")
        out[seat] = kind
    return out


def seat_controllers(npc: str, people: str = "scripted:polite", scenario: Scenario | None = None) -> SeatControllers:
    """Who drives the seats no client holds, for the server (validated, and prepared now).

    Args:
        npc: who drives the NPC seat: ``scripted`` (the seat's scripted convention, polite
            preset), a scripted preset (``scripted:rude``), ``remote`` (no local
            controller: an NPC connects with role npc) or an NPC controller name of
            :mod:`npc_agent.factory` (``pogsmdp``, ``pomdp``, ``mdp``, ``reactive``, with
            options such as ``pogsmdp:time_limit=3``).
        people: the population of the seats no person takes (a shipped name,
            ``scripted:NAME`` or a population file).
        scenario: the loaded scenario (needed by the policy kinds, which compile and
            solve it here, before the server starts).

    Returns:
        The :class:`~game_server.controllers.SeatControllers` (one controller of each
        name has been built, so a bad name fails here and a policy is solved before
        the first instance needs it).

    Raises:
        ValueError: if ``npc`` or ``people`` is not a known controller, or a policy NPC
            has no scenario.
        planner.core.errors.ModelError: if compiling or solving fails.
    """
    from game_server.controllers import SeatControllers
    from npc_agent.controller import KINDS

    if npc == "scripted":
        npc = "scripted:polite"
    kind = npc.partition(":")[0]
    if npc != "remote" and kind not in (*KINDS, "scripted"):
        raise ValueError(f"--npc: unknown NPC controller {npc!r} (one of: {', '.join(KINDS)}, scripted, remote)")
    if kind in KINDS and kind != "reactive" and scenario is None:
        raise ValueError(f"--npc {npc}: a policy NPC needs its scenario")
    out = SeatControllers(None if npc == "remote" else npc, people, scenario)
    out.build("probe", "person")  # validates the population
    if out.npc is not None:
        if kind in KINDS:
            print(f"comity: preparing the {npc} NPC (compile and solve, cached)...", file=sys.stderr)
        seat = "probe"
        if scenario is not None and scenario.world is not None:
            seat = next((s for s, st in scenario.world.seats.items() if st.role == "npc"), seat)
        out.build(seat, "npc")  # validates the name and prepares the policy (kept for the instances)
    return out


def check_server_numbers(port: int, tick_hz: float | None, grace: float = 30.0, max_ticks: int = 100_000) -> None:
    """Check the server's numeric options.

    Raises:
        ValueError: naming the option, if the port is outside 0-65535, the tick rate is not a
            positive finite number, the grace period is negative or the tick cap below 1.
    """
    if not 0 <= port <= 65535:
        raise ValueError(f"--port {port}: out of range (0-65535; 0 picks a free port)")
    if tick_hz is not None and not (math.isfinite(tick_hz) and tick_hz > 0):
        raise ValueError(f"--tick-hz {tick_hz:g}: must be a positive number of ticks a second")
    if not (math.isfinite(grace) and grace >= 0):
        raise ValueError(f"--grace {grace:g}: must be zero or more seconds")
    if max_ticks < 1:
        raise ValueError(f"--max-ticks {max_ticks}: must be at least 1")


def _instruments(names: str) -> list[Any]:
    from game_server.questionnaires import load_instrument

    return [load_instrument(n.strip()) for n in names.split(",") if n.strip()]


def build_server(
    scenario: str = "elevator",
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    log_dir: str | None = "sessions",
    tick_hz: float | None = None,
    npc: str = "scripted",
    seats: str = "",
    seed: int = 0,
    grace: float = 30.0,
    max_ticks: int = 100_000,
    fsync_every: int = 0,
    overrides: dict[str, str] | None = None,
    questionnaire_timeout_s: float = 300.0,
    questionnaire: str = "custom",
    start_on_action: bool = False,
    players: str = "scripted:polite",
    broadcaster: Any = None,
    limits: dict[str, Any] | None = None,
    people_model: str | None = None,
) -> Any:
    """Load the scenario and build a :class:`~game_server.server.GameServer` (not started).

    ``players`` is the population of the scripted seats (:mod:`npc_agent.population_file`);
    its name and content hash go into every session log's ``conditions``. ``people_model``
    (a file) is applied to the scenario the NPC plans with; the world is the scenario's
    own, and the log header records the people model.

    Args:
        broadcaster: a state fan-out factory instead of the server's own (the load
            benchmark's naive one).
        limits: :class:`~game_server.server.ServerConfig` fields (``npc_secret``,
            ``allow_npc_takeover``, ``max_instances_per_address``, ``hello_rate`` ...).

    Raises:
        ScenarioError: if the scenario, the population file or the people model cannot be
            loaded, or the population or the people model does not fit the scenario.
        ValueError: for a scenario without a world, a bad ``seats``, ``npc`` or ``players``.
    """
    from game_server.instance import InstanceConfig, SeatKind
    from game_server.questionnaires import questionnaire_items
    from game_server.server import GameServer, ServerConfig
    from game_server.world import World
    from npc_agent.population_file import load_population, population_controller_name
    from scenarios.loader import load_scenario
    from scenarios.people_model import people_model_info

    check_server_numbers(port, tick_hz, grace, max_ticks)
    sc = load_scenario(scenario, overrides or {})
    if people_model:
        from scenarios.people_model import apply_people_model, load_people_model

        sc = apply_people_model(sc, load_people_model(people_model))
    if sc.world is None:
        raise ValueError(f"scenario {sc.name!r} has no map/world section: it cannot be played")
    population = load_population(players)
    population.check(sc.world)
    probe = World(sc.world, seed)
    seat_kinds = parse_seats(seats, tuple(probe.agent_ids))
    for agent in probe.agent_ids:
        if probe.roles[agent] == "npc" and agent not in seat_kinds:
            seat_kinds[agent] = "remote" if npc == "remote" else "npc"
    humans = any(seat_kinds.get(a, "human") == "human" for a in probe.agent_ids if probe.roles[a] == "person")
    config = InstanceConfig(
        scenario=sc.name,
        content_hash=sc.log_hash,
        tick_hz=float(tick_hz or sc.tick_hz),
        seats={k: SeatKind(v) for k, v in seat_kinds.items()},
        log_dir=log_dir,
        grace_s=grace,
        max_ticks=max_ticks,
        conditions={
            "npc": npc,
            "seats": seat_kinds,
            "overrides": dict(overrides or {}),
            "world_tick_hz": sc.tick_hz,
            "questionnaire": questionnaire,
            "players": players,
            "population": {"name": population.name, "file": population.file, "content_hash": population.content_hash},
            "people_model": people_model_info(sc, "people" if humans else players),
        },
        fsync_every=fsync_every,
        questionnaire_timeout_s=questionnaire_timeout_s,
        broadcaster=broadcaster,
        questionnaire=questionnaire_items(_instruments(questionnaire)),
        start_on_action=start_on_action,
    )
    world_spec = sc.world
    return GameServer(
        config,
        lambda s: World(world_spec, s),
        seat_controllers(npc, people=population_controller_name(players), scenario=sc),
        ServerConfig(host=host, port=port, **(limits or {})),
        seed=seed,
    )


def server_limits(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`~game_server.server.ServerConfig` limits from ``comity serve``'s options.

    The NPC secret is ``--npc-secret``, else ``$COMITY_NPC_SECRET``, else a new random one.

    Raises:
        ValueError: if the secret is not 16 to 128 of ``A-Za-z0-9_-`` or a limit is negative.
    """
    import os
    import re
    import secrets

    secret = args.npc_secret or os.environ.get("COMITY_NPC_SECRET") or secrets.token_urlsafe(18)
    if not re.fullmatch(r"[A-Za-z0-9_-]{16,128}", secret):
        raise ValueError("--npc-secret: use 16 to 128 characters from A-Z, a-z, 0-9, '_' and '-'")
    if args.max_instances_per_address < 0:
        raise ValueError(f"--max-instances-per-address: {args.max_instances_per_address} is negative")
    if args.hello_rate < 0:
        raise ValueError(f"--hello-rate: {args.hello_rate:g} is negative")
    return {
        "npc_secret": secret,
        "allow_npc_takeover": bool(args.allow_npc_takeover),
        "max_instances_per_address": args.max_instances_per_address,
        "hello_rate": args.hello_rate,
    }


def _npc_line(srv: Any) -> str:
    """The console line that gives the operator the NPC secret."""
    if srv.config.allow_npc_takeover:
        return "comity serve: any client may take the NPC seat (--allow-npc-takeover)"
    return f"comity serve: NPC secret {srv.config.npc_secret} (comity npc URL --secret SECRET)"


def _run_study(args: argparse.Namespace) -> int:
    """``comity serve --study STUDY.yaml`` (the study logic lives in :mod:`game_server.study`)."""
    from game_server.study import StudyError, build_study_server
    from planner.core.errors import PlannerError
    from scenarios.errors import ScenarioError

    try:
        check_server_numbers(args.port, args.tick_hz, args.grace, args.max_ticks)
        server = build_study_server(
            args.study,
            seat_controllers,
            host=args.host,
            port=args.port,
            log_dir=None if args.no_logs else args.log_dir,
            tick_hz=args.tick_hz,
            grace=args.grace,
            max_ticks=args.max_ticks,
            fsync_every=args.fsync_every,
            limits=server_limits(args),
        )
    except (StudyError, ScenarioError, PlannerError, ValueError) as exc:
        return _error(str(exc))
    study = server.lobby.study.study
    msg = f"comity serve: study {study.name} ({study.design}, {len(study.conditions)} conditions)"

    def ready(srv: Any) -> None:
        print(f"{msg} on ws://{args.host}:{srv.port}", file=sys.stderr)
        print(_npc_line(srv), file=sys.stderr)

    return _serve(server, ready, quiet=args.quiet)


def _run_town(args: argparse.Namespace) -> int:
    """``comity serve --town [TOWN.yaml]``: one persistent town."""
    from comity.commands._town_serve import build_town_server, parse_npc_kinds, parse_view
    from planner.core.errors import PlannerError
    from scenarios.errors import ScenarioError

    try:
        server = build_town_server(
            args.town,
            host=args.host,
            port=args.port,
            log_dir=None if args.no_logs else args.log_dir,
            tick_hz=args.tick_hz,
            seed=args.seed,
            extras=args.players,
            view=parse_view(args.view),
            near_radius=args.near_radius,
            chat_radius=args.chat_radius,
            grace=args.grace,
            max_people_per_address=args.max_people_per_address,
            fsync_every=args.fsync_every,
            limits=server_limits(args),
            tick_trace=args.tick_trace,
            kinds=parse_npc_kinds(args.npc_kinds),
        )
    except (ScenarioError, PlannerError, ValueError) as exc:
        return _error(str(exc))

    def ready(srv: Any) -> None:
        where = f", logging to {srv.host.run_dir}/" if srv.host.run_dir else ""
        print(
            f"comity serve: town {srv.host.town.town.name} on ws://{args.host}:{srv.port} "
            f"({srv.host.tick_hz:g} ticks a second{where})",
            file=sys.stderr,
        )
        print(_npc_line(srv), file=sys.stderr)
        for npc in sorted(a.id for a in srv.host.town.agents.values() if a.client):
            print(  # how to hold each town NPC of a client kind from another process
                f"comity serve: town NPC {npc} waits for a client: comity npc ws://{args.host}:{srv.port} --town "
                f"--name {npc} --policy pogsmdp --secret SECRET (or comity client ... --role npc --name {npc})",
                file=sys.stderr,
            )

    return _serve(server, ready, quiet=args.quiet)


def _serve(server: Any, ready: Callable[[Any], None], *, quiet: bool = False) -> int:
    """Run the server until SIGINT/SIGTERM; 2 if it cannot listen (only that is reported as such).

    Unless ``quiet``, the console prints joins, episode starts and outcomes (:class:`ServeConsole`).
    """
    from game_server.server import ListenError, run_server

    if not quiet:
        from comity.commands._serve_console import ServeConsole
        from comity.commands._town_serve import town_console

        if hasattr(server, "host"):  # a town server
            server.host.watch = town_console()
        else:
            server.lobby.watch = ServeConsole()

    try:
        asyncio.run(run_server(server, ready=ready))
    except ListenError as exc:
        return _error(str(exc))
    return 0


def run(args: argparse.Namespace, *, broadcaster: Any = None) -> int:
    """Run ``comity serve`` until SIGINT/SIGTERM. Returns 0, or 2 on bad input.

    Args:
        args: the parsed options.
        broadcaster: a state fan-out factory instead of the server's own (the load
            benchmark's naive one, ``bench/naive_broadcast.py``).
    """
    from comity.commands._scenario_args import ScenarioArgumentError, parse_overrides
    from planner.core.errors import PlannerError
    from scenarios.errors import ScenarioError

    try:
        overrides = parse_overrides(args.set)
    except ScenarioArgumentError as exc:
        return _error(str(exc))
    if args.study:
        return _run_study(args)
    if args.town:
        return _run_town(args)
    try:
        server = build_server(
            args.scenario,
            host=args.host,
            port=args.port,
            log_dir=None if args.no_logs else args.log_dir,
            tick_hz=args.tick_hz,
            npc=args.npc,
            seats=args.seats,
            seed=args.seed,
            grace=args.grace,
            max_ticks=args.max_ticks,
            fsync_every=args.fsync_every,
            overrides=overrides,
            questionnaire=args.questionnaire,
            start_on_action=args.start_on_action,
            players=args.players,
            broadcaster=broadcaster,
            limits=server_limits(args),
            people_model=args.people_model,
        )
    except (ScenarioError, PlannerError, ValueError) as exc:
        return _error(str(exc))

    def ready(srv: Any) -> None:
        print(
            f"comity serve: listening on ws://{args.host}:{srv.port} (scenario {args.scenario}, NPC {args.npc})",
            file=sys.stderr,
        )
        print(_npc_line(srv), file=sys.stderr)

    return _serve(server, ready, quiet=args.quiet)
