"""The lobby: places clients into instances and holds the token registry.

Rules: a ``player`` goes to the first waiting instance with a free human seat (a
new instance is opened when there is none); an ``npc`` takes the NPC seat of the
named instance, or the first one whose NPC seat no client holds; an ``observer``
watches the named instance or the newest one. A token is only ever looked up
among the seats that issued it, so it cannot reach another player's avatar.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from typing import Any

from game_server import protocol
from game_server.controllers import SeatControllers
from game_server.instance import Instance, InstanceConfig, JoinError, Member, Phase, Seat
from game_server.seats import TickStats, add_stats

__all__ = ["Lobby", "Placement"]

#: ``(instance, seat or None for an observer, token)``.
Placement = tuple[Instance, Seat | None, str]


class Lobby:
    """All instances of one server.

    Args:
        config: settings shared by every instance.
        make_world: ``make_world(seed) -> World``.
        controllers: who drives the seats no client holds (:class:`game_server.controllers.SeatControllers`).
        seed: the first instance's seed; instance *n* gets ``seed + n``.
        study: a :class:`game_server.study.StudyPlan`, or ``None``. With a study each
            person who joins gets a new instance set up for their next episode
            (``study.setup(name) -> (config, make_world, controllers, seed)``).
    """

    def __init__(
        self,
        config: InstanceConfig,
        make_world: Callable[[int], Any],
        controllers: SeatControllers,
        seed: int = 0,
        study: Any = None,
    ) -> None:
        self.study = study
        self.config = config
        self.make_world = make_world
        self.controllers = controllers
        self.seed = seed
        self.instances: dict[str, Instance] = {}
        #: the tick statistics of the instances :meth:`prune` forgot, summed (``max_late_s``: the largest)
        self.retired = TickStats()
        #: instances forgotten by :meth:`prune`, by the phase they ended in (always ``closed``)
        self.retired_count = 0
        self._counter = itertools.count(1)
        #: passed to every new instance as :attr:`Instance.watch` (``comity serve``'s console)
        self.watch: Callable[[Instance, str, dict[str, Any]], None] | None = None

    def new_instance(self, participant: str | None = None) -> Instance:
        """Open a new instance (its tick task starts at once and waits for its seats).

        Raises:
            StudyError: in a study, if ``participant`` has played every episode.
        """
        self.prune()
        n = next(self._counter)
        seed = self.seed + n - 1
        config, make_world, controllers = self.config, self.make_world, self.controllers
        if self.study is not None:
            config, make_world, controllers, seed = self.study.setup(participant)
        inst = Instance(f"i{n}", make_world(seed), seed, config, controllers)
        inst.watch = self.watch
        self.instances[inst.id] = inst
        inst.start_task()
        return inst

    def _live(self) -> list[Instance]:
        return [i for i in self.instances.values() if i.phase in (Phase.WAITING, Phase.RUNNING)]

    def place(self, member: Member, hello: protocol.Hello) -> Placement:
        """Seat a client who said hello.

        Args:
            member: the connection.
            hello: its hello.

        Returns:
            The instance, the seat (``None`` for an observer) and the token to send back.

        Raises:
            JoinError: ``bad_token`` for a token no seat holds; ``no_instance`` for an
                unknown instance; ``no_seat`` when the asked-for seat is taken.
        """
        if hello.token is not None:
            for inst in self.instances.values():
                seat = inst.seat_of_token(hello.token)
                if seat is not None:
                    if inst.phase == Phase.CLOSED:
                        raise JoinError("episode_over", "that episode is over", "token")
                    inst.rejoin(seat, member)
                    return inst, seat, hello.token
            raise JoinError("bad_token", "field 'token': no seat holds this token (expired or never issued)", "token")
        if hello.instance is not None and hello.instance not in self.instances:
            raise JoinError("no_instance", f"field 'instance': no instance {hello.instance!r}", "instance")
        target = self.instances.get(hello.instance) if hello.instance else None
        if hello.role == "observer":
            inst = target or (self._live()[-1] if self._live() else self.new_instance())
            inst.observers.append(member)
            return inst, None, "observer-" + inst.id.ljust(16, "0")
        if self.study is not None and hello.role == "player" and target is None:
            try:
                inst = self.new_instance(hello.name)
            except ValueError as exc:  # StudyError: this participant has played every episode
                raise JoinError("no_seat", str(exc), "name") from None
            return self._seat_person(inst, member, hello.name)
        candidates = [target] if target else self._live()
        for inst in candidates:
            seat = inst.free_seat(hello.role)
            if seat is not None:
                return inst, seat, inst.take_seat(seat, member, hello.name, hello.controller)
        if target is not None or hello.role == "npc":
            where = f"instance {target.id}" if target else "any instance"
            raise JoinError("no_seat", f"field 'role': no free {hello.role} seat in {where}", "role")
        return self._seat_person(self.new_instance(), member, hello.name)

    @staticmethod
    def _seat_person(inst: Instance, member: Member, name: str) -> Placement:
        """Seat a person in a new instance's human seat.

        Raises:
            JoinError: ``no_seat`` if the scenario has no seat for a person.
        """
        seat = inst.free_seat("player")
        if seat is None:
            raise JoinError("no_seat", "field 'role': this scenario has no seat for a person", "role")
        return inst, seat, inst.take_seat(seat, member, name)

    def prune(self, keep_s: float = 60.0) -> None:
        """Forget instances closed more than ``keep_s`` seconds ago (their tokens stop working)."""
        now = time.monotonic()
        for iid, inst in list(self.instances.items()):
            if inst.phase == Phase.CLOSED and inst.closed_at is not None and now - inst.closed_at > keep_s:
                del self.instances[iid]
                self.retired = add_stats(self.retired, inst.stats)
                self.retired_count += 1

    def close_all(self, reason: str) -> None:
        """Close every instance (writes every footer)."""
        for inst in list(self.instances.values()):
            inst.close(reason)
