"""Helpers for the server tests: a real GameServer on loopback with the real World."""

from __future__ import annotations

import asyncio
import contextlib
import functools
import json
import os
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from websockets.asyncio.client import ClientConnection, connect

from game_server.controllers import SeatControllers
from game_server.instance import InstanceConfig, SeatKind
from game_server.server import GameServer, ServerConfig

#: The one timeout of the asyncio tests, in seconds; scale it on slow machines.
TIMEOUT = float(os.environ.get("COMITY_TEST_TIMEOUT", "10"))
SCENARIO = "elevator"
#: The NPC secret of every test server (a hello with role npc must carry it).
NPC_SECRET = "test-npc-secret-0123456789"


#: The door stays open long enough for the tests; episodes then end at the world's ``max_seconds``.
OVERRIDES = {"door_time": "25 s"}


@functools.lru_cache(maxsize=4)
def _load(scenario: str, overrides: tuple[tuple[str, str], ...]) -> Any:
    from scenarios.loader import load_scenario

    return load_scenario(scenario, dict(overrides))


def world_factory(
    scenario: str = SCENARIO, overrides: dict[str, str] | None = None
) -> tuple[Callable[[int], Any], Any]:
    """``(make_world, scenario)`` for the real World of a shipped scenario."""
    from game_server.world import World

    sc = _load(scenario, tuple(sorted((OVERRIDES if overrides is None else overrides).items())))
    return (lambda seed: World(sc.world, seed)), sc


def scripted_controllers() -> SeatControllers:
    """The command layer's seat controllers (npc_agent's scripted players when installed)."""
    from comity.commands.serve import seat_controllers

    return seat_controllers("scripted")


@contextlib.asynccontextmanager
async def running_server(
    tmp_path: Path,
    *,
    tick_hz: float = 50.0,
    max_ticks: int = 10_000,
    seats: dict[str, str] | None = None,
    controllers: SeatControllers | None = None,
    overrides: dict[str, str] | None = None,
    questionnaire: tuple[dict[str, Any], ...] | None = None,
    start_on_action: bool = False,
    **server_kw: Any,
) -> AsyncIterator[GameServer]:
    """A started server on a free loopback port, logging to ``tmp_path/logs``; stopped on exit."""
    make_world, sc = world_factory(overrides=overrides)
    config = InstanceConfig(
        scenario=sc.name,
        content_hash=sc.content_hash,
        conditions={"overrides": dict(OVERRIDES)},  # so replay can rebuild the same scenario
        tick_hz=tick_hz,
        seats={k: SeatKind(v) for k, v in (seats or {}).items()},
        log_dir=str(tmp_path / "logs"),
        max_ticks=max_ticks,
        questionnaire_timeout_s=TIMEOUT,
        grace_s=server_kw.pop("grace_s", 30.0),
        start_on_action=start_on_action,
        **({} if questionnaire is None else {"questionnaire": questionnaire}),
    )
    server = GameServer(
        config,
        make_world,
        controllers if controllers is not None else scripted_controllers(),
        ServerConfig(port=0, **{"npc_secret": NPC_SECRET, **server_kw}),
    )
    await server.start()
    try:
        yield server
    finally:
        await server.stop()


def url(server: GameServer) -> str:
    return f"ws://127.0.0.1:{server.port}"


async def recv_json(ws: ClientConnection) -> dict[str, Any]:
    return json.loads(await asyncio.wait_for(ws.recv(), TIMEOUT))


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


async def join(server: GameServer, name: str = "ann", **hello: Any) -> tuple[ClientConnection, dict[str, Any]]:
    """Connect and say hello; returns the connection and the welcome."""
    ws = await connect(url(server))
    await send(ws, type="hello", name=name, **hello)
    welcome = await recv_until(ws, lambda m: m["type"] in ("welcome", "error"))
    return ws, welcome


def run(coro: Any) -> Any:
    """Run a test coroutine with the global timeout."""
    return asyncio.run(asyncio.wait_for(coro, 6 * TIMEOUT))


async def play_logged_episode(log_dir: Path, *, max_ticks: int = 40, seed: int = 3) -> Path:
    """One real server episode (scripted NPC, a person sending moves and chat), answered; its log.

    The server is ``comity serve``'s own (``build_server``), at 100 Hz, logging to ``log_dir``.
    """
    from websockets.exceptions import ConnectionClosed

    from comity.commands.serve import build_server

    server = build_server(
        "elevator",
        port=0,
        log_dir=str(log_dir),
        tick_hz=100.0,
        seed=seed,
        max_ticks=max_ticks,
        overrides=dict(OVERRIDES),
        questionnaire_timeout_s=TIMEOUT,
    )
    await server.start()
    try:
        ws, _welcome = await join(server, "ann")
        await send(ws, type="say", text="after you")
        for move in ("north", "west", "east", "south") * 3:
            await send(ws, type="act", action=move)
            await asyncio.sleep(0.015)
        end = await recv_until(ws, lambda m: m["type"] == "episode_end")
        for q in end["questionnaire"]:
            await send(ws, type="answer", item=q["item"], value=q["min"])
        with contextlib.suppress(ConnectionClosed, TimeoutError):
            while True:
                await asyncio.wait_for(ws.recv(), TIMEOUT)
    finally:
        await server.stop()
    return next(log_dir.glob("*.jsonl"))
