"""The town server's tick, in process, without sockets: where its time goes with a crowd.

One command, prints a table::

    .venv/bin/python bench/town_tick.py                      # 200 clients, 20 town NPCs, 300 ticks
    .venv/bin/python bench/town_tick.py --clients 50 100 200 --ticks 300

The bench copy of harbour (``bench/town_load.py``'s, with its NPCs copied up to
``--town-npcs``, warmed up) is stepped with N joined clients that move at random
(a third of them each tick), as ``TownHost.tick`` does: the world's step, the view's
refresh, and one ``state_json`` per client. Each part's milliseconds per tick
(median and 99th percentile over the ticks) and microseconds per state are printed
with the machine's load average (the machine is shared: compare rows of one run).
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

try:
    from bench.town_load import bench_town
except ImportError:  # run as a script: bench/ is on the path
    from town_load import bench_town  # type: ignore[no-redef]

__all__ = ["main"]


def _run(clients: int, town_npcs: int, ticks: int, seed: int) -> dict[str, float]:
    from game_server.town import TownWorld
    from game_server.town.view import TownView
    from game_server.world import Action
    from scenarios.town import load_town

    with tempfile.TemporaryDirectory() as tmp:
        spec = load_town(bench_town(Path(tmp), clients + town_npcs + 16, town_npcs))
    town = TownWorld(spec, seed)
    town.warm_up()
    for i in range(clients):
        town.join(f"c{i}", name=f"client {i}")
    view = TownView(town)
    rng = random.Random(seed)
    pids = [p for p in town.people if p not in town.agents]
    parts: dict[str, list[float]] = {"step": [], "refresh": [], "states": []}
    for t in range(ticks + 20):
        acts = {p: Action(rng.randrange(1, 5)) for p in pids if rng.random() < 0.33}
        t0 = time.perf_counter()
        town.step(acts)
        t1 = time.perf_counter()
        view.refresh()
        t2 = time.perf_counter()
        for p in town.people:
            view.state_json(p)
        t3 = time.perf_counter()
        if t >= 20:  # after the first occurrences start
            parts["step"].append(t1 - t0)
            parts["refresh"].append(t2 - t1)
            parts["states"].append(t3 - t2)
    out: dict[str, float] = {"clients": clients, "people": len(town.people)}
    for k, v in parts.items():
        v.sort()
        out[f"{k}_ms"] = 1000 * statistics.median(v)
        out[f"{k}_p99_ms"] = 1000 * v[min(len(v) - 1, int(0.99 * len(v)))]
    out["us_per_state"] = 1000 * out["states_ms"] / len(town.people)
    total = sorted(a + b + c for a, b, c in zip(parts["step"], parts["refresh"], parts["states"], strict=True))
    out["tick_ms"] = 1000 * statistics.median(total)
    out["tick_p99_ms"] = 1000 * total[int(0.99 * len(total))]
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clients", type=int, nargs="+", default=[200])
    parser.add_argument("--town-npcs", type=int, default=20)
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    rows = [_run(n, args.town_npcs, args.ticks, args.seed) for n in args.clients]
    la = os.getloadavg()
    print(
        f"town tick in process (harbour bench copy, {args.town_npcs} town NPCs, {args.ticks} ticks), "
        f"{os.cpu_count()} cores, load average {la[0]:.1f} {la[1]:.1f} {la[2]:.1f}"
    )
    print(
        f"{'clients':>7} {'people':>6} {'step ms':>8} {'p99':>6} {'refresh':>8} {'states ms':>9} {'p99':>6} "
        f"{'us/state':>8} {'tick ms':>8} {'p99':>6}"
    )
    for r in rows:
        print(
            f"{r['clients']:7.0f} {r['people']:6.0f} {r['step_ms']:8.2f} {r['step_p99_ms']:6.1f} "
            f"{r['refresh_ms']:8.2f} {r['states_ms']:9.2f} {r['states_p99_ms']:6.1f} {r['us_per_state']:8.1f} "
            f"{r['tick_ms']:8.2f} {r['tick_p99_ms']:6.1f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
