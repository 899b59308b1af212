"""The World: a pure, seeded, tick-stepped grid world built from a scenario.

Rules of this module (everything that changes the state lives here):

* ``World.step(actions)`` is the only thing that advances time. One tick: parse the
  actions; apply interactions; resolve moves (:mod:`game_server.world.rules`);
  count blocks and personal-space intrusions; fire due object timers and counter
  services; update goals; check the end (an end condition, every goal reached,
  deadlock, or ``max_ticks``). It returns the tick's events.
* No I/O, no clock, no global randomness. Two generators are derived from the seed:
  the world generator (intentions, timers, contested cells) and the observation
  generator (symbol noise), so calling :meth:`World.observe_symbol` never changes
  the trajectory. Same seed and same actions give the same state hash every tick.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any, SupportsIndex, SupportsInt

import numpy as np

from game_server.world.entities import Agent
from game_server.world.events import (
    Blocked,
    Bumped,
    Chat,
    Emote,
    EpisodeEnded,
    Event,
    GoalReached,
    Interacted,
    Moved,
    ObjectChanged,
    Served,
)
from game_server.world.grounding import Grounder
from game_server.world.maps import ACTION_NAMES, DELTAS, Action, GameMap
from game_server.world.measures import Measures
from game_server.world.objects import TimedObject, draw_seconds, ticks_for
from game_server.world.quests import draw_goal, goal_holds, quest_dict
from game_server.world.rules import resolve_moves
from scenarios.world_spec import WorldSpec

__all__ = ["World", "WorldError", "MAX_TEXT"]

#: Longest chat or emote text accepted.
MAX_TEXT = 500

#: The ints ``World.step`` accepts for an action.
_ACTION_VALUES = frozenset(int(a) for a in Action)


class WorldError(ValueError):
    """A caller asked the world for something impossible: an unknown agent or action,
    a step after the episode ended, an unknown abstract action, bad text."""


class World:
    """A grid world for one episode of a scenario.

    Attributes:
        spec: the scenario's world spec.
        seed: the seed it was built with.
        map: the static map.
        agents: the agents, in seat order.
        agent_ids: their ids.
        roles: ``agent_id -> role``.
        objects: timed objects by id.
        tick: ticks stepped so far (0 after construction).
        tick_hz: ticks a second.
        done: whether the episode has ended.
        end_reason: why it ended (``None`` while running).
    """

    def __init__(self, spec: WorldSpec, seed: int, *, seats: Mapping[str, str] | None = None) -> None:
        """Build the world and draw every person's intention.

        Args:
            spec: the world spec (``scenarios.world_spec.parse_world``).
            seed: the seed of both generators.
            seats: optional ``agent_id -> display name`` (e.g. a human's login).

        Raises:
            WorldError: if ``seats`` names an unknown seat, or a spawn point has fewer
                free cells than the seats that use it.
        """
        self.spec = spec
        self.seed = int(seed)
        self.rng = np.random.default_rng([self.seed, 0])
        self._obs_rng: np.random.Generator | None = None
        self.map = GameMap.for_spec(spec.map)
        self.tick = 0
        self.tick_hz = spec.tick_hz
        self.done = False
        self.end_reason: str | None = None
        self.truncated = False
        names = dict(seats or {})
        for sid in names:
            if sid not in spec.seats:
                raise WorldError(f"unknown seat {sid!r} (the scenario has: {', '.join(spec.seats)})")
        self.agents: list[Agent] = []
        taken: set[int] = set()
        for i, seat in enumerate(spec.seats.values()):
            free = [c for c in self.map.spawns[seat.spawn] if c not in taken]
            if not free:
                raise WorldError(f"spawn {seat.spawn!r} has no free cell left for seat {seat.id!r}")
            intention, goal = draw_goal(spec, seat, self.rng)
            taken.add(free[0])
            self.agents.append(Agent(i, seat, names.get(seat.id, seat.name), free[0], intention, goal))
        self.agent_ids: tuple[str, ...] = tuple(a.id for a in self.agents)
        self.roles: dict[str, str] = {a.id: a.role for a in self.agents}
        self._index = {a.id: a.index for a in self.agents}
        self._occupied: dict[int, int] = {a.cell: a.index for a in self.agents}
        self.objects: dict[str, TimedObject] = {}
        for oid, ospec in spec.objects.items():
            cells = tuple(self.map.index(x, y) for x, y in ospec.cells)
            obj = TimedObject(ospec, cells)
            obj.enter(ospec.initial, 0, self.rng, spec.delays, self.tick_hz)
            self.objects[oid] = obj
        self._timed = [o for o in self.objects.values() if o.spec.timers]
        self._counters = [o for o in self.objects.values() if o.spec.serves is not None]
        self._blocked_cells: frozenset[int] = frozenset()
        self._update_blocked()
        self._end = [(self.objects[e.object], e.state) for e in spec.end]
        self._end_on_goals = spec.end_on_goals and any(a.goal is not None for a in self.agents)
        self.measures = Measures(len(self.agents))
        self._rewards = [0.0] * len(self.agents)
        self._per_tick = any(a.seat.reward.per_tick for a in self.agents)
        self._pending: list[Event] = []
        self._ps = spec.personal_space
        self.grounder = Grounder(self, spec.grounding)
        for a in self.agents:  # goals already true at the start
            self._update_goal(a, 0, [])

    @property
    def obs_rng(self) -> np.random.Generator:
        """The observation generator (seeded from ``[seed, 1]``, created on first use)."""
        if self._obs_rng is None:
            self._obs_rng = np.random.default_rng([self.seed, 1])
        return self._obs_rng

    # ------------------------------------------------------------------ stepping

    def step(self, actions: Mapping[str, Action | int | str]) -> list[Event]:
        """Advance one tick.

        Args:
            actions: ``agent_id -> action`` (an :class:`Action`, its int, or a name:
                ``stay``, ``north``/``n``, ``south``/``s``, ``east``/``e``,
                ``west``/``w``, ``interact``). Agents left out stay.

        Returns:
            The tick's events: chats and emotes queued since the last step, then
            blocks, bumps, moves, object changes, services, goals, and the end.

        Raises:
            WorldError: if an agent id or action is unknown, or the episode is over.
        """
        if self.done:
            raise WorldError(f"the episode ended at tick {self.tick} ({self.end_reason}); build a new World")
        tick = self.tick + 1
        agents = self.agents
        n = len(agents)
        acts = [Action.STAY] * n
        index = self._index
        for aid, act in actions.items():  # all checked before anything changes
            i = index.get(aid)
            if i is None:
                raise WorldError(f"unknown agent {aid!r} (agents: {', '.join(self.agent_ids)})")
            acts[i] = self._action(aid, act)
        events = self._pending
        self._pending = []
        cells = [a.cell for a in agents]
        want = list(cells)
        step_to = self.map.step_to
        blocked_cells = self._blocked_cells
        xy = self.map.xy
        for i in range(n):
            act = acts[i]
            if act is Action.STAY:
                continue
            if act is Action.INTERACT:
                events.append(self._interact(i, tick))
                continue
            j = step_to[cells[i]][act]
            if j < 0 or j in blocked_cells:
                self.measures.bumps[i] += 1
                events.append(Bumped(tick, agents[i].id, self._target_xy(cells[i], act), self._obstacle(cells[i], act)))
                continue
            want[i] = j
        final, blocked = resolve_moves(cells, want, self.rng)
        m = self.measures
        if blocked:
            m.record_tick(blocked)
            for ai, bi, cell, reason in blocked:
                events.append(Blocked(tick, agents[ai].id, agents[bi].id, xy(cell), reason))
        moved = False
        for i in range(n):
            a = agents[i]
            a.prev_cell = cells[i]
            if final[i] != cells[i]:
                moved = True
                a.cell = final[i]
                a.still_ticks = 0
                rm = a.recent_moves
                rm.append(tick)
                if len(rm) > 8:
                    del rm[0]
                m.moves[i] += 1
                events.append(Moved(tick, a.id, xy(cells[i]), xy(final[i])))
            else:
                a.still_ticks += 1
        if moved:
            self._occupied = {a.cell: a.index for a in agents}
            if self._ps:
                self._intrusions(cells, final)
        self.tick = tick
        if self._timed:
            self._fire_timers(tick, events)
        if self._counters:
            self._serve(tick, events)
        for a in agents:
            if a.goal is not None:
                self._update_goal(a, tick, events)
        if self._per_tick:
            for i, a in enumerate(agents):
                self._rewards[i] += a.seat.reward.per_tick
        stuck = any(agents[ai].goal is not None and not agents[ai].reached for ai, _b, _c, _r in blocked)
        self._check_end(tick, moved, stuck, events)
        return events

    def _action(self, aid: str, act: object) -> Action:
        if isinstance(act, int) and not isinstance(act, bool):
            if act in _ACTION_VALUES:
                return Action(act)
        elif isinstance(act, str):
            a = ACTION_NAMES.get(act.lower())
            if a is not None:
                return a
        elif isinstance(act, SupportsInt | SupportsIndex):  # numpy integers
            try:
                v = int(act)
            except (TypeError, ValueError):
                pass
            else:
                if v in _ACTION_VALUES and v == act:
                    return Action(v)
        raise WorldError(
            f"unknown action {act!r} for agent {aid!r} (expected 0-5 or one of: stay, north, south, east, west, "
            f"interact, n, s, e, w)"
        )

    def _target_xy(self, cell: int, a: Action) -> tuple[int, int]:
        x, y = self.map.xy(cell)
        dx, dy = DELTAS[a]
        return x + dx, y + dy

    def _obstacle(self, cell: int, a: Action) -> str:
        j = self.map.step_to[cell][a]
        if j < 0:
            x, y = self._target_xy(cell, a)
            if 0 <= x < self.map.width and 0 <= y < self.map.height:
                return self.map.tiles[self.map.index(x, y)]
            return "edge"
        for o in self.objects.values():
            if j in o.cells:
                return o.id
        return "object"  # pragma: no cover

    def _interact(self, i: int, tick: int) -> Event:
        a = self.agents[i]
        near = {a.cell, *(j for j in self.map.step_to[a.cell][1:5] if j >= 0)}
        x, y = self.map.xy(a.cell)
        w = self.map.width
        for dx, dy in ((0, -1), (0, 1), (1, 0), (-1, 0)):  # objects on impassable cells (counters)
            nx, ny = x + dx, y + dy
            if 0 <= nx < w and 0 <= ny < self.map.height:
                near.add(ny * w + nx)
        for o in self.objects.values():
            nxt = o.spec.interact.get(o.state)
            if nxt is not None and any(c in near for c in o.cells):
                frm = o.state
                o.enter(nxt, tick, self.rng, self.spec.delays, self.tick_hz)
                self._update_blocked()
                return ObjectChanged(tick, o.id, frm, nxt, f"interact:{a.id}", o.delay_s)
        return Interacted(tick, a.id, None)

    def _intrusions(self, before: list[int], after: list[int]) -> None:
        r = self._ps
        w = self.map.width
        n = len(after)
        pos = [(c % w, c // w) for c in after]
        old = [(c % w, c // w) for c in before]
        for i in range(n):
            if after[i] == before[i]:
                continue
            xi, yi = pos[i]
            ox, oy = old[i]
            for j in range(n):
                if j == i or after[j] != before[j]:
                    continue
                xj, yj = pos[j]
                if abs(xi - xj) + abs(yi - yj) <= r < abs(ox - xj) + abs(oy - yj):
                    self.measures.personal_space_intrusions[i] += 1
                    break

    def _update_blocked(self) -> None:
        self._blocked_cells = frozenset(c for o in self.objects.values() if o.blocks for c in o.cells)

    def _fire_timers(self, tick: int, events: list[Event]) -> None:
        changed = False
        for o in self._timed:
            nxt = o.due(tick)
            if nxt is not None:
                frm, cause, delay = o.state, o.timer_event, o.delay_s
                o.enter(nxt, tick, self.rng, self.spec.delays, self.tick_hz)
                events.append(ObjectChanged(tick, o.id, frm, nxt, cause or "", delay))
                changed = True
        if changed:
            self._update_blocked()

    def _serve(self, tick: int, events: list[Event]) -> None:
        for o in self._counters:
            sv = o.spec.serves
            assert sv is not None
            region = self.map.regions[sv.region]
            if o.state != sv.while_state:
                o.serving = o.serve_tick = o.serve_delay_s = None
                continue
            if o.serving is not None:
                a = self.agents[o.serving]
                if a.cell not in region:  # walked off before being served
                    o.serving = o.serve_tick = o.serve_delay_s = None
                elif o.serve_tick is not None and o.serve_tick <= tick:
                    a.served = True
                    events.append(Served(tick, a.id, o.id, o.serve_delay_s or 0.0))
                    o.serving = o.serve_tick = o.serve_delay_s = None
                    continue
                else:
                    continue
            for a in self.agents:
                if a.cell in region and not a.served:
                    s = draw_seconds(self.spec.delays[sv.event], self.rng)
                    o.serving, o.serve_delay_s = a.index, s
                    o.serve_tick = tick + ticks_for(s, self.tick_hz)
                    break

    def _update_goal(self, a: Agent, tick: int, events: list[Event]) -> None:
        g = a.goal
        if g is None:
            return
        if g.check == "reach":
            if not a.reached and goal_holds(self, a.index):
                a.reached, a.tick_reached = True, tick
                events.append(GoalReached(tick, a.id, a.intention or g.name))
        else:
            holds = goal_holds(self, a.index)
            if holds != a.reached:
                a.reached = holds
                a.tick_reached = tick if holds else None
                if holds:
                    events.append(GoalReached(tick, a.id, a.intention or g.name))

    def _check_end(self, tick: int, moved: bool, blocked: bool, events: list[Event]) -> None:
        reason = detail = None
        for o, state in self._end:
            if o.state == state:
                reason, detail = "end_condition", f"{o.id} {state}"
                break
        open_goals = any(a.goal is not None and not a.reached for a in self.agents)
        m = self.measures
        if blocked and not moved and open_goals:
            m.stuck_ticks += 1
        elif moved or not blocked:
            m.stuck_ticks = 0
        if reason is None and self._end_on_goals and not open_goals:
            reason, detail = "goals", "every goal reached"
        if reason is None and m.stuck_ticks >= self.spec.deadlock_ticks:
            m.deadlock = True
            reason, detail = "deadlock", f"{m.stuck_ticks} ticks blocked without a move"
        if reason is None and tick >= self.spec.max_ticks:
            reason, detail = "max_ticks", f"{tick} ticks"
            self.truncated = True
        if reason is not None:
            self.done = True
            self.end_reason = reason
            for i, a in enumerate(self.agents):
                if a.goal is not None:
                    self._rewards[i] += a.seat.reward.reached if a.reached else a.seat.reward.failed
            events.append(EpisodeEnded(tick, reason, detail or ""))

    # ------------------------------------------------------------------ placing

    def place(
        self,
        cells: Mapping[str, tuple[int, int]] | None = None,
        *,
        intentions: Mapping[str, str] | None = None,
    ) -> None:
        """Start seats elsewhere than their spawns, or with a given intention, before the first step.

        The constructor puts every seat at its spawn and draws every intention from
        its prior. A world that starts from a situation (a town occurrence starts
        where people stand, with the intentions their quests give) places them here:
        the seats' cells are set as if they had always stood there, the intentions
        replace the drawn ones (the world generator is not drawn again, so the
        trajectory stays a function of the seed, the placement and the actions), and
        every goal is judged again at tick 0, as the constructor does.

        Args:
            cells: seat id -> ``(x, y)`` on the map; seats left out stay where they are.
            intentions: seat id -> a value of that seat's intention variable.

        Raises:
            WorldError: if the world has stepped, a seat is unknown, a cell is off the
                map or not walkable, two seats would share a cell, a seat has no
                intention variable, or a value is not one of its intention's values.
        """
        if self.tick != 0:
            raise WorldError(f"seats are placed before the first step (the world is at tick {self.tick})")
        gm = self.map
        final = {a.id: a.cell for a in self.agents}
        for seat, xy in (cells or {}).items():
            if seat not in self._index:
                raise WorldError(f"unknown seat {seat!r} (seats: {', '.join(self.agent_ids)})")
            x, y = int(xy[0]), int(xy[1])
            if not (0 <= x < gm.width and 0 <= y < gm.height) or not gm.passable[gm.index(x, y)]:
                raise WorldError(f"seat {seat!r}: cell {[x, y]} is not walkable on {self.spec.name!r}'s map")
            final[seat] = gm.index(x, y)
        if len(set(final.values())) != len(final):
            taken = {aid: list(gm.xy(c)) for aid, c in final.items()}
            raise WorldError(f"two seats would share a cell: {taken}")
        drawn: dict[str, tuple[str, Any]] = {}
        for seat, value in (intentions or {}).items():
            a = self.agent(seat)
            if a.seat.intention is None:
                raise WorldError(f"seat {seat!r} has a fixed goal, no intention to set")
            if value not in a.seat.goals:
                raise WorldError(
                    f"seat {seat!r}: {value!r} is not a value of intention {a.seat.intention!r} "
                    f"(values: {', '.join(a.seat.goals)})"
                )
            drawn[seat] = (value, a.seat.goals[value])
        for a in self.agents:
            a.cell = a.prev_cell = final[a.id]
            a.reached, a.tick_reached = False, None
            if a.id in drawn:
                a.intention, a.goal = drawn[a.id]
        self._occupied = {a.cell: a.index for a in self.agents}
        for a in self.agents:
            self._update_goal(a, 0, [])

    # ------------------------------------------------------------------ talking

    def say(self, agent_id: str, text: str) -> None:
        """Queue a chat line; it appears in the next step's events.

        Raises:
            WorldError: if the agent is unknown or the text is not a string of at most
                :data:`MAX_TEXT` characters.
        """
        self._pending.append(Chat(self.tick + 1, self._check_text(agent_id, text), text))

    def emote(self, agent_id: str, text: str) -> None:
        """Queue an emote (``waves``, ``nods``); it appears in the next step's events.

        Raises:
            WorldError: as :meth:`say`.
        """
        self._pending.append(Emote(self.tick + 1, self._check_text(agent_id, text), text))

    def _check_text(self, agent_id: str, text: str) -> str:
        if agent_id not in self._index:
            raise WorldError(f"unknown agent {agent_id!r} (agents: {', '.join(self.agent_ids)})")
        if not isinstance(text, str) or len(text) > MAX_TEXT:
            raise WorldError(f"text from {agent_id!r} must be a string of at most {MAX_TEXT} characters")
        return agent_id

    # ------------------------------------------------------------------ reading

    def agent(self, agent_id: str) -> Agent:
        """The agent with id ``agent_id``.

        Raises:
            WorldError: if there is none.
        """
        i = self._index.get(agent_id)
        if i is None:
            raise WorldError(f"unknown agent {agent_id!r} (agents: {', '.join(self.agent_ids)})")
        return self.agents[i]

    def position(self, agent_id: str) -> tuple[int, int]:
        """``(x, y)`` of an agent.

        Raises:
            WorldError: if the agent is unknown.
        """
        return self.map.xy(self.agent(agent_id).cell)

    def in_region(self, agent_id: str, region: str) -> bool:
        """Whether the agent stands in ``region``.

        Raises:
            WorldError: if the agent is unknown. KeyError: if the region is unknown.
        """
        return self.agent(agent_id).cell in self.map.regions[region]

    def quest(self, agent_id: str) -> dict[str, Any] | None:
        """The agent's goal as its quest log shows it (``{"goal", "text", ...}``), or ``None``.

        Raises:
            WorldError: if the agent is unknown.
        """
        a = self.agent(agent_id)
        return quest_dict(a.goal, a.intention)

    def map_rows(self) -> list[str]:
        """The static map, one string a row, each tile in its canonical glyph (``#`` wall, ``.`` floor...)."""
        from scenarios.world_spec import TILES

        return ["".join(TILES[t][1] for t in row) for row in self.spec.map.tiles]

    def snapshot(self) -> dict[str, Any]:
        """JSON-able state: ``{tick, done, entities: [{id, name, role, pos, glyph}], objects: [...]}``.

        Quests are not included (each person sees only their own: :meth:`quest`).
        """
        xy = self.map.xy
        objects = []
        for o in self.objects.values():
            d = o.to_dict(xy)
            if o.spec.timer_visible and o.fire_tick is not None:
                d["seconds_left"] = max(0.0, (o.fire_tick - self.tick) / self.tick_hz)
            objects.append(d)
        return {
            "tick": self.tick,
            "done": self.done,
            "entities": [
                {"id": a.id, "name": a.name, "role": a.role, "pos": list(xy(a.cell)), "glyph": a.glyph}
                for a in self.agents
            ],
            "objects": objects,
        }

    def render(self) -> str:
        """ASCII picture: the map (canonical glyphs), blocking objects as ``#``, open doors and gates as
        ``/``, agents as their glyphs, then a status line ``tick N  object=state ...``."""
        rows = [list(r) for r in self.map_rows()]
        for o in self.objects.values():
            g = "#" if o.blocks else ("/" if o.spec.kind in ("door", "gate") else None)
            if g is None:
                continue
            for c in o.cells:
                x, y = self.map.xy(c)
                rows[y][x] = g
        for a in self.agents:
            x, y = self.map.xy(a.cell)
            rows[y][x] = a.glyph
        states = ", ".join(f"{o.id}={o.state}" for o in self.objects.values())
        return "\n".join("".join(r) for r in rows) + f"\ntick {self.tick}" + (f"  {states}" if states else "")

    def rewards(self) -> dict[str, float]:
        """Reward accumulated so far per agent (the goal reward is added when the episode ends)."""
        return {a.id: self._rewards[a.index] for a in self.agents}

    def outcome(self) -> dict[str, Any]:
        """Per-agent true goals and results (the log always records the hidden intentions).

        Returns:
            ``{"scenario", "seed", "ticks", "done", "reason", "agents": {id: {role, name,
            intention, goal, goal_reached, tick_reached, reward}}}``.
        """
        return {
            "scenario": self.spec.name,
            "seed": self.seed,
            "ticks": self.tick,
            "done": self.done,
            "reason": self.end_reason,
            "agents": {
                a.id: {
                    "role": a.role,
                    "name": a.name,
                    "intention": a.intention,
                    "goal": quest_dict(a.goal, a.intention),
                    "goal_reached": a.reached,
                    "tick_reached": a.tick_reached,
                    "reward": self._rewards[a.index],
                }
                for a in self.agents
            },
        }

    def metrics(self) -> dict[str, Any]:
        """Social measures: ``{"agents": {id: {goal_reached, tick_reached, reward, ticks_blocked,
        ticks_blocking, collisions_attempted, personal_space_intrusions, bumps, moves}},
        "episode": {deadlock, ticks, reason}}``."""
        return {
            "agents": {
                a.id: {
                    "goal_reached": a.reached,
                    "tick_reached": a.tick_reached,
                    "reward": self._rewards[a.index],
                    **self.measures.agent(a.index),
                }
                for a in self.agents
            },
            "episode": {"deadlock": self.measures.deadlock, "ticks": self.tick, "reason": self.end_reason},
        }

    def state_hash(self) -> str:
        """A hex digest of the full state, both generators included."""
        return self._digest(observations=True)

    def trajectory_hash(self) -> str:
        """A hex digest of what decides the trajectory: :meth:`state_hash` without the observation generator.

        Everything is included (positions, objects and their timers, measures, rewards,
        the world generator, queued chat) except the generator of the NPCs' noisy
        observations, which hashes as unused: an NPC that observed (or did not) gives
        the same hash. Session logs carry it after every tick; replay compares it.
        """
        return self._digest(observations=False)

    def _digest(self, *, observations: bool) -> str:
        obs = self._obs_rng if observations else None
        parts = (
            self.tick,
            self.done,
            self.end_reason,
            tuple(
                (
                    a.cell,
                    a.prev_cell,
                    a.intention,
                    a.reached,
                    a.tick_reached,
                    a.served,
                    a.still_ticks,
                    tuple(a.recent_moves),
                )
                for a in self.agents
            ),
            tuple(o.hash_tuple() for o in self.objects.values()),
            self.measures.hash_tuple(),
            tuple(self._rewards),
            repr(self.rng.bit_generator.state),
            repr(obs.bit_generator.state) if obs is not None else None,
            tuple(e.to_dict().__repr__() for e in self._pending),
        )
        return hashlib.blake2b(repr(parts).encode(), digest_size=16).hexdigest()

    # ------------------------------------------------------------------ grounding

    def features(self, agent_id: str) -> dict[str, float]:
        """The scenario's grounded features for ``agent_id`` (``self`` = that agent).

        Raises:
            WorldError: if the agent is unknown.
        """
        return self.grounder.features(self.agent(agent_id).index)

    def observe_symbol(self, agent_id: str) -> str:
        """The observation ``agent_id`` perceives now, with the declared noise: the symbol for a
        single channel, else the compiled model's joint label ``cue=px,position=outside``.

        Raises:
            WorldError: if the agent is unknown or the scenario declares no observations.
        """
        a = self.agent(agent_id)
        if not self.spec.grounding.channels:
            raise WorldError(f"scenario {self.spec.name!r} declares no grounding.observations")
        return self.grounder.observe(a.index, self.obs_rng)

    def observe(self, agent_id: str) -> dict[str | None, str]:
        """Each observation channel's perceived symbol (the parts of :meth:`observe_symbol`).

        Raises:
            WorldError: as :meth:`observe_symbol`.
        """
        a = self.agent(agent_id)
        if not self.spec.grounding.channels:
            raise WorldError(f"scenario {self.spec.name!r} declares no grounding.observations")
        return self.grounder.observe_channels(a.index, self.obs_rng)

    def ground_action(self, agent_id: str, abstract_action: str) -> Action:
        """The grid move for an abstract action (``move``, ``wait``...).

        Raises:
            WorldError: if the agent is unknown or the scenario does not ground that action.
        """
        a = self.agent(agent_id)
        if abstract_action not in self.spec.grounding.actions:
            raise WorldError(
                f"unknown abstract action {abstract_action!r} (grounding.actions has: "
                f"{', '.join(self.spec.grounding.actions) or 'none'})"
            )
        return self.grounder.ground(a.index, abstract_action)

    def step_toward(self, agent_id: str, region: str, *, away: bool = False) -> Action:
        """One step along a shortest path to ``region`` (see :meth:`Grounder.step_toward`).

        Raises:
            WorldError: if the agent or region is unknown.
        """
        a = self.agent(agent_id)
        if region not in self.map.regions:
            raise WorldError(f"unknown region {region!r} (the map has: {', '.join(sorted(self.map.regions))})")
        return self.grounder.step_toward(a.index, region, away=away)

    def distance(self, agent_id: str, region: str) -> int:
        """Shortest-path distance of the agent to ``region`` (ignoring agents and doors' state).

        Raises:
            WorldError: if the agent is unknown. KeyError: if the region is unknown.
        """
        return self.map.distance_field(region)[self.agent(agent_id).cell]

    def local_view(self, agent_id: str, radius: int) -> np.ndarray:
        """The local grid around the agent as uint8 codes (:data:`~game_server.world.grounding.VIEW_CODES`).

        Raises:
            WorldError: if the agent is unknown.
        """
        return self.grounder.local_view(self.agent(agent_id).index, radius)
