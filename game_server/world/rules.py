"""Movement rules: who moves where this tick.

Rules, applied to the moves every agent asked for in the same tick (simultaneous
moves, resolved together):

1. A move into a wall, off the map, or into a cell of a closed door or gate is a
   *bump*: the agent stays (``Bumped``).
2. Two agents never swap through each other: if A asks for B's cell and B for A's,
   both stay, each blocked by the other (``reason="swap"``).
3. A move into a cell whose occupant stays (or is itself stopped) fails: the mover is
   blocked by that occupant (``reason="occupied"``). Following is allowed: A may step
   into the cell B leaves in the same tick. Rotations of three or more agents around
   a cycle are allowed (nobody passes through anybody).
4. When several agents ask for the same free cell, one wins, drawn uniformly at random
   with the world's seeded generator (so the outcome is fair and reproducible); the
   others are blocked by the winner (``reason="contested"``). The generator is used
   only when there is such a contest.

Rule 3 is applied until no more movers fail, so chains of followers resolve
correctly. The result never puts two agents on one cell.
"""

from __future__ import annotations

import numpy as np

__all__ = ["resolve_moves"]


def resolve_moves(
    cells: list[int], want: list[int], rng: np.random.Generator
) -> tuple[list[int], list[tuple[int, int, int, str]]]:
    """Resolve simultaneous moves.

    Args:
        cells: current cell of each agent (all distinct).
        want: requested cell of each agent (its own cell to stay; bumps already removed).
        rng: the world's generator (drawn from only for contested cells).

    Returns:
        ``(final_cells, blocked)`` where ``blocked`` lists
        ``(agent, blocker, cell, reason)`` with agent indices and the wanted cell.
    """
    n = len(cells)
    moving = [want[i] != cells[i] for i in range(n)]
    if not any(moving):
        return cells, []
    occ = {c: i for i, c in enumerate(cells)}
    blocked: list[tuple[int, int, int, str]] = []
    # rule 2: swaps
    for i in range(n):
        if moving[i]:
            j = occ.get(want[i])
            if j is not None and moving[j] and want[j] == cells[i]:
                moving[i] = moving[j] = False
                blocked.append((i, j, want[i], "swap"))
                blocked.append((j, i, want[j], "swap"))
    _chain(cells, want, moving, occ, blocked)
    # rule 4: contested cells
    by_target: dict[int, list[int]] = {}
    for i in range(n):
        if moving[i]:
            by_target.setdefault(want[i], []).append(i)
    contested = False
    for cell, group in by_target.items():
        if len(group) > 1:
            contested = True
            winner = group[int(rng.integers(len(group)))]
            for j in group:
                if j != winner:
                    moving[j] = False
                    blocked.append((j, winner, cell, "contested"))
    if contested:
        _chain(cells, want, moving, occ, blocked)
    final = [want[i] if moving[i] else cells[i] for i in range(n)]
    return final, blocked


def _chain(
    cells: list[int], want: list[int], moving: list[bool], occ: dict[int, int], blocked: list[tuple[int, int, int, str]]
) -> None:
    """Rule 3: stop movers whose target's occupant does not move, until stable."""
    changed = True
    while changed:
        changed = False
        for i in range(len(cells)):
            if moving[i]:
                j = occ.get(want[i])
                if j is not None and not moving[j]:
                    moving[i] = False
                    blocked.append((i, j, want[i], "occupied"))
                    changed = True
