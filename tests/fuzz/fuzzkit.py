"""Helpers of the fuzzing suite: a server on its own thread, an honest player beside the
fuzzer, and a log handler that fails the run on any traceback.

The server runs on a background thread with its own event loop (so that each
hypothesis example can use ``asyncio.run``); the honest player is a real websocket
client on a third thread that acts every tick and records when each state arrives.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "game_server"))

from serverkit import TIMEOUT, running_server  # noqa: E402
from websockets.asyncio.client import connect  # noqa: E402
from websockets.exceptions import ConnectionClosed  # noqa: E402

__all__ = ["HonestPlayer", "ServerThread", "TIMEOUT", "Tracebacks", "no_tracebacks"]


class ServerThread:
    """A test server (``serverkit.running_server``) on its own thread and loop.

    Args:
        tmp_path: where its logs go.
        server_kw: options for ``running_server``.
    """

    def __init__(self, tmp_path: Path, **server_kw: Any) -> None:
        self.tmp_path = tmp_path
        self.server_kw = server_kw
        self.loop = asyncio.new_event_loop()
        self.server: Any = None
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self.thread = threading.Thread(target=self._main, name="fuzz-server", daemon=True)

    def _main(self) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self.loop.run_until_complete(self._serve())
        except BaseException as exc:  # reported by start()
            self._error = exc
            self._ready.set()

    async def _serve(self) -> None:
        self._stop = asyncio.Event()
        async with running_server(self.tmp_path, **self.server_kw) as server:
            self.server = server
            self._ready.set()
            await self._stop.wait()

    def start(self) -> Any:
        """Start the thread; returns the server once it listens."""
        self.thread.start()
        self._ready.wait(6 * TIMEOUT)
        if self._error is not None:
            raise self._error
        return self.server

    def call(self, fn: Any) -> Any:
        """Run ``fn()`` on the server's loop and return its result (to read server state safely)."""
        done = threading.Event()
        out: dict[str, Any] = {}

        def run() -> None:
            try:
                out["v"] = fn()
            finally:
                done.set()

        self.loop.call_soon_threadsafe(run)
        done.wait(TIMEOUT)
        return out.get("v")

    def stop(self) -> None:
        """Stop the server (every footer written) and join the thread."""
        if self._stop is not None:
            self.loop.call_soon_threadsafe(self._stop.set)
        self.thread.join(6 * TIMEOUT)


class HonestPlayer:
    """A real client that plays by the rules beside the fuzzer and times its states.

    Args:
        url: the server.
        name: its display name.
    """

    def __init__(self, url: str, name: str = "honest") -> None:
        self.url = url
        self.name = name
        #: state arrival times (monotonic), one list per episode
        self.episodes: list[list[float]] = []
        #: episodes played to their end
        self.finished = 0
        self.ticks: list[int] = []
        self.errors: list[dict[str, Any]] = []
        self.welcome: dict[str, Any] | None = None
        self.closed: tuple[int | None, str | None] | None = None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=lambda: asyncio.run(self._play()), name="honest", daemon=True)

    async def _play(self) -> None:
        """Play episode after episode (a new hello when one ends) until stopped."""
        while not self._stop.is_set():
            if not await self._episode():
                await asyncio.sleep(0.5)  # refused (a limit the fuzzer hit): try again

    async def _episode(self) -> bool:
        moves = ("north", "west", "east", "south")
        self.episodes.append([])
        async with connect(self.url) as ws:
            await ws.send(json.dumps({"type": "hello", "name": self.name}))
            i = 0
            while not self._stop.is_set():
                try:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), 0.5))
                except TimeoutError:
                    continue
                except ConnectionClosed:
                    self.closed = (ws.close_code, ws.close_reason)
                    return True
                if msg["type"] == "welcome":
                    self.welcome = msg
                elif msg["type"] == "state":
                    self.episodes[-1].append(time.monotonic())
                    self.ticks.append(int(msg["tick"]))
                    i += 1
                    if i % 3 == 0:  # a person acts now and then, well under the rate limit
                        await ws.send(json.dumps({"type": "act", "action": moves[(i // 3) % 4]}))
                elif msg["type"] == "error":
                    self.errors.append(msg)
                    if self.welcome is None or msg.get("code") in ("rate_limited", "too_many_instances"):
                        return False
                elif msg["type"] == "episode_end":
                    self.finished += 1
                    with contextlib.suppress(ConnectionClosed):
                        await ws.send('{"type":"bye"}')
                    return True
            with contextlib.suppress(ConnectionClosed):
                await ws.send('{"type":"bye"}')
        return True

    def start(self) -> None:
        """Connect and play on a thread of its own."""
        self.thread.start()

    def stop(self) -> None:
        """Say bye and join the thread."""
        self._stop.set()
        self.thread.join(2 * TIMEOUT)

    def worst_gap(self, since: float) -> float:
        """The longest wait between two states of one episode after ``since`` (monotonic seconds)."""
        gaps = [b - a for times in self.episodes for a, b in zip(times, times[1:], strict=False) if a >= since]
        return max(gaps, default=float("inf"))

    def rate(self, since: float, until: float) -> float:
        """States received a second of episode time between ``since`` and ``until``."""
        n, span = 0, 0.0
        for times in self.episodes:
            inside = [t for t in times if since <= t <= until]
            if len(inside) > 1:
                n += len(inside) - 1
                span += inside[-1] - inside[0]
        return n / span if span > 0 else 0.0


class Tracebacks(logging.Handler):
    """Collects every log record that carries an exception (a traceback printed by the server)."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info is not None:
            self.records.append(record)


@contextlib.contextmanager
def no_tracebacks() -> Iterator[Tracebacks]:
    """Collect tracebacks logged by ``comity.*`` and ``websockets.*`` (the caller asserts there are none)."""
    handler = Tracebacks()
    loggers = [logging.getLogger(n) for n in ("comity", "websockets", "asyncio")]
    for lg in loggers:
        lg.addHandler(handler)
    try:
        yield handler
    finally:
        for lg in loggers:
            lg.removeHandler(handler)
