"""``comity play``: a local server with an NPC, and the client attached to it.

The server runs in a background thread with its own event loop on a free port of
127.0.0.1; the client runs in this terminal. Each episode waits for the person's
first key (``start_on_action``), so nothing moves before they have read the screen;
after it (and its questionnaire) they may play another (``n``, a new instance of the
same server) or quit. When the client ends, the server is shut down gracefully
(every session log gets its footer).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import threading
from typing import Any

from comity.commands._scenario_args import add_people_model_argument
from comity.commands._town_serve import add_npc_kinds_argument

__all__ = ["HELP", "LocalServer", "add_arguments", "run"]

HELP = "start a local server with an NPC and attach the client"
DESCRIPTION = (
    "Play a scenario against the NPC on this machine: starts a server on a free local port "
    "and opens the terminal client. The session is logged under --log-dir."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity play``'s options to ``parser``."""
    parser.add_argument("--scenario", default="elevator", help="scenario name or YAML path (default elevator)")
    parser.add_argument(
        "--town",
        nargs="?",
        const="harbour",
        default=None,
        metavar="TOWN.yaml",
        help="walk a local town instead (default town: the shipped harbour); logged under --log-dir",
    )
    add_npc_kinds_argument(parser)
    parser.add_argument("--name", default=None, help="your display name (default: your login)")
    parser.add_argument(
        "--npc",
        default="pogsmdp",
        help="who drives the NPC: pogsmdp (default; compiled and solved on first use, then cached), "
        "pomdp, mdp, reactive, scripted",
    )
    parser.add_argument("--log-dir", default="sessions", help="where the session log goes (default sessions)")
    parser.add_argument("--tick-hz", type=float, default=None, help="ticks a second (default: the scenario's)")
    parser.add_argument("--seed", type=int, default=None, help="world seed (default: random)")
    parser.add_argument("--plain", action="store_true", help="line-mode client")
    add_people_model_argument(parser)


class LocalServer:
    """A game server on a background thread, on a free port of 127.0.0.1.

    Args:
        server: a built :class:`~game_server.server.GameServer` (port 0).
    """

    def __init__(self, server: Any) -> None:
        self.server = server
        self.loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self.thread = threading.Thread(target=self._main, name="comity-server", daemon=True)

    def _main(self) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self.loop.run_until_complete(self.server.start())
        except BaseException as exc:  # reported by start()
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self.loop.run_forever()
        self.loop.run_until_complete(self.server.stop())
        self.loop.close()

    def start(self) -> int:
        """Start the thread; returns the port once listening.

        Raises:
            OSError: if the server cannot listen.
        """
        self.thread.start()
        self._ready.wait(30)
        if self._error is not None:
            raise self._error
        return int(self.server.port)

    def stop(self) -> None:
        """Shut the server down gracefully and join the thread."""
        if self.thread.is_alive():
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(10)


def _start_local(server: Any) -> tuple[LocalServer, int] | None:
    """Start ``server`` on a thread; ``(the local server, its port)``, or ``None`` (said) if it cannot listen."""
    local = LocalServer(server)
    try:
        return local, local.start()
    except OSError as exc:
        print(f"comity play: error: cannot start the local server: {exc}", file=sys.stderr)
        return None


def _play_town(args: argparse.Namespace, seed: int) -> int:
    """``comity play --town``: a local town server and the client in it."""
    from comity.commands._town_serve import build_town_server, parse_npc_kinds
    from comity.commands.client import _default_name, run_client
    from planner.core.errors import PlannerError
    from scenarios.errors import ScenarioError

    try:
        server = build_town_server(
            args.town,
            port=0,
            log_dir=args.log_dir,
            tick_hz=args.tick_hz,
            seed=seed,
            limits={"hello_rate": 0},
            kinds=parse_npc_kinds(args.npc_kinds),
        )
    except (ScenarioError, PlannerError, ValueError) as exc:
        print(f"comity play: error: {exc}", file=sys.stderr)
        return 2
    started = _start_local(server)
    if started is None:
        return 2
    local, port = started
    print(f"comity play: town {args.town} on ws://127.0.0.1:{port}, logging to {server.host.run_dir}/", file=sys.stderr)
    try:
        return run_client(
            f"ws://127.0.0.1:{port}", (args.name or _default_name()).strip()[:32] or "player", plain=args.plain
        )
    finally:
        local.stop()
        if server.host.run_dir is not None:
            print(f"comity play: town log {server.host.run_dir / 'town.jsonl'}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Run ``comity play``. Returns the client's exit code, or 2 on bad input."""
    import secrets

    from comity.commands.client import _default_name, run_client
    from comity.commands.serve import build_server
    from planner.core.errors import PlannerError
    from scenarios.errors import ScenarioError

    seed = args.seed if args.seed is not None else secrets.randbelow(2**31)
    if args.town:
        return _play_town(args, seed)

    def build(npc: str) -> Any:
        return build_server(
            args.scenario,
            port=0,
            log_dir=args.log_dir,
            tick_hz=args.tick_hz,
            npc=npc,
            seed=seed,
            questionnaire_timeout_s=600.0,
            start_on_action=True,  # nothing moves before the person has read the screen and pressed a key
            people_model=args.people_model,
        )

    try:
        try:
            server = build(args.npc)
        except PlannerError as exc:  # the policy NPC could not be prepared: play against the scripted one
            print(f"comity play: warning: the {args.npc} NPC is unavailable ({exc}); using scripted", file=sys.stderr)
            server = build("scripted")
    except (ScenarioError, PlannerError, ValueError) as exc:
        print(f"comity play: error: {exc}", file=sys.stderr)
        return 2
    started = _start_local(server)
    if started is None:
        return 2
    local, port = started
    from game_server.server import tune_gc

    tune_gc()  # no collector pauses in the ticks (see game_server.server.tune_gc)
    print(f"comity play: server on ws://127.0.0.1:{port}, logging to {args.log_dir}/", file=sys.stderr)
    try:
        return run_client(
            f"ws://127.0.0.1:{port}",
            (args.name or _default_name()).strip()[:32] or "player",
            plain=args.plain,
            offer_again=True,
        )
    finally:
        local.stop()
        logs = sorted(p for i in server.lobby.instances.values() if i.log is not None for p in [i.log.path])
        for p in logs:
            print(f"comity play: session log {p}", file=sys.stderr)
