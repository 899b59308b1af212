"""Diagnosis: why the POGSMDP NPC boards in front of hesitant lift passengers.

    .venv/bin/python bench/npc_hesitant_lift.py [--seeds 400] [--episodes 200]

Part 1 traces the POGSMDP NPC (default elevator, 30 s Perseus policy from the cache)
against ``scripted:hesitant`` passengers who mean to get off: what the world shows
while the passenger is still inside (the true and the observed cue), and the belief
P(exit) at the decision where the NPC starts walking with the passenger still inside.
Part 2 plays the arena's episodes (``episode_seed(2, i)``) of the same world and
population with the NPC's model solved at the shipped exit clock (1-4 s) and at the
population's (``exit_high = 8 s``): a diagnostic of the model's timing, not a
change to the scenario.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from game_server.world import World
from npc_agent.arena import episode_seed, play_arena_episode
from npc_agent.controller import PlanOptions, PolicyController, prepare
from npc_agent.scripted import make_controller as make_scripted
from scenarios.loader import load_scenario

__all__ = ["main"]


def trace(seeds: int) -> None:
    """Part 1: cues and belief at the NPC's first step with an exiting passenger inside."""
    sc = load_scenario("elevator")
    plan = prepare("pogsmdp", sc, PlanOptions(), quiet=True)
    n = Counter()
    p_exit: list[float] = []
    when: Counter = Counter()
    for seed in range(seeds):
        world = World(sc.world, seed)
        if world.agent("player_0").intention != "exit":
            continue
        npc = PolicyController(plan, "npc_0")
        people = make_scripted("scripted:hesitant", "player_0")
        rng = np.random.default_rng([seed, 2])
        first = None
        me = world.agent("npc_0").index
        while not world.done:
            acts = {"npc_0": npc.act(world, rng), "player_0": people.act(world, rng)}
            d = npc.last_decision
            if d["tick"] == world.tick:
                inside = world.in_region("player_0", "cabin")
                if inside:
                    n["decisions, passenger inside"] += 1
                    n[f"  true cue {world.grounder.true_symbols(me)['cue']}"] += 1
                    n[f"  seen {d['observation'].split(',')[0]}"] += 1
                if first is None and d["grounded"] == "move":
                    first = (world.tick, inside, d["intentions"]["intent"]["exit"])
            world.step(acts)
        n["exiting passengers"] += 1
        n["  got off"] += world.outcome()["agents"]["player_0"]["goal_reached"]
        if first is not None and first[1]:
            n["  NPC set off with them inside"] += 1
            p_exit.append(first[2])
            when[first[0]] += 1
    for k, v in n.items():
        print(f"{k:40s} {v:6d}")
    if p_exit:
        print(f"P(exit) when it set off: max {max(p_exit):.3f}, mean {np.mean(p_exit):.3f}; at ticks {dict(when)}")


def matched(episodes: int) -> None:
    """Part 2: the shipped model and one with the population's exit clock, in the same world."""
    world_sc = load_scenario("elevator")
    print(f"{'model exit clock':18s} {'controller':10s} {'states':>6s} {'reward':>7s} {'joint %':>7s} {'blocking':>8s}")
    for high in ("4 s", "8 s"):
        model_sc = load_scenario("elevator", {"exit_high": high})
        plans = {k: prepare(k, model_sc, PlanOptions(), quiet=True) for k in ("pogsmdp", "pomdp")}
        for kind, plan in plans.items():
            recs = [
                play_arena_episode(world_sc, plans, kind, "scripted:hesitant", i, episode_seed(2, i))
                for i in range(episodes)
            ]
            reward = np.mean([r["team_reward"] for r in recs])
            joint = 100 * np.mean([r["joint_success"] for r in recs])
            blocking = np.mean([r["npc_ticks_blocking"] for r in recs])
            states = plan.report["states"]
            print(f"{'1-' + high:18s} {kind:10s} {states:6d} {reward:7.1f} {joint:7.0f} {blocking:8.2f}")


def main(argv: list[str] | None = None) -> int:
    """Run both parts; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=400, help="world seeds traced in part 1 (default 400)")
    ap.add_argument("--episodes", type=int, default=200, help="arena episodes in part 2 (default 200)")
    args = ap.parse_args(argv)
    trace(args.seeds)
    matched(args.episodes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
