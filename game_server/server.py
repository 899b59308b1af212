"""The websocket server: a thin asyncio shell around the protocol, the lobby and the instances.

Rules of this module:

- A connection handler only reads frames, parses and validates them
  (:func:`protocol.parse_client`), checks them against the connection's state and
  hands them to its instance; it never touches a World.
- The connection lifecycle is :class:`ConnState` with the transition table
  :data:`TRANSITIONS`; a message that is illegal in the current state gets an
  ``error`` (code ``not_joined``, ``already_joined``, ...) and the connection stays.
- Each connection has a writer task and a bounded send queue: frames that must
  arrive (welcome, chat, episode_end, error) queue in order; a state replaces an
  unsent older state. A state for an idle connection is written at once, without
  a task switch; a client whose socket buffer is full skips states until it
  catches up. A slow client delays only itself.
- Frames over :data:`protocol.MAX_FRAME_BYTES` close with 1009 (websockets'
  ``max_size``); a client over its token bucket gets one ``rate_limited`` error and
  is closed with 1008 if it keeps flooding. Nothing a client sends can raise out of
  its handler.
- Limits against hostile clients (each a :class:`ServerConfig` field, listed with
  its default in ``docs/protocol.md``, "Security model"): hellos per address per
  second, waiting or running instances per address, pings per connection (a flood
  is closed with 1008), and the NPC seat only with the NPC secret (or
  ``allow_npc_takeover``).
- ``GET /healthz`` answers 200 while the server runs (``degraded: ...`` in the body
  when session logs cannot be written); ``GET /metrics`` shows it too. On
  SIGINT/SIGTERM the server finishes the tick, writes every footer and closes every
  connection with 1001.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import gc
import logging
import secrets
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from http import HTTPStatus
from typing import Any, Final

from websockets.asyncio.server import Server, ServerConnection, broadcast, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.frames import CloseCode, Frame, Opcode
from websockets.http11 import Request, Response
from websockets.protocol import State

from game_server import protocol
from game_server.controllers import SeatControllers
from game_server.instance import Instance, InstanceConfig, JoinError, Phase, Seat
from game_server.lobby import Lobby
from game_server.seats import add_stats

__all__ = [
    "ConnState",
    "GameServer",
    "ListenError",
    "ServerConfig",
    "TRANSITIONS",
    "TokenBucket",
    "run_server",
    "tune_gc",
]

log = logging.getLogger("comity.server")

#: A client whose socket buffer holds more than this skips states until it catches up.
STATE_BUFFER_BYTES: Final = 64 * 1024

#: After the server decides to close a connection normally (1000, e.g. the episode is
#: over), it keeps it open this long (or until the client says ``bye`` or closes), so a
#: client still acting on the last state reads ``episode_end`` before the close.
CLOSE_LINGER_S: Final = 2.0


class ConnState(enum.IntEnum):
    """Lifecycle of one client connection."""

    OPEN = 0  #: connected, no hello yet
    JOINED = 1  #: seated (or observing) in an instance
    ENDED = 2  #: the episode is over; answers may come
    CLOSED = 3  #: bye said or connection lost


#: (state, message type) -> next state. Anything missing is refused with the error code of :data:`REFUSALS`.
TRANSITIONS: Final[dict[tuple[ConnState, str], ConnState]] = {
    (ConnState.OPEN, "hello"): ConnState.JOINED,
    (ConnState.OPEN, "bye"): ConnState.CLOSED,
    (ConnState.JOINED, "act"): ConnState.JOINED,
    (ConnState.JOINED, "say"): ConnState.JOINED,
    (ConnState.JOINED, "emote"): ConnState.JOINED,
    (ConnState.JOINED, "episode_end"): ConnState.ENDED,
    (ConnState.JOINED, "bye"): ConnState.CLOSED,
    (ConnState.ENDED, "answer"): ConnState.ENDED,
    (ConnState.ENDED, "say"): ConnState.ENDED,
    (ConnState.ENDED, "emote"): ConnState.ENDED,
    (ConnState.ENDED, "bye"): ConnState.CLOSED,
}

#: State -> error code sent when a message is illegal there.
REFUSALS: Final[dict[ConnState, str]] = {
    ConnState.OPEN: "not_joined",
    ConnState.JOINED: "not_allowed_now",
    ConnState.ENDED: "episode_over",
    ConnState.CLOSED: "closed",
}


class TokenBucket:
    """A token bucket: ``rate`` tokens a second, at most ``burst`` saved up.

    Args:
        rate: refill rate (messages a second).
        burst: bucket size.
    """

    __slots__ = ("rate", "burst", "tokens", "stamp")

    def __init__(self, rate: float, burst: float) -> None:
        self.rate = rate
        self.burst = burst
        self.tokens = burst
        self.stamp = time.monotonic()

    def take(self, now: float) -> bool:
        """Take one token at time ``now``; ``False`` if the bucket is empty."""
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@dataclass(frozen=True, slots=True)
class ServerConfig:
    """Network settings and the limits on what one client may do.

    Attributes:
        host: interface to listen on.
        port: TCP port (0: any free port; see :attr:`GameServer.port`).
        rate: messages a second each client may send on average.
        burst: messages a client may send at once.
        flood_limit: refused messages after which a flooding client is closed with 1008.
        queue_limit: frames that may wait for a client before it is closed as too slow.
        hello_timeout_s: a connection that sends no hello in this time is closed with 1008.
        hello_rate: hellos a second one address may send on average (0: no limit).
        hello_burst: hellos one address may send at once.
        max_instances_per_address: instances one address may have opened and still
            waiting or running (0: no limit).
        ping_rate: websocket pings a second a connection may send on average (0: no limit).
        ping_burst: pings a connection may send at once; past the bucket it is closed with 1008.
        npc_secret: the secret a ``hello`` with role ``npc`` must carry (``None``: none
            is accepted unless ``allow_npc_takeover``).
        allow_npc_takeover: anyone may take the NPC's seat (a lab without strangers).
    """

    host: str = "127.0.0.1"
    port: int = 8765
    rate: float = 20.0
    burst: float = 40.0
    flood_limit: int = 40
    queue_limit: int = 256
    hello_timeout_s: float = 10.0
    hello_rate: float = 2.0
    hello_burst: float = 20.0
    max_instances_per_address: int = 16
    ping_rate: float = 1.0
    ping_burst: float = 10.0
    npc_secret: str | None = None
    allow_npc_takeover: bool = False


class ListenError(OSError):
    """The server cannot listen on its host and port (the port is taken, no permission)."""


class _Connection(ServerConnection):
    """websockets' server connection with a token bucket on incoming pings.

    websockets answers every ping with a pong inside its parser, before any event
    reaches the connection; so the bucket sits in front of the protocol's
    ``recv_frame``. A ping over :attr:`ServerConfig.ping_burst` (refilled at
    ``ping_rate`` a second) fails the connection with 1008 ``too many pings`` and is
    not answered, nor is any ping after it.
    """

    ping_rate: float = 0.0
    ping_burst: float = 0.0

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.ping_rate > 0:
            proto = self.protocol
            inner = proto.recv_frame
            bucket = TokenBucket(self.ping_rate, self.ping_burst)

            def recv_frame(frame: Frame) -> None:
                if frame.opcode is Opcode.PING:
                    if proto.state is not State.OPEN:
                        return  # failed already: answer nothing more
                    if not bucket.take(time.monotonic()):
                        proto.fail(CloseCode.POLICY_VIOLATION, "too many pings")
                        return
                inner(frame)

            proto.recv_frame = recv_frame  # type: ignore[method-assign]


#: What ``GET /metrics`` reports: (name, Prometheus type, help text).
METRICS: Final = (
    ("clients", "gauge", "Open websocket connections."),
    ("connections_total", "counter", "Websocket connections accepted since the server started."),
    ("instances", "gauge", "Instances by phase (closed ones include those already forgotten)."),
    ("ticks_total", "counter", "Ticks run by every instance."),
    ("ticks_late_total", "counter", "Ticks that started more than a quarter period after they were due."),
    ("ticks_skipped_total", "counter", "Ticks skipped because the schedule was more than a period behind."),
    ("tick_busy_seconds_total", "counter", "Event-loop time spent inside ticks."),
    ("tick_max_late_seconds", "gauge", "The latest start of any tick, after it was due."),
    ("states_dropped_total", "counter", "States not sent to a slow client (a newer one replaced them)."),
    ("logs_degraded", "gauge", "1 while session logs cannot be written (no new episodes start), else 0."),
    ("log_write_failures_total", "counter", "Session log writes that failed (disk full, device gone)."),
    ("hellos_refused_total", "counter", "Hellos refused by a limit (rate per address, instances per address)."),
)


def text_frame(text: str) -> bytes:
    """The bytes of a server's websocket text frame carrying ``text`` (unmasked, no extension)."""
    return Frame(Opcode.TEXT, text.encode()).serialize(mask=False)


class Client:
    """One connection: its state, rate limiter, send queue and writer task."""

    def __init__(self, ws: ServerConnection, config: ServerConfig) -> None:
        self.ws = ws
        #: prepared frames may be written as they are (no extension, such as compression, rewrites them)
        self._raw = not ws.protocol.extensions
        self.config = config
        self.name = "?"
        self.state = ConnState.OPEN
        self.instance: Instance | None = None
        self.seat: Seat | None = None
        self.bucket = TokenBucket(config.rate, config.burst)
        self.refused = 0
        self._frames: deque[str] = deque()
        self._state: str | None = None
        self._wake = asyncio.Event()
        self._close: tuple[int, str] | None = None
        self._linger_until: float | None = None
        self._linger_timer: asyncio.TimerHandle | None = None
        self._busy = False
        self.dropped_states = 0
        self.writer = asyncio.get_running_loop().create_task(self._write())

    # Member protocol -------------------------------------------------------
    def push_state(self, text: str) -> None:
        """Send a state now if the connection is idle, else queue it, replacing an unsent one.

        An idle connection is written synchronously (``websockets``' ``broadcast``, no task
        switch); one whose socket buffer holds more than :data:`STATE_BUFFER_BYTES` (a
        client that does not keep up) skips this state and gets the next one.
        """
        if self._idle():
            if self._can_take_state():
                self._write_frame(text_frame(text)) if self._raw else broadcast((self.ws,), text)
            return
        self._queue_state(text)

    @staticmethod
    def push_state_many(clients: Sequence[Client], text: str) -> None:
        """:meth:`push_state` of one frame to many clients (an instance's observers).

        The websocket frame is built once and its bytes written to each idle client (a
        server's frames are unmasked and, without compression, the same for every
        connection; ``websockets``' own ``broadcast`` frames the message once per
        connection); the others queue it as :meth:`push_state` does.
        """
        frame: bytes | None = None
        for c in clients:
            if not c._idle():
                c._queue_state(text)
            elif c._can_take_state():
                if not c._raw:
                    broadcast((c.ws,), text)
                    continue
                if frame is None:
                    frame = text_frame(text)
                c._write_frame(frame)

    def _write_frame(self, frame: bytes) -> None:
        """Write a prepared frame if the connection is open (``broadcast`` skips the others too)."""
        if self.ws.protocol.state is State.OPEN:
            self.ws.transport.write(frame)

    def _idle(self) -> bool:
        return not self._busy and not self._frames and self._close is None and self._state is None

    def _can_take_state(self) -> bool:
        """The socket buffer has room for a state; if not, this state is skipped (counted)."""
        transport = self.ws.transport
        if transport is None or transport.get_write_buffer_size() > STATE_BUFFER_BYTES:
            self.dropped_states += 1
            return False
        return True

    def _queue_state(self, text: str) -> None:
        if self._state is not None:
            self.dropped_states += 1
        self._state = text
        self._wake.set()

    def push(self, text: str) -> None:
        """Queue a frame that must arrive; a client too slow to drain the queue is closed."""
        if len(self._frames) >= self.config.queue_limit:
            self.close_soon(1008, "too slow: send queue full")
            return
        if self._state is not None:  # keep order: the pending state goes first
            self._frames.append(self._state)
            self._state = None
        self._frames.append(text)
        self._wake.set()

    def close_soon(self, code: int, reason: str, linger_s: float | None = None) -> None:
        """Close after the queued frames (states excepted) are sent.

        Args:
            code: the close code.
            reason: the close reason.
            linger_s: how long to keep the connection open after the last queued frame,
                unless the client says ``bye`` or closes first (default
                :data:`CLOSE_LINGER_S` for code 1000, else 0).
        """
        if self._close is None:
            self._close = (code, reason)
            linger = (CLOSE_LINGER_S if code == 1000 else 0.0) if linger_s is None else linger_s
            if linger > 0:
                self._linger_until = asyncio.get_running_loop().time() + linger
        self._wake.set()

    def end_linger(self) -> None:
        """Close without lingering (the client said ``bye``, left, or the server stops)."""
        self._linger_until = None
        self._wake.set()

    def error(self, code: str, message: str, field: str | None = None) -> None:
        """Send an ``error`` message."""
        self.push(protocol.encode(protocol.Error(code, message, field)))

    async def _write(self) -> None:
        ws = self.ws
        try:
            while True:
                await self._wake.wait()
                self._wake.clear()
                self._busy = True
                while self._frames:
                    await ws.send(self._frames.popleft())
                if self._close is not None:
                    loop = asyncio.get_running_loop()
                    if self._linger_until is not None and (left := self._linger_until - loop.time()) > 0:
                        if self._linger_timer is None:
                            self._linger_timer = loop.call_later(left, self._wake.set)
                        self._busy = False
                        continue
                    await ws.close(*self._close)
                    return
                if self._state is not None:
                    text, self._state = self._state, None
                    await ws.send(text)
                self._busy = False
        except ConnectionClosed:
            return
        except Exception:  # our bug (a frame that cannot be sent): close this client, say why in the log
            log.exception("writer failed for %s", self.name)
            with contextlib.suppress(Exception):
                await ws.close(1011, "internal error")


class GameServer:
    """The game server: lobby, instances and the websocket listener.

    Args:
        instance_config: settings for every instance.
        make_world: ``make_world(seed) -> World``.
        controllers: who drives the seats no client holds, given by the command layer.
        config: network settings.
        seed: seed of the first instance.
    """

    #: (state, message type) -> next state for this server's connections.
    transitions: dict[tuple[ConnState, str], ConnState] = TRANSITIONS

    def __init__(
        self,
        instance_config: InstanceConfig,
        make_world: Callable[[int], Any],
        controllers: SeatControllers,
        config: ServerConfig | None = None,
        seed: int = 0,
    ) -> None:
        self._init_network(config)
        self.lobby = Lobby(instance_config, make_world, controllers, seed)
        self.lobby.max_instances_per_address = self.config.max_instances_per_address

    def _init_network(self, config: ServerConfig | None) -> None:
        """The listener's and the connections' part of the server (shared by ``game_server.town.server``)."""
        self.config = config or ServerConfig()
        self.server: Server | None = None
        self.clients: set[Client] = set()
        self.port: int = self.config.port
        self._stopping = False
        self._dropped_by_gone = 0  # states skipped for clients that have since disconnected
        self._connections_total = 0
        self._hello_buckets: dict[str, TokenBucket] = {}
        self._hellos_refused = 0

    def degraded(self) -> str | None:
        """Why the server cannot do all it should (session logs cannot be written), or ``None``."""
        return self.lobby.degraded

    def _http(self, connection: ServerConnection, request: Request) -> Response | None:
        """Answer the plain HTTP paths (/healthz, /metrics); anything else goes on to the websocket handshake."""
        if request.path == "/healthz":
            degraded = self.degraded()
            return connection.respond(HTTPStatus.OK, f"degraded: {degraded}\n" if degraded else "ok\n")
        if request.path == "/metrics":
            body = self.metrics_text().encode()
            headers = Headers(
                [
                    ("Content-Type", "text/plain; version=0.0.4; charset=utf-8"),
                    ("Content-Length", str(len(body))),
                    ("Connection", "close"),
                ]
            )
            return Response(HTTPStatus.OK.value, HTTPStatus.OK.phrase, headers, body)
        return None

    def metrics(self) -> dict[str, Any]:
        """Counters and gauges of the running server (what ``GET /metrics`` reports)."""
        stats = self.lobby.retired
        phases = dict.fromkeys((p.name.lower() for p in Phase), 0)
        for inst in self.lobby.instances.values():
            stats = add_stats(stats, inst.stats)
            phases[inst.phase.name.lower()] += 1
        phases["closed"] += self.lobby.retired_count
        return {
            "clients": len(self.clients),
            "connections_total": self._connections_total,
            "instances": phases,
            "ticks_total": stats.ticks,
            "ticks_late_total": stats.late,
            "ticks_skipped_total": stats.skipped,
            "tick_busy_seconds_total": stats.busy_s,
            "tick_max_late_seconds": stats.max_late_s,
            "states_dropped_total": self._dropped_by_gone + sum(c.dropped_states for c in self.clients),
            "logs_degraded": 1 if self.lobby.degraded else 0,
            "log_write_failures_total": self.lobby.log_failures,
            "hellos_refused_total": self._hellos_refused,
        }

    def metrics_text(self) -> str:
        """:meth:`metrics` in the Prometheus text exposition format."""
        m = self.metrics()
        lines = []
        for name, kind, text in METRICS:
            lines += [f"# HELP comity_{name} {text}", f"# TYPE comity_{name} {kind}"]
            if name == "instances":
                lines += [f'comity_instances{{phase="{p}"}} {n}' for p, n in m["instances"].items()]
            else:
                lines.append(f"comity_{name} {m[name]:g}" if isinstance(m[name], float) else f"comity_{name} {m[name]}")
        return "\n".join(lines) + "\n"

    async def start(self) -> None:
        """Start listening (``self.port`` is the bound port afterwards).

        Raises:
            ListenError: if the host and port cannot be bound.
        """
        connection = type(
            "Connection", (_Connection,), {"ping_rate": self.config.ping_rate, "ping_burst": self.config.ping_burst}
        )
        try:
            self.server = await serve(
                self._handle,
                self.config.host,
                self.config.port,
                max_size=protocol.MAX_FRAME_BYTES,
                max_queue=16,
                process_request=self._http,
                compression=None,
                ping_interval=20,
                ping_timeout=20,
                close_timeout=2,
                create_connection=connection,
            )
        except OSError as exc:
            raise ListenError(exc.errno, f"cannot listen on {self.config.host}:{self.config.port}: {exc}") from None
        sock = next(iter(self.server.sockets))
        self.port = sock.getsockname()[1]

    async def stop(self) -> None:
        """Finish the current tick, write every footer, close every connection with 1001."""
        if self._stopping:
            return
        self._stopping = True
        await asyncio.sleep(0)  # a tick in progress is synchronous: it has finished by now
        await self._stop_hosting()
        for client in list(self.clients):
            client.close_soon(1001, "server shutting down")
            client.end_linger()
        if self.clients:
            _, stuck = await asyncio.wait([c.writer for c in self.clients], timeout=1.0)
            for client in list(self.clients):
                if client.writer in stuck:  # not reading: no closing handshake to wait for
                    client.ws.transport.abort()
        if self.server is not None:
            self.server.close(close_connections=True)
            await self.server.wait_closed()

    async def _handle(self, ws: ServerConnection) -> None:
        client = Client(ws, self.config)
        self.clients.add(client)
        self._connections_total += 1
        hello_timer = asyncio.get_running_loop().call_later(
            self.config.hello_timeout_s,
            lambda: client.state == ConnState.OPEN and client.close_soon(1008, "no hello"),
        )
        try:
            async for frame in ws:
                if not client.bucket.take(time.monotonic()):
                    client.refused += 1
                    if client.refused == 1:
                        client.error("rate_limited", f"too many messages; at most {self.config.rate:g} a second")
                    if client.refused >= self.config.flood_limit:
                        client.close_soon(1008, "flooding")
                        break
                    continue
                self._dispatch(client, frame)
                if client.state == ConnState.CLOSED:
                    break
        except ConnectionClosed:
            pass
        except Exception:  # our bug: keep the server up, drop this client, say why in the log
            log.exception("handler failed for %s", client.name)
            client.close_soon(1011, "internal error")
        finally:
            hello_timer.cancel()
            try:
                self._gone(client, for_good=client.state == ConnState.CLOSED)
            except Exception:  # our bug: still close and forget this client
                log.exception("leaving failed for %s", client.name)
            if client._close is None:
                client.close_soon(1000, "bye", linger_s=0.0)
            client.end_linger()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(client.writer, 2.0)
            self.clients.discard(client)
            self._dropped_by_gone += client.dropped_states

    def _check_hello(self, hello: protocol.Hello, address: str | None) -> None:
        """Refuse a hello over the per-address rate, or for the NPC seat without its secret.

        Raises:
            JoinError: ``rate_limited`` over :attr:`ServerConfig.hello_rate`;
                ``npc_not_allowed`` for role ``npc`` without the right ``secret``.
        """
        cfg = self.config
        if cfg.hello_rate > 0 and address is not None:
            now = time.monotonic()
            if len(self._hello_buckets) > 10_000:  # forget addresses whose bucket has refilled
                full = cfg.hello_burst / cfg.hello_rate
                self._hello_buckets = {a: b for a, b in self._hello_buckets.items() if now - b.stamp < full}
            bucket = self._hello_buckets.setdefault(address, TokenBucket(cfg.hello_rate, cfg.hello_burst))
            if not bucket.take(now):
                self._hellos_refused += 1
                raise JoinError(
                    "rate_limited", f"too many hellos from your address; at most {cfg.hello_rate:g} a second"
                )
        if hello.role == "npc" and hello.token is None and not cfg.allow_npc_takeover:
            secret = cfg.npc_secret
            if secret is None or hello.secret is None or not secrets.compare_digest(hello.secret, secret):
                raise JoinError(
                    "npc_not_allowed",
                    "field 'secret': the NPC seat needs the server's NPC secret (printed by comity serve)",
                    "secret",
                )

    async def _stop_hosting(self) -> None:
        """Close every instance (writing every footer) and wait for their tick tasks."""
        self.lobby.close_all("shutdown")
        tasks = [t for i in self.lobby.instances.values() if (t := i._task) is not None and not t.done()]
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    def _gone(self, client: Client, *, for_good: bool) -> None:
        if client.instance is not None:
            client.instance.leave(client, for_good=for_good, now=time.monotonic())

    def _sync_state(self, client: Client) -> None:
        """A joined client whose episode has ended is in state ``ENDED`` from now on."""
        if client.state == ConnState.JOINED and client.instance is not None and client.instance.phase >= Phase.ENDED:
            client.state = ConnState.ENDED

    def _dispatch(self, client: Client, frame: str | bytes) -> None:
        try:
            msg = protocol.parse_client(frame)
        except protocol.ProtocolError as exc:
            client.error(exc.code, exc.message, exc.field)
            return
        kind = protocol.to_dict(msg)["type"]
        self._sync_state(client)
        nxt = self.transitions.get((client.state, kind))
        if nxt is None:
            client.error(REFUSALS[client.state], f"{kind} is not allowed in state {client.state.name.lower()}")
            return
        try:
            self._apply(client, msg)
        except JoinError as exc:
            if exc.code == "too_many_instances":
                self._hellos_refused += 1
            client.error(exc.code, exc.message, exc.field)
            return
        client.state = nxt

    def _apply(self, client: Client, msg: protocol.ClientMessage) -> None:
        if isinstance(msg, protocol.Hello):
            if self._stopping:
                raise JoinError("shutting_down", "the server is shutting down")
            if msg.occurrences:
                raise JoinError(
                    "invalid",
                    "field 'occurrences': this server hosts single encounters, not a town "
                    "(a town NPC's occurrences come from comity serve --town)",
                    "occurrences",
                )
            address = _address(client.ws)
            self._check_hello(msg, address)
            inst, seat, token = self.lobby.place(client, msg, address)
            client.name, client.instance, client.seat = msg.name, inst, seat
            role = msg.role if seat is None or msg.token is None else ("npc" if seat.role == "npc" else "player")
            client.push(protocol.encode(inst.welcome(seat, token, role)))
            if (preview := inst.waiting_state(seat)) is not None:
                client.push_state(preview)  # queued behind the welcome
            if inst.phase >= Phase.ENDED and seat is not None:
                client.push(
                    protocol.encode(protocol.EpisodeEnd(inst.outcome, inst.metrics, tuple(inst.config.questionnaire)))
                )
            return
        inst, seat = client.instance, client.seat
        if isinstance(msg, protocol.Bye) or inst is None:
            return
        if seat is None:
            raise JoinError("observer", "observers cannot act, talk or answer")
        if isinstance(msg, protocol.Act):
            inst.submit_action(seat, msg.action)
        elif isinstance(msg, protocol.Say):
            inst.submit_chat(seat, "say", msg.text)
        elif isinstance(msg, protocol.Emote):
            inst.submit_chat(seat, "emote", msg.text)
        elif isinstance(msg, protocol.Answer):
            inst.submit_answer(seat, msg.item, msg.value)


def _address(ws: ServerConnection) -> str | None:
    """The peer's IP address (``None`` if unknown)."""
    peer = ws.remote_address
    return str(peer[0]) if isinstance(peer, tuple) and peer else None


#: Garbage-collector thresholds of a serving process (gen0 allocations, gen1 and gen2 ratios).
GC_THRESHOLDS: Final = (50_000, 50, 100)


def tune_gc() -> None:
    """Keep the cyclic garbage collector from pausing the ticks.

    Everything loaded before serving (numpy, scipy, the compiled scenario: ~100 MB)
    is frozen out of the collector's scans, and collections run less often. Without
    this, a full collection stalled the event loop for 70-90 ms every few seconds at
    1000 clients (``bench/load.py``), which was most of the p99 latency.
    """
    gc.collect()
    gc.freeze()
    gc.set_threshold(*GC_THRESHOLDS)


async def run_server(
    server: GameServer, *, ready: Callable[[GameServer], None] | None = None, gc_tuning: bool = True
) -> None:
    """Run until SIGINT or SIGTERM, then shut down gracefully.

    Args:
        server: the server to run.
        ready: called once the server listens (e.g. to print its port).
        gc_tuning: call :func:`tune_gc` once listening (this is a whole-process setting).
    """
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
            loop.add_signal_handler(sig, stop.set)
    await server.start()
    if gc_tuning:
        tune_gc()
    if ready is not None:
        ready(server)
    try:
        await stop.wait()
    finally:
        await server.stop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.remove_signal_handler(sig)
