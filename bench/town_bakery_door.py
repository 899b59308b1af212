"""Five agents queue for harbour's bakery door (issue 14's jam): when each is served, and their blocked ticks.

Four scripted people and one reactive NPC start on the square with the bakery as their first
errand (then a walk, each to its own cell). Prints, per seed, the town tick each one's bakery
step was done, the last of them, the occurrences' casts and everyone's blocked and waiting
ticks. To compare with an older commit, run it with that commit's tree on ``PYTHONPATH``::

    .venv/bin/python bench/town_bakery_door.py --seeds 0 1 2 3
    git archive 59d474e | tar -x -C out/before && PYTHONPATH=out/before .venv/bin/python bench/town_bakery_door.py
"""

from __future__ import annotations

import argparse
import os

from game_server.town import TownWorld
from scenarios.town import load_town
from scenarios.town_agents import StepSpec


def run(seed: int, ticks: int = 1200) -> dict[str, object]:
    """One town from ``seed``: the five agents' bakery steps, casts and walking counters."""
    town = load_town("harbour")
    w = TownWorld(town, seed, npcs=False)
    ids = ["a", "b", "c", "d", "e"]
    for i, pid in enumerate(ids):
        kind, role = ("reactive", "npc") if pid == "e" else ("scripted:polite", "person")
        steps = [
            StepSpec("bakery", "bakery", "ground"),
            StepSpec("away", None, "ground", (24 + 2 * i, 24), wait_ticks=400),
        ]
        w.add_agent(pid, kind=kind, role=role, spawn="square", routine=steps)
    done: dict[str, int] = {}
    casts = []
    for _ in range(ticks):
        for e in w.step({}):
            if e.type == "occurrence_started" and e.zone == "bakery":
                casts.append(sorted(e.cast))
        done.update({p: w.tick for p in ids if p not in done and w.agents[p].routine.completed})
        if len(done) == len(ids):
            break
    return {
        "done": done,
        "last": max(done.values()) if len(done) == len(ids) else None,
        "casts": casts,
        "blocked": sum(w.agents[p].walker.blocked_ticks for p in ids),
        "waiting": sum(w.agents[p].walker.waiting_ticks for p in ids),
    }


def main() -> None:
    """Print one line per seed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    args = ap.parse_args()
    print(f"code: {os.environ.get('PYTHONPATH') or 'this tree'}")
    print("seed  last served (tick)  blocked ticks  waiting ticks  casts")
    for s in args.seeds:
        r = run(s)
        print(f"{s:>4}  {r['last']!s:>19}  {r['blocked']:>13}  {r['waiting']:>13}  {r['casts']}")


if __name__ == "__main__":
    main()
