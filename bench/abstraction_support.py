"""How often logged episodes leave the compiled model's transition support, per scenario.

One command, one table: for every shipped scenario with a world, arena episodes of the
reactive and POGSMDP NPCs against scripted players (polite and hesitant) are logged,
read back through the scenario's abstraction (game_server.abstract_log) and checked
step by step against the compiled model (game_server.model_trajectory.support_check).
Prints the fraction of impossible steps and the most common impossible transitions.

    .venv/bin/python bench/abstraction_support.py [--episodes 20]
"""

from __future__ import annotations

import argparse
import tempfile
from collections import Counter
from pathlib import Path

from game_server.abstract_log import read_abstract_trajectory
from game_server.model_trajectory import support_check
from npc_agent.arena import ArenaConfig, run_arena
from planner.pogsmdp.compile import compile_model
from scenarios.loader import list_scenarios, load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = []
    for name in list_scenarios():
        sc = load_scenario(name)
        if sc.world is None or sc.world.grounding.abstraction is None:
            continue
        compiled = compile_model(sc.model)
        steps = bad = 0
        kinds: Counter = Counter()
        with tempfile.TemporaryDirectory() as d:
            for players in ("scripted:polite", "scripted:hesitant"):
                cfg = ArenaConfig(name, npcs=("reactive", "pogsmdp"), players=players, episodes=args.episodes,
                                  seed=args.seed, log_dir=d)  # fmt: skip
                run_arena(cfg, scenario=sc, progress=False)
            for p in sorted(Path(d).glob("*.jsonl")):
                t = read_abstract_trajectory(p)
                r = support_check(t, compiled, sc.model)
                steps += r.steps
                bad += r.impossible
                kinds.update(r.transitions)
        rows.append((name, steps, bad, kinds.most_common(3)))
    print(f"{'scenario':<14} {'steps':>6} {'impossible':>10} {'fraction':>8}")
    for name, steps, bad, _ in rows:
        print(f"{name:<14} {steps:>6} {bad:>10} {bad / max(1, steps):>8.3f}")
    for name, _, _, common in rows:
        for (before, act, after), n in common:
            print(f"  {name}: {n} x  {before}  --{act}-->  {after}")


if __name__ == "__main__":
    main()
