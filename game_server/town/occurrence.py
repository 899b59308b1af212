"""One occurrence of a zone's encounter: the scenario's own ``World``, started where people stand.

An occurrence is built when a zone's trigger fires (:mod:`game_server.town.world`).
Its rules are the scenario's, unchanged: the occurrence holds a ``World`` of the
zone's scenario and steps it at the scenario's tick rate; the town only decides
who sits in which seat and where they stand when it starts:

* every *cast* seat (a town person or NPC) starts on the cell that person stands on
  (in the scenario map's coordinates), not at the scenario's spawn;
* every seat nobody in the town takes is an *extra* (the lift's passenger, the
  shopper already in line): it starts at its spawn, or the nearest free cell when a
  cast person stands there, and is driven by a controller built by name through
  the controller contract (:func:`game_server.controllers.build_controller`, the
  scenario in its context); extras belong to the occurrence and leave with it;
* a participant who leaves the town mid-occurrence hands the seat to an extra's
  controller where they stand.

Intentions are drawn by the ``World`` from the scenario's priors (seats in file
order), timers run from the start, and the occurrence ends when the ``World``
ends it (an end condition, goals, deadlock, ``max_ticks``).

The :class:`OccurrenceRecord` keeps what today's per-encounter session log holds
(the seats with who played them, the seed, the start placement, per tick the
actions, positions, objects, events and the world's trajectory hash, the outcome
and the metrics), and :func:`replay_record` re-simulates it from the scenario,
comparing every hash.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from game_server.controllers import Controller, ControllerContext, build_controller
from game_server.world import Action, World
from game_server.world.events import Event
from scenarios.town import ZoneSpec

__all__ = ["Occurrence", "OccurrenceRecord", "replay_record"]

Cell = tuple[int, int]


@dataclass
class OccurrenceRecord:
    """What one occurrence was and how it came out: the material of a per-encounter session log.

    Attributes:
        zone: the zone's id.
        number: the occurrence's number in the town (0, 1, ...).
        scenario: the scenario's name; ``scenario_path``, ``content_hash`` and
            ``overrides`` say exactly which.
        seed: the occurrence world's seed.
        tick_hz: the scenario's ticks a second.
        start_tick: the town tick it started on; ``end_tick`` the one it ended on.
        seats: seat id -> ``{role, participant, controller}``: ``participant`` is the
            town id of who took the seat when it started (``None`` for an extra),
            ``controller`` is ``client`` (a town participant's actions) or ``local``
            (a town agent's or an extra's controller; also after the participant left,
            see ``seat_changes``), ``kind`` the controller's name (``client`` for a client).
        placements: seat id -> ``[x, y]`` where it started (scenario coordinates).
        intentions: seat id -> the intention its taker's quest or routine set (the
            others' were drawn by the world from the scenario's priors).
        hash: the world's trajectory hash after placement (before the first tick).
        ticks: per world tick, ``{tick, actions, positions, objects, events, hash}``.
        seat_changes: ``{tick, seat, event, participant}`` when a participant left.
        outcome, metrics, reason: the world's outcome, metrics and end reason.
    """

    zone: str
    number: int
    scenario: str
    scenario_path: str
    content_hash: str
    overrides: Mapping[str, str]
    seed: int
    tick_hz: float
    start_tick: int
    seats: dict[str, dict[str, Any]]
    placements: dict[str, list[int]]
    hash: str
    intentions: dict[str, str] = field(default_factory=dict)
    ticks: list[dict[str, Any]] = field(default_factory=list)
    seat_changes: list[dict[str, Any]] = field(default_factory=list)
    end_tick: int | None = None
    outcome: dict[str, Any] | None = None
    metrics: dict[str, Any] | None = None
    reason: str | None = None

    @property
    def participants(self) -> dict[str, str]:
        """Town id -> the seat they played (every town person or NPC who took part)."""
        return {s["participant"]: seat for seat, s in self.seats.items() if s["participant"] is not None}

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict of every field."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


class Occurrence:
    """A running occurrence of a zone's scenario (see the module docstring).

    Args:
        zone: the zone.
        number: the occurrence's number in the town.
        seed: the world's seed.
        start_tick: the town tick it starts on.
        town_hz: the town's ticks a second (a multiple of the scenario's).
        cast: town id -> ``(seat, (x, y) on the scenario map, display name)``.
        extras: the controller name for seats no town person takes (``scripted:polite``).
        drivers: cast town id -> the controller name that plays their seat (a town
            agent the world drives: its controller is built through the controller
            contract with ``observed_start`` set, so a planning NPC starts its belief
            from what it sees now); the other cast seats take their person's actions.
        intentions: cast town id -> the intention their seat plays with (a quest's),
            set on the world with :meth:`World.place`.
        clients: cast town id -> ``(kind, controller)`` the record names for a seat a
            client-held town agent plays (``("remote:pogsmdp", "client:pogsmdp")``); other
            client seats are ``("client", "client")``.

    Raises:
        ValueError: if the cast cannot be placed, an extra finds no free cell, or the
            extras' controller cannot be built.
    """

    def __init__(
        self,
        zone: ZoneSpec,
        number: int,
        seed: int,
        start_tick: int,
        town_hz: float,
        cast: Mapping[str, tuple[str, Cell, str]],
        extras: str,
        *,
        drivers: Mapping[str, str] | None = None,
        intentions: Mapping[str, str] | None = None,
        clients: Mapping[str, tuple[str, str]] | None = None,
    ) -> None:
        assert zone.scenario.world is not None
        spec = zone.scenario.world
        self.zone = zone
        self.number = number
        self.extras_name = extras
        self.ratio = round(town_hz / spec.tick_hz)
        self.start_tick = start_tick
        self.seat_of = {pid: seat for pid, (seat, _c, _n) in cast.items()}
        self.who = {seat: pid for pid, seat in self.seat_of.items()}
        drivers = dict(drivers or {})
        unknown = set(drivers) - set(cast)
        if unknown:
            raise ValueError(f"zone {zone.id!r}: drivers for people not cast: {sorted(unknown)}")
        self.drivers = {self.seat_of[pid]: name for pid, name in drivers.items()}
        self.intentions = {self.seat_of[pid]: v for pid, v in (intentions or {}).items()}
        # seats keep the scenario's names (as the per-encounter log and its replay have them); the town shows people's
        self.world = World(spec, seed)
        taken = {seat: cell for seat, cell, _n in cast.values()}
        cells = dict(taken)
        for a in self.world.agents:
            if a.id not in cells:
                cells[a.id] = self._free_cell(a.seat.spawn, set(cells.values()))
        self.world.place(cells, intentions=self.intentions)
        self.controllers: dict[str, Controller] = {}
        self.rngs: dict[str, np.random.Generator] = {}
        for i, a in enumerate(self.world.agents):
            self.rngs[a.id] = np.random.default_rng([seed, 7, i])
            if a.id in self.drivers:  # a town agent: its kind's controller, its belief from what it sees now
                ctx = ControllerContext(a.id, zone.scenario, observed_start=True)
                self.controllers[a.id] = build_controller(self.drivers[a.id], ctx)
            elif a.id not in self.who:
                self.controllers[a.id] = build_controller(extras, ControllerContext(a.id, zone.scenario))
        self.pending: dict[str, Action] = {}
        labels = {self.seat_of[pid]: label for pid, label in (clients or {}).items() if pid in self.seat_of}
        self.record = OccurrenceRecord(
            zone=zone.id,
            number=number,
            scenario=zone.scenario.name,
            scenario_path=zone.scenario.path,
            content_hash=zone.scenario.content_hash,
            overrides=dict(zone.scenario.overrides),
            seed=seed,
            tick_hz=spec.tick_hz,
            start_tick=start_tick,
            seats={
                a.id: {
                    "role": a.role,
                    "participant": self.who.get(a.id),
                    "controller": "local" if a.id in self.controllers else labels.get(a.id, ("client", "client"))[1],
                    "kind": self.drivers.get(a.id, labels.get(a.id, ("client", ""))[0] if a.id in self.who else extras),
                }
                for a in self.world.agents
            },
            placements={seat: [x, y] for seat, (x, y) in cells.items()},
            intentions=dict(self.intentions),
            hash=self.world.trajectory_hash(),
        )

    def _free_cell(self, spawn: str, used: set[Cell]) -> Cell:
        """The first free cell of ``spawn``, else the free walkable cell nearest to it (breadth first)."""
        gm = self.world.map
        starts = [gm.xy(c) for c in gm.spawns[spawn]]
        for c in starts:
            if c not in used:
                return c
        seen = set(starts)
        frontier = list(starts)
        while frontier:
            nxt = []
            for x, y in frontier:
                for nx, ny in ((x, y - 1), (x, y + 1), (x + 1, y), (x - 1, y)):
                    if (nx, ny) in seen or not (0 <= nx < gm.width and 0 <= ny < gm.height):
                        continue
                    seen.add((nx, ny))
                    if gm.passable[gm.index(nx, ny)]:
                        if (nx, ny) not in used:
                            return nx, ny
                        nxt.append((nx, ny))
            frontier = nxt
        raise ValueError(f"zone {self.zone.id!r}: no free cell for spawn {spawn!r}")

    @property
    def done(self) -> bool:
        """Whether the scenario's world has ended."""
        return self.world.done

    def submit(self, pid: str, action: Action) -> None:
        """Record a participant's action for the next world step (the last move since the previous step wins)."""
        seat = self.seat_of[pid]
        if action is not Action.STAY or seat not in self.pending:
            self.pending[seat] = action

    def due(self, town_tick: int) -> bool:
        """Whether the world steps on this town tick (the scenario may run slower than the town)."""
        return (town_tick - self.start_tick) % self.ratio == 0

    def step(self, town_tick: int) -> list[Event]:
        """Step the world once: participants' pending actions, extras' controllers' choices.

        Returns:
            The world's events (cells in the scenario map's coordinates).
        """
        w = self.world
        actions: dict[str, Action] = {}
        for seat, ctl in self.controllers.items():
            actions[seat] = ctl.act(w, self.rngs[seat])
        for seat in self.who:
            if seat not in self.controllers:
                actions[seat] = self.pending.get(seat, Action.STAY)
        self.pending.clear()
        beliefs: dict[str, dict[str, Any]] = {}
        for seat in self.drivers:
            driver = self.controllers.get(seat)
            b = driver.belief() if driver is not None else None
            if b is not None:
                beliefs[seat] = dict(b)
        events = w.step(actions)
        snap = w.snapshot()
        self.record.ticks.append(
            {
                "tick": w.tick,
                "town_tick": town_tick,
                "actions": {a.id: Action(actions[a.id]).name.lower() for a in w.agents},
                "positions": {e["id"]: e["pos"] for e in snap["entities"]},
                "objects": snap["objects"],
                "events": [e.to_dict() for e in events],
                "hash": w.trajectory_hash(),
                "beliefs": beliefs or None,
            }
        )
        if w.done:
            self.record.end_tick = town_tick
            self.record.outcome = w.outcome()
            self.record.metrics = w.metrics()
            self.record.reason = w.end_reason
        return events

    def hand_over(self, pid: str, town_tick: int) -> str:
        """A participant left: their seat goes on under an extra's controller. Returns the seat."""
        seat = self.seat_of.pop(pid)
        del self.who[seat]
        self.pending.pop(seat, None)
        self.drivers.pop(seat, None)
        self.controllers[seat] = build_controller(self.extras_name, ControllerContext(seat, self.zone.scenario))
        self.record.seats[seat]["controller"] = "local"
        self.record.seats[seat]["kind"] = self.extras_name
        self.record.seat_changes.append(
            {"tick": self.world.tick, "town_tick": town_tick, "seat": seat, "event": "bye", "participant": pid}
        )
        return seat

    def client_changed(self, pid: str, kind: str, controller: str, event: str, town_tick: int) -> None:
        """A client took (``event`` ``join``) or let go of (``drop``) a cast town agent mid-occurrence.

        A seat change is kept (``controller``: what drives the seat from then on); a seat nobody
        held when it started (a bare ``client``) takes the joining client's ``kind`` and
        ``controller`` in the record's seats, so the log names who played it."""
        seat = self.seat_of.get(pid)
        if seat is None or seat in self.controllers:
            return
        if event == "join" and self.record.seats[seat]["controller"] == "client":
            self.record.seats[seat]["kind"] = kind
            self.record.seats[seat]["controller"] = controller
        self.record.seat_changes.append(
            {
                "tick": self.world.tick,
                "town_tick": town_tick,
                "seat": seat,
                "event": event,
                "participant": pid,
                "controller": controller,
            }
        )

    def cell_of(self, pid: str) -> Cell:
        """Where a participant stands, in the scenario map's coordinates."""
        return self.world.position(self.seat_of[pid])


def replay_record(record: OccurrenceRecord | Mapping[str, Any]) -> int:
    """Re-simulate an occurrence from its record: the scenario's world, the placement, the logged actions.

    Args:
        record: an :class:`OccurrenceRecord` or its dict.

    Returns:
        The number of ticks checked.

    Raises:
        ValueError: at the first tick whose trajectory hash differs (or if the
            placement's hash differs), naming the zone, occurrence and tick.
        ScenarioError: if the scenario cannot be loaded.
    """
    from scenarios.loader import load_scenario

    rec = record.to_dict() if isinstance(record, OccurrenceRecord) else dict(record)
    scenario = load_scenario(rec["scenario_path"], rec["overrides"])
    assert scenario.world is not None
    what = f"zone {rec['zone']!r} occurrence {rec['number']}"
    if scenario.content_hash != rec["content_hash"]:
        raise ValueError(f"{what}: the scenario file changed since it was recorded")
    world = World(scenario.world, rec["seed"])
    world.place({s: (c[0], c[1]) for s, c in rec["placements"].items()}, intentions=rec.get("intentions") or {})
    if world.trajectory_hash() != rec["hash"]:
        raise ValueError(f"{what}: the start differs")
    for t in rec["ticks"]:
        world.step(t["actions"])
        if world.trajectory_hash() != t["hash"]:
            raise ValueError(f"{what}: tick {t['tick']} differs")
    return len(rec["ticks"])
