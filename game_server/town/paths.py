"""Walking the streets: a path planner that keeps to free cells and respects people.

A town agent outside zones walks to its errand's cells along a shortest path
(breadth first over the level's walkable cells, :meth:`GameMap.field_to`, cached per
goal and obstacle set) around walls, running occurrences' zones and blocking zone
objects. People are never pushed:

* it never steps into a cell someone stands on, nor into a cell someone else is
  about to enter this tick (a client's move given to the same step, or an agent
  that decided before it: agents decide in id order);
* when the next cell of every shortest path is taken it waits (that tick counts as
  *blocked*), and after :attr:`Walker.patience` blocked ticks in a row it plans a
  detour around the people in its way (their cells as obstacles, for
  :attr:`Walker.detour_ticks` ticks); when there is no detour (two facing each other
  in a doorway) the one without the right of way gives way: a step into a free cell
  that does not lead on, where it stands for :attr:`Walker.patience` ticks so the
  other can pass (and again, a cell further back, while it is still in the way);
  the one with the right of way waits for it (for 4 x patience blocked ticks in a
  row: then it gives way too, the other may have had nowhere to go). Who has it is the caller's rule
  (``right_of_way``; the town's: whoever leaves a zone, then a client, then the
  smaller id): when both gave way they came back together and met again for good
  (a one-lane lift exit or bridge). Without a rule everyone gives way; when it cannot
  even do that it keeps waiting;
* when no path is open at all (the zone it goes to is busy, a door is closed) it
  waits too, counted apart (*waiting*, not blocked).

Everything is deterministic: ties between equally short moves go N, S, E, W.
"""

from __future__ import annotations

from collections.abc import Callable, Set

from game_server.world.maps import UNREACHABLE, Action, GameMap

__all__ = ["MOVES", "Walker"]

#: The moves tried, in tie order.
MOVES = (Action.NORTH, Action.SOUTH, Action.EAST, Action.WEST)


class Walker:
    """One agent's walking state between ticks.

    Args:
        patience: blocked ticks in a row before it plans a detour.
        detour_ticks: how long a detour's obstacles are kept.

    Attributes:
        blocked_ticks: ticks it wanted to move and a person was in the way (the
            town arena's "time lost to being blocked").
        waiting_ticks: ticks it wanted to move and no path was open.
        detours: detours planned.
        sidesteps: times it gave way (stepped off its path when no detour was open).
    """

    def __init__(self, patience: int = 3, detour_ticks: int = 8) -> None:
        self.patience = patience
        self.detour_ticks = detour_ticks
        self.blocked_ticks = 0
        self.waiting_ticks = 0
        self.detours = 0
        self.sidesteps = 0
        self._stuck = 0
        self._waited = 0
        self._avoid: frozenset[int] = frozenset()
        self._avoid_until = -1
        self._hold_until = -1

    def state(self) -> tuple[int, int, int, int, int, int, tuple[int, ...], int, int]:
        """What decides its next moves (for the town's trajectory hash)."""
        return (
            self.blocked_ticks,
            self.waiting_ticks,
            self.detours,
            self.sidesteps,
            self._stuck,
            self._waited,
            tuple(sorted(self._avoid)),
            self._avoid_until,
            self._hold_until,
        )

    def move(
        self,
        gm: GameMap,
        here: int,
        goals: frozenset[int],
        walls: frozenset[int],
        held: Set[int],
        claimed: Set[int],
        tick: int,
        right_of_way: Callable[[int], bool] | None = None,
    ) -> Action:
        """The move toward the nearest of ``goals`` this tick (``STAY`` when there or when it must wait).

        Args:
            gm: the level's map.
            here: the agent's cell.
            goals: the cells it walks to.
            walls: cells closed to everyone now (zones, closed doors).
            held: cells other people stand on.
            claimed: cells other people move into this tick.
            tick: the town tick (for the detour's lifetime).
            right_of_way: whether the one standing on a cell has the right of way over
                this agent (it gives way to them when there is no way round); ``None``:
                everyone has.

        Returns:
            The move; its target cell is free of people and claims.
        """
        if here in goals or not goals:
            self._stuck = 0
            return Action.STAY
        if tick < self._hold_until:  # it gave way: let the other pass first
            self.blocked_ticks += 1
            return Action.STAY
        goals = goals - walls  # a busy zone's trigger cells are not open now
        avoid = walls | self._avoid if tick < self._avoid_until else walls
        dist = gm.field_to(goals, avoid)
        if dist[here] >= UNREACHABLE and avoid is not walls:
            avoid = walls
            dist = gm.field_to(goals, walls)
        if dist[here] >= UNREACHABLE:
            self.waiting_ticks += 1
            self._stuck = 0
            return Action.STAY
        a = _best(gm, here, dist, held, claimed)
        if a is not None:
            self._stuck = self._waited = 0
            return a
        self.blocked_ticks += 1
        self._stuck += 1
        self._waited += 1
        if self._stuck >= self.patience:
            self._stuck = 0
            near = frozenset(c for c in held | claimed if _manhattan(gm, c, here) <= 2)
            detour = gm.field_to(goals, walls | near)
            if detour[here] < UNREACHABLE:
                self.detours += 1
                self._avoid, self._avoid_until = near, tick + self.detour_ticks
                b = _best(gm, here, detour, held, claimed)
                if b is not None:
                    return b
            ahead = [j for j in gm.step_to[here][1:5] if j >= 0 and dist[j] < dist[here] and j in held]
            if (
                right_of_way is not None
                and ahead
                and not any(right_of_way(j) for j in ahead)
                and self._waited < 4 * self.patience
            ):
                return Action.STAY  # it has the right of way: the other gives way (unless it cannot)
            side = _aside(gm, here, dist, held, claimed)
            if side is not None:  # no way round: give way, off the path (two facing in a doorway)
                self.sidesteps += 1
                self._waited = 0
                self._hold_until = tick + 1 + self.patience
                return side
        return Action.STAY


def _best(gm: GameMap, here: int, dist: list[int], held: Set[int], claimed: Set[int]) -> Action | None:
    """The first move (N, S, E, W) down the distance field into a cell nobody holds or claims."""
    d = dist[here]
    for a in MOVES:
        j = gm.step_to[here][a]
        if j >= 0 and dist[j] < d and j not in held and j not in claimed:
            return a
    return None


def _aside(gm: GameMap, here: int, dist: list[int], held: Set[int], claimed: Set[int]) -> Action | None:
    """A step into a free cell that does not lead on (the farthest from the goal first; ties N, S, E, W)."""
    best: tuple[int, Action] | None = None
    for a in MOVES:
        j = gm.step_to[here][a]
        if j < 0 or j in held or j in claimed or dist[j] >= UNREACHABLE or dist[j] < dist[here]:
            continue
        if best is None or dist[j] > best[0]:
            best = (dist[j], a)
    return None if best is None else best[1]


def _manhattan(gm: GameMap, a: int, b: int) -> int:
    ax, ay = gm.xy(a)
    bx, by = gm.xy(b)
    return abs(ax - bx) + abs(ay - by)
