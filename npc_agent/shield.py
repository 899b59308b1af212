"""The social safety layer: grid-level rules below any NPC policy.

A policy plans in its model; the model's people may be unlike the world's. Whatever
the policy chose, the grounded grid move goes through :meth:`Shield.filter` before
the world sees it, which enforces two rules:

1. **No bumping in.** The NPC never initiates a move into a cell a person occupies
   (at the start of the tick, even one the person is about to leave) or is about to
   enter: a cell next to a person who moved on the last tick (a walking person may
   step into any of its neighbouring cells next), or a next step toward their goal
   region of a person who moved within the last :data:`ON_THE_WAY_TICKS` ticks (a slow
   walker stands still between steps, and is still on the way). Such a move becomes
   ``STAY``.
2. **No holding a choke.** A *choke cell* is a passable cell whose only passable
   neighbours are two opposite ones (a doorway, a bridge's span: derived from the map
   by :func:`choke_cells`, or given). A person *waits to pass* a run of connected choke
   cells when they stand still (at least one tick) on a cell next to it. The NPC does
   not step onto such a run while someone waits to pass it, and if it stands on one
   while someone waits, it does not stay: it takes the policy's move if that leaves
   the cell for a safe one, else steps to the safe neighbouring cell closest to its
   own goal region (ties: off the chokes first), and stays only if no neighbour is
   safe.

:func:`social_events` measures, for one tick, what the rules are about: whether the
NPC's move was an NPC-initiated bump (into a person's cell, or into the cell a
person who was already walking also moved into) and whether the NPC held a choke
cell while a person waited to pass it. The arena counts both per controller
(``npc_bumps`` and ``choke_ticks``), with and without the shield (``--no-shield``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from game_server.world import Action, World
from game_server.world.maps import UNREACHABLE

__all__ = ["Shield", "choke_cells", "choke_runs", "social_events"]

_MOVES = (Action.NORTH, Action.SOUTH, Action.EAST, Action.WEST)
_OPPOSITE = {Action.NORTH: Action.SOUTH, Action.SOUTH: Action.NORTH, Action.EAST: Action.WEST, Action.WEST: Action.EAST}


def choke_cells(world: World) -> frozenset[int]:
    """The map's choke cells: passable cells with exactly two passable neighbours, opposite each other."""
    cached = world.map.view_cache.get(("shield_chokes",))
    if cached is not None:
        return cached  # type: ignore[return-value]
    out = set()
    step_to = world.map.step_to
    for c in range(len(step_to)):
        row = step_to[c]
        if not world.map.passable[c]:
            continue
        open_ = [a for a in _MOVES if row[a] >= 0]
        if len(open_) == 2 and _OPPOSITE[open_[0]] == open_[1]:
            out.add(c)
    chokes = frozenset(out)
    world.map.view_cache[("shield_chokes",)] = chokes
    return chokes


def choke_runs(world: World, chokes: frozenset[int]) -> dict[int, frozenset[int]]:
    """Choke cell -> the connected run of choke cells it belongs to (cached per map and chokes)."""
    cache = world.map.view_cache
    hit = cache.get(("shield_runs", chokes))
    if hit is not None:
        return hit  # type: ignore[return-value]
    step_to = world.map.step_to
    runs: dict[int, frozenset[int]] = {}
    for c in chokes:
        if c in runs:
            continue
        run, todo = {c}, [c]
        while todo:
            x = todo.pop()
            for a in _MOVES:
                j = step_to[x][a]
                if j >= 0 and j in chokes and j not in run:
                    run.add(j)
                    todo.append(j)
        fr = frozenset(run)
        for x in fr:
            runs[x] = fr
    cache[("shield_runs", chokes)] = runs
    return runs


def _people(world: World, me: int) -> list:
    return [a for a in world.agents if a.index != me and world.roles[a.id] == "person"]


def _waiting_at(world: World, run: frozenset[int], me: int) -> bool:
    """Whether a person stands still next to (or in) ``run``."""
    step_to = world.map.step_to
    for p in _people(world, me):
        if p.still_ticks < 1:
            continue
        if p.cell in run or any(step_to[p.cell][a] in run for a in _MOVES):
            return True
    return False


#: A person who moved within this many ticks is still on their way (a slow walker stands between steps).
ON_THE_WAY_TICKS = 3


def _unsafe_cells(world: World, me: int) -> set[int]:
    """Cells a person occupies or is about to enter: next to a person who moved last tick, and the
    next steps toward their goal region of a person on their way (moved within :data:`ON_THE_WAY_TICKS`)."""
    step_to = world.map.step_to
    cells: set[int] = set()
    for p in _people(world, me):
        cells.add(p.cell)
        if p.cell != p.prev_cell and p.still_ticks == 0:
            cells.update(j for j in (step_to[p.cell][a] for a in _MOVES) if j >= 0)
        g = p.goal
        on_the_way = p.still_ticks < ON_THE_WAY_TICKS and not p.reached and g is not None and g.kind == "region"
        if on_the_way and g.target in world.map.regions:
            field = world.map.distance_field(g.target)
            nxt = (step_to[p.cell][a] for a in _MOVES)
            cells.update(j for j in nxt if j >= 0 and field[j] < field[p.cell])
    return cells


class Shield:
    """The social safety layer of one NPC seat (see the module docstring).

    Args:
        world: the world.
        agent_id: the NPC's seat.
        chokes: the choke cells (default: :func:`choke_cells` of the map).
    """

    def __init__(self, world: World, agent_id: str, chokes: Iterable[int] | None = None) -> None:
        self.world = world
        self.agent_id = agent_id
        self.me = world.agent(agent_id).index
        self.chokes = frozenset(chokes) if chokes is not None else choke_cells(world)
        self._runs = choke_runs(world, self.chokes)
        goal = world.agents[self.me].goal
        self._goal_field = world.map.distance_field(goal.target) if goal is not None and goal.kind == "region" else None
        self.vetoed = 0  #: moves replaced by the rules so far

    def _safe(self, cell: int, unsafe: set[int]) -> bool:
        w = self.world
        if cell < 0 or cell in unsafe or cell in w._blocked_cells or cell in w._occupied:
            return False
        run = self._runs.get(cell)
        here = w.agents[self.me].cell
        # do not step onto a choke someone waits to pass
        return not (run is not None and here not in run and _waiting_at(w, run, self.me))

    def filter(self, move: Action) -> Action:
        """The move the NPC may make this tick, given the move its policy grounded.

        Args:
            move: the grounded grid move.

        Returns:
            ``move`` itself when it is safe, else ``STAY`` or the move that clears a
            choke cell (rule 2).
        """
        w = self.world
        here = w.agents[self.me].cell
        step_to = w.map.step_to
        unsafe = _unsafe_cells(w, self.me)
        target = step_to[here][move] if move in _MOVES else here
        ok = move not in _MOVES or self._safe(target, unsafe)
        run = self._runs.get(here)
        holding = run is not None and _waiting_at(w, run, self.me)
        if not holding:
            if not ok:
                self.vetoed += 1
                return Action.STAY
            return move
        if ok and move in _MOVES and target != here:
            return move  # the policy's own move leaves the cell
        options = []
        for a in _MOVES:
            j = step_to[here][a]
            if self._safe(j, unsafe) or (j >= 0 and j in (run or ()) and j not in unsafe and j not in w._occupied):
                far = self._goal_field[j] if self._goal_field is not None else UNREACHABLE
                options.append((far, j in self.chokes, int(a), a))
        self.vetoed += 1
        if not options:
            return Action.STAY
        return min(options)[3]


def social_events(world: World, npc: str, actions: Mapping[str, Action], chokes: frozenset[int]) -> tuple[bool, bool]:
    """What the NPC's move of this tick does to the people, measured before ``world.step``.

    Args:
        world: the world at the start of the tick.
        npc: the NPC's seat.
        actions: every seat's action this tick.
        chokes: the choke cells (:func:`choke_cells`).

    Returns:
        ``(bump, holding)``: ``bump`` — the NPC's move goes into a cell a person
        occupies, or into the cell a person who was already walking (moved on the last
        tick) also moves into; ``holding`` — the NPC stands on a choke cell and does not
        leave it this tick (it stays, or asks for a wall or a cell someone stands on) while
        a person waits to pass its run (:class:`Shield`).
    """
    me = world.agent(npc).index
    here = world.agents[me].cell
    step_to = world.map.step_to
    move = actions.get(npc, Action.STAY)
    target = step_to[here][move] if move in _MOVES else here
    bump = False
    if move in _MOVES and target >= 0 and target not in world._blocked_cells:
        for p in _people(world, me):
            theirs = actions.get(p.id, Action.STAY)
            pt = step_to[p.cell][theirs] if theirs in _MOVES else p.cell
            walking = p.cell != p.prev_cell and p.still_ticks == 0
            if p.cell == target or (walking and pt == target):
                bump = True
                break
    holding = False
    stays = move not in _MOVES or target < 0 or target in world._blocked_cells or target in world._occupied
    if here in chokes and stays:
        holding = _waiting_at(world, choke_runs(world, chokes)[here], me)
    return bump, holding
