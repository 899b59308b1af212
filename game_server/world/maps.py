"""The grid: tiles, regions and shortest paths, built from a :class:`~scenarios.world_spec.MapSpec`.

Cells are numbered ``i = y * width + x`` (``x`` the column, ``y`` the row, ``(0, 0)``
top left). Moves are looked up in a precomputed table (``GameMap.step_to[i][action]``)
and distances to a region come from a breadth-first distance field computed once per
region and cached, so a world tick never searches.
"""

from __future__ import annotations

from collections import deque
from enum import IntEnum

import numpy as np

from scenarios.world_spec import TILES, MapSpec

__all__ = ["Action", "ACTION_NAMES", "DELTAS", "GameMap", "UNREACHABLE"]


class Action(IntEnum):
    """One move a tick."""

    STAY = 0
    NORTH = 1
    SOUTH = 2
    EAST = 3
    WEST = 4
    INTERACT = 5


#: Lower-case names accepted for each action (``World.step`` also takes these strings).
ACTION_NAMES: dict[str, Action] = {
    "stay": Action.STAY,
    "wait": Action.STAY,
    "north": Action.NORTH,
    "n": Action.NORTH,
    "up": Action.NORTH,
    "south": Action.SOUTH,
    "s": Action.SOUTH,
    "down": Action.SOUTH,
    "east": Action.EAST,
    "e": Action.EAST,
    "right": Action.EAST,
    "west": Action.WEST,
    "w": Action.WEST,
    "left": Action.WEST,
    "interact": Action.INTERACT,
}

#: ``(dx, dy)`` of each action.
DELTAS: dict[Action, tuple[int, int]] = {
    Action.STAY: (0, 0),
    Action.NORTH: (0, -1),
    Action.SOUTH: (0, 1),
    Action.EAST: (1, 0),
    Action.WEST: (-1, 0),
    Action.INTERACT: (0, 0),
}

#: Distance of a cell from which a region cannot be reached.
UNREACHABLE = 1 << 30

_CACHE: dict[int, tuple[MapSpec, GameMap]] = {}


class GameMap:
    """Static geometry of a scenario map.

    Attributes:
        width, height: size in cells.
        tiles: tile kind of each cell (flat list).
        passable: whether each cell's tile can be walked on (doors and gates included;
            whether they are closed is the objects' business).
        step_to: ``step_to[i][a]`` is the cell reached from ``i`` by action ``a``, or
            ``-1`` if the move leaves the map or hits an impassable tile.
        regions: region name -> frozenset of cells.
        spawns: spawn name -> cells in reading order.
    """

    def __init__(self, spec: MapSpec) -> None:
        """Build the tables.

        Args:
            spec: a validated map spec.
        """
        self.spec = spec
        self.width = spec.width
        self.height = spec.height
        w = self.width
        self.tiles: list[str] = [t for row in spec.tiles for t in row]
        self.passable: list[bool] = [TILES[t][0] for t in self.tiles]
        n = len(self.tiles)
        step_to: list[tuple[int, ...]] = []
        for i in range(n):
            x, y = i % w, i // w
            row = [i]
            for a in (Action.NORTH, Action.SOUTH, Action.EAST, Action.WEST):
                dx, dy = DELTAS[a]
                nx, ny = x + dx, y + dy
                j = ny * w + nx
                ok = 0 <= nx < w and 0 <= ny < self.height and self.passable[j]
                row.append(j if ok else -1)
            row.append(i)  # INTERACT stays
            step_to.append(tuple(row))
        self.step_to = step_to
        #: the cells one move (N, S, E, W) from each cell, for the breadth-first fields
        self._nbrs: list[tuple[int, ...]] = [tuple(j for j in row[1:5] if j >= 0) for row in step_to]
        self.regions: dict[str, frozenset[int]] = {
            name: frozenset(y * w + x for x, y in cells) for name, cells in spec.regions.items()
        }
        self.spawns: dict[str, tuple[int, ...]] = {
            name: tuple(y * w + x for x, y in cells) for name, cells in spec.spawns.items()
        }
        self._fields: dict[str, list[int]] = {}
        self._cell_fields: dict[tuple[frozenset[int], frozenset[int]], list[int]] = {}
        #: padded local-view base arrays, keyed by (radius, objects' blocking states); see Grounder.local_view
        self.view_cache: dict[tuple[int, tuple[bool, ...]], np.ndarray] = {}

    @classmethod
    def for_spec(cls, spec: MapSpec) -> GameMap:
        """The (shared, cached) map of ``spec``: built once, reused by every world of that spec."""
        hit = _CACHE.get(id(spec))
        if hit is not None and hit[0] is spec:
            return hit[1]
        gm = cls(spec)
        if len(_CACHE) > 256:
            _CACHE.clear()
        _CACHE[id(spec)] = (spec, gm)
        return gm

    def index(self, x: int, y: int) -> int:
        """Flat index of cell ``(x, y)``."""
        return y * self.width + x

    def xy(self, i: int) -> tuple[int, int]:
        """``(x, y)`` of flat index ``i``."""
        return i % self.width, i // self.width

    def distance_field(self, region: str) -> list[int]:
        """Shortest-path distance (in moves) from every cell to the nearest cell of ``region``.

        Computed by breadth-first search over passable cells on first use, then cached.
        Cells that cannot reach the region get :data:`UNREACHABLE`.

        Raises:
            KeyError: if ``region`` is not a region of the map.
        """
        f = self._fields.get(region)
        if f is None:
            f = self._fields[region] = self._breadth_first(self.regions[region], frozenset())
        return f

    def field_to(self, cells: frozenset[int], avoid: frozenset[int] = frozenset()) -> list[int]:
        """Distance to the nearest of ``cells`` moving around the cells in ``avoid`` (cached per pair).

        Cells in ``avoid`` are not entered (they keep :data:`UNREACHABLE` unless in ``cells``).
        """
        key = (cells, avoid)
        f = self._cell_fields.get(key)
        if f is not None:
            return f
        if len(self._cell_fields) > 4096:
            self._cell_fields.clear()
        f = self._cell_fields[key] = self._breadth_first(cells, avoid)
        return f

    def _breadth_first(self, cells: frozenset[int], avoid: frozenset[int]) -> list[int]:
        """Moves from every cell to the nearest of ``cells``, not entering ``avoid`` (:data:`UNREACHABLE` if none)."""
        dist = [UNREACHABLE] * len(self.tiles)
        q: deque[int] = deque()
        for c in cells:
            dist[c] = 0
            q.append(c)
        nbrs = self._nbrs
        pop, push = q.popleft, q.append
        while q:
            i = pop()
            d = dist[i] + 1
            for j in nbrs[i]:
                # moves are symmetric on a grid of passable cells
                if dist[j] > d and j not in avoid:
                    dist[j] = d
                    push(j)
        return dist

    def distance_array(self, region: str) -> np.ndarray:
        """The distance field of ``region`` as an ``(height, width)`` array (-1 where unreachable)."""
        a = np.asarray(self.distance_field(region), dtype=np.int64).reshape(self.height, self.width)
        return np.where(a >= UNREACHABLE, -1, a)
