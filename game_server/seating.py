"""Who sits where in one instance: the seats, their tokens, and the controllers that fill empty ones.

Rules of this module (the one place where an instance's seats are filled):

- Every agent of the world has one :class:`~game_server.seats.Seat`. Its kind comes
  from the config, else from its role (the NPC's seat is ``npc``, the first person's
  ``human``, any other ``scripted``).
- A seat with nobody connected is driven by a controller built by name through
  :class:`game_server.controllers.SeatControllers` (the contract is documented in
  :mod:`game_server.controllers`), each with its own generator
  ``default_rng([seed, 7, seat index])``; ``act`` runs on the event loop, so it is
  fast. A seat without a controller stays put.
- A token is a fresh ``secrets.token_urlsafe`` per seat taken; it is compared in
  constant time and only ever against this table's seats.
- Seat changes are reported through ``on_change(seat, what)`` (the instance logs
  them), and so is a local controller's drawn person type (``what`` is
  ``person_type``, :meth:`SeatTable.person_type` says which) on the tick it first
  shows; a controller that fails is reported through ``notice(text)`` and its avatar
  stays for that tick.
"""

from __future__ import annotations

import secrets
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from game_server import protocol
from game_server.controllers import SeatControllers
from game_server.jsonable import json_safe
from game_server.seats import InstanceConfig, Member, Seat, SeatKind, _action_name

__all__ = ["SeatTable"]


class SeatTable:
    """The seats of one instance and what drives each.

    Args:
        world: the instance's World.
        seed: its seed (each controller's generator is ``[seed, 7, seat index]``).
        config: the instance settings (seat kinds, grace period).
        controllers: who drives the seats no client holds (names, scenario, people model).
        on_change: called as ``on_change(seat, what)`` when a seat changes hands.
        notice: called with a one-line notice for every client (a controller failed).
    """

    def __init__(
        self,
        world: Any,
        seed: int,
        config: InstanceConfig,
        controllers: SeatControllers,
        on_change: Callable[[Seat, str], None],
        notice: Callable[[str], None],
    ) -> None:
        self.world = world
        self.seed = seed
        self.config = config
        self.controllers = controllers
        self._on_change = on_change
        self._notice = notice
        self.seats: dict[str, Seat] = {}
        #: seat -> the controller its client said drives it (``hello.controller``), while that client holds it
        self.client_controllers: dict[str, str] = {}
        #: seat -> the person type its local controller drew last (reported once per draw)
        self._types: dict[str, str] = {}
        for agent in world.agent_ids:
            role = str(world.roles[agent])
            kind = config.seats.get(agent) or self._default_kind(role)
            seat = Seat(agent, role, SeatKind(kind))
            self.seats[agent] = seat
            self._give_controller(seat)

    def __iter__(self) -> Iterator[Seat]:
        return iter(self.seats.values())

    def get(self, agent_id: str | None) -> Seat | None:
        """The seat of ``agent_id``, or ``None``."""
        return self.seats.get(agent_id) if agent_id is not None else None

    # ------------------------------------------------------------ filling seats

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

    def free_seat(self, role: protocol.Role, *, waiting: bool) -> Seat | None:
        """The seat a new client with ``role`` would take, or ``None``.

        Args:
            role: ``player`` (a human seat, only while the episode waits) or ``npc`` (the
                NPC's seat, unless a client holds it).
            waiting: the episode has not started.

        Returns:
            The seat, or ``None`` if none is free.
        """
        for seat in self.seats.values():
            if not seat.open:
                continue
            if role == "player" and seat.kind == SeatKind.HUMAN and waiting:
                return seat
            if role == "npc" and seat.role == "npc":
                return seat
        return None

    def take(self, seat: Seat, member: Member, name: str, controller: str | None = None) -> str:
        """Give ``seat`` to a newly connected client; returns its new token.

        Args:
            seat: a free seat.
            member: the connection.
            name: the display name.
            controller: what drives the client, as its ``hello`` says (``None``: it did not say).
        """
        seat.member = member
        seat.name = name
        if controller:
            self.client_controllers[seat.agent_id] = controller
        else:
            self.client_controllers.pop(seat.agent_id, None)
        seat.token = secrets.token_urlsafe(18)
        seat.participant = "P-" + secrets.token_hex(4)
        seat.held_until = None
        if seat.kind == SeatKind.NPC:
            seat.controller = None  # a client took over the NPC's seat
        self._on_change(seat, "join")
        return seat.token

    def rejoin(self, seat: Seat, member: Member) -> None:
        """Give a seat back to its token holder (a reconnect); an older live connection is closed."""
        old = seat.member
        if old is not None and old is not member:
            old.close_soon(1000, "replaced by a newer connection with this token")
        seat.member = member
        seat.held_until = None
        self._on_change(seat, "rejoin")

    def leave(self, member: Member, *, for_good: bool, now: float, running: bool, waiting: bool) -> None:
        """A client dropped (its seat held for the grace period) or said bye (released at once)."""
        for seat in self.seats.values():
            if seat.member is member:
                seat.member = None
                seat.action = "stay"
                if for_good or waiting:
                    self.release(seat, running=running)
                else:
                    seat.held_until = now + self.config.grace_s
                self._on_change(seat, "bye" if for_good else "drop")

    def release(self, seat: Seat, *, running: bool) -> None:
        """Free a seat (its token stops working); while running, a controller takes it over."""
        seat.token = None
        seat.held_until = None
        seat.member = None
        if running:
            npc = seat.role == "npc" and seat.kind in (SeatKind.NPC, SeatKind.REMOTE)
            self._build_controller(seat, npc_only=npc)

    def expire_held(self, now: float, *, running: bool) -> None:
        """Release every seat whose grace period is over."""
        for seat in self.seats.values():
            if seat.held_until is not None and now > seat.held_until:
                self.release(seat, running=running)
                self._on_change(seat, "expired")

    def seat_of_token(self, token: str) -> Seat | None:
        """The seat a token holds here, if any (constant-time comparison)."""
        found = None
        for seat in self.seats.values():
            if seat.token is not None and secrets.compare_digest(seat.token, token):
                found = seat
        return found

    def all_connected(self) -> bool:
        """Every seat that needs a connection has one."""
        return all(s.member is not None for s in self.seats.values() if s.needs_connection)

    def people(self) -> list[Seat]:
        """The seats a person took (kind ``human`` and seated at least once): those asked the questionnaire."""
        return [s for s in self.seats.values() if s.kind == SeatKind.HUMAN and s.participant is not None]

    def members(self) -> list[Member]:
        """The connections of the seated clients."""
        return [s.member for s in self.seats.values() if s.member is not None]

    def controller_kind(self, seat: Seat) -> str:
        """What drives the seat now (logged): ``client`` (``client:KIND`` if the client said), ``local`` or ``none``."""
        if seat.member:
            kind = self.client_controllers.get(seat.agent_id)
            return f"client:{kind}" if kind else "client"
        return "local" if seat.controller else "none"

    def remote_npc_kind(self) -> str | None:
        """The controller kind a client holding an NPC seat said it runs, or ``None``."""
        for seat in self.seats.values():
            if seat.role == "npc" and seat.member is not None and seat.agent_id in self.client_controllers:
                return self.client_controllers[seat.agent_id]
        return None

    # ------------------------------------------------------------ driving seats

    def collect_actions(self) -> dict[str, str]:
        """Every seat's action for this tick: the client's last one, or its controller's (else ``stay``)."""
        actions: dict[str, str] = {}
        for seat in self.seats.values():
            if seat.member is not None:
                actions[seat.agent_id] = seat.action
                seat.action = "stay"
            elif seat.controller is not None and seat.rng is not None:
                try:
                    actions[seat.agent_id] = _action_name(seat.controller.act(self.world, seat.rng))
                except Exception as exc:  # a controller bug must not stop the world
                    self._notice(f"controller of {seat.agent_id} failed: {exc!r}"[:200])
                    actions[seat.agent_id] = "stay"
                self._report_type(seat)
            else:
                actions[seat.agent_id] = "stay"
        return actions

    def person_type(self, seat: Seat) -> str | None:
        """The person type the seat's local controller drew (a population's scripted player), else ``None``."""
        if seat.member is not None or seat.controller is None:
            return None
        t = getattr(seat.controller, "person_type", None)
        return str(t) if t is not None else None

    def _report_type(self, seat: Seat) -> None:
        """Report a newly drawn person type of the seat's controller (``on_change(seat, "person_type")``)."""
        t = self.person_type(seat)
        if t is not None and self._types.get(seat.agent_id) != t:
            self._types[seat.agent_id] = t
            self._on_change(seat, "person_type")

    def beliefs(self) -> dict[str, Any] | None:
        """The NPC controllers' beliefs (for the log), or ``None`` without any."""
        out = {
            s.agent_id: json_safe(s.controller.belief())
            for s in self.seats.values()
            if s.role == "npc" and s.controller is not None
        }
        return out or None
