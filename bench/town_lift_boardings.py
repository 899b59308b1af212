"""The town arena's lift boardings (issue 14 follow-up): who boards, how often it fails, and how.

Plays the town arena's runs (:func:`npc_agent.town_arena.play_town_run`, the same seeds and
cached policies as ``comity arena --town harbour``) and reads every lift occurrence's record
(the boarding seat ``npc_0``, taken by an NPC or by a town person). Prints per kind and lift:
the NPCs' and the people's boardings that succeeded, where the boarders were cast, and how
many failures ended with the boarder on its start cell behind the passenger, who had got off
and stood on the next cell toward the door (the cause found). To compare with an older commit,
run it with that commit's tree on ``PYTHONPATH``::

    nice .venv/bin/python bench/town_lift_boardings.py --kinds pogsmdp,reactive --runs 5
    git archive 2275252 | tar -x -C out/before && PYTHONPATH=out/before .venv/bin/python bench/town_lift_boardings.py
"""

from __future__ import annotations

import argparse
import os
from collections import Counter
from typing import Any

from npc_agent import town_arena
from npc_agent.arena import episode_seed
from scenarios.town import load_town

LIFTS = ("lift_ground", "lift_upper")


def _behind_passenger(rec: dict[str, Any]) -> bool:
    """Whether a failed boarding ended with the boarder on its start cell and the passenger, goal
    reached, on the cell next to it toward the door (one cell nearer in y: the lobby is below)."""
    start = tuple(rec["placements"]["npc_0"])
    end = rec["ticks"][-1]["positions"] if rec["ticks"] else {}
    boarder, passenger = tuple(end.get("npc_0", ())), tuple(end.get("player_0", ()))
    gone = rec["outcome"]["agents"]["player_0"]["goal_reached"]
    return bool(gone and boarder == start and passenger == (start[0], start[1] - 1))


def run(kind: str, runs: int, players: str) -> list[dict[str, Any]]:
    """The boarding seat's records of every lift occurrence of ``runs`` town arena runs of ``kind``."""
    worlds: list[Any] = []

    class Kept(town_arena.TownWorld):  # the arena keeps only its NPCs' measures: keep the world too
        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, **k)
            worlds.append(self)

    cfg = town_arena.TownArenaConfig(kinds=(kind,), runs=runs, players=players)
    town = load_town(cfg.town)
    town_arena.prepare_town_plans(town, cfg.kinds, cfg.options, quiet=True)
    npcs = {n for n, spec in town.npcs.items() if spec.role == "npc"}
    original = town_arena.TownWorld
    town_arena.TownWorld = Kept  # type: ignore[misc]
    try:
        out = []
        for i in range(runs):
            worlds.clear()
            town_arena.play_town_run(cfg, town, kind, i, episode_seed(cfg.seed, i))
            for rec in worlds[0].records:
                pid = rec.seats.get("npc_0", {}).get("participant") if rec.zone in LIFTS else None
                if pid is not None:
                    d = rec.to_dict()
                    d["who"] = "npc" if pid in npcs else "person"
                    out.append(d)
        return out
    finally:
        town_arena.TownWorld = original  # type: ignore[misc]


def main() -> None:
    """Print one line per kind, boarder and lift."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="pogsmdp,reactive")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--players", default="scripted:polite")
    args = ap.parse_args()
    print(f"code: {os.environ.get('PYTHONPATH') or 'this tree'}; load average {os.getloadavg()[0]:.1f}")
    print("kind      boarder  lift         ok/n     failed: behind the passenger  cast at (cells: n)")
    for kind in args.kinds.split(","):
        recs = run(kind, args.runs, args.players)
        for who in ("npc", "person"):
            for zone in LIFTS:
                mine = [r for r in recs if r["who"] == who and r["zone"] == zone]
                ok = sum(bool(r["outcome"]["agents"]["npc_0"]["goal_reached"]) for r in mine)
                failed = [r for r in mine if not r["outcome"]["agents"]["npc_0"]["goal_reached"]]
                behind = sum(_behind_passenger(r) for r in failed)
                starts = Counter(tuple(r["placements"]["npc_0"]) for r in mine)
                cast = ", ".join(f"{c}: {n}" for c, n in starts.most_common())
                print(f"{kind:<9} {who:<8} {zone:<12} {ok:>3}/{len(mine):<4} {behind:>3} of {len(failed):<24} {cast}")


if __name__ == "__main__":
    main()
