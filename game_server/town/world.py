"""The town: a persistent, seeded, tick-stepped world of streets and encounter zones.

Like :class:`game_server.world.World` it is sans-I/O: ``TownWorld.step(actions) ->
events``, no clock, no sockets, no global randomness (every draw comes from
generators derived from the town's seed). A server, an env or an arena is a shell
that calls :meth:`TownWorld.join`, :meth:`TownWorld.leave` and :meth:`TownWorld.step`.

A town tick, in order:

1. actions are checked (an unknown person or action raises before anything changes);
   a person in an occurrence hands theirs to it (the last move since its previous
   step wins: a zone whose scenario runs at half the town's rate steps every other tick);
2. people on the streets move by the world's rules (:func:`game_server.world.rules.resolve_moves`:
   simultaneous, no swaps, contests drawn from the town generator); the cells of a
   running occurrence's zone and of a zone object in a blocking state (a closed lift
   door) are walls to them;
3. every running occurrence that is due steps its scenario's own world; one that
   ends hands its people back to the streets where they stand (a link, the lift,
   carries those in its region to the linked zone), its record goes to
   :attr:`TownWorld.records` and the zone cools down;
4. riders whose linked zone is free arrive there;
5. each free zone (not running, cooled down) whose trigger region someone has
   entered starts an occurrence: everyone standing on the zone's walkable cells is
   cast into a seat (the triggers say which), the seats left are extras.

A person who took part in a zone's occurrence does not start another one there
until they have left its cells (an agent the town drives walks off them first). Same seed, same joins and leaves at the
same ticks and same actions give the same :meth:`TownWorld.trajectory_hash` every tick.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from game_server.controllers import controller_kinds
from game_server.town.agents import TownAgent, seat_controller
from game_server.town.errands import Errand, Quest
from game_server.town.events import (
    AgentAdded,
    ErrandDone,
    Joined,
    Left,
    OccurrenceEnded,
    OccurrenceStarted,
    OnLevel,
    QuestCompleted,
    QuestGiven,
    QuestStepDone,
    Rode,
    ZoneEvent,
)
from game_server.town.occurrence import Occurrence, OccurrenceRecord
from game_server.world import Action, WorldError
from game_server.world.events import Blocked, Bumped, Event, Moved
from game_server.world.maps import ACTION_NAMES, GameMap
from game_server.world.rules import resolve_moves
from scenarios.town import TownSpec, ZoneSpec
from scenarios.town_agents import CLIENT_KINDS, StepSpec

__all__ = ["Person", "TownError", "TownWorld", "ZoneState"]

Cell = tuple[int, int]
_ACTION_VALUES = frozenset(int(a) for a in Action)


class TownError(WorldError):
    """A caller asked the town for something impossible (unknown person or action, a full town, no free spawn)."""


@dataclass
class Person:
    """Someone in the town: a person (a client, a scripted player) or an NPC.

    Attributes:
        id: the town id.
        name: display name.
        role: ``person`` or ``npc`` (triggers may admit only one).
        level: the level they are on.
        cell: where they stand, in level coordinates.
        zone: the zone of the occurrence they take part in, or ``None`` on the streets.
        riding: the zone a link carries them to, while they wait for it to be free.
    """

    id: str
    name: str
    role: str
    level: str
    cell: Cell
    zone: str | None = None
    riding: str | None = None


@dataclass
class ZoneState:
    """A zone between and during occurrences.

    Attributes:
        spec: the zone.
        occurrence: the running occurrence, or ``None``.
        objects: object id -> state between occurrences (the last end state while cooling down, then idle).
        ready_at: the town tick from which it may start again.
        spent: who took part in its last occurrences and has not left its cells since.
    """

    spec: ZoneSpec
    occurrence: Occurrence | None = None
    objects: dict[str, str] = field(default_factory=dict)
    ready_at: int = 0
    spent: set[str] = field(default_factory=set)

    def status(self, tick: int) -> str:
        """``active`` (an occurrence runs), ``cooldown`` (before ``ready_at``) or ``idle``, at town tick ``tick``."""
        return "active" if self.occurrence is not None else "cooldown" if tick < self.ready_at else "idle"


class TownWorld:
    """A running town (see the module docstring).

    Args:
        town: the loaded town (:func:`scenarios.town.load_town`).
        seed: the seed of every draw (street contests, each occurrence's seed).
        extras: the controller name for seats no town person takes
            (:func:`game_server.controllers.build_controller`).
        npcs: add the town file's ``npcs:`` as agents (:meth:`add_agent`) at tick 0.
        kinds: town id -> controller kind, replacing the town file's kind of those
            NPCs (a study runs one town with other kinds).

    Attributes:
        town: the town spec.
        seed: the seed.
        tick: town ticks stepped so far.
        tick_hz: town ticks a second.
        people: town id -> :class:`Person`, in join order.
        zones: zone id -> :class:`ZoneState`, in file order.
        records: every finished occurrence's :class:`OccurrenceRecord`, in the order they ended.
        agents: town id -> :class:`~game_server.town.agents.TownAgent`, the people the town drives.
        quests: town id -> a person's quest (:class:`~game_server.town.errands.Errand`).
    """

    def __init__(
        self,
        town: TownSpec,
        seed: int,
        *,
        extras: str = "scripted:polite",
        npcs: bool = True,
        kinds: Mapping[str, str] | None = None,
    ) -> None:
        self.town = town
        self.seed = int(seed)
        self.extras = extras
        self.rng = np.random.default_rng([self.seed, 0])
        self.tick = 0
        self.tick_hz = town.tick_hz
        self.maps = {name: GameMap.for_spec(mp) for name, mp in town.levels.items()}
        self.people: dict[str, Person] = {}
        self.zones = {zid: ZoneState(z, objects=dict(z.idle)) for zid, z in town.zones.items()}
        self.records: list[OccurrenceRecord] = []
        self._started = 0
        self._pending: list[Event] = []
        self.agents: dict[str, TownAgent] = {}
        self.quests: dict[str, Errand] = {}
        self._quests_given = 0
        self._rings: dict[tuple[str, int], frozenset[int]] = {}
        self._gather: dict[tuple[str, str], frozenset[Cell]] = {}
        kinds = dict(kinds or {})
        unknown = set(kinds) - set(town.npcs)
        if unknown:
            raise TownError(f"kinds for NPCs the town has not: {sorted(unknown)} (npcs: {', '.join(town.npcs)})")
        if npcs:
            for n in town.npcs.values():
                self.add_agent(
                    n.id, kind=kinds.get(n.id, n.kind), routine=n.routine, name=n.name, role=n.role, spawn=n.spawn
                )

    # ------------------------------------------------------------------ people

    def join(
        self,
        pid: str,
        *,
        name: str | None = None,
        role: str = "person",
        spawn: str | None = None,
        quest: str | None = "auto",
    ) -> Cell:
        """Put someone in the town at a free cell of a spawn point; a ``joined`` event comes with the next step.

        Args:
            pid: their town id (unique while they are in).
            name: display name (default: the id).
            role: ``person`` or ``npc``.
            spawn: a spawn point's name on any level (default: the first level's first spawn).
            quest: the quest a person is given (:meth:`give_quest`): a quest id, ``auto``
                (one of the town's quests, drawn from the town's quest generator; none
                when the town declares none) or ``None`` (no quest). An NPC gets none.

        Returns:
            The cell they stand on (on the spawn's level).

        Raises:
            TownError: if the id is taken or empty, the role, spawn or quest is unknown,
                the town is full, or every cell of the spawn is taken.
        """
        if quest not in (None, "auto") and quest not in self.town.quests:
            raise TownError(f"no quest {quest!r} (quests: {', '.join(self.town.quests) or 'none'})")
        cell = self._join(pid, name, role, spawn)
        if role == "person" and quest is not None and self.town.quests:
            if quest == "auto":
                pick = np.random.default_rng([self.seed, 5, self._quests_given])
                quest = list(self.town.quests)[int(pick.integers(len(self.town.quests)))]
            self.give_quest(pid, quest)
        return cell

    def free_spawn_cell(self, spawn: str) -> Cell | None:
        """The cell someone joining at ``spawn`` would take now, or ``None`` when every cell of it is taken.

        Raises:
            TownError: if no level has a spawn point of that name.
        """
        for level, mp in self.town.levels.items():
            if spawn in mp.spawns:
                held = self._held(level)
                return next((c for c in mp.spawns[spawn] if c not in held), None)
        raise TownError(f"no spawn {spawn!r}")

    def _join(self, pid: str, name: str | None, role: str, spawn: str | None) -> Cell:
        if not isinstance(pid, str) or not pid or pid in self.people:
            raise TownError(f"cannot join as {pid!r}: the id is {'taken' if pid in self.people else 'not a name'}")
        if role not in ("person", "npc"):
            raise TownError(f"role is 'person' or 'npc', got {role!r}")
        if len(self.people) >= self.town.max_people:
            raise TownError(f"the town is full ({self.town.max_people} people)")
        where = [(lv, s) for lv, mp in self.town.levels.items() for s in mp.spawns]
        if not where:
            raise TownError(f"town {self.town.name!r} has no spawn points")
        if spawn is None:
            level, spawn = where[0]
        else:
            hits = [lv for lv, s in where if s == spawn]
            if not hits:
                raise TownError(f"no spawn {spawn!r} (spawns: {', '.join(s for _l, s in where)})")
            level = hits[0]
        held = self._held(level)
        for cell in self.town.levels[level].spawns[spawn]:
            if cell not in held:
                self.people[pid] = Person(pid, name or pid, role, level, cell)
                self._pending.append(Joined(self.tick, pid, role, level, cell))
                return cell
        raise TownError(f"every cell of spawn {spawn!r} is taken")

    def leave(self, pid: str) -> None:
        """Take someone out of the town; in an occurrence their seat goes on under an extra's controller.

        Raises:
            TownError: if nobody of that id is in the town.
        """
        p = self._person(pid)
        zone = p.zone
        if zone is not None:
            occ = self.zones[zone].occurrence
            assert occ is not None
            occ.hand_over(pid, self.tick)
        for zs in self.zones.values():
            zs.spent.discard(pid)
        del self.people[pid]
        self.agents.pop(pid, None)
        self.quests.pop(pid, None)
        self._pending.append(Left(self.tick, pid, zone))

    def add_agent(
        self,
        pid: str,
        *,
        kind: str,
        routine: Sequence[StepSpec | str],
        name: str | None = None,
        role: str = "npc",
        spawn: str | None = None,
    ) -> Cell:
        """Add an agent the town drives itself: it walks its routine and plays its seats with ``kind``.

        Args:
            pid: its town id.
            kind: the controller name its seats are played with when an occurrence
                casts it (any kind of the controller registry: ``pogsmdp``,
                ``reactive``, ``scripted:polite``...), or a client kind (``client``,
                ``person``, ``remote``): a client of the host sends its moves in
                :meth:`step` (see :mod:`game_server.town.agents`).
            routine: its errands, looped: steps (:class:`~scenarios.town_agents.StepSpec`)
                or zone ids (a zone step each).
            name: display name (default: the id).
            role: ``npc``, or ``person`` (a scripted town person: triggers for people admit it).
            spawn: as :meth:`join`.

        Returns:
            The cell it stands on.

        Raises:
            TownError: as :meth:`join`; or if the kind is unknown to the controller
                registry, or the routine is empty or names an unknown zone.
        """
        base = kind.split(":", 1)[0]
        if kind not in CLIENT_KINDS and base not in controller_kinds():
            known = ", ".join((*controller_kinds(), *CLIENT_KINDS))
            raise TownError(f"agent {pid!r}: no controller kind {base!r} (kinds: {known})")
        steps: list[StepSpec] = []
        for st in routine:
            if isinstance(st, str):
                z = self.town.zones.get(st)
                if z is None:
                    raise TownError(f"agent {pid!r}: no zone {st!r} in its routine (zones: {', '.join(self.zones)})")
                st = StepSpec(f"{z.scenario.name} at {st}", st, z.level)
            steps.append(st)
        if not steps:
            raise TownError(f"agent {pid!r}: a routine needs at least one step")
        cell = self._join(pid, name, role, spawn)
        self.agents[pid] = TownAgent(pid, kind, Errand(pid, f"{pid}'s routine", tuple(steps), loop=True))
        self._pending.append(AgentAdded(self.tick, pid, kind, tuple(s.text for s in steps)))
        return cell

    def hold(self, pid: str, reported: str | None) -> None:
        """A client holds the town agent ``pid`` of a client kind now, running ``reported`` (its
        ``hello``'s controller, or ``None``): the occurrences it is cast into record it
        (``remote:pogsmdp``); one running now records a ``join`` seat change.

        Raises:
            TownError: if ``pid`` is no agent of a client kind.
        """
        ag = self._client_agent(pid)
        ag.reported = reported
        self._seat_change(pid, "join")

    def release(self, pid: str) -> None:
        """The client holding ``pid`` let go: a running occurrence records a ``drop`` (its seat stays put
        until the occurrence ends; the routine walks it on the streets).

        Raises:
            TownError: if ``pid`` is no agent of a client kind.
        """
        self._client_agent(pid).reported = None
        self._seat_change(pid, "drop")

    def _client_agent(self, pid: str) -> TownAgent:
        ag = self.agents.get(pid)
        if ag is None or not ag.client:
            raise TownError(f"{pid!r} is no town agent of a client kind")
        return ag

    def _seat_change(self, pid: str, event: str) -> None:
        p = self.people.get(pid)
        if p is None or p.zone is None:
            return
        occ = self.zones[p.zone].occurrence
        if occ is not None:
            kind, controller = self.agents[pid].client_label()
            occ.client_changed(pid, kind, controller, event, self.tick)

    def warm_up(self) -> int:
        """Build, once, every controller an agent's kind would play each zone's NPC seat with.

        A planning kind compiles and solves a zone's scenario when its controller is
        first built (cached on disk and shared in the process by the kind's factory,
        one plan per scenario content hash). A shell calls this before its first tick
        so that no occurrence start waits for a solve.

        Returns:
            The number of distinct (kind, scenario) pairs built.

        Raises:
            ValueError: if a factory refuses (see :func:`game_server.controllers.build_controller`).
        """
        from game_server.controllers import ControllerContext, build_controller

        done: set[tuple[str, str]] = set()
        for ag in self.agents.values():
            if ag.client:
                continue
            for z in self.town.zones.values():
                world = z.scenario.world
                assert world is not None
                for t in z.triggers:
                    for seat in t.seats:
                        name = seat_controller(ag.kind, world.seats[seat].role)
                        key = (name, z.scenario.content_hash)
                        if key not in done:
                            build_controller(name, ControllerContext(seat, z.scenario, observed_start=True))
                            done.add(key)
        return len(done)

    def give_quest(self, pid: str, quest: str) -> Quest:
        """Give a person a quest (replacing any): its intentions are drawn now; a ``quest_given`` event follows.

        Raises:
            TownError: if the person or the quest is unknown.
        """
        p = self._person(pid)
        spec = self.town.quests.get(quest)
        if spec is None:
            raise TownError(f"no quest {quest!r} (quests: {', '.join(self.town.quests) or 'none'})")
        rng = np.random.default_rng([self.seed, 6, self._quests_given])
        self._quests_given += 1
        errand = Errand.quest(spec, self.town, p.role, rng)
        self.quests[pid] = errand
        v = errand.view()
        self._pending.append(QuestGiven(self.tick, pid, quest, v.text, v.steps, v.intentions))
        return v

    def quest_of(self, pid: str) -> Quest | None:
        """A person's quest as their quest log shows it (``.text``, ``.step``, ``.done``), or ``None``.

        Raises:
            TownError: if nobody of that id is in the town.
        """
        self._person(pid)
        q = self.quests.get(pid)
        return None if q is None else q.view()

    def _person(self, pid: str) -> Person:
        p = self.people.get(pid)
        if p is None:
            raise TownError(f"nobody called {pid!r} is in the town (people: {', '.join(self.people) or 'none'})")
        return p

    def _held(self, level: str) -> set[Cell]:
        """Cells of ``level`` that someone stands on or a running occurrence owns."""
        held = {p.cell for p in self.people.values() if p.level == level}
        for zs in self.zones.values():
            if zs.occurrence is not None and zs.spec.level == level:
                held |= zs.spec.area
        return held

    # ------------------------------------------------------------------ stepping

    def step(self, actions: Mapping[str, Action | int | str]) -> list[Event]:
        """Advance the town one tick (see the module docstring for the order).

        Args:
            actions: town id -> action (an :class:`Action`, its int, or a name as the
                world takes them). People left out stay.

        Returns:
            The tick's events: joins and leaves since the last step, street events
            (:class:`~game_server.town.events.OnLevel`), each occurrence's events
            (:class:`~game_server.town.events.ZoneEvent`), occurrence starts and ends, rides.

        Raises:
            TownError: if a person or an action is unknown (nothing changes then).
        """
        parsed: dict[str, Action] = {}
        for pid, act in actions.items():
            self._person(pid)
            ag = self.agents.get(pid)
            if ag is not None and not ag.client:
                raise TownError(f"{pid!r} is an agent the town drives ({ag.kind}); only a client kind takes moves")
            parsed[pid] = _action(pid, act)
        tick = self.tick + 1
        self.tick = tick
        events, self._pending = self._pending, []
        for pid, act in parsed.items():
            p = self.people[pid]
            if p.zone is not None:
                occ = self.zones[p.zone].occurrence
                assert occ is not None
                occ.submit(pid, act)
        street = {**parsed, **self._agent_moves(parsed, tick)}
        for level in self.town.levels:
            self._walk(level, tick, street, events)
        self._walk_steps(tick, events)
        for zs in self.zones.values():
            if zs.occurrence is not None and zs.occurrence.due(tick):
                self._step_occurrence(zs, tick, events)
            elif zs.occurrence is None and tick >= zs.ready_at and zs.objects != dict(zs.spec.idle):
                zs.objects = dict(zs.spec.idle)
        self._ride(tick, events)
        for zs in self.zones.values():
            if zs.occurrence is None and tick >= zs.ready_at:
                self._maybe_start(zs, tick, events)
        self._update_spent()
        return events

    def _blocked(self, level: str) -> set[int]:
        gm = self.maps[level]
        out: set[int] = set()
        for zs in self.zones.values():
            z = zs.spec
            if z.level != level:
                continue
            if zs.occurrence is not None:
                out |= {gm.index(x, y) for x, y in z.area}
                continue
            assert z.scenario.world is not None
            for oid, state in zs.objects.items():
                o = z.scenario.world.objects[oid]
                if state in o.blocking:
                    out |= {gm.index(*z.to_level(c)) for c in o.cells}
        return out

    def _walk(self, level: str, tick: int, acts: Mapping[str, Action], events: list[Event]) -> None:
        walkers = [p for p in self.people.values() if p.level == level and p.zone is None]
        if not walkers:
            return
        gm = self.maps[level]
        blocked = self._blocked(level)
        cells = [gm.index(*p.cell) for p in walkers]
        want = list(cells)
        for i, p in enumerate(walkers):
            a = acts.get(p.id, Action.STAY)
            if a is Action.STAY or a is Action.INTERACT:
                continue
            j = gm.step_to[cells[i]][a]
            if j < 0 or j in blocked:
                x, y = p.cell
                obstacle = "zone" if j >= 0 else "wall"
                events.append(OnLevel(tick, level, Bumped(tick, p.id, _ahead(x, y, a), obstacle).to_dict()))
                continue
            want[i] = j
        final, stops = resolve_moves(cells, want, self.rng)
        for ai, bi, cell, reason in stops:
            b = Blocked(tick, walkers[ai].id, walkers[bi].id, gm.xy(cell), reason)
            events.append(OnLevel(tick, level, b.to_dict()))
        for i, p in enumerate(walkers):
            if final[i] != cells[i]:
                to = gm.xy(final[i])
                events.append(OnLevel(tick, level, Moved(tick, p.id, p.cell, to).to_dict()))
                p.cell = to

    def _step_occurrence(self, zs: ZoneState, tick: int, events: list[Event]) -> None:
        occ = zs.occurrence
        assert occ is not None
        z = zs.spec
        for e in occ.step(tick):
            events.append(ZoneEvent(tick, z.id, occ.number, z.at, e.to_dict()))
        for pid in occ.seat_of:
            self.people[pid].cell = z.to_level(occ.cell_of(pid))
        if not occ.done:
            return
        outcome = occ.record.outcome or {}
        goals = {pid: bool(outcome["agents"][seat]["goal_reached"]) for pid, seat in occ.seat_of.items()}
        link = z.region_cells(z.link_region) if z.link_region else frozenset()
        for pid in occ.seat_of:
            p = self.people[pid]
            p.zone = None
            zs.spent.add(pid)
            if p.cell in link:
                p.riding = z.link_to
            self._took_part(pid, z.id, goals[pid], tick, events)
        zs.objects = {oid: o.state for oid, o in occ.world.objects.items()}
        zs.ready_at = tick + z.cooldown_ticks
        zs.occurrence = None
        self.records.append(occ.record)
        events.append(OccurrenceEnded(tick, z.id, occ.number, occ.world.end_reason or "", goals))

    def _ride(self, tick: int, events: list[Event]) -> None:
        for p in self.people.values():
            if p.riding is None:
                continue
            src = next(
                zs.spec
                for zs in self.zones.values()
                if zs.spec.link_to == p.riding and zs.spec.level == p.level and p.cell in zs.spec.area
            )
            dst = self.zones[p.riding]
            if dst.occurrence is not None:
                continue
            cell = dst.spec.to_level(src.to_local(p.cell))
            there = next((q for q in self.people.values() if q.level == dst.spec.level and q.cell == cell), None)
            if there is not None and there.riding == src.id and p.level == src.level:
                # two riders on the same cell of the two cabins, each waiting for the other's
                # zone (neither starts while a rider is in it): they pass each other
                events.append(Rode(tick, p.id, src.id, dst.spec.id, dst.spec.level, cell))
                events.append(Rode(tick, there.id, dst.spec.id, src.id, src.level, p.cell))
                p.level, p.cell, p.riding, there.level, there.cell, there.riding = (
                    dst.spec.level,
                    cell,
                    None,
                    src.level,
                    p.cell,
                    None,
                )
                continue
            if cell in self._held(dst.spec.level):
                continue
            assert dst.spec.scenario.world is not None
            there = sum(1 for q in self.people.values() if q.level == dst.spec.level and q.cell in dst.spec.area)
            if there + 1 > len(dst.spec.scenario.world.seats):
                continue  # no seat for it there now (it would stand in a closed cabin and the zone never start)
            events.append(Rode(tick, p.id, src.id, dst.spec.id, dst.spec.level, cell))
            p.level, p.cell, p.riding = dst.spec.level, cell, None

    def _maybe_start(self, zs: ZoneState, tick: int, events: list[Event]) -> None:
        z = zs.spec
        inside = [p for p in self.people.values() if p.level == z.level and p.zone is None and p.cell in z.area]
        if not inside or any(p.riding is not None for p in inside):
            return
        entrants = [
            p
            for p in inside
            if p.id not in zs.spent and any(p.cell in t.cells and t.who in ("any", p.role) for t in z.triggers)
        ]
        if not entrants:
            return
        free = list(z.scenario.world.seats) if z.scenario.world else []
        cast: dict[str, tuple[str, Cell, str]] = {}
        for p in entrants + [p for p in inside if p not in entrants]:
            seat = _seat_for(z, p, free)
            if seat is None:
                return  # someone on the zone's cells has no seat: wait until they move
            free.remove(seat)
            cast[p.id] = (seat, z.to_local(p.cell), p.name)
        number = self._started
        seed = int(np.random.default_rng([self.seed, 2, number]).integers(2**31 - 1))
        assert z.scenario.world is not None
        seats = z.scenario.world.seats
        drivers = {
            pid: seat_controller(self.agents[pid].kind, seats[c[0]].role)
            for pid, c in cast.items()
            if pid in self.agents and not self.agents[pid].client
        }
        intentions = {}
        for pid, (seat, _c, _n) in cast.items():
            errand = self.agents[pid].routine if pid in self.agents else self.quests.get(pid)
            value = errand.intention_for(z.id) if errand is not None else None
            if value is None and pid in self.agents and z.link_region is not None:
                value = self._ride_intention(z, seats[seat], self.agents[pid].routine.current)
            if value is not None and value in seats[seat].goals:
                intentions[pid] = value
        clients = {
            pid: self.agents[pid].client_label() for pid in cast if pid in self.agents and self.agents[pid].client
        }
        try:
            occ = Occurrence(
                z,
                number,
                seed,
                tick,
                self.tick_hz,
                cast,
                self.extras,
                drivers=drivers,
                intentions=intentions,
                clients=clients,
            )
        except ValueError:
            return  # no free cell for an extra: wait
        self._started += 1
        zs.occurrence = occ
        for pid in cast:
            self.people[pid].zone = z.id
        events.append(
            OccurrenceStarted(
                tick,
                z.id,
                number,
                z.scenario.name,
                {pid: c[0] for pid, c in cast.items()},
                tuple(free),
                intentions,
                {**drivers, **{pid: label[0] for pid, label in clients.items()}},
            )
        )
        for pid in cast:
            if pid in self.agents:
                self.agents[pid].occurrences += 1

    def _ride_intention(self, z: ZoneSpec, seat: Any, step: StepSpec | None) -> str | None:
        """The intention of a town agent cast into a lift's seat that its errand does not set:
        to stay in the cabin (a goal in the link's region) when its step is on the linked zone's
        level, else to get off here. Drawn from the prior instead, an agent whose step was
        elsewhere rode up and down for good whenever the draw said ride on."""
        if step is None or not seat.goals or z.link_to is None:
            return None
        ride = self.town.zones[z.link_to].level == step.level and step.level != z.level
        for value, goal in seat.goals.items():
            if goal.kind == "region" and (goal.target == z.link_region) == ride:
                return str(value)
        return None

    def _errand(self, pid: str) -> Errand | None:
        ag = self.agents.get(pid)
        return ag.routine if ag is not None else self.quests.get(pid)

    def _step_done(self, pid: str, errand: Errand, tick: int, events: list[Event]) -> None:
        index = errand.index
        s = errand.finish_step(tick)
        if pid in self.agents:
            events.append(ErrandDone(tick, pid, index, s.text, s.zone))
            return
        events.append(QuestStepDone(tick, pid, errand.id, index, s.text, s.zone))
        if errand.done:
            events.append(QuestCompleted(tick, pid, errand.id))

    def _took_part(self, pid: str, zone: str, reached: bool, tick: int, events: list[Event]) -> None:
        """An occurrence of ``zone`` that ``pid`` took part in ended: their errand's step may be done."""
        ag = self.agents.get(pid)
        if ag is not None and reached:
            ag.goals += 1
        errand = self._errand(pid)
        step = errand.current if errand is not None else None
        if errand is not None and step is not None and step.zone == zone and (reached or not step.need_goal):
            self._step_done(pid, errand, tick, events)

    def _walk_steps(self, tick: int, events: list[Event]) -> None:
        """Walk steps are done on standing on their cell."""
        for pid, p in self.people.items():
            errand = self._errand(pid)
            step = errand.current if errand is not None else None
            if (
                errand is not None
                and step is not None
                and step.cell is not None
                and p.zone is None
                and (p.level, p.cell) == (step.level, step.cell)
                and tick >= errand.wait_until
            ):
                self._step_done(pid, errand, tick, events)

    def _goal_cells(self, p: Person, step: StepSpec) -> frozenset[int]:
        """Where an agent on the streets walks for ``step`` (empty: nowhere to go now)."""
        gm = self.maps[p.level]
        for zs in self.zones.values():
            if p.id in zs.spent and p.level == zs.spec.level and p.cell in zs.spec.area:
                # it took part here just now: off the zone's cells first, whatever comes next (one
                # that waited on a counter's cell for its next way to open was cast into the
                # zone's next occurrence and stood between the next in line and the counter)
                return self._ring(zs.spec)
        level = step.level
        if level != p.level:  # by a lift: the lobby of a zone on this level linked to the step's level
            via = [z for z in self.town.zones.values() if z.level == p.level and z.link_to is not None]
            via = [z for z in via if self.town.zones[z.link_to].level == level]  # type: ignore[index]
            spent = [z for z in via if p.id in self.zones[z.id].spent]
            if spent:  # it took part in that lift's occurrence just now: off its cells first
                return self._ring(spent[0])
            crowded = [(z, d) for z in via if (d := self._crowded(self.zones[z.id], p))]
            if crowded:
                return self._ring(*crowded[0])
            return frozenset(gm.index(*c) for z in via for c in self._trigger_cells(z, p.role))
        if step.cell is not None:
            return frozenset({gm.index(*step.cell)})
        assert step.zone is not None
        zs = self.zones[step.zone]
        z = zs.spec
        if p.id in zs.spent:  # it took part here just now: off its cells first
            return self._ring(z)
        triggers = self._trigger_cells(z, p.role)
        cooling = zs.occurrence is None and self.tick < zs.ready_at
        gather = self._gathering(z, p.role) if cooling else triggers
        if zs.occurrence is None and p.cell not in gather:
            # an occurrence casts everyone on the zone's cells or nobody: when the seats are
            # taken by those ahead of it, it waits outside rather than crowd the zone so that
            # it never starts. Ahead of one outside: everyone on the zone's cells (those
            # leaving it too: until they are out it cannot start); of one walking in: those
            # on a trigger or gathering cell, a client, an agent of a smaller id
            every = frozenset(c for t in z.triggers for c in t.cells) | gather
            outside = p.cell not in z.area
            mine = _seats_for(z, p.role)
            ahead = sum(
                1
                for q in self.people.values()
                if q is not p
                and q.level == z.level
                and q.cell in z.area
                and _seats_for(z, q.role) & mine
                and (outside or q.cell in every or q.id not in self.agents or q.id < p.id)
            )
            if ahead + 1 > len(mine):
                return self._ring(z, 2)
        crowded = self._crowded(zs, p)
        if crowded:
            return self._ring(z, crowded)
        if cooling and p.cell in triggers and gather != triggers:
            # on the door while the zone cools down: step in to a free gathering cell when
            # someone waits behind, so that the door is free for them and the occurrence casts both
            held = {q.cell for q in self.people.values() if q is not p and q.level == p.level}
            deeper = gather - triggers - held
            ring = {gm.xy(i) for i in self._ring(z)}
            if deeper and any(q.cell in ring for q in self.people.values() if q is not p and q.level == p.level):
                return frozenset(gm.index(*c) for c in deeper)
            return frozenset({gm.index(*p.cell)})
        return frozenset(gm.index(*c) for c in gather)

    def _crowded(self, zs: ZoneState, p: Person) -> int:
        """How many cells outside a free zone ``p`` (on its cells or coming to it) should wait to
        make room (the ring's depth), or 0.

        Those who just took part (spent agents) are leaving: while one of them is on its cells
        everyone else waits outside, out of their way (one standing on its trigger by a one-cell way out kept
        them in for good, or stepped out and straight back in). With more people on the zone's
        cells than it seats (for ``p``'s role) it cannot start until some go: those after the
        first it seats (clients, then agents by id) step out, two cells.
        """
        z = zs.spec
        if zs.occurrence is not None or p.level != z.level:
            return 0
        inside = [q for q in self.people.values() if q.level == z.level and q.cell in z.area]
        if any(q is not p and q.id in zs.spent and q.id in self.agents for q in inside):
            return 3  # let those leaving out first, three cells out (two out is a lift's way out)
        if p.cell not in z.area:
            return 0
        mine = _seats_for(z, p.role)
        crowd = [q for q in inside if _seats_for(z, q.role) & mine]
        if len(crowd) <= len(mine):
            return 0
        order = sorted(crowd, key=lambda q: (q.id in self.agents, q.id))
        return 2 if p in order[len(mine) :] else 0

    @staticmethod
    def _trigger_cells(z: ZoneSpec, role: str) -> frozenset[Cell]:
        return frozenset(c for t in z.triggers if t.who in ("any", role) for c in t.cells)

    def _gathering(self, z: ZoneSpec, role: str) -> frozenset[Cell]:
        """Where agents of ``role`` wait on a zone's cells while it cools down: its trigger cells
        and, when they are fewer than the seats (a one-cell door), the zone's cells nearest to
        them (breadth first within the zone, ties in cell order) up to as many cells as seats, so
        that as many as it seats (of their role) stand on it when it starts, not only the one in the door."""
        key = (z.id, role)
        cells = self._gather.get(key)
        if cells is None:
            seats = len(_seats_for(z, role))
            triggers = self._trigger_cells(z, role)
            out = set(triggers)
            frontier = sorted(triggers)
            while len(out) < seats and frontier:
                nxt = []
                for x, y in frontier:
                    for c in ((x, y - 1), (x, y + 1), (x + 1, y), (x - 1, y)):
                        if c in z.area and c not in out and len(out) < seats:
                            out.add(c)
                            nxt.append(c)
                frontier = nxt
            cells = self._gather[key] = frozenset(out)
        return cells

    def _ring(self, z: ZoneSpec, depth: int = 1) -> frozenset[int]:
        """The walkable cells ``depth`` steps outside a zone's area: 1, next to it (where one
        stands after leaving it); 2, one further out (where one waits to go in, leaving the
        entrance free for those coming out). When there is no cell that far out, those of
        ``depth - 1``."""
        key = (z.id, depth)
        ring = self._rings.get(key)
        if ring is None:
            gm = self.maps[z.level]
            seen = {gm.index(*c) for c in z.area}
            ring = frozenset(seen)
            for _ in range(depth):
                ring = frozenset(j for i in ring for j in gm.step_to[i][1:5] if j >= 0 and j not in seen)
                seen |= ring
            if not ring and depth > 1:
                ring = self._ring(z, depth - 1)
            self._rings[key] = ring
        return ring

    def _agent_moves(self, given: Mapping[str, Action], tick: int) -> dict[str, Action]:
        """The street moves of the agents the town drives this tick (id order; see :mod:`game_server.town.paths`)."""
        out: dict[str, Action] = {}
        if not self.agents:
            return out
        held: dict[str, set[int]] = {}
        claimed: dict[str, set[int]] = {}
        leaving = set().union(*(zs.spent for zs in self.zones.values()))
        rank: dict[tuple[str, int], tuple[int, str]] = {}  # who has the right of way: smaller first
        walls: dict[tuple[str, frozenset[str]], frozenset[int]] = {}
        for q in self.people.values():
            gm = self.maps[q.level]
            here = gm.index(*q.cell)
            held.setdefault(q.level, set()).add(here)
            ag_q = self.agents.get(q.id)
            rank[(q.level, here)] = (0 if q.id in leaving else 1 if ag_q is None or ag_q.client else 2, q.id)
            a = given.get(q.id)
            if q.zone is None and a is not None and a not in (Action.STAY, Action.INTERACT):
                j = gm.step_to[here][a]
                if j >= 0:
                    claimed.setdefault(q.level, set()).add(j)
        for pid in sorted(self.agents):
            ag = self.agents[pid]
            p = self.people[pid]
            if p.zone is not None or p.riding is not None or (ag.client and pid in given):
                continue
            errand = ag.routine
            step = errand.current
            if step is None or tick < errand.wait_until:
                continue
            gm = self.maps[p.level]
            key = (p.level, self._passing(p, step, tick))
            if key not in walls:
                walls[key] = frozenset(self._blocked(p.level)) | self._cooling_walls(p.level, key[1], tick)
            here = gm.index(*p.cell)
            mine = held.setdefault(p.level, set())
            mine.discard(here)
            cl = claimed.setdefault(p.level, set())
            me = rank[(p.level, here)]
            lv = p.level

            def before_me(j: int, lv: str = lv, me: tuple[int, str] = me) -> bool:
                return rank.get((lv, j), me) < me

            waited = ag.walker.waiting_ticks
            a = ag.walker.move(gm, here, self._goal_cells(p, step), walls[key], mine, cl, tick, before_me)
            if ag.walker.waiting_ticks > waited:
                # no way off a zone it just took part in (shut in a cabin whose door closed): it
                # may start that zone again, or nobody would while it stands there
                for zs in self.zones.values():
                    if pid in zs.spent and p.level == zs.spec.level and p.cell in zs.spec.area:
                        zs.spent.discard(pid)
            mine.add(here)
            if a is not Action.STAY:
                out[pid] = a
                cl.add(gm.step_to[here][a])
        return out

    def _passing(self, p: Person, step: StepSpec, tick: int) -> frozenset[str]:
        """The zones cooling down on ``p``'s level that are open to it: the one its step goes
        to (or its lift's lobby) and those it stands in."""
        out = set()
        for zid, zs in self.zones.items():
            z = zs.spec
            if z.level != p.level or zs.occurrence is not None or tick >= zs.ready_at:
                continue
            lift = step.level != p.level and z.link_to is not None and self.town.zones[z.link_to].level == step.level
            if p.cell in z.area or step.zone == zid or lift:
                out.add(zid)
        return frozenset(out)

    def _cooling_walls(self, level: str, open_: frozenset[str], tick: int) -> frozenset[int]:
        """The cells of the zones cooling down on ``level`` but those in ``open_``: walls to agents
        passing by, so that nobody walks onto a zone between its occurrences on the way elsewhere
        (two meeting on a one-lane bridge that way had no occurrence to sort them out, and
        stood face to face for good)."""
        gm = self.maps[level]
        out: set[int] = set()
        for zid, zs in self.zones.items():
            z = zs.spec
            if z.level == level and zs.occurrence is None and tick < zs.ready_at and zid not in open_:
                out |= {gm.index(x, y) for x, y in z.area}
        return frozenset(out)

    def _update_spent(self) -> None:
        for zs in self.zones.values():
            if not zs.spent:
                continue
            area = zs.spec.area
            for pid in list(zs.spent):
                p = self.people.get(pid)
                if p is None or p.zone is None and (p.level != zs.spec.level or p.cell not in area):
                    zs.spent.discard(pid)

    # ------------------------------------------------------------------ reading

    def step_toward(self, pid: str, cell: Cell) -> Action:
        """One street step along a shortest path to ``cell`` on the person's level, around closed zones.

        Walls, running occurrences' zones and blocking zone objects are avoided; a free
        neighbour is preferred to one someone stands on (ties N, S, E, W). ``STAY`` when
        there, or when no path is open now.

        Raises:
            TownError: if the person is unknown or ``cell`` is off their level.
        """
        p = self._person(pid)
        gm = self.maps[p.level]
        x, y = cell
        if not (0 <= x < gm.width and 0 <= y < gm.height):
            raise TownError(f"cell {list(cell)} is off level {p.level!r} ({gm.width}x{gm.height})")
        blocked = frozenset(self._blocked(p.level))
        dist = gm.field_to(frozenset({gm.index(x, y)}), blocked)
        here = gm.index(*p.cell)
        held = {gm.index(*q.cell) for q in self.people.values() if q.level == p.level and q is not p}
        best: tuple[int, int, Action] | None = None
        for a in (Action.NORTH, Action.SOUTH, Action.EAST, Action.WEST):
            j = gm.step_to[here][a]
            if j < 0 or j in blocked or dist[j] >= dist[here]:
                continue
            key = (j in held, dist[j], a)
            if best is None or key[:2] < best[:2]:
                best = key
        return Action.STAY if best is None else best[2]

    def occurrences(self) -> dict[str, Occurrence]:
        """Zone id -> its running occurrence, for the zones that have one."""
        return {zid: zs.occurrence for zid, zs in self.zones.items() if zs.occurrence is not None}

    def snapshot(self) -> dict[str, Any]:
        """JSON-able state: ``{tick, people: [...], extras: [...], zones: [...]}`` (cells in level coordinates)."""
        people = [
            {"id": p.id, "name": p.name, "role": p.role, "level": p.level, "pos": list(p.cell), "zone": p.zone}
            for p in self.people.values()
        ]
        extras = []
        zones = []
        for zid, zs in self.zones.items():
            z = zs.spec
            occ = zs.occurrence
            if occ is not None:
                for a in occ.world.agents:
                    if a.id in occ.controllers:
                        extras.append(
                            {
                                "zone": zid,
                                "seat": a.id,
                                "name": a.name,
                                "level": z.level,
                                "pos": list(z.to_level(occ.world.position(a.id))),
                            }
                        )
                objects = {oid: o.state for oid, o in occ.world.objects.items()}
            else:
                objects = dict(zs.objects)
            zones.append(
                {
                    "id": zid,
                    "scenario": z.scenario.name,
                    "level": z.level,
                    "status": zs.status(self.tick),
                    "occurrence": occ.number if occ else None,
                    "objects": objects,
                }
            )
        return {"tick": self.tick, "people": people, "extras": extras, "zones": zones}

    def trajectory_hash(self) -> str:
        """A hex digest of what decides what happens next: people, zones, occurrences' worlds, the generator."""
        parts = (
            self.tick,
            tuple((p.id, p.role, p.level, p.cell, p.zone, p.riding) for p in self.people.values()),
            tuple(
                (
                    zid,
                    zs.occurrence.world.trajectory_hash() if zs.occurrence else None,
                    sorted(zs.objects.items()),
                    zs.ready_at,
                    sorted(zs.spent),
                )
                for zid, zs in self.zones.items()
            ),
            self._started,
            len(self.records),
            tuple(ag.state() for ag in self.agents.values()),
            tuple((pid, q.state()) for pid, q in self.quests.items()),
            self._quests_given,
            repr(self.rng.bit_generator.state),
            tuple(repr(e.to_dict()) for e in self._pending),
        )
        return hashlib.blake2b(repr(parts).encode(), digest_size=16).hexdigest()


def _seats_for(z: ZoneSpec, role: str) -> frozenset[str]:
    """The seats an occurrence of ``z`` can cast someone of ``role`` into (those of the triggers admitting them)."""
    return frozenset(seat for t in z.triggers if t.who in ("any", role) for seat in t.seats)


def _seat_for(z: ZoneSpec, p: Person, free: list[str]) -> str | None:
    """The seat ``p`` takes: the first free one of a trigger holding them, else of any trigger admitting them."""
    admits = [t for t in z.triggers if t.who in ("any", p.role)]
    for t in [t for t in admits if p.cell in t.cells] + admits:
        for seat in t.seats:
            if seat in free:
                return seat
    return None


def _ahead(x: int, y: int, a: Action) -> Cell:
    dx, dy = {Action.NORTH: (0, -1), Action.SOUTH: (0, 1), Action.EAST: (1, 0), Action.WEST: (-1, 0)}[a]
    return x + dx, y + dy


def _action(pid: str, act: object) -> Action:
    if isinstance(act, Action):
        return act
    if isinstance(act, int) and not isinstance(act, bool) and act in _ACTION_VALUES:
        return Action(act)
    if isinstance(act, str) and act.lower() in ACTION_NAMES:
        return ACTION_NAMES[act.lower()]
    raise TownError(
        f"unknown action {act!r} for {pid!r} (expected 0-5 or one of: stay, north, south, east, west, interact)"
    )
