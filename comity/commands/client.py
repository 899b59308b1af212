"""``comity client ws://HOST:PORT``: play in the terminal (curses, or ``--plain`` lines)."""

from __future__ import annotations

import argparse
import asyncio
import getpass
import os
import sys

__all__ = ["HELP", "add_arguments", "run", "run_client"]

HELP = "play in the terminal"
DESCRIPTION = (
    "Connect to a Comity server and play: arrows/WASD/hjkl move, . waits, e interacts, t talks, ? helps, "
    "q quits. --plain reads commands from stdin and prints state lines (for screen readers and scripts)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity client``'s options to ``parser``."""
    parser.add_argument("url", metavar="ws://HOST:PORT", help="the server")
    parser.add_argument("--name", default=None, help="your display name (default: your login)")
    parser.add_argument("--plain", action="store_true", help="line mode: commands on stdin, state lines out")
    parser.add_argument("--role", choices=("player", "npc", "observer"), default="player", help="default player")
    parser.add_argument("--instance", default=None, help="join this instance")
    parser.add_argument(
        "--secret",
        default=None,
        help="the server's NPC secret, printed by comity serve, to play the NPC with --role npc "
        "(default: $COMITY_NPC_SECRET)",
    )


def _default_name() -> str:
    try:
        return (getpass.getuser() or "player")[:32]
    except Exception:
        return "player"


def run_client(
    url: str,
    name: str,
    *,
    plain: bool,
    role: str = "player",
    instance: str | None = None,
    offer_again: bool = False,
    secret: str | None = None,
) -> int:
    """Run the client until the episode is over (or the user quits); returns the exit code.

    Args:
        url: the server.
        name: the display name.
        plain: line mode (also used when stdin or stdout is not a terminal).
        role: ``player``, ``npc`` or ``observer``.
        instance: the instance to join, if any.
        offer_again: at the end of an episode, offer another one; each is a fresh
            ``hello`` (the lobby opens a new instance) until the person quits.
        secret: the server's NPC secret (for role ``npc``).

    Returns:
        0 after a normal end, 1 if the connection was lost.
    """
    from human_client.connection import Connection

    while True:
        conn = Connection(url, name, role, instance, secret=secret)  # type: ignore[arg-type]
        if plain or not sys.stdout.isatty() or not sys.stdin.isatty():
            from human_client.plain import run_plain

            code = asyncio.run(run_plain(conn, offer_again=offer_again))
        else:
            from human_client.app import run_curses

            code = run_curses(conn, offer_again=offer_again)
        if code != 0:
            print(f"comity client: error: {conn.detail or 'the connection was lost'}", file=sys.stderr)
            return code
        if not conn.again:
            return 0
        instance = None  # the next episode is wherever the lobby puts it


def run(args: argparse.Namespace) -> int:
    """Run ``comity client``. Returns 0, 1 if the connection was lost, 2 on bad input."""
    from human_client.connection import url_problem

    problem = url_problem(args.url)
    if problem is not None:
        print(f"comity client: error: {problem}", file=sys.stderr)
        return 2
    name = (args.name if args.name is not None else _default_name()).strip()
    if not name or len(name) > 32 or not name.isprintable():
        print("comity client: error: --name must be 1 to 32 printable characters", file=sys.stderr)
        return 2
    secret = args.secret or os.environ.get("COMITY_NPC_SECRET") or None
    return run_client(args.url, name, plain=args.plain, role=args.role, instance=args.instance, secret=secret)
