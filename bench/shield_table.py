"""What the social safety layer prevents: each policy NPC, shipped scenario and population, with and without it.

For each shipped scenario (elevator at noise 0.4) and each shipped population it plays
paired arena episodes of the policy NPCs (pogsmdp, pomdp, mdp) with the shield
(:mod:`npc_agent.shield`) and without it (``--no-shield``), and prints per row the
NPC-initiated bumps and the choke-holding ticks per episode and the joint success,
with and without. The shielded columns must be 0 everywhere (the script exits 1
otherwise); the unshielded ones show what the layer prevents and the success columns
what it costs.

Usage::

    nice python bench/shield_table.py                # 50 episodes a row
    nice python bench/shield_table.py --episodes 20 --scenarios elevator
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from npc_agent.arena import ArenaConfig, prepare_plans, run_arena  # noqa: E402
from npc_agent.controller import POLICY_KINDS, PlanOptions  # noqa: E402
from npc_agent.population_file import shipped_populations  # noqa: E402
from scenarios.loader import load_scenario  # noqa: E402

SCENARIOS = {"elevator": {"noise": "0.4"}, "narrow_bridge": {}, "queue": {}}


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs) if xs else float("nan")


def main(argv: list[str] | None = None) -> int:
    """Print the table; 0 if every shielded policy NPC had no bump and no choke tick, else 1."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=50, help="episodes a row (50)")
    ap.add_argument("--seed", type=int, default=21, help="the run's seed (21)")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS), help="comma-separated shipped scenarios")
    ap.add_argument("--time-limit", type=float, default=30.0, help="solver seconds per policy (30)")
    args = ap.parse_args(argv)
    opts = PlanOptions(time_limit=args.time_limit)
    print(f"{'scenario':<14} {'population':<15} {'npc':<8} {'bumps on/off':>13} {'choke on/off':>13} "
          f"{'joint % on/off':>15}")  # fmt: skip
    bad = 0
    for name in [s.strip() for s in args.scenarios.split(",") if s.strip()]:
        sc = load_scenario(name, SCENARIOS.get(name, {}))
        plans = prepare_plans(sc, POLICY_KINDS, opts, quiet=True)
        off = {
            k: dataclasses.replace(p, options=dataclasses.replace(p.options, shield=False)) for k, p in plans.items()
        }
        for pop in shipped_populations():
            cfg = ArenaConfig(scenario=name, npcs=POLICY_KINDS, players=pop, episodes=args.episodes, seed=args.seed)
            on_recs = run_arena(cfg, scenario=sc, plans=plans, progress=False)
            off_recs = run_arena(cfg, scenario=sc, plans=off, progress=False)
            for kind in POLICY_KINDS:
                a = [r for r in on_recs if r["kind"] == kind]
                b = [r for r in off_recs if r["kind"] == kind]
                bumps = (_mean([r["npc_bumps"] for r in a]), _mean([r["npc_bumps"] for r in b]))
                choke = (_mean([r["choke_ticks"] for r in a]), _mean([r["choke_ticks"] for r in b]))
                joint = (100 * _mean([r["joint_success"] for r in a]), 100 * _mean([r["joint_success"] for r in b]))
                bad += any(r["npc_bumps"] or r["choke_ticks"] for r in a)
                print(f"{name:<14} {pop:<15} {kind:<8} {bumps[0]:>6.2f}/{bumps[1]:<6.2f} "
                      f"{choke[0]:>6.2f}/{choke[1]:<6.2f} {joint[0]:>7.1f}/{joint[1]:<7.1f}")  # fmt: skip
                sys.stdout.flush()
    print(f"\n{args.episodes} paired episodes a row, seed {args.seed}; on = with the shield, off = --no-shield")
    if bad:
        print(f"FAIL: {bad} shielded rows with a bump or a choke tick")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
