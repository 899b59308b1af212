"""An NPC in its own process, connecting to ``comity serve`` over the wire protocol.

``comity npc ws://HOST:PORT --scenario NAME --policy KIND`` says ``hello`` with
``role: npc`` and takes the NPC's seat (a ``remote`` seat the episode waits for, or
the local NPC's seat, which it takes over). It needs the scenario file itself: the
controller compiles and solves it before connecting (cached), exactly as inside the
server.

The controllers read a :class:`~game_server.world.World`; a remote process only gets
``state`` frames. So it keeps a *shadow world* (:class:`ShadowWorld`): a World built
from the same scenario whose agents, objects and tick are set from each frame —
positions (and the previous ones, for "moved toward"), how long each agent has stood
still, object states and when they changed, who was served, who this NPC blocked.
The grounded features, observation symbols (with the scenario's noise, from the
shadow's own seeded generator) and grounded moves then come from the same code as
in-process. Hidden things (the people's intentions, timer draws) are never in a
frame and the controllers never read them.

Per frame the work is the sync and one ``act`` (a belief update and an alpha-vector
lookup on decision ticks); the ``act`` reply is applied by the server at its next
tick, as for a local controller.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from typing import TYPE_CHECKING, Any

import numpy as np

from game_server import protocol
from game_server.controllers import Controller
from game_server.world import World

if TYPE_CHECKING:
    from scenarios.loader import Scenario
    from scenarios.world_spec import WorldSpec

__all__ = ["RemoteNPC", "ShadowWorld"]


class _NoSeat(Exception):
    """The server has no free NPC seat yet (its ``no_seat`` error before a welcome)."""


class ShadowWorld:
    """A World kept in step with the server's ``state`` frames.

    Args:
        spec: the scenario's world spec.
        seed: seed of the shadow's observation noise.
        me: the NPC's seat.

    Raises:
        game_server.world.WorldError: if the spec cannot be built.
    """

    def __init__(self, spec: WorldSpec, seed: int, me: str) -> None:
        self.world = World(spec, seed)
        self.me = me
        self._index = self.world._index

    def sync(self, state: protocol.State) -> World:
        """Apply one ``state`` frame; returns the shadow world."""
        w = self.world
        for ent in state.entities:
            i = self._index.get(ent.get("id"))
            if i is None:
                continue
            a = w.agents[i]
            x, y = ent["pos"]
            cell = w.map.index(int(x), int(y))
            a.prev_cell = a.cell
            if cell != a.cell:
                a.cell = cell
                a.still_ticks = 0
            else:
                a.still_ticks += max(1, int(state.tick) - int(w.tick))
        w._occupied = {a.cell: a.index for a in w.agents}
        changed = False
        for od in state.objects:
            obj = w.objects.get(od.get("id"))
            if obj is not None and od.get("state") != obj.state:
                obj.state = od["state"]
                obj.entered_tick = int(state.tick)
                obj.blocks = obj.state in obj.spec.blocking
                changed = True
        if changed:
            w._update_blocked()
        me = self._index.get(self.me)
        for ev in state.events:
            kind = ev.get("type")
            if kind == "served" and ev.get("agent") in self._index:
                w.agents[self._index[ev["agent"]]].served = True
            elif kind == "blocked" and ev.get("by") == self.me and me is not None:
                w.measures.ticks_blocking[me] += 1
        w.tick = int(state.tick)
        return w

    def start(self, state: protocol.State, intentions: dict[str, str] | None = None) -> World:
        """Begin from an encounter's first frame: seats placed where the frame has them (``World.place``,
        as a town occurrence places its cast), with the given intentions (the NPC's own, from its
        routine), and the objects in the frame's states; no move is inferred from the scenario's
        spawns. A frame after tick 0 (joined mid-encounter) is synced instead.

        Raises:
            ValueError: if the frame's cells cannot be placed (unwalkable, shared) or an
                intention is not one of its seat's values.
        """
        from game_server.world import WorldError

        w = self.world
        cells = {}
        for ent in state.entities:
            if ent.get("id") in self._index:
                x, y = ent["pos"]
                cells[str(ent["id"])] = (int(x), int(y))
        try:
            w.place(cells, intentions=intentions or {})
        except WorldError as exc:
            raise ValueError(f"the encounter's first state cannot be placed: {exc}") from None
        if int(state.tick) == 0:
            for od in state.objects:
                obj = w.objects.get(od.get("id"))
                if obj is not None and od.get("state") != obj.state:
                    obj.state = od["state"]
                    obj.blocks = obj.state in obj.spec.blocking
            w._update_blocked()
            return w
        return self.sync(state)


class RemoteNPC:
    """Plays the NPC seat of a server over a websocket.

    Args:
        url: ``ws://HOST:PORT``.
        scenario: the loaded scenario (the server's scenario; its name is checked
            against the ``welcome``).
        controller: an NPC controller (:class:`game_server.controllers.Controller`),
            e.g. from :func:`game_server.controllers.build_controller`.
        name: the display name in ``hello``.
        seed: seed of the shadow world's observation noise and the controller's generator.
        timeout: seconds to wait for the welcome.
        secret: the server's NPC secret (printed by ``comity serve``), sent in ``hello``.
        kind: the controller's kind (``pogsmdp`` ...), sent in ``hello`` so the session log
            records which controller drove the NPC.
        seat_wait_s: while the server has no free NPC seat (no person has joined yet),
            ask again every ``retry_s`` for this long (``None``: until a seat comes);
            0 fails at once.
        retry_s: seconds between asks for a seat.
        on_wait: called once with the server's message when the NPC starts waiting.
    """

    def __init__(
        self,
        url: str,
        scenario: Scenario,
        controller: Controller,
        *,
        name: str = "NPC",
        seed: int = 0,
        timeout: float = 10.0,
        secret: str | None = None,
        kind: str | None = None,
        seat_wait_s: float | None = None,
        retry_s: float = 1.0,
        on_wait: Any = None,
    ) -> None:
        self.url = url
        self.secret = secret
        self.kind = kind
        self.seat_wait_s = seat_wait_s
        self.retry_s = retry_s
        self.on_wait = on_wait
        self.scenario = scenario
        self.controller = controller
        self.name = name
        self.seed = seed
        self.timeout = timeout
        self.welcome: protocol.Welcome | None = None
        self.episode_end: protocol.EpisodeEnd | None = None
        self.decisions: list[dict[str, Any]] = []
        self.frames = 0
        #: tick of the ``episode_ended`` event seen in a state frame (the episode is over
        #: even if the connection closes before ``episode_end`` arrives).
        self.ended_tick: int | None = None

    async def run(self) -> protocol.EpisodeEnd | None:
        """Connect (waiting for a free NPC seat), play until ``episode_end``, say bye.

        Returns:
            The ``episode_end`` message, or ``None`` if the connection closed first
            (``ended_tick`` then says whether the world had ended: a server that closes
            an instance at once, with nobody left to answer a questionnaire, may close
            the socket before its ``episode_end`` frame goes out).

        Raises:
            ValueError: if the server refuses the NPC (an ``error`` before the welcome; for
                ``no_seat`` only once ``seat_wait_s`` has passed) or runs another scenario.
            OSError, websockets.exceptions.InvalidHandshake: if the server cannot be reached.
        """
        loop = asyncio.get_running_loop()
        start = loop.time()
        told = False
        while True:
            try:
                return await self._play()
            except _NoSeat as exc:
                if self.seat_wait_s is not None and loop.time() - start >= self.seat_wait_s:
                    raise ValueError(f"the server refused the NPC: no_seat: {exc}") from None
                if not told and self.on_wait is not None:
                    self.on_wait(str(exc))
                told = True
                await asyncio.sleep(self.retry_s)

    async def _play(self) -> protocol.EpisodeEnd | None:
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        rng = np.random.default_rng([self.seed, 7])
        async with connect(self.url, open_timeout=self.timeout, compression=None) as ws:
            hello = protocol.Hello(self.name, None, "npc", None, secret=self.secret, controller=self.kind)
            await ws.send(protocol.encode(hello))
            shadow: ShadowWorld | None = None
            try:
                async for frame in ws:
                    msg = protocol.parse_server(frame)
                    if isinstance(msg, protocol.Error) and self.welcome is None and msg.code == "no_seat":
                        raise _NoSeat(msg.message)
                    if isinstance(msg, protocol.Error) and self.welcome is None:
                        raise ValueError(f"the server refused the NPC: {msg.code}: {msg.message}")
                    if isinstance(msg, protocol.TownWelcome):
                        raise ValueError(
                            f"the server hosts the town {msg.town!r}, not one {self.scenario.name!r} encounter: "
                            "hold a town NPC of a client kind (comity serve --town --npc-kinds NAME=remote) with "
                            "comity npc URL --town --name NAME, or join as an NPC with "
                            "comity client --role npc --secret SECRET"
                        )
                    if isinstance(msg, protocol.Welcome):
                        if msg.scenario != self.scenario.name:
                            raise ValueError(f"the server plays {msg.scenario!r}, not {self.scenario.name!r}")
                        if msg.player_id is None:
                            raise ValueError("the server gave no seat to the NPC")
                        self.welcome = msg
                        shadow = ShadowWorld(self.scenario.world, self.seed, msg.player_id)
                    elif isinstance(msg, protocol.State) and shadow is not None and self.welcome is not None:
                        self.frames += 1
                        if any(ev.get("type") == "episode_ended" for ev in msg.events):
                            self.ended_tick = int(msg.tick)
                        world = shadow.sync(msg)
                        move = self.controller.act(world, rng)
                        d = getattr(self.controller, "last_decision", None)
                        if d is not None and d.get("tick") == world.tick and "action" in d:
                            self.decisions.append(json.loads(json.dumps(d)))
                        await ws.send(protocol.encode(protocol.Act(move.name.lower())))
                    elif isinstance(msg, protocol.EpisodeEnd):
                        self.episode_end = msg
                        with contextlib.suppress(ConnectionClosed):
                            await ws.send(protocol.encode(protocol.Bye()))
                        break
            except ConnectionClosed:
                pass
        return self.episode_end

    def run_sync(self) -> protocol.EpisodeEnd | None:
        """:meth:`run` in a fresh event loop."""
        return asyncio.run(self.run())
