"""Does ``comity analyze`` on an arena run's logs give the arena's own figures?

Runs ``comity arena --log-dir D --json``, then ``comity analyze D --json``, and prints,
for every controller and metric, the arena's mean [interval] beside the largest
difference from the analysis (means, interval ends and the paired tests' p-values).

Run: ``.venv/bin/python bench/arena_vs_analyze.py --npc pogsmdp,pomdp,reactive --episodes 50``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

from npc_agent.arena_stats import ARENA_ONLY, METRICS

COMITY = [sys.executable, "-m", "comity.cli"]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--npc", default="pogsmdp,pomdp,reactive")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/arena_vs_analyze")
    a = p.parse_args()
    logs = Path(a.out) / "logs"
    if logs.exists():
        shutil.rmtree(logs)
    arena = json.loads(
        subprocess.run(
            [*COMITY, "arena", "--npc", a.npc, "--episodes", str(a.episodes), "--seed", str(a.seed),
             "--log-dir", str(logs), "--json"],
            check=True, capture_output=True, text=True,
        ).stdout
    )  # fmt: skip
    ana = json.loads(
        subprocess.run([*COMITY, "analyze", str(logs), "--json"], check=True, capture_output=True, text=True).stdout
    )
    worst = 0.0
    print(f"{'controller':<16} {'metric':<15} {'arena mean [95% CI]':<28} max |diff|")
    for kind, row in arena["summary"]["controllers"].items():
        for theirs in (m for m in METRICS if m not in ARENA_ONLY):  # the arena and the analysis share names
            t = row[theirs]
            m = ana["objective"].get(kind, {}).get(theirs)
            if t["n"] == 0 or t["mean"] is None:
                diff = 0.0 if m is None else float("inf")
                cell = "-"
            else:
                diff = max(
                    abs(t["mean"] - m["estimate"]),
                    abs(t["lo"] - m["low"]),
                    abs(t["hi"] - m["high"]),
                    abs(t["n"] - m["n"]),
                )
                cell = f"{t['mean']:.3f} [{t['lo']:.3f}, {t['hi']:.3f}]"
            worst = max(worst, diff)
            print(f"{kind:<16} {theirs:<15} {cell:<28} {diff:.1e}")
    tests = {}
    for c in ana["comparisons"]:
        tests[c["measure"]] = c
    print(f"design found by analyze: {ana['design']}; episodes: {len(ana['episodes'])}")
    if len(arena["summary"]["controllers"]) == 2:
        (pair,) = arena["summary"]["tests"]
        d1 = abs(pair["joint_success"]["p"] - tests["joint_success"]["p"])
        d2 = abs(pair["wilcoxon_p"] - tests["team_reward"].get("p", 1.0))
        print(f"McNemar p (joint success) |diff| {d1:.1e}; Wilcoxon p (reward) |diff| {d2:.1e}")
        worst = max(worst, d1, d2)
    print(f"largest difference: {worst:.1e}")
    return 0 if worst < 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
