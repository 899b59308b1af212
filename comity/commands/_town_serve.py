"""``comity serve --town`` and ``comity play --town``: build a town server (one persistent town).

:func:`build_town_server` loads the town file, builds its :class:`TownWorld`, the host
that ticks it for connected people (:class:`game_server.town.host.TownHost`) and the
websocket server around it (:class:`game_server.town.server.TownServer`).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, TextIO

__all__ = [
    "add_npc_kinds_argument",
    "add_town_arguments",
    "build_town_server",
    "parse_npc_kinds",
    "parse_view",
    "town_console",
]


def add_town_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of a town server (beside ``--town`` itself)."""
    g = parser.add_argument_group("town (with --town)")
    g.add_argument("--view", default="61x21", metavar="WxH", help="each person's viewport in cells (default 61x21)")
    g.add_argument(
        "--near-radius", type=int, default=8, metavar="R", help="who is listed as near, in cells (default 8)"
    )
    g.add_argument("--chat-radius", type=int, default=8, metavar="R", help="who hears a say, in cells (default 8)")
    g.add_argument(
        "--max-people-per-address",
        type=int,
        default=16,
        metavar="N",
        help="people one address may have in the town at once (0: no limit; default 16)",
    )
    add_npc_kinds_argument(g)
    g.add_argument(
        "--tick-trace",
        default=None,
        metavar="FILE",
        help="append each town tick's start time and lateness to FILE (for bench/town_load.py)",
    )


def add_npc_kinds_argument(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """The ``--npc-kinds ID=KIND,...`` option (``comity serve --town``, ``comity play --town``)."""
    parser.add_argument(
        "--npc-kinds",
        default=None,
        metavar="ID=KIND,...",
        help="replace town NPCs' kinds (a study): pogsmdp, pomdp, mdp, reactive, scripted:..., or a client kind "
        "(person, remote, client) that a connection holds: comity client --role npc --secret S --name ID; "
        "a kind may carry plan options (baker=pogsmdp:time_limit=5,precision=0.1)",
    )


def parse_npc_kinds(text: str | None) -> dict[str, str]:
    """``"courier=remote,baker=mdp"`` -> ``{"courier": "remote", "baker": "mdp"}`` (``None``: none).

    A kind may carry plan options as elsewhere (``baker=pogsmdp:time_limit=5,precision=0.1``):
    an entry whose key is a plan option belongs to the kind before it.

    Raises:
        ValueError: naming ``--npc-kinds`` for an entry that is not ``ID=KIND``.
    """
    from dataclasses import fields

    from npc_agent.controller import PlanOptions

    options = {f.name for f in fields(PlanOptions)}
    out: dict[str, str] = {}
    last: str | None = None
    for part in (text or "").split(","):
        if not part.strip():
            continue
        npc, sep, kind = part.partition("=")
        npc, kind = npc.strip(), kind.strip()
        if not sep or not npc or not kind:
            raise ValueError(f"--npc-kinds {text!r}: use ID=KIND,ID=KIND (e.g. courier=remote,baker=mdp)")
        if npc in options and last is not None and ":" in out[last]:
            out[last] += f",{npc}={kind}"
            continue
        out[npc] = kind
        last = npc
    return out


def parse_view(text: str) -> tuple[int, int]:
    """``"61x21"`` -> ``(61, 21)``.

    Raises:
        ValueError: naming ``--view`` unless it is two positive integers joined by ``x``.
    """
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit() or int(w) < 1 or int(h) < 1 or int(w) > 255 or int(h) > 255:
        raise ValueError(f"--view {text!r}: use WIDTHxHEIGHT, each 1 to 255 cells (e.g. 61x21)")
    return int(w), int(h)


def build_town_server(
    town: str = "harbour",
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    log_dir: str | None = "sessions",
    tick_hz: float | None = None,
    seed: int = 0,
    extras: str = "scripted:polite",
    view: tuple[int, int] = (61, 21),
    near_radius: int = 8,
    chat_radius: int = 8,
    grace: float = 10.0,
    max_people_per_address: int = 16,
    fsync_every: int = 0,
    limits: dict[str, Any] | None = None,
    tick_trace: str | None = None,
    kinds: dict[str, str] | None = None,
) -> Any:
    """Load a town and build its :class:`~game_server.town.server.TownServer` (not started).

    Args:
        town: a shipped town's name or a town file.
        tick_hz: town ticks a second on the wall clock (default: the town's ``tick_hz``).
        extras: who plays the seats of an occurrence nobody in the town takes.
        limits: :class:`~game_server.server.ServerConfig` fields (``npc_secret``, ``hello_rate`` ...).
        kinds: town NPC id -> kind, replacing the town file's (``TownWorld(kinds=)``); an NPC of
            a client kind is held by a connection that joins as an NPC with its id as name.

    Raises:
        ScenarioError: if the town file (or a zone's scenario) is wrong.
        ValueError: for a bad number (naming the option), an unknown extras controller or NPC
            (or an unknown kind) in ``kinds``.
    """
    from game_server.controllers import ControllerContext, build_controller
    from game_server.server import ServerConfig
    from game_server.town.host import TownHost, TownHostConfig
    from game_server.town.server import TownServer
    from game_server.town.world import TownError, TownWorld
    from scenarios.town import load_town

    if not 0 <= port <= 65535:
        raise ValueError(f"--port {port}: out of range (0-65535; 0 picks a free port)")
    if tick_hz is not None and not (math.isfinite(tick_hz) and tick_hz > 0):
        raise ValueError(f"--tick-hz {tick_hz:g}: must be a positive number of ticks a second")
    if not (math.isfinite(grace) and grace >= 0):
        raise ValueError(f"--grace {grace:g}: must be zero or more seconds")
    for name, value in (("--near-radius", near_radius), ("--chat-radius", chat_radius)):
        if value < 0:
            raise ValueError(f"{name} {value}: must be zero or more cells")
    if max_people_per_address < 0:
        raise ValueError(f"--max-people-per-address: {max_people_per_address} is negative")
    spec = load_town(town)
    zone = next(iter(spec.zones.values()), None)
    if zone is not None:  # fail now, not at the first occurrence
        build_controller(extras, ControllerContext(next(iter(zone.scenario.world.seats)), zone.scenario))
    try:
        world = TownWorld(spec, seed, extras=extras, kinds=kinds)
    except TownError as exc:
        raise ValueError(f"--npc-kinds: {exc}") from None
    world.warm_up()  # every NPC kind's policy for every zone solved (or read from the cache) before the first tick
    config = TownHostConfig(
        tick_hz=tick_hz,
        view=view,
        near_radius=near_radius,
        chat_radius=chat_radius,
        grace_s=grace,
        max_people_per_address=max_people_per_address,
        log_dir=log_dir,
        fsync_every=fsync_every,
        seed=seed,
        tick_trace=tick_trace,
    )
    return TownServer(TownHost(world, config), ServerConfig(host=host, port=port, **(limits or {})))


def town_console(out: TextIO | None = None, prefix: str = "comity serve: ") -> Any:
    """A :attr:`TownHost.watch` callback printing joins, leaves and occurrences, one line each."""

    def watch(event: str, d: dict[str, Any]) -> None:
        stream = out or sys.stderr
        if event in ("joined", "left", "rejoined"):
            line = f"town: {d.get('name')} ({d.get('pid')}) {event}"
        elif event == "occurrence_started":
            cast = ", ".join(f"{p} as {s}" for p, s in d.get("cast", {}).items())
            line = f"town: {d.get('zone')} #{d.get('number')} started ({cast})"
        elif event == "occurrence_ended":
            line = f"town: {d.get('zone')} #{d.get('number')} ended ({d.get('reason')}); log {d.get('log')}"
        else:
            line = f"town: {event} {d}"
        print(prefix + line, file=stream, flush=True)

    return watch
