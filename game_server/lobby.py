"""The lobby: places clients into instances and holds the token registry.

Rules: a ``player`` goes to the first waiting instance with a free human seat (a
new instance is opened when there is none); an ``npc`` takes the NPC seat of the
named instance, or the first one whose NPC seat no client holds (the server
checks the NPC authority first); an ``observer`` watches the named instance or the
newest one, never one that is over. A token is only ever looked up among the seats
that issued it, so it cannot reach another player's avatar.

Limits: an address may have at most ``max_instances_per_address`` instances it
opened waiting or running at once (``0``: no limit). When a session log cannot be
written the lobby is *degraded*: no new instance opens (``logs_unavailable``) until
a probe write in the log directory succeeds again (tried at most every
:data:`LOG_PROBE_S` seconds).
"""

from __future__ import annotations

import itertools
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from game_server import protocol
from game_server.controllers import SeatControllers
from game_server.instance import Instance, InstanceConfig, JoinError, Member, Phase, Seat
from game_server.seats import TickStats, add_stats

__all__ = ["LOG_PROBE_S", "Lobby", "Placement", "probe_log_dir"]

log = logging.getLogger("comity.lobby")

#: A degraded lobby tries writing to its log directory again at most this often (seconds).
LOG_PROBE_S: Final = 5.0


def probe_log_dir(log_dir: str) -> OSError | None:
    """Create, write, fsync and remove a small file in ``log_dir``; the error if any step fails."""
    from game_server import session_log

    path = Path(log_dir) / f".probe-{os.getpid()}"
    try:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            session_log.os_write(fd, b"probe\n")
            os.fsync(fd)
        finally:
            os.close(fd)
        path.unlink()
    except OSError as exc:
        return exc
    return None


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
        max_instances_per_address: int = 0,
    ) -> None:
        self.study = study
        self.max_instances_per_address = max_instances_per_address
        #: why no new episode may start (``None``: healthy)
        self.degraded: str | None = None
        #: session log writes that failed since the server started
        self.log_failures = 0
        self._probe_at = 0.0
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

    def log_failed(self, exc: OSError) -> None:
        """An instance could not write its log: refuse new episodes until a probe write works."""
        self.log_failures += 1
        if self.degraded is None:
            log.error("session logs cannot be written (%s): no new episodes until they can", exc)
        self.degraded = f"session logs cannot be written: {exc.strerror or exc}"
        self._probe_at = time.monotonic() + LOG_PROBE_S

    def _check_logs(self) -> None:
        """Raise ``logs_unavailable`` while degraded (a probe write may clear it)."""
        if self.degraded is None or self.config.log_dir is None:
            return
        now = time.monotonic()
        if now >= self._probe_at:
            self._probe_at = now + LOG_PROBE_S
            if probe_log_dir(self.config.log_dir) is None:
                log.warning("session logs can be written again: new episodes may start")
                self.degraded = None
                return
        raise JoinError("logs_unavailable", f"{self.degraded}; no new episodes start until they can")

    def _check_address(self, address: str | None) -> None:
        if address is None or self.max_instances_per_address <= 0:
            return
        mine = sum(1 for i in self._live() if i.opened_by == address)
        if mine >= self.max_instances_per_address:
            raise JoinError(
                "too_many_instances",
                f"your address already has {mine} episodes waiting or running "
                f"(at most {self.max_instances_per_address})",
            )

    def new_instance(self, participant: str | None = None, address: str | None = None) -> Instance:
        """Open a new instance (its tick task starts at once and waits for its seats).

        Args:
            participant: the person's name (a study sets their episode up).
            address: the client address that opens it (counted against its limit).

        Raises:
            JoinError: ``logs_unavailable`` while logs cannot be written;
                ``too_many_instances`` over the per-address limit.
            StudyError: in a study, if ``participant`` has played every episode.
        """
        self._check_logs()
        self._check_address(address)
        self.prune()
        n = next(self._counter)
        seed = self.seed + n - 1
        config, make_world, controllers = self.config, self.make_world, self.controllers
        if self.study is not None:
            config, make_world, controllers, seed = self.study.setup(participant)
        inst = Instance(
            f"i{n}",
            make_world(seed),
            seed,
            config,
            controllers,
            broadcaster=config.broadcaster,
            on_log_failure=self.log_failed,
        )
        inst.opened_by = address
        inst.watch = self.watch
        self.instances[inst.id] = inst
        inst.start_task()
        return inst

    def _live(self) -> list[Instance]:
        return [i for i in self.instances.values() if i.phase in (Phase.WAITING, Phase.RUNNING)]

    def place(self, member: Member, hello: protocol.Hello, address: str | None = None) -> Placement:
        """Seat a client who said hello.

        Args:
            member: the connection.
            hello: its hello.
            address: the client's address (for the per-address instance limit).

        Returns:
            The instance, the seat (``None`` for an observer) and the token to send back.

        Raises:
            JoinError: ``bad_token`` for a token no seat holds; ``no_instance`` for an
                unknown instance; ``episode_over`` to watch an instance that is over;
                ``no_seat`` when the asked-for seat is taken; as :meth:`new_instance`.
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
            if target is not None and target.phase >= Phase.ENDED:
                raise JoinError("episode_over", f"field 'instance': the episode of {target.id} is over", "instance")
            inst = target or (self._live()[-1] if self._live() else self.new_instance(address=address))
            inst.observers.append(member)
            return inst, None, "observer-" + inst.id.ljust(16, "0")
        if self.study is not None and hello.role == "player" and target is None:
            try:
                inst = self.new_instance(hello.name, address)
            except JoinError:
                raise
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
        return self._seat_person(self.new_instance(address=address), member, hello.name)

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
