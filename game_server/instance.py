"""One instance: a World, its seats, its tick task and its session log.

Rules of this module:

- The instance owns the only reference to its :class:`World`; the world is touched
  only from the event loop, inside a tick or a join.
- Connections never call the world: they call :meth:`Instance.submit_action`,
  :meth:`Instance.submit_chat` and :meth:`Instance.submit_answer`, which only
  record the request; the tick task applies them.
- The jobs are split: :mod:`game_server.tick_schedule` says when a tick is due,
  :mod:`game_server.seating` fills the seats and collects their actions,
  :mod:`game_server.broadcast` sends the state, :mod:`game_server.questionnaire_phase`
  checks answers, :mod:`game_server.session_log` writes the typed records; this
  module runs the episode through its phases (:mod:`game_server.phases`).
- Seats that no client holds are driven by controllers built by name through
  :class:`game_server.controllers.SeatControllers` (see :mod:`game_server.seating`).
- Nothing one client sends can end another's episode: text is checked by the
  protocol, and any exception in a tick ends only that instance, with
  ``internal_error`` in its footer and every client closed with a reason.
- A log that cannot be written (a full disk) ends the episode cleanly: clients are
  closed with 1011 and the reason, and ``on_log_failure`` tells the server.
- :attr:`Instance.watch` hears seat changes, phase changes and the outcome
  (``comity serve`` prints them); an exception in it never reaches the tick.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import time
from collections.abc import Callable
from typing import Any

from game_server import protocol
from game_server.broadcast import Broadcaster, BroadcasterFactory, SharedBroadcast, named_snapshot, public_events
from game_server.controllers import Controller, SeatControllers
from game_server.jsonable import json_safe
from game_server.phases import Phase, PhaseError, next_phase
from game_server.questionnaire_phase import Questionnaire
from game_server.seating import SeatTable
from game_server.seats import (
    DEFAULT_QUESTIONNAIRE,
    InstanceConfig,
    JoinError,
    Member,
    Seat,
    SeatKind,
    TickStats,
)
from game_server.session_log import (
    AnswerRecord,
    FooterRecord,
    HeaderRecord,
    LogRecord,
    LogWriteError,
    SeatRecord,
    SessionLog,
    TickRecord,
    software_versions,
)
from game_server.tick_schedule import TickSchedule, phase_offset

__all__ = [
    "DEFAULT_QUESTIONNAIRE",
    "Controller",
    "Instance",
    "InstanceConfig",
    "JoinError",
    "Member",
    "Phase",
    "PhaseError",
    "Seat",
    "SeatKind",
    "TickStats",
]


log = logging.getLogger("comity.instance")

#: Close code and reason of every connection when the session log cannot be written.
LOG_FAILED_CLOSE = 1011


class Instance:
    """One World with its seats, tick task and log.

    Args:
        instance_id: short id, unique within the server.
        world: the World (already constructed and seeded).
        seed: the seed it was built with (logged).
        config: shared settings.
        controllers: who drives the seats no client holds (names, scenario, people model).
        broadcaster: builds the state fan-out (default :class:`SharedBroadcast`).
        on_log_failure: called once with the error if the session log cannot be written.
    """

    def __init__(
        self,
        instance_id: str,
        world: Any,
        seed: int,
        config: InstanceConfig,
        controllers: SeatControllers,
        *,
        broadcaster: BroadcasterFactory | None = None,
        on_log_failure: Callable[[OSError], None] | None = None,
    ) -> None:
        self.id = instance_id
        self.world = world
        self.seed = seed
        self.config = config
        self.phase = Phase.WAITING
        self.stats = TickStats()
        #: ``watch(instance, event, detail)`` hears seat changes (``seat``), phase changes
        #: (``phase``) and the outcome (``ended``); ``comity serve`` prints them. Never raises into the tick.
        self.watch: Callable[[Instance, str, dict[str, Any]], None] | None = None
        self.observers: list[Member] = []
        self.log: SessionLog | None = None
        self.outcome: Any = None
        self.metrics: dict[str, Any] = {}
        #: why the instance closed (``None`` while open)
        self.reason: str | None = None
        #: the address of the client that opened it (``None``: the server or a study)
        self.opened_by: str | None = None
        self.closed_at: float | None = None
        self._chat: list[tuple[Seat, str, str]] = []
        self._notices: list[str] = []
        self._started = asyncio.Event()
        self._finished = asyncio.Event()
        self._ended_at = 0.0
        self._task: asyncio.Task[None] | None = None
        self._on_log_failure = on_log_failure
        self._map = tuple(world.map_rows())
        self._schedule = TickSchedule(config.tick_hz, phase_offset(instance_id), self.stats)
        self.seat_table = SeatTable(world, seed, config, controllers, self._seat_changed, self._notices.append)
        self.seats: dict[str, Seat] = self.seat_table.seats
        self.questionnaire = Questionnaire(config, self.seat_table)
        make = broadcaster or SharedBroadcast
        self._broadcaster: Broadcaster = make(self.seat_table, self.observers, world)

    # ------------------------------------------------------------ joining

    def free_seat(self, role: protocol.Role) -> Seat | None:
        """The seat a new client with ``role`` would take here, or ``None``.

        Args:
            role: ``player`` (a human seat) or ``npc`` (the NPC's seat, unless a client holds it).

        Returns:
            The seat, or ``None`` if there is none free (or the episode is over).
        """
        if self.phase not in (Phase.WAITING, Phase.RUNNING):
            return None
        return self.seat_table.free_seat(role, waiting=self.phase == Phase.WAITING)

    def welcome(self, seat: Seat | None, token: str, role: protocol.Role) -> protocol.Welcome:
        """The welcome message for a client who took ``seat`` (``None``: an observer)."""
        quest = json_safe(self.world.quest(seat.agent_id)) if seat is not None else None
        phase = {Phase.WAITING: "waiting", Phase.RUNNING: "running"}.get(self.phase, "ended")
        return protocol.Welcome(
            seat.agent_id if seat else None,
            token,
            self.id,
            self.config.scenario,
            self._map,
            float(self.config.tick_hz),
            quest,
            role,
            {s.agent_id: s.kind.value for s in self.seat_table},
            phase,  # type: ignore[arg-type]
            dict(self.config.study) if self.config.study else None,
            self.config.start_on_action and self.phase == Phase.WAITING,
        )

    def waiting_state(self, seat: Seat | None) -> str | None:
        """The world before its first tick, as a ``state`` frame for ``seat``, while it waits for first actions.

        With ``start_on_action`` a person sees the scene (and reads it) before the
        episode starts; nothing ticks and nothing is logged.

        Args:
            seat: the seat the frame is for (``None``: an observer).

        Returns:
            The frame, or ``None`` unless the episode is waiting for first actions.
        """
        if not self.config.start_on_action or self.phase != Phase.WAITING:
            return None
        snap = named_snapshot(self.world, self.seat_table)
        shared = protocol.state_shared_part(
            int(snap.get("tick", 0)), snap.get("entities", []), snap.get("objects", []), [], snap.get("timers"), None
        )
        common = protocol.encode_state_common(shared, [])
        return protocol.encode_state_for(common, seat.agent_id if seat else None, None)

    def take_seat(self, seat: Seat, member: Member, name: str, controller: str | None = None) -> str:
        """Give ``seat`` to a newly connected client.

        Args:
            seat: a seat from :meth:`free_seat`.
            member: the connection.
            name: the display name.
            controller: what drives the client, as its ``hello`` says (logged with the seat).

        Returns:
            The seat's new token.
        """
        token = self.seat_table.take(seat, member, name, controller)
        self._notices.append(f"{name} joined as {seat.agent_id}")
        self._maybe_start()
        return token

    def rejoin(self, seat: Seat, member: Member) -> None:
        """Give a seat back to its token holder (a reconnect); an older live connection is closed."""
        self.seat_table.rejoin(seat, member)

    def leave(self, member: Member, *, for_good: bool, now: float) -> None:
        """A client dropped (held for the grace period) or said bye (released at once)."""
        if member in self.observers:
            self.observers.remove(member)
            return
        self.seat_table.leave(
            member, for_good=for_good, now=now, running=self.phase == Phase.RUNNING, waiting=self.phase == Phase.WAITING
        )

    def seat_of_token(self, token: str) -> Seat | None:
        """The seat a token holds here, if any."""
        return self.seat_table.seat_of_token(token)

    def _tell(self, event: str, **detail: Any) -> None:
        """Tell :attr:`watch` about ``event``; an exception in it is swallowed (an onlooker never breaks an episode)."""
        if self.watch is not None:
            with contextlib.suppress(Exception):
                self.watch(self, event, detail)

    def _seat_changed(self, seat: Seat, what: str) -> None:
        if what == "person_type":  # logged, not announced: nobody changed seats
            self._write(
                SeatRecord(
                    int(self.world.tick),
                    seat.agent_id,
                    what,
                    seat.participant,
                    self.seat_table.controller_kind(seat),
                    person_type=self.seat_table.person_type(seat),
                )
            )
            return
        self._tell("seat", seat=seat.agent_id, what=what, name=seat.name, kind=seat.kind.value)
        self._write(
            SeatRecord(
                int(self.world.tick), seat.agent_id, what, seat.participant, self.seat_table.controller_kind(seat)
            )
        )

    # ------------------------------------------------------------ requests from connections

    def submit_action(self, seat: Seat, action: str) -> None:
        """Record the action for the seat's next tick (the last one before a tick wins)."""
        seat.action = action
        if not seat.acted:
            seat.acted = True
            self._maybe_start()

    def submit_chat(self, seat: Seat, kind: str, text: str) -> None:
        """Queue a say or emote for the next tick."""
        self._chat.append((seat, kind, text))

    def submit_answer(self, seat: Seat, item: str, value: int) -> None:
        """Record one questionnaire answer and log it.

        Raises:
            JoinError: ``no_questionnaire`` before the episode ends or for a seat that is
                not a person's; ``invalid`` for an item not asked or a value outside its
                scale (field names which).
        """
        if self.phase != Phase.ENDED:
            raise JoinError("no_questionnaire", "the questionnaire opens when the episode ends")
        if not self.questionnaire.asked(seat):
            raise JoinError("no_questionnaire", "only people are asked the questionnaire")
        self.questionnaire.check(item, value)
        seat.answers[item] = value
        self._write(AnswerRecord(seat.participant, seat.agent_id, item, value))
        if self.questionnaire.all_answered():
            self.close(self.questionnaire.reason())

    # ------------------------------------------------------------ the log

    def _write(self, record: LogRecord) -> None:
        """Write one record if the log is open; a failed write ends the episode (:meth:`_log_failed`)."""
        if self.log is None or self.log.closed:
            return
        try:
            self.log.write(record)
        except LogWriteError as exc:
            self._log_failed(exc)

    def _log_failed(self, exc: OSError) -> None:
        log.error("instance %s: %s; the episode is closed", self.id, exc)
        if self._on_log_failure is not None:
            self._on_log_failure(exc)
        self.close("log_failed", detail=f"the session log cannot be written ({exc.strerror or exc})")

    def _conditions(self) -> dict[str, Any]:
        """The logged conditions; a remote NPC's own controller kind replaces the bare ``remote``."""
        cond = dict(self.config.conditions)
        kind = self.seat_table.remote_npc_kind()
        if kind is not None:
            cond["npc_client"] = kind
            if cond.get("npc") == "remote":
                cond["npc"] = f"remote:{kind}"
        return cond

    def _open_log(self) -> None:
        if self.config.log_dir is None:
            return
        try:
            self.log = SessionLog.create(
                self.config.log_dir, self.config.scenario, self.id, fsync_every=self.config.fsync_every
            )
            self.log.write_header(
                HeaderRecord(
                    scenario=self.config.scenario,
                    content_hash=self.config.content_hash,
                    seed=self.seed,
                    instance=self.id,
                    tick_hz=self.config.tick_hz,
                    conditions=self._conditions(),
                    versions=dict(software_versions()),
                    seats={
                        s.agent_id: {
                            "role": s.role,
                            "kind": s.kind.value,
                            "participant": s.participant,
                            "controller": self.seat_table.controller_kind(s),
                        }
                        for s in self.seat_table
                    },
                    questionnaire=tuple(self.config.questionnaire),
                    map=self._map,
                    hash=self.world.trajectory_hash(),
                )
            )
        except (LogWriteError, FileExistsError) as exc:
            self._log_failed(exc)

    # ------------------------------------------------------------ phases

    def _go(self, event: str) -> Phase:
        self.phase = next_phase(self.phase, event, f"instance {self.id}")
        self._tell("phase", step=event, phase=self.phase.name.lower())
        return self.phase

    def _maybe_start(self) -> None:
        if self.phase == Phase.WAITING and self.seat_table.all_connected():
            if self.config.start_on_action and not all(s.acted for s in self.seat_table if s.kind == SeatKind.HUMAN):
                return
            self._go("start")
            self._started.set()
            self._open_log()

    def start_task(self) -> asyncio.Task[None]:
        """Start the tick task (idempotent); it waits for the seats, then ticks."""
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._run(), name=f"instance-{self.id}")
        return self._task

    async def wait_closed(self) -> None:
        """Return once the footer is written (or the instance was stopped)."""
        await self._finished.wait()

    async def _run(self) -> None:
        """The tick task: any exception ends this instance only (``internal_error``), never silently."""
        try:
            await self._episode()
        except asyncio.CancelledError:
            raise
        except Exception:  # our bug (or a controller's): end this episode cleanly, keep the server
            log.exception("instance %s: tick %s failed", self.id, self.world.tick)
            self.close("internal_error")

    async def _episode(self) -> None:
        await self._started.wait()
        if self.phase != Phase.RUNNING:
            return
        loop = asyncio.get_running_loop()
        self._schedule.begin(loop.time())
        self._broadcast([])
        await self._broadcaster.flush()
        while self.phase == Phase.RUNNING:
            late = await self._schedule.wait_next(loop)
            if self.phase != Phase.RUNNING:
                break
            t0 = loop.time()
            self._tick(loop, late)
            await self._broadcaster.flush()
            self.stats.ticks += 1
            self.stats.busy_s += loop.time() - t0
        if self.phase == Phase.ENDED:
            await self._questionnaire_phase()

    def _apply_chat(self) -> list[dict[str, Any]]:
        """Hand the queued chat to the world; the log lines (seat, kind, text; not display names)."""
        chat, self._chat = self._chat, []
        lines = []
        for seat, kind, text in chat:
            try:
                (self.world.say if kind == "say" else self.world.emote)(seat.agent_id, text)
            except ValueError as exc:  # the world refusing a line is not fatal
                self._notices.append(f"{seat.agent_id}: {exc}"[:200])
            lines.append({"from": seat.agent_id, "name": seat.name, "kind": kind, "text": text})
        return lines

    def _tick(self, loop: asyncio.AbstractEventLoop, late_s: float = 0.0) -> None:
        world = self.world
        self.seat_table.expire_held(time.monotonic(), running=True)
        actions = self.seat_table.collect_actions()
        chat = self._apply_chat()
        try:
            events = [e.to_dict() if hasattr(e, "to_dict") else json_safe(e) for e in world.step(actions)]
        except ValueError as exc:  # a WorldError: should not happen (actions are validated)
            self._notices.append(f"world refused the actions: {exc}"[:200])
            events = []
        tick = int(world.tick)
        for c in chat:
            self._send_all(protocol.encode(protocol.Chat(c["from"], c.pop("name"), c["kind"], c["text"], tick)))
        snap = self._broadcast(events)
        self._write(
            TickRecord(
                tick=tick,
                time=round(snap["time"], 4),
                late_ms=round(max(0.0, late_s) * 1000, 2),
                actions=actions,
                positions={e["id"]: e["pos"] for e in snap["entities"]},
                objects=snap["objects"],
                events=events,
                chat=chat,
                hash=world.trajectory_hash(),
                beliefs=self.seat_table.beliefs(),
            )
        )
        if self.phase != Phase.RUNNING:  # the log failed: the episode is closed
            return
        if world.done or tick >= self.config.max_ticks:
            self._end()

    def _broadcast(self, events: list[Any]) -> dict[str, Any]:
        snap = named_snapshot(self.world, self.seat_table)
        notices, self._notices[:] = list(self._notices), []
        snap["time"] = time.time()
        self._broadcaster.send_state(snap, public_events(events), notices)
        return snap

    def _members(self) -> list[Member]:
        """Every connection of the instance: the seated ones, then the observers."""
        return self.seat_table.members() + self.observers

    def _send_all(self, frame: str) -> None:
        for m in self._members():
            m.push(frame)

    def _take_outcome(self) -> None:
        """Record the world's outcome and metrics now (a world that fails to say leaves an ``error`` metric)."""
        try:
            self.outcome = json_safe(self.world.outcome())
            self.metrics = json_safe(self.world.metrics())
        except Exception as exc:
            self.outcome, self.metrics = None, {"error": str(exc)}

    def _end(self) -> None:
        self._go("end")
        self._ended_at = time.monotonic()
        self._take_outcome()
        self._tell("ended", outcome=self.outcome, metrics=self.metrics)
        for seat in self.seat_table:
            if seat.member is not None:
                questions = self.config.questionnaire if self.questionnaire.asked(seat) else ()
                seat.member.push(protocol.encode(protocol.EpisodeEnd(self.outcome, self.metrics, tuple(questions))))
        for m in self.observers:
            m.push(protocol.encode(protocol.EpisodeEnd(self.outcome, self.metrics, ())))
        if self.questionnaire.all_answered():
            self.close(self.questionnaire.reason())

    async def _questionnaire_phase(self) -> None:
        deadline = self._ended_at + self.questionnaire.timeout_s
        while self.phase == Phase.ENDED:
            now = time.monotonic()
            if now > deadline:
                self.close("questionnaire_timeout")
                break
            self.seat_table.expire_held(now, running=False)  # gone for good
            if self.questionnaire.all_answered():
                self.close(self.questionnaire.reason())
                break
            await asyncio.sleep(0.2)

    def close(self, reason: str, *, detail: str | None = None) -> None:
        """Write the footer (with why the episode ended) and close every connection.

        Never raises for a log that cannot be written: the footer is then missing and
        the server was told through ``on_log_failure``.

        Args:
            reason: ``answered``, ``questionnaire_timeout``, ``shutdown``, ``internal_error``,
                ``log_failed`` ...
            detail: the close reason sent to clients (default from ``reason``).
        """
        if self.phase == Phase.CLOSED:
            return
        self.closed_at = time.monotonic()
        self.reason = reason
        was_running = self.phase == Phase.RUNNING
        self._go("close" if self.phase == Phase.ENDED else "stop")
        if self.log is not None and not self.log.closed:
            if was_running:
                self._take_outcome()
            try:
                self.log.write_footer(
                    FooterRecord(
                        outcome=self.outcome,
                        metrics=self.metrics,
                        ticks=int(self.world.tick),
                        reason=reason,
                        finished=not was_running,
                        timing=dataclasses.asdict(self.stats),
                    )
                )
                log.info("instance %s: log %s closed, chain head %s", self.id, self.log.path, self.log.chain)
            except LogWriteError as exc:
                log.error("instance %s: %s (no footer)", self.id, exc)
                if self._on_log_failure is not None:
                    self._on_log_failure(exc)
        if reason == "shutdown":
            code, why = 1001, "server shutting down"
        elif reason in ("internal_error", "log_failed"):
            code, why = 1011, (detail or "internal error: this episode had to stop")[:120]
        else:
            code, why = 1000, "episode over"
        for m in self._members():
            m.close_soon(code, why)
        self._started.set()
        self._finished.set()
