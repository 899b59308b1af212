"""One instance: a World, its seats, its tick task and its session log.

Rules of this module:

- The instance owns the only reference to its :class:`World`; the world is touched
  only from the event loop, inside a tick or a join.
- Connections never call the world: they call :meth:`Instance.submit_action`,
  :meth:`Instance.submit_chat` and :meth:`Instance.submit_answer`, which only
  record the request; the tick task applies them.
- The tick task runs at a fixed rate scheduled against ``loop.time()`` (tick *k*
  is due at ``start + k / hz``, so errors do not accumulate; ``start`` is offset by
  a golden-ratio fraction of a period per instance, so instances that start
  together still tick at evenly spread moments); a tick that starts
  more than a quarter period late counts as late, and a tick more than a whole
  period late skips the schedule forward instead of bursting.
- Seats that no client holds are driven by controllers built by name through
  :class:`game_server.controllers.SeatControllers` (the contract is documented in
  :mod:`game_server.controllers`); ``act`` runs on the event loop, so it is fast.
- Episode phases are an enum with a transition table; an illegal transition
  raises :class:`PhaseError` (our bug, an ``AssertionError``).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import enum
import logging
import secrets
import time
from collections.abc import Callable
from typing import Any, Final

import numpy as np

from game_server import protocol
from game_server.controllers import Controller, SeatControllers
from game_server.jsonable import json_safe
from game_server.seats import (
    DEFAULT_QUESTIONNAIRE,
    InstanceConfig,
    JoinError,
    Member,
    Seat,
    SeatKind,
    TickStats,
    _action_name,
)
from game_server.session_log import SessionLog, software_versions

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


class Phase(enum.IntEnum):
    """Episode phases of an instance."""

    WAITING = 0  #: seats still open; no ticks
    RUNNING = 1  #: ticking
    ENDED = 2  #: world done; questionnaire open
    CLOSED = 3  #: footer written; nothing more happens


_PHASES: Final[dict[tuple[Phase, str], Phase]] = {
    (Phase.WAITING, "start"): Phase.RUNNING,
    (Phase.WAITING, "stop"): Phase.CLOSED,
    (Phase.RUNNING, "end"): Phase.ENDED,
    (Phase.RUNNING, "stop"): Phase.CLOSED,
    (Phase.ENDED, "close"): Phase.CLOSED,
    (Phase.ENDED, "stop"): Phase.CLOSED,
    (Phase.CLOSED, "stop"): Phase.CLOSED,
}


class PhaseError(AssertionError):
    """An illegal phase transition: a bug in the server, never the client's fault."""


class Instance:
    """One World with its seats, tick task and log.

    Args:
        instance_id: short id, unique within the server.
        world: the World (already constructed and seeded).
        seed: the seed it was built with (logged).
        config: shared settings.
        controllers: who drives the seats no client holds (names, scenario, people model).
    """

    def __init__(
        self,
        instance_id: str,
        world: Any,
        seed: int,
        config: InstanceConfig,
        controllers: SeatControllers,
    ) -> None:
        self.id = instance_id
        self.world = world
        self.seed = seed
        self.config = config
        self.controllers = controllers
        self.phase = Phase.WAITING
        self.stats = TickStats()
        #: ``watch(instance, event, detail)`` hears seat changes (``seat``), phase changes
        #: (``phase``) and the outcome (``ended``); ``comity serve`` prints them. Never raises into the tick.
        self.watch: Callable[[Instance, str, dict[str, Any]], None] | None = None
        #: seat -> the controller its client said drives it (``hello.controller``)
        self.client_controllers: dict[str, str] = {}
        self.observers: list[Member] = []
        self.seats: dict[str, Seat] = {}
        self.log: SessionLog | None = None
        self.outcome: Any = None
        self.metrics: dict[str, Any] = {}
        self._chat: list[tuple[Seat, str, str]] = []
        self._notices: list[str] = []
        self._started = asyncio.Event()
        self._finished = asyncio.Event()
        self._ended_at = 0.0
        self.closed_at: float | None = None
        self._task: asyncio.Task[None] | None = None
        self._naive_out: list[tuple[Any, str]] = []
        number = int("".join(c for c in instance_id if c.isdigit()) or 0)
        self._phase = (number * 0.6180339887498949) % 1.0  # golden-ratio spacing of tick phases
        self._map = tuple(world.map_rows())
        for agent in world.agent_ids:
            role = str(world.roles[agent])
            kind = config.seats.get(agent) or self._default_kind(role)
            seat = Seat(agent, role, SeatKind(kind))
            self.seats[agent] = seat
            self._give_controller(seat)

    # ------------------------------------------------------------ seats

    def _default_kind(self, role: str) -> SeatKind:
        if role == "npc":
            return SeatKind.NPC
        if role == "person" and not any(s.kind == SeatKind.HUMAN for s in self.seats.values()):
            return SeatKind.HUMAN
        return SeatKind.SCRIPTED

    def _give_controller(self, seat: Seat) -> None:
        if seat.kind in (SeatKind.NPC, SeatKind.SCRIPTED):
            self._build_controller(seat)

    def _build_controller(self, seat: Seat, *, npc_only: bool = False) -> None:
        """A fresh controller for ``seat``, with its own generator ``[seed, 7, seat index]``."""
        seat.controller = self.controllers.build(seat.agent_id, seat.role, npc_only=npc_only)
        index = list(self.world.agent_ids).index(seat.agent_id)
        seat.rng = np.random.default_rng([self.seed, 7, index])

    def free_seat(self, role: protocol.Role) -> Seat | None:
        """The seat a new client with ``role`` would take here, or ``None``.

        Args:
            role: ``player`` (a human seat) or ``npc`` (the NPC's seat, unless a client holds it).

        Returns:
            The seat, or ``None`` if there is none free (or the episode is over).
        """
        if self.phase not in (Phase.WAITING, Phase.RUNNING):
            return None
        for seat in self.seats.values():
            if not seat.open:
                continue
            if role == "player" and seat.kind == SeatKind.HUMAN and self.phase == Phase.WAITING:
                return seat
            if role == "npc" and seat.role == "npc":
                return seat
        return None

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
            {s.agent_id: s.kind.value for s in self.seats.values()},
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
        snap = self._named_snapshot()
        shared = protocol.state_shared_part(
            int(snap.get("tick", 0)), snap.get("entities", []), snap.get("objects", []), [], snap.get("timers"), None
        )
        common = protocol.encode_state_common(shared, [])
        return protocol.encode_state_for(common, seat.agent_id if seat else None, None)

    def _named_snapshot(self) -> dict[str, Any]:
        """The world's snapshot with the display names of the connected people on their entities."""
        snap = self.world.snapshot()  # JSON-able by the World's contract
        for ent in snap.get("entities", []):
            seat = self.seats.get(ent.get("id"))
            if seat is not None and seat.member is not None and seat.name:
                ent["name"] = seat.name
        return snap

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
        seat.member = member
        seat.name = name
        if controller is not None:
            self.client_controllers[seat.agent_id] = controller
        seat.token = secrets.token_urlsafe(18)
        seat.participant = "P-" + secrets.token_hex(4)
        seat.held_until = None
        if seat.kind == SeatKind.NPC:
            seat.controller = None  # a client took over the NPC's seat
        self._seat_changed(seat, "join")
        self._notices.append(f"{name} joined as {seat.agent_id}")
        self._maybe_start()
        return seat.token

    def rejoin(self, seat: Seat, member: Member) -> None:
        """Give a seat back to its token holder (a reconnect); an older live connection is closed."""
        old = seat.member
        if old is not None and old is not member:
            old.close_soon(1000, "replaced by a newer connection with this token")
        seat.member = member
        seat.held_until = None
        self._seat_changed(seat, "rejoin")

    def leave(self, member: Member, *, for_good: bool, now: float) -> None:
        """A client dropped (held for the grace period) or said bye (released at once)."""
        if member in self.observers:
            self.observers.remove(member)
            return
        for seat in self.seats.values():
            if seat.member is member:
                seat.member = None
                seat.action = "stay"
                if for_good or self.phase == Phase.WAITING:
                    self._release(seat)
                else:
                    seat.held_until = now + self.config.grace_s
                self._seat_changed(seat, "bye" if for_good else "drop")

    def _release(self, seat: Seat) -> None:
        seat.token = None
        seat.held_until = None
        seat.member = None
        if self.phase == Phase.RUNNING:
            if seat.role == "npc" and seat.kind in (SeatKind.NPC, SeatKind.REMOTE):
                self._build_controller(seat, npc_only=True)
            else:
                self._build_controller(seat)

    def _tell(self, event: str, **detail: Any) -> None:
        if self.watch is not None:
            with contextlib.suppress(Exception):  # an onlooker never breaks an episode
                self.watch(self, event, detail)

    def _seat_changed(self, seat: Seat, what: str) -> None:
        self._tell("seat", seat=seat.agent_id, what=what, name=seat.name, kind=seat.kind.value)
        if self.log is not None and not self.log.closed:
            self.log.write(
                {
                    "kind": "seat",
                    "tick": int(self.world.tick),
                    "seat": seat.agent_id,
                    "event": what,
                    "participant": seat.participant,
                    "controller": self._controller_of(seat),
                }
            )

    def seat_of_token(self, token: str) -> Seat | None:
        """The seat a token holds here, if any."""
        for seat in self.seats.values():
            if seat.token is not None and secrets.compare_digest(seat.token, token):
                return seat
        return None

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
            JoinError: ``no_questionnaire`` before the episode ends; ``invalid`` for an item
                not asked or a value outside its scale (field names which).
        """
        if self.phase != Phase.ENDED:
            raise JoinError("no_questionnaire", "the questionnaire opens when the episode ends")
        spec = next((q for q in self.config.questionnaire if q["item"] == item), None)
        if spec is None:
            raise JoinError("invalid", f"field 'item': no questionnaire item {item!r}", "item")
        if not spec["min"] <= value <= spec["max"]:
            raise JoinError("invalid", f"field 'value': {value} is outside {spec['min']}..{spec['max']}", "value")
        seat.answers[item] = value
        if self.log is not None and not self.log.closed:
            self.log.write(
                {"kind": "answer", "participant": seat.participant, "seat": seat.agent_id, "item": item, "value": value}
            )
        if self._all_answered():
            self.close(self._answered_reason())

    def _answered_reason(self) -> str:
        items = {q["item"] for q in self.config.questionnaire}
        complete = all(items <= s.answers.keys() for s in self._humans())
        return "answered" if complete else "participants_left"

    def _humans(self) -> list[Seat]:
        return [s for s in self.seats.values() if s.participant is not None and s.kind != SeatKind.REMOTE]

    def _all_answered(self) -> bool:
        items = {q["item"] for q in self.config.questionnaire}
        waiting = [s for s in self._humans() if s.member is not None or s.held_until is not None]
        return all(items <= s.answers.keys() for s in waiting)

    # ------------------------------------------------------------ phases

    def _go(self, event: str) -> Phase:
        new = _PHASES.get((self.phase, event))
        if new is None:
            raise PhaseError(f"instance {self.id}: event {event!r} is illegal in phase {self.phase.name}")
        self.phase = new
        self._tell("phase", step=event, phase=new.name.lower())
        return new

    def _maybe_start(self) -> None:
        if self.phase == Phase.WAITING and all(s.member is not None for s in self.seats.values() if s.needs_connection):
            if self.config.start_on_action and not all(
                s.acted for s in self.seats.values() if s.kind == SeatKind.HUMAN
            ):
                return
            self._go("start")
            self._open_log()
            self._started.set()

    def _controller_of(self, s: Seat) -> str:
        """``client`` (``client:KIND`` when the client said what drives it), ``local`` or ``none``."""
        if s.member:
            kind = self.client_controllers.get(s.agent_id)
            return f"client:{kind}" if kind else "client"
        return "local" if s.controller else "none"

    def _conditions(self) -> dict[str, Any]:
        """The logged conditions; a remote NPC's own controller kind replaces the bare ``remote``."""
        cond = dict(self.config.conditions)
        npc_seats = [s for s in self.seats.values() if s.role == "npc" and s.member is not None]
        kinds = [self.client_controllers[s.agent_id] for s in npc_seats if s.agent_id in self.client_controllers]
        if kinds:
            cond["npc_client"] = kinds[0]
            if cond.get("npc") == "remote":
                cond["npc"] = f"remote:{kinds[0]}"
        return cond

    def _open_log(self) -> None:
        if self.config.log_dir is None:
            return
        self.log = SessionLog.create(
            self.config.log_dir, self.config.scenario, self.id, fsync_every=self.config.fsync_every
        )
        self.log.header(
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
                    "controller": self._controller_of(s),
                }
                for s in self.seats.values()
            },
            questionnaire=list(self.config.questionnaire),
            map=list(self._map),
            hash=self.world.trajectory_hash(),
        )

    def start_task(self) -> asyncio.Task[None]:
        """Start the tick task (idempotent); it waits for the seats, then ticks."""
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._run(), name=f"instance-{self.id}")
        return self._task

    async def wait_closed(self) -> None:
        """Return once the footer is written (or the instance was stopped)."""
        await self._finished.wait()

    async def _run(self) -> None:
        await self._started.wait()
        if self.phase != Phase.RUNNING:
            return
        loop = asyncio.get_running_loop()
        period = 1.0 / self.config.tick_hz
        start = loop.time() + self._phase * period  # staggered: instances don't all tick at once
        k = 0
        self._broadcast_state([])
        while self.phase == Phase.RUNNING:
            k += 1
            due = start + k * period
            delay = due - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            if self.phase != Phase.RUNNING:
                break
            t0 = loop.time()
            late = t0 - due
            self.stats.max_late_s = max(self.stats.max_late_s, late)
            if late > period / 4:
                self.stats.late += 1
            if late > period:  # skip ahead rather than burst
                missed = int(late // period)
                self.stats.skipped += missed
                k += missed
            try:
                self._tick(loop, late)
            except Exception:  # our bug (or a controller's): end this episode cleanly, keep the server
                log.exception("instance %s: tick %s failed", self.id, self.world.tick)
                self.close("internal_error")
                break
            if self._naive_out:
                await self._naive_send()
            self.stats.ticks += 1
            self.stats.busy_s += loop.time() - t0
        if self.phase == Phase.ENDED:
            await self._questionnaire_phase()

    def _collect_actions(self, now: float) -> dict[str, str]:
        actions: dict[str, str] = {}
        for seat in self.seats.values():
            if seat.held_until is not None and now > seat.held_until:
                self._release(seat)
                self._seat_changed(seat, "expired")
            if seat.member is not None:
                actions[seat.agent_id] = seat.action
                seat.action = "stay"
            elif seat.controller is not None and seat.rng is not None:
                try:
                    actions[seat.agent_id] = _action_name(seat.controller.act(self.world, seat.rng))
                except Exception as exc:  # a controller bug must not stop the world
                    self._notices.append(f"controller of {seat.agent_id} failed: {exc!r}"[:200])
                    actions[seat.agent_id] = "stay"
            else:
                actions[seat.agent_id] = "stay"
        return actions

    def _tick(self, loop: asyncio.AbstractEventLoop, late_s: float = 0.0) -> None:
        world = self.world
        actions = self._collect_actions(time.monotonic())
        chat = self._chat
        self._chat = []
        chat_log = []
        for seat, kind, text in chat:
            if seat.agent_id:
                try:
                    (world.say if kind == "say" else world.emote)(seat.agent_id, text)
                except Exception as exc:  # the world refusing a line is not fatal
                    self._notices.append(f"{seat.agent_id}: {exc}"[:200])
            chat_log.append({"from": seat.agent_id or None, "name": seat.name, "kind": kind, "text": text})
        try:
            events = [e.to_dict() if hasattr(e, "to_dict") else json_safe(e) for e in world.step(actions)]
        except ValueError as exc:  # a WorldError: should not happen (actions are validated)
            self._notices.append(f"world refused the actions: {exc}"[:200])
            events = []
        tick = int(world.tick)
        for c in chat_log:
            frame = protocol.encode(protocol.Chat(c["from"], c.pop("name"), c["kind"], c["text"], tick))  # type: ignore[arg-type]
            self._send_all(frame)  # the log keeps the seat, not the display name a person typed
        snap = self._broadcast_state(events)
        if self.log is not None:
            self.log.write(
                {
                    "kind": "tick",
                    "tick": tick,
                    "time": round(snap["time"], 4),
                    "late_ms": round(max(0.0, late_s) * 1000, 2),
                    "actions": actions,
                    "positions": {e["id"]: e["pos"] for e in snap["entities"]},
                    "objects": snap["objects"],
                    "events": events,
                    "chat": chat_log,
                    "hash": world.trajectory_hash(),
                    "beliefs": {
                        s.agent_id: json_safe(s.controller.belief())
                        for s in self.seats.values()
                        if s.role == "npc" and s.controller is not None
                    }
                    or None,
                }
            )
        if world.done or tick >= self.config.max_ticks:
            self._end()

    async def _naive_send(self) -> None:
        out, self._naive_out = self._naive_out, []
        for member, text in out:
            await member.send_direct(text)

    def _broadcast_state(self, events: list[Any]) -> dict[str, Any]:
        snap = self._named_snapshot()
        notices, self._notices = self._notices, []
        now = snap["time"] = time.time()
        if self.config.broadcast == "naive":
            self._naive_out = self._naive_frames(snap, events, notices, now)
            return snap
        shared = protocol.state_shared_part(
            int(snap.get("tick", self.world.tick)),
            snap.get("entities", []),
            snap.get("objects", []),
            events,
            snap.get("timers"),
            now,
        )
        common = protocol.encode_state_common(shared, notices)
        for seat in self.seats.values():
            if seat.member is not None:
                quest = self.world.quest(seat.agent_id)
                if quest == seat.quest_sent:
                    quest = None  # unchanged since the last state this client was sent
                else:
                    seat.quest_sent = quest
                seat.member.push_state(protocol.encode_state_for(common, seat.agent_id, quest))
        if self.observers:
            frame = protocol.encode_state_for(common, None, None)
            kind = type(self.observers[0])
            many = getattr(kind, "push_state_many", None)
            if many is not None and all(type(m) is kind for m in self.observers):
                many(self.observers, frame)  # the server's clients: one broadcast, encoded once
            else:
                for m in self.observers:
                    m.push_state(frame)
        return snap

    def _naive_frames(self, snap: dict[str, Any], events: list[Any], notices: list[str], now: float) -> list[Any]:
        members = [(s.member, s.agent_id) for s in self.seats.values() if s.member is not None]
        members += [(m, None) for m in self.observers]
        out = []
        for member, you in members:
            msg = protocol.State(
                int(snap.get("tick", 0)),
                you,
                tuple(snap.get("entities", [])),
                tuple(snap.get("objects", [])),
                tuple(events),
                tuple(notices),
                json_safe(self.world.quest(you)) if you else None,
                (),
                now,
            )
            out.append((member, protocol.encode(msg)))
        return out

    def _members(self) -> list[Member]:
        """Every connection of the instance: the seated ones, then the observers."""
        return [s.member for s in self.seats.values() if s.member is not None] + self.observers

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
        for seat in self.seats.values():
            if seat.member is not None:
                questions = self.config.questionnaire if seat.kind != SeatKind.REMOTE else ()
                seat.member.push(protocol.encode(protocol.EpisodeEnd(self.outcome, self.metrics, tuple(questions))))
        for m in self.observers:
            m.push(protocol.encode(protocol.EpisodeEnd(self.outcome, self.metrics, ())))
        if self._all_answered():
            self.close(self._answered_reason())

    async def _questionnaire_phase(self) -> None:
        deadline = self._ended_at + self.config.questionnaire_timeout_s
        while self.phase == Phase.ENDED:
            now = time.monotonic()
            if now > deadline:
                self.close("questionnaire_timeout")
                break
            for seat in self.seats.values():
                if seat.held_until is not None and now > seat.held_until:  # gone for good
                    seat.held_until = None
                    seat.token = None
                    self._seat_changed(seat, "expired")
            if self._all_answered():
                self.close(self._answered_reason())
                break
            await asyncio.sleep(0.2)

    def close(self, reason: str) -> None:
        """Write the footer (with why the episode ended) and close every connection.

        Args:
            reason: ``answered``, ``questionnaire_timeout``, ``shutdown`` ...
        """
        if self.phase == Phase.CLOSED:
            return
        self.closed_at = time.monotonic()
        was_running = self.phase == Phase.RUNNING
        self._go("close" if self.phase == Phase.ENDED else "stop")
        if self.log is not None:
            if was_running:
                self._take_outcome()
            self.log.footer(
                outcome=self.outcome,
                metrics=self.metrics,
                ticks=int(self.world.tick),
                reason=reason,
                finished=not was_running,
                timing=dataclasses.asdict(self.stats),
            )
        code, why = (1001, "server shutting down") if reason == "shutdown" else (1000, "episode over")
        for m in self._members():
            m.close_soon(code, why)
        self._started.set()
        self._finished.set()
