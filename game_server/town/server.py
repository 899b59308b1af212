"""The town's websocket server: :class:`game_server.server.GameServer`'s listener around one :class:`TownHost`.

Everything about connections is the game server's, unchanged: the frame size limit
(1009), the message token bucket and flood close (1008), hellos per address per
second, pings per connection, the hello timeout, the NPC secret for role ``npc``,
the writer task and send queue of each client, ``/healthz`` and ``/metrics``, the
graceful shutdown. What differs is what a joined connection may send and where it
goes: ``act``, ``say``, ``emote``, ``look`` and ``bye`` to the town host
(:mod:`game_server.town.host`), which ticks one town for everyone. ``answer`` is
refused (a town has no questionnaire), as is a second ``hello``.
"""

from __future__ import annotations

import time
from typing import Any, Final

from game_server import protocol
from game_server.instance import JoinError
from game_server.server import Client, ConnState, GameServer, ServerConfig, _address
from game_server.town.host import TownHost

__all__ = ["TOWN_TRANSITIONS", "TownServer"]

#: (state, message type) -> next state of a town connection; anything else is refused.
TOWN_TRANSITIONS: Final[dict[tuple[ConnState, str], ConnState]] = {
    (ConnState.OPEN, "hello"): ConnState.JOINED,
    (ConnState.OPEN, "bye"): ConnState.CLOSED,
    (ConnState.JOINED, "act"): ConnState.JOINED,
    (ConnState.JOINED, "say"): ConnState.JOINED,
    (ConnState.JOINED, "emote"): ConnState.JOINED,
    (ConnState.JOINED, "look"): ConnState.JOINED,
    (ConnState.JOINED, "bye"): ConnState.CLOSED,
}


class TownServer(GameServer):
    """A websocket server hosting one persistent town.

    Args:
        host: the town host (not yet ticking; :meth:`start` starts it).
        config: network settings and limits (``max_instances_per_address`` is not used:
            the host's ``max_people_per_address`` is the per-address cap).
    """

    transitions = TOWN_TRANSITIONS

    def __init__(self, host: TownHost, config: ServerConfig | None = None) -> None:
        self._init_network(config)
        self.host = host
        self._pid: dict[Client, str] = {}

    def degraded(self) -> str | None:
        """Why the town's logs are not written, or ``None``."""
        return self.host.degraded

    def metrics(self) -> dict[str, Any]:
        """The game server's counters, with the town's tick statistics in place of the instances'."""
        st = self.host.stats
        return {
            "clients": len(self.clients),
            "connections_total": self._connections_total,
            "instances": {"running": 0 if self.host.closed else 1, "closed": 1 if self.host.closed else 0},
            "ticks_total": st.ticks,
            "ticks_late_total": st.late,
            "ticks_skipped_total": st.skipped,
            "tick_busy_seconds_total": st.busy_s,
            "tick_max_late_seconds": st.max_late_s,
            "states_dropped_total": self._dropped_by_gone + sum(c.dropped_states for c in self.clients),
            "logs_degraded": 1 if self.host.degraded else 0,
            "log_write_failures_total": self.host.log_failures,
            "hellos_refused_total": self._hellos_refused,
        }

    async def start(self) -> None:
        """Listen (as :meth:`GameServer.start`) and start the town's tick task."""
        await super().start()
        self.host.start_task()

    async def _stop_hosting(self) -> None:
        await self.host.stop("shutdown")

    def _sync_state(self, client: Client) -> None:
        """A town never ends for a connection: nothing to do."""

    def _gone(self, client: Client, *, for_good: bool) -> None:
        if self._pid.pop(client, None) is not None:
            self.host.drop(client, for_good=for_good, now=time.monotonic())

    def _apply(self, client: Client, msg: protocol.ClientMessage) -> None:
        host = self.host
        if isinstance(msg, protocol.Hello):
            if self._stopping:
                raise JoinError("shutting_down", "the server is shutting down")
            address = _address(client.ws)
            self._check_hello(msg, address)
            pid, _token = host.join(client, msg, address)
            client.name = msg.name
            self._pid[client] = pid
            client.push(host.welcome(pid))
            return
        pid = self._pid.get(client)
        if isinstance(msg, protocol.Bye) or pid is None or pid not in host.people:
            return
        if isinstance(msg, protocol.Act):
            host.act(pid, msg.action, msg.zone, msg.number, msg.seat)
        elif isinstance(msg, protocol.Say):
            host.chat(pid, "say", msg.text)
        elif isinstance(msg, protocol.Emote):
            host.chat(pid, "emote", msg.text)
        elif isinstance(msg, protocol.Look):
            client.push(host.look(pid))
