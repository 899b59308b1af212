"""A remote *policy* NPC in a town: holds a town NPC over the wire and plays every occurrence it is cast into.

``comity npc ws://HOST:PORT --town [TOWN] --name courier --policy pogsmdp`` says ``hello``
with ``role: npc``, the NPC's id as name and ``occurrences: true`` to a ``comity serve
--town --npc-kinds courier=remote`` server. On the streets it sends nothing: the
town's routine walks the NPC. When the NPC is cast into an occurrence the host sends
``occurrence_start`` (zone, number, scenario and its content hash, seat, the seat's
intention) and then the occurrence's own ``state`` frames; the NPC plays its seat as
an in-process town NPC does:

* its controller is built through the controller contract with the zone's scenario
  and ``observed_start`` set (:func:`game_server.controllers.build_controller`, the name
  from :func:`game_server.town.agents.seat_controller`: the policy in the scenario's NPC
  seat, the seat's scripted convention in a person's), so a policy NPC's first belief
  comes from what it sees at that moment (:mod:`npc_agent.situated`);
* it reads a :class:`~npc_agent.remote.ShadowWorld` kept in step with the frames,
  started with :meth:`~npc_agent.remote.ShadowWorld.start` where the frame places the
  seats;
* each ``act`` names the occurrence and seat, so the host refuses a late one;
* ``occurrence_end`` drops the controller and the routine walks the NPC again.

The town file says which scenarios its zones use: :meth:`RemoteTownNPC.prepare` builds
one controller per zone seat the NPC can take (compiled and solved once per scenario
content hash, cached on disk) before it plays; a zone whose content hash differs from
the server's is refused by name.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from game_server import protocol
from game_server.controllers import Controller, ControllerContext, build_controller
from game_server.town.agents import seat_controller
from npc_agent.remote import ShadowWorld

if TYPE_CHECKING:
    from scenarios.town import TownSpec, ZoneSpec

__all__ = ["OccurrencePlay", "RemoteTownNPC", "town_seats"]


def town_seats(town: TownSpec, role: str = "npc") -> list[tuple[ZoneSpec, str]]:
    """Every ``(zone, seat)`` a town agent of ``role`` can be cast into: the seats of the triggers admitting it."""
    out: list[tuple[ZoneSpec, str]] = []
    for z in town.zones.values():
        for t in z.triggers:
            if t.who in ("any", role):
                out.extend((z, s) for s in t.seats if (z, s) not in out)
    return out


@dataclass
class OccurrencePlay:
    """One occurrence the remote NPC played.

    Attributes:
        start: the ``occurrence_start`` message.
        controller_name: the controller that played the seat.
        frames: ``state`` frames read; ``acts``: actions sent.
        decisions: the controller's decision records (a policy's: belief marginals,
            action, value; the first says how its belief started).
        end: the ``occurrence_end`` message, once it came.
    """

    start: protocol.OccurrenceStart
    controller_name: str
    controller: Controller | None = None
    shadow: ShadowWorld | None = None
    rng: np.random.Generator | None = None
    frames: int = 0
    acts: int = 0
    decisions: list[dict[str, Any]] = field(default_factory=list)
    end: protocol.OccurrenceEnd | None = None

    def summary(self) -> dict[str, Any]:
        """A JSON-able line: zone, number, scenario, seat, controller, the end (reason, goal) and counts."""
        s, e = self.start, self.end
        me = ((e.outcome.get("agents") or {}).get(s.seat) or {}) if e is not None else {}
        first = self.decisions[0].get("start") if self.decisions else None
        return {
            "zone": s.zone,
            "number": s.number,
            "scenario": s.scenario,
            "seat": s.seat,
            "role": s.role,
            "controller": self.controller_name,
            "reason": e.reason if e else None,
            "goal_reached": e.goal_reached if e else None,
            "reward": me.get("reward"),
            "world_ticks": e.ticks if e else None,
            "frames": self.frames,
            "acts": self.acts,
            "decisions": len(self.decisions),
            "belief_start": first,
        }


class RemoteTownNPC:
    """Holds one town NPC of a client kind over a websocket and plays its occurrences with a policy.

    Args:
        url: ``ws://HOST:PORT`` of a ``comity serve --town`` server.
        npc: the town NPC's id (the town file's ``npcs:`` key, e.g. ``courier``).
        policy: a controller name for the scenario's NPC seat (``pogsmdp``,
            ``pomdp:time_limit=5``, ``reactive``...); a person's seat is played by its
            scripted convention (:func:`~game_server.town.agents.seat_controller`).
        town: the town's spec (``None``: the shipped town the server names in its welcome).
        secret: the server's NPC secret.
        kind: what the ``hello`` reports as its controller (logged: ``remote:KIND``;
            default the policy's kind).
        seed: seed of the shadow worlds' observation noise and the controllers' generators.
        occurrences: stop (``bye``) after this many occurrences (``None``: until the
            connection closes).
        timeout: seconds to wait for the welcome.
        on_occurrence: called with each finished :class:`OccurrencePlay`.
        on_prepare: called with a line of progress while preparing.
    """

    def __init__(
        self,
        url: str,
        npc: str,
        policy: str,
        *,
        town: TownSpec | None = None,
        secret: str | None = None,
        kind: str | None = None,
        seed: int = 0,
        occurrences: int | None = None,
        timeout: float = 10.0,
        on_occurrence: Callable[[OccurrencePlay], None] | None = None,
        on_prepare: Callable[[str], None] | None = None,
    ) -> None:
        self.url = url
        self.npc = npc
        self.policy = policy
        self.town = town
        self.secret = secret
        self.kind = kind or policy.split(":", 1)[0]
        self.seed = seed
        self.max_occurrences = occurrences
        self.timeout = timeout
        self.on_occurrence = on_occurrence
        self.on_prepare = on_prepare
        self.welcome: protocol.TownWelcome | None = None
        self.played: list[OccurrencePlay] = []
        self.current: OccurrencePlay | None = None
        #: the server's refusals of this NPC's messages after the welcome (``code -> count``)
        self.refused: dict[str, int] = {}
        #: occurrence ``state`` frames read and actions sent, over every occurrence
        self.states_read = 0
        self.acts_sent = 0
        self._built: dict[tuple[str, str], str] = {}

    # ------------------------------------------------------------ preparing

    def role(self) -> str:
        """The NPC's town role (the town file's ``role:``, ``npc`` by default)."""
        n = self.town.npcs.get(self.npc) if self.town is not None else None
        return n.role if n is not None else "npc"

    def prepare(self) -> int:
        """Build, once, the controller of every zone seat the NPC can be cast into (plans compiled and solved, cached).

        Returns:
            The number of distinct (controller, scenario) pairs prepared.

        Raises:
            ValueError: if there is no town yet, the NPC is not one of its NPCs, or a
                controller cannot be built.
            planner.core.errors.PlannerError: if compiling or solving fails.
        """
        if self.town is None:
            raise ValueError("no town to prepare for")
        if self.npc not in self.town.npcs:
            raise ValueError(
                f"the town {self.town.name!r} has no NPC {self.npc!r} (its NPCs: {', '.join(self.town.npcs) or 'none'})"
            )
        for z, seat in town_seats(self.town, self.role()):
            assert z.scenario.world is not None
            name = seat_controller(self.policy, z.scenario.world.seats[seat].role)
            key = (name, z.scenario.content_hash)
            if key in self._built:
                continue
            if self.on_prepare is not None:
                self.on_prepare(f"preparing {name} for {z.scenario.name} (zone {z.id}, seat {seat})")
            build_controller(name, ControllerContext(seat, z.scenario, observed_start=True))
            self._built[key] = z.id
        return len(self._built)

    def _check_town(self, msg: protocol.TownWelcome) -> None:
        """Load the server's town if none was given; refuse a town that is not the server's."""
        if self.town is None:
            from scenarios.errors import ScenarioError
            from scenarios.town import load_town

            try:
                self.town = load_town(msg.town)
            except ScenarioError:
                raise ValueError(
                    f"the server hosts the town {msg.town!r}, which is not a shipped town: "
                    "pass its file with --town FILE"
                ) from None
        town = self.town
        if town.name != msg.town:
            raise ValueError(f"the server hosts the town {msg.town!r}, not {town.name!r}: pass its file with --town")
        theirs = {str(z.get("id")): str(z.get("scenario")) for z in msg.zones}
        mine = {zid: z.scenario.name for zid, z in town.zones.items()}
        if theirs and theirs != mine:
            raise ValueError(
                f"the server's town {msg.town!r} has other zones than this town file "
                f"(server: {sorted(theirs.items())}; file: {sorted(mine.items())}): pass the server's file with --town"
            )

    # ------------------------------------------------------------ playing

    async def run(self) -> list[OccurrencePlay]:
        """Connect, hold the NPC, play every occurrence it is cast into until the connection closes.

        Returns:
            The occurrences played (also in :attr:`played`).

        Raises:
            ValueError: if the server refuses the NPC (an ``error`` before the welcome: a wrong
                secret, no such town NPC, an NPC of a kind the town drives, taken), hosts no
                town or another town, or a zone's scenario differs from the server's.
            OSError, websockets.exceptions.InvalidHandshake: if the server cannot be reached.
        """

        if self.town is None:  # learn the town from a first hello and let go
            await self._connect(probe=True)
        if not self._built:  # prepare (off the event loop), then hold the NPC
            await asyncio.to_thread(self.prepare)
        await self._connect(probe=False)
        return self.played

    async def _connect(self, *, probe: bool) -> None:
        """One connection: hello, the welcome checked; a probe says ``bye`` then, else it plays until the end."""
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        self.welcome = None
        async with connect(self.url, open_timeout=self.timeout, compression=None) as ws:
            hello = protocol.Hello(
                self.npc, None, "npc", None, secret=self.secret, controller=self.kind, occurrences=True
            )
            await ws.send(protocol.encode(hello))
            welcomed = False
            try:
                async for frame in ws:
                    msg = protocol.parse_server(frame)
                    if not welcomed:
                        welcomed = self._before_welcome(msg)
                        if welcomed and probe:
                            await ws.send(protocol.encode(protocol.Bye()))
                            break
                        continue
                    if await self._handle(ws, msg):
                        with contextlib.suppress(ConnectionClosed):
                            await ws.send(protocol.encode(protocol.Bye()))
                        break
            except ConnectionClosed:
                pass
            except asyncio.CancelledError:  # Ctrl-C: let go of the NPC at once (no grace period to wait out)
                with contextlib.suppress(ConnectionClosed):
                    await ws.send(protocol.encode(protocol.Bye()))
                raise

    def _before_welcome(self, msg: protocol.ServerMessage) -> bool:
        """A message before the welcome: ``True`` once it is the (checked) ``town_welcome``."""
        if isinstance(msg, protocol.Error):
            raise ValueError(f"the server refused the NPC: {msg.code}: {msg.message}")
        if isinstance(msg, protocol.Welcome):
            raise ValueError(
                f"the server hosts single {msg.scenario!r} encounters, not a town: run comity npc without --town"
            )
        if not isinstance(msg, protocol.TownWelcome):
            return False
        if msg.player_id != self.npc:
            raise ValueError(f"the server gave {msg.player_id!r}, not the town NPC {self.npc!r}")
        self._check_town(msg)
        self.welcome = msg
        return True

    async def _handle(self, ws: Any, msg: protocol.ServerMessage) -> bool:
        """One message after the welcome; ``True`` once the NPC has played its last occurrence."""
        if isinstance(msg, protocol.OccurrenceStart):
            self._begin(msg)
        elif isinstance(msg, protocol.State) and self.current is not None:
            move = self._act(self.current, msg)
            if move is not None:
                s = self.current.start
                await ws.send(protocol.encode(protocol.Act(move, s.zone, s.number, s.seat)))
                self.current.acts += 1
                self.acts_sent += 1
            self.states_read += 1  # after the act: a lockstep driver waits for both
        elif isinstance(msg, protocol.OccurrenceEnd):
            return self._finish(msg)
        elif isinstance(msg, protocol.Error):
            self.refused[msg.code] = self.refused.get(msg.code, 0) + 1
        return False

    def _zone(self, start: protocol.OccurrenceStart) -> ZoneSpec:
        assert self.town is not None
        z = self.town.zones.get(start.zone)
        if z is None:
            raise ValueError(f"the server cast the NPC into zone {start.zone!r}, which this town file has not")
        if z.scenario.content_hash != start.content_hash:
            raise ValueError(
                f"zone {start.zone!r}: the server's {start.scenario!r} (content hash {start.content_hash[:12]}, "
                f"set {start.overrides}) is not this town file's (content hash {z.scenario.content_hash[:12]}, "
                f"set {dict(z.scenario.overrides)}): pass the server's town file with --town"
            )
        return z

    def _begin(self, start: protocol.OccurrenceStart) -> None:
        z = self._zone(start)
        assert z.scenario.world is not None
        if start.seat not in z.scenario.world.seats:
            raise ValueError(f"zone {start.zone!r}: the server cast the NPC into an unknown seat {start.seat!r}")
        name = seat_controller(self.policy, z.scenario.world.seats[start.seat].role)
        controller = build_controller(name, ControllerContext(start.seat, z.scenario, observed_start=True))
        self.current = OccurrencePlay(
            start,
            name,
            controller,
            ShadowWorld(z.scenario.world, self.seed, start.seat),
            np.random.default_rng([self.seed, 7, start.number]),
        )

    def _act(self, play: OccurrencePlay, state: protocol.State) -> str | None:
        """Sync the shadow world with a frame of the occurrence and ask the controller for its move
        (``None`` on the frame of its end: nothing more to do)."""
        assert play.shadow is not None and play.controller is not None and play.rng is not None
        if play.frames == 0:
            mine = {play.start.seat: play.start.intention} if play.start.intention is not None else {}
            world = play.shadow.start(state, mine)
        else:
            world = play.shadow.sync(state)
        play.frames += 1
        if any(ev.get("type") == "episode_ended" for ev in state.events):
            return None
        move = play.controller.act(world, play.rng)
        d = getattr(play.controller, "last_decision", None)
        if d is not None and d.get("tick") == world.tick and "action" in d:
            play.decisions.append(json.loads(json.dumps(d)))
        return move.name.lower()

    def _finish(self, end: protocol.OccurrenceEnd) -> bool:
        play = self.current
        self.current = None
        if play is None or (end.zone, end.number) != (play.start.zone, play.start.number):
            return False
        play.end = end
        play.controller = play.shadow = None  # handed back: the routine walks the NPC again
        self.played.append(play)
        if self.on_occurrence is not None:
            self.on_occurrence(play)
        return self.max_occurrences is not None and len(self.played) >= self.max_occurrences

    def run_sync(self) -> list[OccurrencePlay]:
        """:meth:`run` in a fresh event loop."""
        return asyncio.run(self.run())
