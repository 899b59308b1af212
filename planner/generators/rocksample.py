"""RockSample(n, k) (Smith & Simmons, "Heuristic search value iteration for POMDPs", UAI 2004).

A rover on an ``n`` x ``n`` grid knows where ``k`` rocks are but not which are good.
It can move (north, south, east, west), ``sample`` the rock under it (+10 if good,
after which the rock is bad; -10 if bad; sampling an empty cell does nothing), or
``check`` rock ``i`` with a noisy long-range sensor whose accuracy is
``eta = (1 + 2 ** (-d / d0)) / 2`` at Euclidean distance ``d`` (``d0`` is the
half-efficiency distance, 20 as in the original code). Moving east off the grid
ends the episode with +10 in an absorbing ``exit`` state. Moves into the other
walls leave the rover where it is.

States: ``n * n * 2**k + 1`` (position and rock qualities, plus ``exit``); actions:
``5 + k``; observations: 2 (``good``, ``bad``). Actions other than ``check`` always
observe ``good``, which carries no information. Discount 0.95. The rover starts at
``(0, n // 2)``; each rock is good with probability 1/2, independently.

Coordinates: ``x`` grows to the east, ``y`` to the north; position index ``y * n + x``;
state index ``position * 2**k + bits`` where bit ``i`` set means rock ``i`` is good.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from planner.core.errors import ModelError
from planner.core.pomdp import POMDP

__all__ = ["ROCKSAMPLE_7_8", "rocksample"]

#: Rock positions ``(x, y)`` and start of the RockSample(7, 8) instance used across the literature.
_ROCKS_7_8: tuple[tuple[int, int], ...] = ((2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4), (5, 5), (1, 6))
ROCKSAMPLE_7_8 = {"rocks": _ROCKS_7_8, "start": (0, 3)}


def rocksample(
    n: int,
    k: int,
    rocks: Sequence[tuple[int, int]] | None = None,
    start: tuple[int, int] | None = None,
    rng: np.random.Generator | None = None,
    half_efficiency_distance: float = 20.0,
    discount: float = 0.95,
) -> POMDP:
    """Build RockSample(n, k).

    Args:
        n: grid side (>= 1).
        k: number of rocks (0 <= k <= min(n * n, 16)).
        rocks: rock positions ``(x, y)``; default: the standard layout for (7, 8),
            otherwise ``k`` distinct cells drawn with ``rng``.
        start: the rover's start ``(x, y)``; default ``(0, n // 2)``.
        rng: random generator for the rock layout (default ``default_rng(0)``).
        half_efficiency_distance: the sensor's ``d0``.
        discount: the discount factor.

    Returns:
        The model, with ``meta["rocks"]`` and ``meta["start"]`` set.

    Raises:
        ModelError: if a size is out of range or a rock or the start lies off the grid.
    """
    if n < 1 or not 0 <= k <= min(n * n, 16):
        raise ModelError(f"RockSample needs n >= 1 and 0 <= k <= min(n*n, 16), got n={n}, k={k}")
    if rocks is None:
        if (n, k) == (7, 8):
            rocks = _ROCKS_7_8
        else:
            gen = rng if rng is not None else np.random.default_rng(0)
            cells = gen.choice(n * n, size=k, replace=False)
            rocks = tuple((int(c % n), int(c // n)) for c in cells)
    rocks = tuple((int(x), int(y)) for x, y in rocks)
    if len(rocks) != k or len(set(rocks)) != k:
        raise ModelError(f"RockSample({n}, {k}) needs {k} distinct rock positions, got {rocks}")
    if start is None:
        start = (0, n // 2)
    for what, (cx, cy) in [("start", start), *(("rock", r) for r in rocks)]:
        if not (0 <= cx < n and 0 <= cy < n):
            raise ModelError(f"{what} position {(cx, cy)} is off the {n}x{n} grid")
    B = 1 << k
    N = n * n * B
    S = N + 1
    exit_s = N
    s = np.arange(N)
    pos, bits = s >> k, s & (B - 1)
    x, y = pos % n, pos // n
    rock_at = np.full(n * n, -1)
    for i, (rx, ry) in enumerate(rocks):
        rock_at[ry * n + rx] = i
    here = rock_at[pos]
    on_rock = here >= 0
    good_here = on_rock & (((bits >> np.maximum(here, 0)) & 1) == 1)

    def trans(nxt: np.ndarray) -> sp.csr_array:
        rows = np.append(s, exit_s)
        cols = np.append(nxt, exit_s)
        return sp.csr_array((np.ones(S), (rows, cols)), shape=(S, S))

    moves = {
        "north": (x, np.minimum(y + 1, n - 1)),
        "south": (x, np.maximum(y - 1, 0)),
        "east": (x + 1, y),
        "west": (np.maximum(x - 1, 0), y),
    }
    actions = ["north", "south", "east", "west", "sample"] + [f"check{i + 1}" for i in range(k)]
    A = len(actions)
    T, R = [], np.zeros((A, S))
    for a, (nx, ny) in enumerate(moves.values()):
        off = nx >= n
        nxt = np.where(off, exit_s, ((ny * n + np.minimum(nx, n - 1)) << k) + bits)
        T.append(trans(nxt))
        R[a, :N] = np.where(off, 10.0, 0.0)
    cleared = np.where(on_rock, bits & ~(1 << np.maximum(here, 0)), bits)
    T.append(trans((pos << k) + cleared))
    R[4, :N] = np.where(on_rock, np.where(good_here, 10.0, -10.0), 0.0)
    ident = sp.eye_array(S, format="csr")
    none_obs = sp.csr_array((np.ones(S), (np.arange(S), np.zeros(S, dtype=np.int64))), shape=(S, 2))
    O = [none_obs] * 5
    for i, (rx, ry) in enumerate(rocks):
        T.append(ident)
        d = np.hypot(x - rx, y - ry)
        eta = (1.0 + np.power(2.0, -d / half_efficiency_distance)) / 2.0
        good = ((bits >> i) & 1) == 1
        p_good = np.where(good, eta, 1.0 - eta)
        dense = np.zeros((S, 2))
        dense[:N, 0] = p_good
        dense[:N, 1] = 1.0 - p_good
        dense[exit_s, 0] = 1.0
        O.append(sp.csr_array(dense))
    b0 = np.zeros(S)
    b0[((start[1] * n + start[0]) << k) + np.arange(B)] = 1.0 / B
    names = [f"x{xx}y{yy}r{format(bb, f'0{k}b')[::-1] if k else ''}" for xx, yy, bb in zip(x, y, bits, strict=True)]
    names.append("exit")
    return POMDP.create(
        states=names,
        actions=actions,
        observations=("good", "bad"),
        T=T,
        O=O,
        R=R,
        discount=discount,
        initial=b0,
        meta={"generator": f"rocksample({n}, {k})", "rocks": rocks, "start": tuple(start)},
    )
