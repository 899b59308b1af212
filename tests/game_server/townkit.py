"""Helpers for the town server tests: the real town server (``comity serve --town``'s) on loopback."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from serverkit import NPC_SECRET, TIMEOUT
from websockets.asyncio.client import ClientConnection, connect


@contextlib.asynccontextmanager
async def running_town(tmp_path: Path | None, *, ticking: bool = True, **kw: Any) -> AsyncIterator[Any]:
    """A started town server (harbour, 50 ticks a second, its planning NPCs with small solves) on a free
    loopback port; stopped on exit. ``ticking=False``: it listens but its town steps only when the test
    calls ``server.host.tick()`` (lockstep: the run is a function of the seed and what clients send)."""
    from comity.commands._town_serve import build_town_server
    from game_server.server import GameServer
    from tests.conftest import quick_town_kinds

    limits = {"npc_secret": NPC_SECRET, **kw.pop("limits", {})}
    town = kw.pop("town", "harbour")
    server = build_town_server(
        town,
        port=0,
        log_dir=None if tmp_path is None else str(tmp_path / "logs"),
        tick_hz=kw.pop("tick_hz", 50.0),
        limits=limits,
        kinds={**quick_town_kinds(town), **kw.pop("kinds", {})},
        **kw,
    )
    if ticking:
        await server.start()
    else:
        await GameServer.start(server)  # the listener only: no tick task
    try:
        yield server
    finally:
        await server.stop()


def url(server: Any) -> str:
    return f"ws://127.0.0.1:{server.port}"


async def recv_until(ws: ClientConnection, pred: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
    """The first message satisfying ``pred`` (others are skipped)."""

    async def loop() -> dict[str, Any]:
        while True:
            msg = json.loads(await ws.recv())
            if pred(msg):
                return msg

    return await asyncio.wait_for(loop(), TIMEOUT)


async def send(ws: ClientConnection, **msg: Any) -> None:
    await ws.send(json.dumps(msg))


async def join(server: Any, name: str = "ann", **hello: Any) -> tuple[ClientConnection, dict[str, Any]]:
    """Connect and say hello; the connection and the town_welcome (or the error)."""
    ws = await connect(url(server))
    await send(ws, type="hello", name=name, **hello)
    welcome = await recv_until(ws, lambda m: m["type"] in ("town_welcome", "error"))
    return ws, welcome


async def state_of(ws: ClientConnection, pred: Callable[[dict[str, Any]], bool] = lambda m: True) -> dict[str, Any]:
    """The next ``town_state`` satisfying ``pred``."""
    return await recv_until(ws, lambda m: m["type"] == "town_state" and pred(m))


async def walk_to(
    server: Any, ws: ClientConnection, pid: str, cell: tuple[int, int], until: Callable[[dict], bool]
) -> dict:
    """Send the town's own shortest-path step towards ``cell`` after each state, until a state satisfies ``until``."""

    async def loop() -> dict[str, Any]:
        while True:
            st = await state_of(ws)
            if until(st):
                return st
            if server.host.town.people[pid].zone is None:
                action = server.host.town.step_toward(pid, cell)
                await send(ws, type="act", action=action.name.lower())

    return await asyncio.wait_for(loop(), 3 * TIMEOUT)
