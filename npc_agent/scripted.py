"""Scripted players: hand-written controllers that follow (or break) each scenario's conventions.

Like the seed's reactive person controller (its Appendix A) a scripted player reads the
world directly (it knows its own goal; it is not told anyone else's). Each seat names
its *convention* in the scenario (``world.seats.X.scripted.convention``):

``lift_passenger``
    In the cabin. Intends to exit: walk to the door and wait there for a delay drawn
    from the seat's ``hesitation`` event (the model's ``passenger_exits``), step out
    to its goal region, then clear the doorway. Intends to ride on: make room — step away from the doorway if it stands
    next to it — and stay.
``lift_boarder``
    Outside, wants the cabin (the reactive NPC of the elevator). Waits while the door
    is closed, while someone stands in the doorway, while someone in the cabin is
    walking out or waiting by the door (for ``door_patience`` seconds), and until the
    people inside have stood still for ``patience`` seconds (letting people off before
    entering); then walks in and steps back from the doorway to make room.
``bridge``
    Crosses a one-lane bridge (the ``bridge`` region) with yield rules: enter only
    when the bridge is empty and nobody has waited longer at the other end (ties: a
    coin flip); on the bridge, facing an oncoming walker, whoever has farther to go
    backs off the bridge (ties: a coin flip; and anyone kept waiting face to face for
    twice ``patience``). An intention listed in
    ``yield_intentions`` lets everyone else cross first, waiting clear of the
    bridge's end.
``queue``
    Joins the end of the line (the ``line`` region, ordered by distance to the
    ``service`` region), moves up when the cell ahead frees, waits to be served, then
    leaves for its ``exit`` region. A scripted person knows who is only browsing and
    walks around them; the scripted NPC does not. Browsing (a goal ``always: true``):
    stand about for a delay of the ``browse_for`` event, then wander off to ``exit``.
    Whoever leaves walks to a cell of ``exit`` that nobody stands on, along a path around
    people (the town's path planner, :class:`game_server.town.paths.Walker`: a detour
    round whoever stands in the way, giving way when there is none).
    Passing by: walk to its goal without stepping into the line.
``goal``
    Walk along a shortest path to the goal and stay there.

Hesitation: a seat's ``hesitation`` delay (a model event, as the lift passenger's
``passenger_exits``) is drawn and scaled by the player's ``hesitation`` parameter; its
``extra_hesitation`` delay is hesitation beyond what the model times, shown only by
players more hesitant than polite (scaled by ``hesitation - 1``: ``scripted:hesitant``
stands for one draw, polite, rude and slow players not at all). ``lift_passenger``
waits by the door for it; every other convention stands still for it at the start
(a bridge walker before setting off, a person in line before moving up).

Any convention: an intention listed in the seat's ``dawdle_intentions`` moves only
every ``dawdle_speed`` (default 3) ticks while someone else's goal is still open —
its pace is a cue an observer can read.

Parameters (:class:`ScriptedParams`): ``speed`` (move every ``speed`` ticks),
``hesitation`` (scale of the hesitation delay), ``rude`` (probability, drawn once an
episode, of ignoring the convention — walking straight to the goal and standing in
the way), ``noise`` (probability a tick of a random move), ``patience`` (seconds the
people inside must stand still before a boarder walks in) and ``door_patience``
(seconds a boarder lets someone waiting by the door get off first). Presets:
``scripted:polite``, ``scripted:rude``, ``scripted:hesitant``, ``scripted:slow``,
``scripted:noisy``: each is a shipped population file (``npc_agent/populations/NAME.yaml``,
see :mod:`npc_agent.population_file`), and so is any ``population.yaml``: a population
gives each seat a mixture of person types (parameters, convention, own delays), and a
player draws its type when it sees a new world (:attr:`ScriptedPlayer.person_type`).

Interface: ``controller.act(world, rng) -> Action`` every tick; a controller resets
itself when it sees a new world.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from game_server.controllers import ControllerContext
from game_server.town.paths import Walker
from game_server.world.maps import UNREACHABLE, Action
from game_server.world.objects import draw_seconds, ticks_for
from game_server.world.world import World
from npc_agent.population_file import CONVENTIONS, Population, ScriptedParams, load_population

__all__ = [
    "CONVENTIONS",
    "PRESETS",
    "ScriptedParams",
    "ScriptedPlayer",
    "controller_factory",
    "make_controller",
]

_MOVES = (Action.NORTH, Action.SOUTH, Action.EAST, Action.WEST)


class _Presets(Mapping[str, ScriptedParams]):
    """The shipped one-type populations' parameters by name, read from their files on first use."""

    _NAMES = ("polite", "rude", "hesitant", "slow", "noisy")

    def _table(self) -> dict[str, ScriptedParams]:
        return {n: load_population(n).default.types[0].params for n in self._NAMES}

    def __getitem__(self, name: str) -> ScriptedParams:
        if name not in self._NAMES:
            raise KeyError(name)
        return self._table()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._NAMES)

    def __len__(self) -> int:
        return len(self._NAMES)


#: The named presets, used as ``scripted:NAME`` (the shipped population files of those names).
PRESETS: Mapping[str, ScriptedParams] = _Presets()

_SELF_TIMED = frozenset({"lift_passenger"})  # conventions that use the hesitation themselves


class ScriptedPlayer:
    """A convention-following controller for one seat.

    Attributes:
        agent_id: the seat it plays.
        params: its parameters (this episode's person type's, with a population).
        convention: the convention it follows (from the seat, or ``"goal"``).
        population: the population its person types come from, or ``None``.
        person_type: this episode's person type's name (``None`` before the first act
            and without a population).
    """

    def __init__(
        self,
        agent_id: str,
        params: ScriptedParams = ScriptedParams(),
        convention: str | None = None,
        *,
        population: Population | None = None,
        overrides: Mapping[str, Any] | None = None,
    ):
        """Args:
        agent_id: the seat to play.
        params: behaviour parameters (without a population).
        convention: override the seat's (and the person type's) convention.
        population: draw a person type from this population every episode.
        overrides: :class:`ScriptedParams` fields set on every drawn type's parameters.

        Raises:
            ValueError: if ``convention`` is not one of :data:`CONVENTIONS`.
        """
        if convention is not None and convention not in CONVENTIONS:
            raise ValueError(f"unknown convention {convention!r} (expected one of: {', '.join(CONVENTIONS)})")
        self.agent_id = agent_id
        self.params = params
        self.convention = convention or "goal"
        self._forced = convention
        self.population = population
        self._overrides = dict(overrides or {})
        self.person_type: str | None = None
        self._delays: Mapping[str, Any] = {}
        self._checked: Any = None
        self._world: World | None = None

    # ------------------------------------------------------------------ lifecycle

    def reset(self, world: World, rng: np.random.Generator) -> None:
        """Prepare for a new episode in ``world`` (called automatically by :meth:`act`)."""
        self._world = world
        a = world.agent(self.agent_id)
        self._me = a.index
        self._opts: Mapping[str, Any] = a.seat.scripted
        typed = None
        if self.population is not None:
            if self._checked is not world.spec:
                self.population.check(world.spec)
                self._checked = world.spec
            typed = self.population.for_seat(self.agent_id, world.roles[self.agent_id]).draw(rng)
            self.params = replace(typed.params, **self._overrides)
            self._delays = typed.delays
            self.person_type = typed.name
        self.convention = self._forced or (typed and typed.convention) or str(self._opts.get("convention", "goal"))
        if self.convention not in CONVENTIONS:
            raise ValueError(f"seat {self.agent_id!r}: unknown convention {self.convention!r}")
        self._hesitate = 0
        scale = self.params.hesitation
        for opt, factor in (("hesitation", scale), ("extra_hesitation", scale - 1.0)):
            hes = self._opts.get(opt)
            if hes is not None and factor > 0:  # no draw otherwise: the generator's stream stays as it was
                s = draw_seconds(self._delay(world, opt, hes), rng) * factor
                self._hesitate += ticks_for(s, world.tick_hz) if s > 0 else 0
        self._phase_tick = 0
        self._walker = Walker()
        self._offset = int(rng.integers(self.params.speed)) if self.params.speed > 1 else 0
        self._rude = bool(rng.random() < self.params.rude)
        dawdlers = self._opts.get("dawdle_intentions", ())
        self._dawdle = int(self._opts.get("dawdle_speed", 3)) if a.intention in dawdlers else 1
        self._patience = int(round(self.params.patience * world.tick_hz))
        self._wait_by_door = int(round(self.params.door_patience * world.tick_hz))
        self._start = a.cell
        self._goal_region = a.goal.target if a.goal is not None and a.goal.kind == "region" else None
        if self.convention == "queue":
            self._setup_queue(world, rng)
        if self.convention == "bridge":
            self._bridge_cells = world.map.regions[self._opts.get("bridge", "bridge")]
            self._home = self._region_of(world, a.cell)
            self._backing = False

    @property
    def hesitation_ticks(self) -> int:
        """Ticks this episode's hesitation lasts: its ``hesitation`` and ``extra_hesitation`` draws
        (0 before the first :meth:`act`)."""
        return getattr(self, "_hesitate", 0)

    def belief(self) -> None:
        """Nothing to log: a scripted player has no belief (the controller contract's ``belief``)."""
        return None

    def act(self, world: World, rng: np.random.Generator) -> Action:
        """The move for this tick.

        Args:
            world: the world (read only).
            rng: the controller's generator.

        Returns:
            An :class:`Action`.
        """
        if world is not self._world:
            self.reset(world, rng)
        p = self.params
        if p.speed > 1 and (world.tick + self._offset) % p.speed:
            return Action.STAY
        if self._dawdle > 1 and world.tick % self._dawdle and self._others_busy(world):
            return Action.STAY
        if p.noise > 0 and rng.random() < p.noise:
            return _MOVES[int(rng.integers(4))]
        if self._hesitate > 0 and world.tick < self._hesitate and self.convention not in _SELF_TIMED:
            return Action.STAY
        return getattr(self, "_" + self.convention)(world, rng)

    # ------------------------------------------------------------------ helpers

    def _delay(self, world: World, option: str, event: str) -> Any:
        """The delay this person draws for a ``scripted`` option naming ``event``: its type's
        (by event name, or by the option's name) else the world's."""
        own = self._delays.get(event, self._delays.get(option))
        return own if own is not None else world.spec.delays[event]

    def _toward(self, world: World, region: str | None, *, away: bool = False) -> Action:
        if region is None:
            return Action.STAY
        return world.grounder.step_toward(self._me, region, away=away)

    def _region_of(self, world: World, cell: int) -> str | None:
        for name, cells in world.map.regions.items():
            if cell in cells and name != self._opts.get("bridge", "bridge"):
                return name
        return None

    def _others_busy(self, world: World) -> bool:
        """Whether some other agent has not reached its goal yet."""
        return any(a.goal is not None and not a.reached for a in world.agents if a.index != self._me)

    def _others(self, world: World) -> list:
        return [a for a in world.agents if a.index != self._me]

    def _clear_of(self, world: World, region: str, dist: int = 1) -> Action:
        """Step away from ``region`` while closer than ``dist`` (staying in our goal region if possible)."""
        me = world.agents[self._me]
        field = world.map.distance_field(region)
        if field[me.cell] > dist:
            return Action.STAY
        act = world.grounder.step_toward(self._me, region, away=True)
        if act != Action.STAY and self._goal_region is not None and me.cell in world.map.regions[self._goal_region]:
            j = world.map.step_to[me.cell][act]
            if j not in world.map.regions[self._goal_region]:
                return Action.STAY
        return act

    def _round_standing(self, world: World, step: Action, region: str) -> Action:
        """``step`` (one toward ``region``), or, when it goes into someone who stood still on the
        last tick, the first step of a shortest path to ``region`` around every agent standing
        anywhere (``step`` when there is no such path). The shortest step alone does not go round:
        a boarder behind a passenger who stepped off and stood still on the way to the door pushed
        into them until the door closed (the town's lifts, where the boarder waits on the door's
        column)."""
        if step == Action.STAY:
            return step
        me = world.agents[self._me]
        j = world.map.step_to[me.cell][step]
        other = world._occupied.get(j) if j >= 0 else None
        if other is None or other == self._me or world.agents[other].still_ticks < 1:
            return step
        avoid = {c for c, i in world._occupied.items() if i != self._me} | set(world._blocked_cells)
        target = [c for c in world.map.regions.get(region, frozenset()) if c not in avoid]
        dist = {c: 0 for c in target}
        frontier = list(target)
        while frontier and me.cell not in dist:
            nxt: list[int] = []
            for c in frontier:
                for k in world.map.step_to[c][1:5]:
                    if k >= 0 and k not in dist and k not in avoid:
                        dist[k] = dist[c] + 1
                        nxt.append(k)
            frontier = nxt
        if me.cell not in dist:
            return step
        for a in _MOVES:
            k = world.map.step_to[me.cell][a]
            if k >= 0 and dist.get(k, UNREACHABLE) < dist[me.cell]:
                return a
        return step

    # ------------------------------------------------------------------ conventions

    def _goal(self, world: World, rng: np.random.Generator) -> Action:
        return self._toward(world, self._goal_region)

    def _lift_passenger(self, world: World, rng: np.random.Generator) -> Action:
        me = world.agents[self._me]
        doorway = self._opts.get("doorway", "doorway")
        if me.goal is None or self._goal_region is None:
            return Action.STAY
        goal_cells = world.map.regions[self._goal_region]
        if me.cell not in goal_cells:
            if world.tick < self._hesitate:  # getting off: wait by the door, then step out
                ready = frozenset(c for c in world.map.regions[doorway] for c in world.map.step_to[c][1:5] if c >= 0)
                ready = frozenset(c for c in ready if c not in world.map.regions[doorway] and c not in goal_cells)
                if me.cell in ready:
                    return Action.STAY
                return world.grounder.descend(self._me, world.map.field_to(ready))
            return self._toward(world, self._goal_region)
        if self._rude:
            return Action.STAY  # stands where it is, even in front of the door
        return self._clear_of(world, doorway, 1)

    def _lift_boarder(self, world: World, rng: np.random.Generator) -> Action:
        me = world.agents[self._me]
        cabin = self._goal_region or "cabin"
        doorway = self._opts.get("doorway", "doorway")
        door = world.objects.get(self._opts.get("door", "lift_door"))
        cabin_cells = world.map.regions[cabin]
        if me.cell in cabin_cells:
            return Action.STAY if self._rude else self._clear_of(world, doorway, 1)
        if door is not None and door.blocks:
            return Action.STAY
        if self._rude:
            return self._toward(world, cabin)
        door_cells = world.map.regions[doorway]
        door_field = world.map.distance_field(doorway)
        for a in self._others(world):
            if a.cell in door_cells:
                return self._clear_of(world, doorway, 1)  # someone in the doorway: make way
            if a.cell in cabin_cells:
                if a.cell != a.prev_cell and door_field[a.cell] < door_field[a.prev_cell]:
                    return self._clear_of(world, doorway, 1)  # someone walking out
                if door_field[a.cell] <= 1 and world.tick < self._wait_by_door:
                    return self._clear_of(world, doorway, 1)  # someone waiting by the door: let them off
                if a.still_ticks < self._patience:
                    return Action.STAY  # not sure yet: let them off first
        return self._round_standing(world, self._toward(world, cabin), cabin)

    def _bridge(self, world: World, rng: np.random.Generator) -> Action:
        me = world.agents[self._me]
        bridge = self._bridge_cells
        g = me.goal
        if g is None or self._goal_region is None:
            return Action.STAY
        goal_cells = world.map.regions[self._goal_region]
        if me.cell in goal_cells:
            return self._clear_of(world, self._opts.get("bridge", "bridge"), 1)  # arrived: keep the end clear
        if self._rude:
            return self._toward(world, self._goal_region)
        field = world.map.distance_field(self._goal_region)
        bname = self._opts.get("bridge", "bridge")
        bfield = world.map.distance_field(bname)
        yields = me.intention in self._opts.get("yield_intentions", ()) and me.cell not in bridge
        if yields and any(a.goal is not None and not a.reached for a in self._others(world)):
            return self._clear_of(world, bname, 1)  # let the others cross first
        on_bridge = [a for a in self._others(world) if a.cell in bridge]
        if me.cell in bridge:
            if self._backing:  # committed: back off the bridge entirely
                return _ascend(world, self._me, field)
            act = self._toward(world, self._goal_region)
            j = world.map.step_to[me.cell][act]
            if j in world._occupied and world.agents[world._occupied[j]].cell in bridge:
                oncoming = world.agents[world._occupied[j]]
                # face to face: whoever has farther to go backs off (ties: a coin flip)
                theirs = _remaining(world, oncoming)
                mine = field[me.cell]
                stuck = me.still_ticks >= 2 * self._patience  # they are not giving way: we do
                if mine > theirs or stuck or (mine == theirs and rng.random() < 0.5):
                    self._backing = True
                    return _ascend(world, self._me, field)
            return act
        self._backing = False
        nxt = self._toward(world, self._goal_region)
        j = world.map.step_to[me.cell][nxt] if nxt != Action.STAY else -1
        if bfield[me.cell] <= 2 and (j in bridge or bfield[j] == 1):
            if on_bridge:  # wait for the bridge to clear, out of the way of whoever comes off it
                return self._clear_of(world, self._opts.get("bridge", "bridge"), 1)
            # someone waiting at the other end longer than us has the right of way
            for a in self._others(world):
                if me.still_ticks >= 2 * self._patience:
                    break  # they have had their turn and did not take it: go
                if bfield[a.cell] <= 2 and _other_end(world, a.cell, me.cell):
                    if a.still_ticks > me.still_ticks:
                        return Action.STAY
                    if a.still_ticks == me.still_ticks and rng.random() < 0.5:
                        return Action.STAY
        return nxt

    def _setup_queue(self, world: World, rng: np.random.Generator) -> None:
        self._line_name = self._opts.get("line", "line")
        self._service = self._opts.get("service", "service")
        self._line = world.grounder.line_order(self._line_name, self._service)
        self._line_set = frozenset(self._line)
        self._exit = self._opts.get("exit")
        leave = self._opts.get("browse_for")
        self._leave_tick = None
        if leave is not None:
            s = draw_seconds(self._delay(world, "browse_for", leave), rng)
            self._leave_tick = ticks_for(s, world.tick_hz)

    def _queue(self, world: World, rng: np.random.Generator) -> Action:
        me = world.agents[self._me]
        g = me.goal
        if g is None:
            return Action.STAY
        if g.kind == "always":  # browsing: stand about, then wander off
            if self._leave_tick is not None and world.tick >= self._leave_tick and self._exit is not None:
                return self._leave(world, self._exit)
            return Action.STAY
        if g.kind != "served":  # passing by: go to the goal, keep out of the line
            return self._walk_avoiding(world, self._goal_region, self._line_set)
        if me.served:
            if self._exit is None:
                return self._clear_of(world, self._service, 1)
            return self._leave(world, self._exit)
        if self._rude:  # cut in: straight to the counter
            return self._toward(world, self._service)
        # polite: join the end and move up; people who are only browsing do not count as a line
        skip = frozenset(a.index for a in world.agents if a.goal is not None and a.goal.kind == "always")
        if world.roles[self.agent_id] == "npc":
            skip = frozenset()  # the NPC cannot see who is only browsing
        return world.grounder.queue_step(self._me, self._line_name, self._service, skip=skip)

    def _leave(self, world: World, region: str) -> Action:
        """Walk to a cell of ``region`` that nobody stands on, along a path around people
        (:meth:`_walk_to`), and once in it step deeper while a cell farther in is free: those
        who left first make room for the next instead of blocking the way. Stay when no such
        cell can be reached."""
        me = world.agents[self._me]
        cells = world.map.regions[region]
        occupied = world._occupied
        row = world.map.step_to[me.cell]
        if me.cell in cells:
            depth = self._depth(world, region)
            for a in _MOVES:
                j = row[a]
                if j >= 0 and j in cells and j not in occupied and depth[j] > depth[me.cell]:
                    return a
            return Action.STAY
        taken = frozenset(c for c in cells if c in occupied)
        free = cells - taken
        if not free:
            return Action.STAY
        return self._walk_to(world, free, taken)

    def _walk_to(self, world: World, cells: frozenset[int], avoid: frozenset[int] = frozenset()) -> Action:
        """One step toward the nearest of ``cells`` by the town's path planner
        (:class:`game_server.town.paths.Walker`, one per episode): never into someone, and
        when someone stands in the way for a few ticks a detour around them, or giving way
        when there is none. Closed doors and ``avoid`` are walls."""
        me = world.agents[self._me]
        held = set(world._occupied)
        held.discard(me.cell)
        walls = world._blocked_cells | avoid
        return self._walker.move(world.map, me.cell, cells, walls, held, frozenset(), world.tick)

    def _depth(self, world: World, region: str) -> list[int]:
        """Moves from the cells just outside ``region`` (how deep into it a cell is)."""
        cells = world.map.regions[region]
        step_to = world.map.step_to
        mouth = frozenset(j for c in cells for j in step_to[c][1:5] if j >= 0 and j not in cells)
        return world.map.field_to(mouth)

    def _walk_avoiding(self, world: World, region: str | None, avoid: frozenset[int]) -> Action:
        if region is None:
            return Action.STAY
        if not avoid:
            return self._toward(world, region)
        cells = world.map.regions[region]
        if world.agents[self._me].cell in cells:
            return Action.STAY
        return self._walk_to(world, cells, avoid)


def _remaining(world: World, agent: object) -> int:
    """Moves ``agent`` still needs to reach its goal region (large if it has none)."""
    g = agent.goal  # type: ignore[attr-defined]
    if g is None or g.kind != "region":
        return UNREACHABLE
    return world.map.distance_field(g.target)[agent.cell]  # type: ignore[attr-defined]


def _other_end(world: World, a: int, b: int) -> bool:
    """Whether cells ``a`` and ``b``, both near the bridge, are at different ends of it."""
    ax, ay = world.map.xy(a)
    bx, by = world.map.xy(b)
    return abs(ax - bx) + abs(ay - by) > 4


def _ascend(world: World, me: int, field: list[int]) -> Action:
    """Step to a free neighbour farther from the goal (backing off), or stay."""
    cell = world.agents[me].cell
    here = field[cell]
    row = world.map.step_to[cell]
    for a in _MOVES:
        j = row[a]
        if j >= 0 and j not in world._occupied and j not in world._blocked_cells and here < field[j] < UNREACHABLE:
            return a
    return Action.STAY


def make_controller(name: str, agent_id: str, **overrides: Any) -> ScriptedPlayer:
    """Build a scripted controller from a population's name: ``scripted:polite``,
    ``scripted:rude``, ``scripted:hesitant``, ``scripted:slow``, ``scripted:noisy``, any
    other shipped population (with or without ``scripted:``), or a population file's path
    (``scripted:people/brisk.yaml``).

    Args:
        name: the controller name.
        agent_id: the seat it plays.
        overrides: :class:`ScriptedParams` fields to change (``speed=2``), or ``convention``.

    Returns:
        A player that draws its person type from the population every episode.

    Raises:
        ValueError: if the population or a parameter is unknown.
        scenarios.errors.ScenarioError: if the population file is invalid.
    """
    population = load_population(name)
    convention = overrides.pop("convention", None)
    try:
        params = replace(population.default.types[0].params, **overrides)
    except TypeError as e:
        raise ValueError(f"bad scripted parameter: {e}") from None
    return ScriptedPlayer(agent_id, params, convention, population=population, overrides=overrides)


def controller_factory(name: str, context: ControllerContext) -> ScriptedPlayer:
    """The ``comity.controllers`` entry point factory of ``scripted[:POPULATION]`` (see :func:`make_controller`).

    Raises:
        ValueError: if the population is unknown.
        scenarios.errors.ScenarioError: if the population file is invalid.
    """
    return make_controller(name, context.seat)
