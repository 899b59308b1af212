"""A websocket client that says hello, parses server messages and reconnects by itself.

After a dropped connection it reconnects with its token (so the server gives back
the same avatar), backing off between tries, until the server closes normally
(1000: the episode is over, or 1001 twice: the server went away), the user says
bye, or ``give_up_s`` passes without a successful connection.
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass
from typing import Final

from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidURI

from game_server import protocol

__all__ = ["Connection", "Status", "url_problem"]

_BACKOFF: Final = (0.1, 0.25, 0.5, 1.0, 2.0)
#: At most this many ``act`` messages a second (a held key repeats faster; the server
#: uses only the last action before each tick, and rate-limits floods).
MAX_ACTS_PER_S: Final = 12.0


def url_problem(url: str) -> str | None:
    """What is wrong with a server URL (scheme, host, port range), or ``None`` if it looks usable.

    Checked before connecting, so a typo is a clear error instead of a retry loop.
    """
    from urllib.parse import urlsplit

    if not url.startswith(("ws://", "wss://")):
        return f"{url!r} is not a ws:// or wss:// URL"
    parts = urlsplit(url)
    text = parts.netloc.rpartition("@")[2].rpartition("]")[2].rpartition(":")[2] if ":" in parts.netloc else ""
    try:
        port = parts.port
    except ValueError:  # a port that is not a number, or out of range
        if text.isdigit():
            return f"{url}: port {int(text)} is out of range (1-65535)"
        return f"{url}: bad port {text!r} (a number from 1 to 65535)"
    if not parts.hostname:
        return f"{url}: no host"
    if port is not None and not 1 <= port <= 65535:
        return f"{url}: port {port} is out of range (1-65535)"
    return None


@dataclass(frozen=True, slots=True)
class Status:
    """A change in the connection: ``connected``, ``reconnecting`` or ``closed`` (with why)."""

    kind: str
    detail: str = ""


class Connection:
    """A reconnecting client of the game server.

    Args:
        url: ``ws://host:port``.
        name: display name for hello.
        role: ``player``, ``npc`` or ``observer``.
        instance: an instance to join, if any.
        give_up_s: stop reconnecting after this long without a connection (a server
            never reached at all is given up after 3 tries).
        secret: the server's NPC secret (printed by ``comity serve``), sent with a
            first hello so a person may take the NPC seat with role ``npc``.

    Attributes:
        incoming: server messages (:data:`protocol.ServerMessage`) and :class:`Status` changes, in order.
        token: the token of the last welcome (used to reconnect).
    """

    def __init__(
        self,
        url: str,
        name: str,
        role: protocol.Role = "player",
        instance: str | None = None,
        *,
        give_up_s: float = 30.0,
        secret: str | None = None,
    ) -> None:
        self.url = url
        self.secret = secret
        self.name = name
        self.role = role
        self.instance = instance
        self.give_up_s = give_up_s
        self.token: str | None = None
        self.incoming: asyncio.Queue[protocol.ServerMessage | Status] = asyncio.Queue()
        self.ws: ClientConnection | None = None
        self._quit = False
        self.ended = False
        #: set by the UI when the person asked for another episode after this one (``comity play``)
        self.again = False
        self.detail = ""
        self._pending_act: str | None = None
        self._last_act = -1e9
        self._act_flush: asyncio.Task[None] | None = None
        self._joined = asyncio.Event()
        self._connecting: asyncio.Task[None] | None = None

    async def send(self, msg: protocol.ClientMessage, *, wait_s: float = 10.0) -> bool:
        """Send a message, waiting up to ``wait_s`` for a (re)connection; ``False`` if it was dropped."""
        if self.ws is None and not self._quit:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._joined.wait(), wait_s)
        ws = self.ws
        if ws is None:
            return False
        try:
            await ws.send(protocol.encode(msg))
            return True
        except ConnectionClosed:
            return False

    async def act(self, action: str) -> None:
        """Send an ``act``, coalescing bursts: within ``1 / MAX_ACTS_PER_S`` of the last one
        only the newest action is kept and sent when the interval is over."""
        loop = asyncio.get_running_loop()
        self._pending_act = action
        if self._act_flush is not None and not self._act_flush.done():
            return
        wait = self._last_act + 1.0 / MAX_ACTS_PER_S - loop.time()
        if wait <= 0:
            self._last_act = loop.time()
            self._pending_act = None
            await self.send(protocol.Act(action))
            return

        async def flush() -> None:
            await asyncio.sleep(wait)
            if self._pending_act is not None:
                self._last_act = loop.time()
                pending, self._pending_act = self._pending_act, None
                await self.send(protocol.Act(pending))

        self._act_flush = loop.create_task(flush())

    async def bye(self) -> None:
        """Say bye and stop (no reconnect); a connection still being opened is abandoned at once."""
        self._quit = True
        if self.ws is None and self._connecting is not None and not self._connecting.done():
            self._connecting.cancel()  # run() then reports ``closed`` without waiting for the timeout
            return
        await self.send(protocol.Bye(), wait_s=0)
        if self.ws is not None:
            with contextlib.suppress(Exception):
                await self.ws.close()

    async def run(self) -> None:
        """Connect, read until the end, reconnecting after drops. Always ends with a ``closed`` status.

        :meth:`bye` while connecting (or waiting to reconnect) stops at once; an address
        that cannot be used at all (a port out of range) ends it without retrying.
        """
        self._connecting = asyncio.current_task()
        try:
            await self._run()
        except asyncio.CancelledError:
            if not self._quit:
                raise
            self.detail = self.detail or "quit while connecting"
            self.ws = None
            await self.incoming.put(Status("closed", self.detail))
        finally:
            self._connecting = None

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        failed_since: float | None = None
        tries = 0
        going_away = 0
        detail = ""
        ever_connected = False
        while not self._quit:
            try:
                async with connect(self.url, max_size=2**22, open_timeout=5, compression=None) as ws:
                    failed_since, tries, ever_connected = None, 0, True
                    hello = protocol.Hello(
                        self.name,
                        self.token,
                        self.role,
                        None if self.token else self.instance,
                        None if self.token else self.secret,
                    )
                    await ws.send(protocol.encode(hello))
                    self.ws = ws  # only now may other messages go out: the hello is first
                    self._joined.set()
                    await self.incoming.put(Status("connected"))
                    async for frame in ws:
                        try:
                            msg = protocol.parse_server(frame)
                        except protocol.ProtocolError as exc:
                            await self.incoming.put(protocol.Error("bad_server_message", exc.message, exc.field))
                            continue
                        if isinstance(msg, (protocol.Welcome, protocol.TownWelcome)):
                            self.token = msg.token
                        elif isinstance(msg, protocol.EpisodeEnd):
                            self.ended = True
                        elif isinstance(msg, protocol.Error) and msg.code in ("bad_token", "episode_over"):
                            self._quit = True
                        await self.incoming.put(msg)
                    rcvd = ws.close_code
                    detail = f"{rcvd} {ws.close_reason or ''}".strip()
                    if rcvd == 1000 or rcvd in (1008, 1009):
                        break
                    if rcvd == 1001:
                        going_away += 1
                        if going_away >= 2 or self.ended:
                            break
            except (TimeoutError, OSError, InvalidHandshake, ConnectionClosed) as exc:
                detail = f"{type(exc).__name__}: {exc}"[:120]
            except InvalidURI as exc:
                detail = str(exc)
                break
            except (ValueError, OverflowError) as exc:  # e.g. "Port out of range 0-65535": retrying cannot help
                detail = f"cannot connect to {self.url} ({exc})"
                break
            finally:
                self.ws = None
                self._joined.clear()
            if self._quit:
                break
            now = loop.time()
            failed_since = failed_since if failed_since is not None else now
            if not ever_connected and tries >= 3:
                detail = f"cannot connect to {self.url} ({detail})"
                break
            if now - failed_since > self.give_up_s:
                detail = f"gave up reconnecting ({detail})"
                break
            await self.incoming.put(Status("reconnecting", detail))
            await asyncio.sleep(_BACKOFF[min(tries, len(_BACKOFF) - 1)])
            tries += 1
        self.detail = detail
        await self.incoming.put(Status("closed", detail))
