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
class _Person:
    """A connected (or held) person: their connection, token, pending action and chat bucket."""

    pid: str
    name: str
    token: str
    address: str | None
    member: Member | None
    chat: _Bucket
    action: str = "stay"
    held_until: float | None = None
    notices: list[str] = field(default_factory=list)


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
            if old is not None and old is not member:
                old.close_soon(1008, "replaced by a newer connection")
            self._tell("rejoined", pid=pid, name=p.name)
            return pid, p.token
        if hello.role == "observer":
            raise JoinError("no_observers", "field 'role': a town has no observers; join as a player", "role")
        agent = self.town.agents.get(hello.name) if hello.role == "npc" else None
        if agent is not None and agent.client:  # a town NPC of a client kind: this connection holds it
            if agent.id in self.people:
                raise JoinError("npc_taken", f"the town NPC {agent.id!r} is held by another connection", "name")
            token = secrets.token_urlsafe(16)
            name = self.town.people[agent.id].name
            self.people[agent.id] = _Person(
                agent.id, name, token, address, member, _Bucket(self.config.chat_rate, self.config.chat_burst)
            )
            self._tokens[token] = agent.id
            self.joins += 1
            self._write(
                "event",
                self.town.tick,
                {"type": "npc_held", "tick": self.town.tick, "person": agent.id, "kind": agent.kind},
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

    def act(self, pid: str, action: str) -> None:
        """Record ``pid``'s action for the next tick (the last one before a tick wins)."""
        self.people[pid].action = action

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
