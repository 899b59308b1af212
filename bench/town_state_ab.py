"""A/B of the town's state encoding: another version of ``game_server/town/view.py`` against this one, in one process.

One command, prints two lines::

    git show adc2129:game_server/town/view.py > out/view_old.py
    .venv/bin/python bench/town_state_ab.py out/view_old.py

Both views read the same running town (the harbour bench copy of ``bench/town_load.py``
with 200 clients moving at random and 20 town NPCs); each tick after a warm-up each
view refreshes and encodes every person's state, the two in alternating order, so a
shared, noisy machine slows both alike. Prints the median milliseconds a tick and
microseconds a state of each.
"""

from __future__ import annotations

import importlib.util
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


def main(argv: list[str] | None = None) -> int:
    """Run the A/B (``argv``: the other view module's path, then optionally the ticks)."""
    from game_server.town import TownWorld
    from game_server.town import view as new
    from game_server.world import Action
    from scenarios.town import load_town

    args = sys.argv[1:] if argv is None else argv
    if not args or not Path(args[0]).is_file():
        print("usage: bench/town_state_ab.py OTHER_VIEW.py [TICKS]", file=sys.stderr)
        return 2
    ticks = int(args[1]) if len(args) > 1 else 100
    spec_ = importlib.util.spec_from_file_location("view_other", args[0])
    assert spec_ is not None and spec_.loader is not None
    other = importlib.util.module_from_spec(spec_)
    sys.modules["view_other"] = other
    spec_.loader.exec_module(other)
    with tempfile.TemporaryDirectory() as tmp:
        spec = load_town(bench_town(Path(tmp), 240, 20))
    town = TownWorld(spec, 1)
    town.warm_up()
    for i in range(200):
        town.join(f"c{i}", name=f"client {i}")
    rng = random.Random(1)
    pids = [p for p in town.people if p not in town.agents]
    views = {"other": other.TownView(town), "this": new.TownView(town)}
    res: dict[str, list[float]] = {k: [] for k in views}
    for t in range(ticks + 20):
        town.step({p: Action(rng.randrange(1, 5)) for p in pids if rng.random() < 0.33})
        if t < 20:
            continue
        for name in ("other", "this") if t % 2 else ("this", "other"):
            t0 = time.perf_counter()
            views[name].refresh()
            for p in town.people:
                views[name].state_json(p)
            res[name].append(time.perf_counter() - t0)
    print(f"{len(town.people)} states a tick, {ticks} ticks, load average {os.getloadavg()[0]:.1f}")
    for k, v in res.items():
        m = statistics.median(v)
        print(
            f"{k:5s} ({args[0] if k == 'other' else 'game_server/town/view.py'}): "
            f"{m * 1000:.2f} ms a tick, {m / len(town.people) * 1e6:.1f} us a state"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
