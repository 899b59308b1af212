"""The town host: one persistent :class:`~game_server.town.world.TownWorld` ticking for connected people.

Rules of this module:

- The host owns the only reference to its town; connections never call it: they
  call :meth:`TownHost.join`, :meth:`TownHost.act`, :meth:`TownHost.chat`,
  :meth:`TownHost.look` and :meth:`TownHost.drop`, which record the request (or,
  for a join or a leave, change the town between two ticks on the event loop).
- One tick task steps the town at a fixed rate (:class:`~game_server.tick_schedule.TickSchedule`),
  with the last action each person sent since the previous tick (then ``stay``);
  NPCs the town drives itself (``TownWorld.add_agent``) need nothing from the host.
- After each tick every connected person gets a ``town_state`` of what they see
  (:mod:`game_server.town.view`), built and sent one by one: a client whose state
  cannot be built or sent loses that state only, never another's tick; a slow
  client skips states (:meth:`Client.push_state`).
- Chat is local: a ``say`` or ``emote`` goes (as ``chat``) to everyone within the
  chat radius at the next tick; each person has a token bucket for chat
  (``chat_rate`` a second, ``chat_burst`` at once) beside the server's message
  bucket, text is stripped and its runs of spaces collapsed, and lines over
  ``chat_max_chars`` are refused with the limit named.
- A dropped connection keeps its person standing in the town for ``grace_s`` (a
  reconnect with the welcome's token takes them back); ``bye`` or the end of the
  grace takes them out (mid-occurrence their seat goes on under an extra's controller).
- Logs: one run folder per host (:mod:`game_server.town.town_log`): the town log
  (joins, leaves, occurrences, rides, quest events, chat, positions every
  ``positions_every`` ticks) and one session log per finished occurrence
  (:func:`game_server.town.logs.write_occurrence_log`). A log that cannot be written
  makes the host *degraded* (``/healthz`` says so); the town goes on without logs.
- A connection holding a town NPC of a client kind that asked for its occurrences
  (``hello`` with ``occurrences: true``: a remote NPC, ``comity npc --town``) is told
  when the NPC is cast into an occurrence (``occurrence_start``: zone, number, scenario
  and its content hash, its seat and intention), then gets the occurrence's own
  ``state`` frames (the scenario's world, as a per-encounter NPC sees it; ``goal_reached``
  kept out) instead of ``town_state`` until ``occurrence_end`` (outcome, its goal).
  Only the holder of that NPC gets them. An ``act`` naming an occurrence (``zone``,
  ``number``, ``seat``) is refused unless the NPC plays that seat of that occurrence
  now (``wrong_occurrence``, ``not_your_seat``): a late one never moves it on the streets.
- An exception in a tick is logged and that tick's states are skipped; the town
  and every connection go on.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import re
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from game_server import protocol
from game_server.broadcast import PRIVATE_EVENTS
from game_server.seats import JoinError, Member, TickStats
from game_server.session_log import LogWriteError
from game_server.tick_schedule import TickSchedule
from game_server.town.logs import write_occurrence_log
from game_server.town.town_log import TownLog, new_run_dir
from game_server.town.view import TownView
from game_server.town.world import TownError

__all__ = ["LOGGED_EVENTS", "TownHost", "TownHostConfig"]

log = logging.getLogger("comity.town")

#: Town event types the town log keeps (street moves and zone-internal events stay out; quest events are in).
_UNLOGGED: Final = frozenset({"street", "zone_event"})
#: Town event types a person is told about (as a notice) when they concern them.
LOGGED_EVENTS: Final = frozenset({"joined", "left", "occurrence_started", "occurrence_ended", "rode"})
_SPACES: Final = re.compile(r"\s+")


@dataclass(frozen=True, slots=True)
class TownHostConfig:
    """Settings of one town host.

    Attributes:
        tick_hz: town ticks a second on the wall clock (``None``: the town's own rate).
        view: the viewport's ``(width, height)`` in cells.
        near_radius: who is listed as near (``nearby``, ``look``).
        chat_radius: who hears a ``say`` or ``emote``.
        chat_rate: chat lines a second one person may send on average.
        chat_burst: chat lines one person may send at once.
        chat_max_chars: longest chat line (after stripping).
        grace_s: seconds a dropped person stays in the town for a reconnect.
        max_people_per_address: people one address may have in the town at once (0: no limit).
        log_dir: where the run folder goes (``None``: no logs).
        positions_hz: position lines a second in the town log (on the town's clock).
        fsync_every: fsync the town log every N lines (0: never).
        seed: the town's seed (logged).
        tick_trace: a file to which each tick's start (wall clock, Unix seconds) and
            lateness (seconds) are appended, one ``START LATE`` line a tick
            (``bench/town_load.py`` reads it; ``None``: none).
    """

    tick_hz: float | None = None
    view: tuple[int, int] = (61, 21)
    near_radius: int = 8
    chat_radius: int = 8
    chat_rate: float = 1.0
    chat_burst: float = 5.0
    chat_max_chars: int = 200
    grace_s: float = 10.0
    max_people_per_address: int = 16
    log_dir: str | None = None
    positions_hz: float = 1.0
    fsync_every: int = 0
    seed: int = 0
    tick_trace: str | None = None


class _Bucket:
    """A token bucket (the server's :class:`TokenBucket` without importing the server)."""

    __slots__ = ("rate", "burst", "tokens", "stamp")

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst, self.tokens, self.stamp = rate, burst, burst, time.monotonic()

    def take(self, now: float) -> bool:
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@dataclass(slots=True)
class _Playing:
    """The occurrence a held NPC that follows its occurrences plays, and the last world tick sent."""

    occurrence: Any
    zone: str
    number: int
    seat: str
    sent: int = -1


@dataclass(slots=True)
class _Person:
    """A connected (or held) person: their connection, token, pending action and chat bucket.

    ``follows``: a held town NPC's connection asked for its occurrences (``hello.occurrences``);
    ``playing``: the occurrence it is being sent, if any; ``acts``: actions accepted from it;
    ``occurrence_states``: occurrence ``state`` frames sent to it."""

    pid: str
    name: str
    token: str
    address: str | None
    member: Member | None
    chat: _Bucket
    action: str = "stay"
    held_until: float | None = None
    notices: list[str] = field(default_factory=list)
    follows: bool = False
    playing: _Playing | None = None
    acts: int = 0
    occurrence_states: int = 0


class TownHost:
    """One persistent town for connected people (see the module docstring).

    Args:
        town: the running town (a :class:`~game_server.town.world.TownWorld`).
        config: the host's settings.

    Raises:
        ValueError: for a viewport or radius the view refuses.
    """

    def __init__(self, town: Any, config: TownHostConfig | None = None) -> None:
        self.town = town
        self.config = cfg = config or TownHostConfig()
        self.tick_hz = float(cfg.tick_hz or town.tick_hz)
        self.view = TownView(
            town, width=cfg.view[0], height=cfg.view[1], near_radius=cfg.near_radius, chat_radius=cfg.chat_radius
        )
        self.people: dict[str, _Person] = {}
        self._tokens: dict[str, str] = {}
        self._count = 0
        self._chat: list[tuple[str, str, str]] = []
        self.stats = TickStats()
        self.schedule = TickSchedule(self.tick_hz, 0.0, self.stats)
        self.positions_every = max(1, round(town.tick_hz / cfg.positions_hz)) if cfg.positions_hz > 0 else 0
        #: why logs are not written (``None``: healthy or logging off)
        self.degraded: str | None = None
        self.log_failures = 0
        self.run_dir: Path | None = None
        self.town_log: TownLog | None = None
        self.occurrence_logs: list[Path] = []
        self._rows: dict[str, tuple[str, ...]] | None = None
        self.joins = 0
        self.closed = False
        self._task: asyncio.Task[None] | None = None
        self._refreshed = -1
        #: called with (event, detail) for joins, leaves and occurrences (``comity serve``'s console)
        self.watch: Callable[[str, dict[str, Any]], None] | None = None
        if cfg.log_dir is not None:
            self._open_logs(cfg.log_dir)

    # ------------------------------------------------------------ logs

    def _open_logs(self, log_dir: str) -> None:
        try:
            self.run_dir = new_run_dir(log_dir, self.town.town.name)
            self.town_log = TownLog(self.run_dir, fsync_every=self.config.fsync_every)
            self.town_log.header(
                self.town, seed=self.config.seed, wall_hz=self.tick_hz, positions_every=self.positions_every
            )
        except OSError as exc:
            self._log_failed(exc)

    def _log_failed(self, exc: OSError) -> None:
        self.log_failures += 1
        if self.degraded is None:
            log.error("town logs cannot be written (%s): the town goes on without them", exc)
        self.degraded = f"town logs cannot be written: {exc.strerror or exc}"

    def _write(self, what: str, *args: Any, **kw: Any) -> None:
        """Call the town log's writer ``what`` (``event``, ``chat``, ``positions``, ``footer``) unless logs are off."""
        if self.town_log is None or self.town_log.closed or self.degraded is not None:
            return
        try:
            getattr(self.town_log, what)(*args, **kw)
        except (LogWriteError, OSError) as exc:
            self._log_failed(exc)

    def _write_occurrences(self) -> dict[tuple[str, int], str]:
        """Write a session log for each occurrence that ended since the last call; ``(zone, number) -> file name``."""
        records = self.town.records
        names: dict[tuple[str, int], str] = {}
        if self.run_dir is not None and self.degraded is None:
            for rec in records:
                try:
                    path = write_occurrence_log(
                        rec, self.run_dir, town=self.town.town.name, town_hz=self.town.tick_hz, extras=self.town.extras
                    )
                except (LogWriteError, OSError) as exc:
                    self._log_failed(exc)
                    break
                self.occurrence_logs.append(path)
                names[(rec.zone, rec.number)] = path.name
        records.clear()  # the session logs are their store: a town that runs for days keeps none in memory
        return names

    # ------------------------------------------------------------ requests from connections

    def join(self, member: Member, hello: protocol.Hello, address: str | None) -> tuple[str, str]:
        """Put a client who said hello in the town (or back, with a token), between two ticks.

        Returns:
            ``(town id, token)``.

        Raises:
            JoinError: ``bad_token`` for a token no person holds; ``no_observers`` for role
                ``observer``; ``npc_taken`` for a town NPC of a client kind another
                connection holds; ``too_many_people`` over the per-address limit; ``town_full``
                when the town is full (or the spawn is taken); ``shutting_down`` after close.
                With ``occurrences`` (a remote NPC): ``invalid`` unless the role is ``npc``,
                ``no_town_npc`` when the name is no town NPC's id, ``npc_not_client`` when
                that NPC's kind is one the town drives itself.

        A hello with role ``npc`` (the server checked its secret) whose name is the id of
        a town NPC of a client kind (``person``, ``remote``, ``client``) holds that NPC:
        its moves come from this connection (its routine walks it on ticks without one),
        and when the connection goes the NPC stays in the town on its routine.
        """
        if self.closed:
            raise JoinError("shutting_down", "the town is closing")
        if hello.token is not None:
            pid = self._tokens.get(hello.token)
            if pid is None or pid not in self.people:
                raise JoinError("bad_token", "field 'token': nobody in the town holds this token", "token")
            p = self.people[pid]
            old, p.member, p.held_until = p.member, member, None
            p.follows, p.playing = bool(hello.occurrences) and pid in self.town.agents, None  # told again
            if old is not None and old is not member:
                old.close_soon(1008, "replaced by a newer connection")
            self._tell("rejoined", pid=pid, name=p.name)
            return pid, p.token
        if hello.role == "observer":
            raise JoinError("no_observers", "field 'role': a town has no observers; join as a player", "role")
        agent = self.town.agents.get(hello.name) if hello.role == "npc" else None
        if hello.occurrences:
            self._check_follower(hello, agent)
        if agent is not None and agent.client:  # a town NPC of a client kind: this connection holds it
            if agent.id in self.people:
                raise JoinError("npc_taken", f"the town NPC {agent.id!r} is held by another connection", "name")
            token = secrets.token_urlsafe(16)
            name = self.town.people[agent.id].name
            self.people[agent.id] = _Person(
                agent.id,
                name,
                token,
                address,
                member,
                _Bucket(self.config.chat_rate, self.config.chat_burst),
                follows=bool(hello.occurrences),
            )
            self._tokens[token] = agent.id
            self.town.hold(agent.id, hello.controller)
            self.joins += 1
            self._write(
                "event",
                self.town.tick,
                {
                    "type": "npc_held",
                    "tick": self.town.tick,
                    "person": agent.id,
                    "kind": agent.kind,
                    "controller": hello.controller,
                    "occurrences": bool(hello.occurrences),
                },
            )
            self._tell("joined", pid=agent.id, name=name)
            return agent.id, token
        cap = self.config.max_people_per_address
        if cap > 0 and address is not None:
            mine = sum(1 for p in self.people.values() if p.address == address)
            if mine >= cap:
                raise JoinError(
                    "too_many_people", f"your address already has {mine} people in the town (at most {cap})"
                )
        self._count += 1
        pid = f"p{self._count}"
        try:
            self.town.join(pid, name=hello.name, role="npc" if hello.role == "npc" else "person")
        except TownError as exc:
            raise JoinError("town_full", str(exc)) from None
        token = secrets.token_urlsafe(16)
        self.people[pid] = _Person(
            pid, hello.name, token, address, member, _Bucket(self.config.chat_rate, self.config.chat_burst)
        )
        self._tokens[token] = pid
        self.joins += 1
        self._tell("joined", pid=pid, name=hello.name)
        return pid, token

    def _check_follower(self, hello: protocol.Hello, agent: Any) -> None:
        """Refuse a hello asking for occurrences unless it names a town NPC of a client kind (role ``npc``)."""
        if hello.role != "npc":
            raise JoinError(
                "invalid", "field 'occurrences': only a hello with role npc holding a town NPC asks for them", "role"
            )
        held = sorted(a.id for a in self.town.agents.values() if a.client)
        if agent is None:
            known = ", ".join(sorted(self.town.agents)) or "none"
            raise JoinError(
                "no_town_npc",
                f"field 'name': the town has no NPC {hello.name!r} (its NPCs: {known}; "
                f"held by clients: {', '.join(held) or 'none'})",
                "name",
            )
        if not agent.client:
            raise JoinError(
                "npc_not_client",
                f"field 'name': the town NPC {agent.id!r} is of kind {agent.kind!r}: the town drives it; "
                f"start the server with --npc-kinds {agent.id}=remote to hold it from a client",
                "name",
            )

    def _level_rows(self) -> dict[str, tuple[str, ...]]:
        """Every level's static map rows (:func:`gm_rows`), built once (a crowd joining asks for them each)."""
        if self._rows is None:
            self._rows = {name: tuple(gm_rows(self.town, name)) for name in self.town.town.levels}
        return self._rows

    def welcome(self, pid: str) -> str:
        """The ``town_welcome`` frame for ``pid``."""
        town = self.town
        return protocol.encode(
            protocol.TownWelcome(
                pid,
                self.people[pid].token,
                town.town.name,
                self.tick_hz,
                self._level_rows(),
                (self.view.width, self.view.height),
                self.view.near_radius,
                self.view.chat_radius,
                tuple(
                    {"id": z.id, "scenario": z.scenario.name, "level": z.level, "at": list(z.at)}
                    for z in town.town.zones.values()
                ),
                town.town.doc,
            )
        )

    def act(
        self, pid: str, action: str, zone: str | None = None, number: int | None = None, seat: str | None = None
    ) -> None:
        """Record ``pid``'s action for the next tick (the last one before a tick wins).

        Args:
            pid: who acts.
            action: an action name.
            zone, number, seat: the occurrence and seat the action is for (all or none).

        Raises:
            JoinError: for an action naming an occurrence: ``wrong_occurrence`` unless ``pid``
                takes part in occurrence ``number`` of ``zone`` now (a late action, or another
                one's); ``not_your_seat`` when its seat there is not ``seat``. The action is
                dropped; nothing else changes.
        """
        if zone is not None or number is not None or seat is not None:
            p = self.town.people.get(pid)
            occ = self.town.zones[p.zone].occurrence if p is not None and p.zone is not None else None
            if occ is None or p is None or p.zone != zone or occ.number != number:
                now = "none" if occ is None or p is None else f"{p.zone} #{occ.number}"
                raise JoinError(
                    "wrong_occurrence",
                    f"field 'zone': you do not take part in {str(zone)[:40]!r} #{number} (now: {now}); action dropped",
                    "zone",
                )
            mine = occ.seat_of.get(pid)
            if mine != seat:
                raise JoinError(
                    "not_your_seat",
                    f"field 'seat': your seat in {zone} #{number} is {mine!r}, not {str(seat)[:40]!r}; action dropped",
                    "seat",
                )
        p = self.people[pid]
        p.action = action
        p.acts += 1

    def chat(self, pid: str, kind: str, text: str) -> None:
        """Queue a local ``say`` or ``emote`` for the next tick.

        Raises:
            JoinError: ``chat_rate_limited`` over the person's chat bucket; ``invalid``
                (field ``text``) for a line empty after stripping or longer than the limit.
        """
        p = self.people[pid]
        line = _SPACES.sub(" ", text).strip()
        if not line:
            raise JoinError("invalid", "field 'text': nothing to say once spaces are stripped", "text")
        if len(line) > self.config.chat_max_chars:
            raise JoinError(
                "invalid", f"field 'text': {len(line)} characters; at most {self.config.chat_max_chars}", "text"
            )
        if not p.chat.take(time.monotonic()):
            raise JoinError(
                "chat_rate_limited",
                f"too much chat; at most {self.config.chat_rate:g} lines a second ({self.config.chat_burst:g} at once)",
            )
        self._chat.append((pid, kind, line))

    def look(self, pid: str) -> str:
        """The ``description`` frame answering ``pid``'s ``look`` (what is around them now)."""
        self._refresh()
        d = self.view.describe(pid)
        return protocol.encode(
            protocol.Description(
                d["tick"],
                d["place"],
                d["text"],
                tuple(d["exits"]),
                tuple(d["here"]),
                tuple(d["objects"]),
                tuple(d["zones"]),
            )
        )

    def drop(self, member: Member, *, for_good: bool, now: float) -> None:
        """A connection ended: hold its person for the grace period, or (``bye``, no grace) take them out."""
        for p in self.people.values():
            if p.member is member:
                break
        else:
            return
        p.member = None
        if for_good or self.config.grace_s <= 0:
            self._leave(p.pid)
        else:
            p.held_until = now + self.config.grace_s

    def _leave(self, pid: str) -> None:
        p = self.people.pop(pid)
        self._tokens.pop(p.token, None)
        if pid in self.town.agents:  # a held town NPC stays in the town: its routine walks it again
            self.town.release(pid)
            self._write("event", self.town.tick, {"type": "npc_released", "tick": self.town.tick, "person": pid})
            self._tell("left", pid=pid, name=p.name)
            return
        try:
            self.town.leave(pid)
        except TownError:  # not in the town any more (cannot happen: the host is the only one to take people out)
            log.exception("town leave failed for %s", pid)
        self._tell("left", pid=pid, name=p.name)

    def _tell(self, event: str, **detail: Any) -> None:
        if self.watch is not None:
            try:
                self.watch(event, detail)
            except Exception:  # an onlooker never breaks the town
                log.exception("town watch failed")

    # ------------------------------------------------------------ ticking

    def start_task(self) -> asyncio.Task[None]:
        """Start the tick task (idempotent)."""
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._run(), name="town")
        return self._task

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        self.schedule.begin(loop.time())
        # line-buffered: a server killed mid-run (a bench's) keeps its trace up to the last tick
        trace = open(self.config.tick_trace, "a", buffering=1) if self.config.tick_trace else None  # noqa: SIM115
        try:
            await self._ticks(loop, trace)
        finally:
            if trace is not None:
                trace.close()

    async def _ticks(self, loop: asyncio.AbstractEventLoop, trace: Any) -> None:
        while not self.closed:
            late = await self.schedule.wait_next(loop)
            if self.closed:
                break
            if trace is not None:
                trace.write(f"{time.time():.6f} {max(0.0, late):.6f}\n")
            t0 = loop.time()
            try:
                self.tick(late)
            except Exception:  # our bug (or a controller's): this tick's states are lost, the town goes on
                log.exception("town tick %s failed", self.town.tick)
            self.stats.ticks += 1
            self.stats.busy_s += loop.time() - t0

    def _refresh(self) -> None:
        if self._refreshed != self.town.tick:
            self.view.refresh()
            self._refreshed = self.town.tick

    def tick(self, late_s: float = 0.0) -> None:
        """One town tick: held people expire, actions and chat are applied, the town steps, states go out."""
        now = time.monotonic()
        for p in [p for p in self.people.values() if p.held_until is not None and now >= p.held_until]:
            self._leave(p.pid)
        actions = {}
        for p in self.people.values():
            if p.action != "stay":
                actions[p.pid] = p.action
                p.action = "stay"
        self._refresh()
        chat, self._chat = self._chat, []
        tick = self.town.tick + 1
        for pid, kind, text in chat:
            if pid not in self.people:
                continue
            heard = self.view.hearers(pid)
            frame = protocol.encode(protocol.Chat(pid, self.people[pid].name, kind, text, tick))  # type: ignore[arg-type]
            for h in heard:
                q = self.people.get(h)
                if q is not None and q.member is not None:
                    q.member.push(frame)
            self._write(
                "chat",
                tick,
                {"from": pid, "name": self.people[pid].name, "how": kind, "text": text, "heard_by": heard},
            )
        events = self.town.step(actions)
        self._refresh()
        self._after_step(events)
        stamp = time.time()
        for p in self.people.values():
            if p.follows and p.member is not None and self._follow(p, events, stamp):
                continue  # it is sent its occurrence's state instead of the town's
            if p.member is None:
                continue
            try:
                body = self.view.state_json(p.pid)
            except Exception:  # one person's state failing never costs the others theirs
                log.exception("town state for %s failed", p.pid)
                continue
            notices, p.notices = p.notices, []
            said = json.dumps(notices, ensure_ascii=False) if notices else "[]"
            p.member.push_state(
                f'{{"type":"town_state",{body[1:-1]},"events":[],"messages":{said},"time":{stamp:.3f}}}'
            )
        if self.positions_every and self.town.tick % self.positions_every == 0:
            self._write(
                "positions",
                self.town.tick,
                self.town.tick / self.town.tick_hz,
                self.town.snapshot(),
            )

    def _follow(self, p: _Person, events: list[Any], stamp: float) -> bool:
        """Send a held NPC that follows its occurrences what its occurrence did this tick.

        The end of the occurrence it was sent (its last ``state``, then ``occurrence_end``),
        the start of a new one (``occurrence_start``, then the ``state`` the NPC's controller
        starts from), and on every world tick of the occurrence a ``state`` of its world with
        that tick's public events. Returns whether it plays an occurrence now (no
        ``town_state`` then: a droppable frame would replace its unsent occurrence state).
        """
        assert p.member is not None
        pl = p.playing
        if pl is not None:
            occ = pl.occurrence
            if occ.world.tick != pl.sent:
                self._send_occurrence_state(p, pl, events, stamp)
            if occ.done:
                rec = occ.record
                outcome = rec.outcome or {}
                me = (outcome.get("agents") or {}).get(pl.seat) or {}
                p.member.push(
                    protocol.encode(
                        protocol.OccurrenceEnd(
                            pl.zone,
                            pl.number,
                            pl.seat,
                            str(rec.reason or ""),
                            bool(me.get("goal_reached")),
                            outcome,
                            rec.metrics or {},
                            int(occ.world.tick),
                            int(self.town.tick),
                        )
                    )
                )
                p.playing = pl = None
        person = self.town.people.get(p.pid)
        if pl is None and person is not None and person.zone is not None:
            zs = self.town.zones[person.zone]
            occ = zs.occurrence
            if occ is None or p.pid not in occ.seat_of:
                return False
            z = zs.spec
            seat = occ.seat_of[p.pid]
            world = occ.world
            p.member.push(
                protocol.encode(
                    protocol.OccurrenceStart(
                        z.id,
                        occ.number,
                        z.scenario.name,
                        z.scenario.content_hash,
                        {str(k): str(v) for k, v in dict(z.scenario.overrides).items()},
                        seat,
                        str(world.roles[seat]),
                        occ.intentions.get(seat),
                        {a: str(r) for a, r in world.roles.items()},
                        float(world.tick_hz),
                        tuple(world.map_rows()),
                        (int(z.at[0]), int(z.at[1])),
                        z.level,
                        int(self.town.tick),
                    )
                )
            )
            p.playing = pl = _Playing(occ, z.id, occ.number, seat)
            self._send_occurrence_state(p, pl, [], stamp, quest=world.quest(seat))
        return pl is not None

    def _send_occurrence_state(
        self, p: _Person, pl: _Playing, events: list[Any], stamp: float, quest: Any = None
    ) -> None:
        """One ``state`` frame of ``pl``'s occurrence world for ``p`` (this tick's public events of that occurrence)."""
        assert p.member is not None
        world = pl.occurrence.world
        snap = world.snapshot()
        mine = [
            e.event
            for e in events
            if e.type == "zone_event" and e.zone == pl.zone and e.number == pl.number
            if e.event.get("type") not in PRIVATE_EVENTS
        ]
        shared = protocol.state_shared_part(
            int(world.tick), snap.get("entities", []), snap.get("objects", []), mine, snap.get("timers"), stamp
        )
        p.member.push_state(protocol.encode_state(shared, pl.seat, [], quest))
        pl.sent = int(world.tick)
        p.occurrence_states += 1

    def _after_step(self, events: list[Any]) -> None:
        """Log the tick's town events, write finished occurrences' logs, queue the notices people get."""
        ended = [e for e in events if e.type == "occurrence_ended"]
        names = self._write_occurrences() if ended else {}
        for e in events:
            if e.type in _UNLOGGED:
                continue
            d = e.to_dict()
            if e.type == "occurrence_ended":
                d["log"] = names.get((e.zone, e.number))
            self._write("event", e.tick, d)
            if e.type == "occurrence_started":
                for pid, seat in e.cast.items():
                    if pid in self.people:
                        self.people[pid].notices.append(
                            f"an encounter of {e.zone} ({e.scenario}) starts: you are {seat}"
                        )
                self._tell("occurrence_started", zone=e.zone, number=e.number, cast=dict(e.cast))
            elif e.type == "occurrence_ended":
                for pid, reached in e.goals.items():
                    if pid in self.people:
                        self.people[pid].notices.append(
                            f"the encounter of {e.zone} is over ({e.reason}): goal {'reached' if reached else 'missed'}"
                        )
                self._tell("occurrence_ended", zone=e.zone, number=e.number, reason=e.reason, log=d["log"])
            elif e.type == "rode" and e.person in self.people:
                self.people[e.person].notices.append(f"you rode from {e.frm} to {e.to} ({e.level})")
            elif e.type in ("quest_given", "quest_step", "quest_completed") and e.person in self.people:
                self.people[e.person].notices.append(_quest_notice(d))
            elif e.type not in LOGGED_EVENTS:
                for key in ("person", "agent", "pid"):
                    who = getattr(e, key, None)
                    if isinstance(who, str) and who in self.people:
                        self.people[who].notices.append(f"{e.type}: {_short(d)}")
                        break

    # ------------------------------------------------------------ the end

    def close(self, reason: str) -> None:
        """Stop ticking, write the footer (occurrences still running are named there), close every connection."""
        if self.closed:
            return
        self.closed = True
        running = {zid: occ.number for zid, occ in self.town.occurrences().items()}
        last = self.town_log.last_positions if self.town_log is not None else None
        if self.positions_every and last != self.town.tick:  # the last frame: where everyone was at the end
            self._write("positions", self.town.tick, self.town.tick / self.town.tick_hz, self.town.snapshot())
        self._write(
            "footer",
            ticks=self.town.tick,
            reason=reason,
            occurrences=len(self.occurrence_logs),
            running=running,
            joins=self.joins,
            timing={
                "ticks": self.stats.ticks,
                "late": self.stats.late,
                "skipped": self.stats.skipped,
                "max_late_s": self.stats.max_late_s,
                "busy_s": self.stats.busy_s,
            },
        )
        code, why = (1001, "server shutting down") if reason == "shutdown" else (1000, "the town closed")
        for p in self.people.values():
            if p.member is not None:
                p.member.close_soon(code, why)

    async def stop(self, reason: str = "shutdown") -> None:
        """:meth:`close`, then wait for the tick task to finish."""
        self.close(reason)
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task


def gm_rows(town: Any, level: str) -> list[str]:
    """The static map rows of ``level`` in canonical glyphs (``#`` wall, ``.`` floor, ``_`` lift ...)."""
    from scenarios.world_spec import TILES

    return ["".join(TILES[t][1] for t in row) for row in town.town.levels[level].tiles]


def _quest_notice(d: dict[str, Any]) -> str:
    """What a person is told of their quest's events, in words."""
    if d["type"] == "quest_given":
        steps = "; then ".join(d.get("steps") or ())
        return f"new quest: {d['text']}" + (f" ({steps})" if steps else "")
    if d["type"] == "quest_step":
        return f"done: {d['text']}"
    return "quest complete!"


def _short(d: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in d.items() if k not in ("type", "tick"))[:160]
