"""The town arena: NPC kinds compared in one persistent town, scripted people doing quests around them.

``comity arena --town harbour --minutes 10 --kinds pogsmdp,reactive`` runs, for every
kind and every run seed, the town (:class:`game_server.town.TownWorld`) for the given
town time with every NPC of the town file (role ``npc``) played by that kind, and
``--people`` scripted town people (a population of :mod:`npc_agent.populations`:
``scripted:polite``, ``scripted:brisk_hesitant``...) walking the town's quests as
looped routines (each person a quest in turn, its intentions drawn from the
scenarios' priors with the run's seed). Run ``i`` uses the town seed
:func:`npc_agent.arena.episode_seed` ``(seed, i)`` for every kind, so the people, their
intentions and the towns' draws start alike and the kinds are compared pair by pair.

Measures, per kind:

* per occurrence an NPC of the town took part in, in the NPC's seat: today's arena
  measures (:mod:`npc_agent.arena_stats`: NPC, people's and joint success, team
  reward, seconds, time to goal, ticks blocking and blocked, deadlock, bumps), with
  95% intervals over the occurrences;
* per run (town level): the NPCs' errands completed per hour, the seconds an hour
  an NPC lost being blocked by people on the streets, the NPCs' bumps an hour (on
  the streets and in their seats), the people's errands an hour and the seconds an
  hour people lost being blocked, with 95% intervals over the runs and paired
  Wilcoxon tests between kinds on the same run seeds;
* where the time goes (:data:`TIME_PARTS`), per NPC and hour and per person and hour:
  in occurrences (by zone), blocked on the streets and waiting for a way to open (a
  busy zone, a closed door), each by the place its step went to (a zone, or ``walk``),
  standing out a step's wait, and walking; with how the NPCs' occurrences ended (by
  zone and reason).

Policies are compiled and solved (cached) before any run, so a run's time is the town's.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np

from game_server.town import TownWorld
from game_server.town.errands import draw_intentions
from game_server.town.events import OnLevel
from npc_agent.arena import episode_seed
from npc_agent.arena_stats import _cell, _wilcoxon, mean_ci, summarize
from npc_agent.controller import KINDS, POLICY_KINDS, PlanOptions
from npc_agent.progress import ProgressLine
from scenarios.town import TownSpec, load_town
from scenarios.town_agents import StepSpec

Cell = tuple[int, int]

__all__ = [
    "TIME_PARTS",
    "TOWN_METRICS",
    "TownArenaConfig",
    "format_town_table",
    "play_town_run",
    "run_town_arena",
    "summarize_town",
]

_NONE = {"mean": math.nan, "lo": math.nan, "hi": math.nan, "n": 0}

#: Town-level measures of a run (per hour of town time).
TOWN_METRICS = (
    "npc_errands_per_hour",
    "npc_blocked_s_per_hour",
    "npc_bumps_per_hour",
    "people_errands_per_hour",
    "people_blocked_s_per_hour",
    "occurrences_per_hour",
)


#: What an agent does in a town tick, for the time breakdown (:func:`play_town_run`'s ``time``).
TIME_PARTS = ("occurrence", "blocked", "waiting", "step_wait", "walking", "still")


def _time_part(world: TownWorld, pid: str, before: tuple[int, int, Cell], tick: int) -> tuple[str, str]:
    """What ``pid`` did this tick (a :data:`TIME_PARTS` name) and where (its zone, its step's zone or ``walk``)."""
    ag = world.agents[pid]
    p = world.people[pid]
    if p.zone is not None:
        return "occurrence", p.zone
    step = ag.routine.current
    place = "-" if step is None else step.zone or "walk"
    w = ag.walker
    if w.blocked_ticks > before[0]:
        return "blocked", place
    if w.waiting_ticks > before[1]:
        return "waiting", place
    if tick <= ag.routine.wait_until:
        return "step_wait", place
    return ("still" if p.cell == before[2] else "walking"), place


@dataclass(frozen=True, slots=True)
class TownArenaConfig:
    """One town arena run.

    Attributes:
        town: a shipped town's name or a town file.
        kinds: the NPC kinds compared (:data:`npc_agent.controller.KINDS` or ``scripted:...``).
        minutes: town time a run lasts.
        people: scripted town people.
        players: their population (``scripted:polite``...).
        runs: runs per kind (paired: the same seeds for every kind).
        seed: the seed of the runs' seeds.
        options: compile/solve options of the policy kinds.
    """

    town: str = "harbour"
    kinds: tuple[str, ...] = ("pogsmdp", "reactive")
    minutes: float = 10.0
    people: int = 8
    players: str = "scripted:polite"
    runs: int = 3
    seed: int = 0
    options: PlanOptions = PlanOptions()


def _kind_name(kind: str, options: PlanOptions) -> str:
    """The controller name the town builds a kind with (a policy kind carries the arena's solve options)."""
    if kind not in POLICY_KINDS or options == PlanOptions():
        return kind
    return f"{kind}:solver={options.solver},time_limit={options.time_limit:g},precision={options.precision:g}"


def _check_kind(kind: str) -> None:
    if kind not in KINDS and not kind.startswith("scripted:"):
        raise ValueError(f"unknown NPC kind {kind!r} (one of: {', '.join(KINDS)}, or scripted:PRESET)")


def prepare_town_plans(town: TownSpec, kinds: Sequence[str], options: PlanOptions, *, quiet: bool = False) -> int:
    """Compile and solve (cached) every policy kind for every zone scenario with an NPC seat.

    Returns:
        The number of plans prepared.

    Raises:
        ValueError: if a kind is unknown.
        planner.core.errors.ModelError: if compiling or solving fails.
    """
    from npc_agent.factory import parse_name, plan_for

    n = 0
    seen: set[tuple[str, str]] = set()
    for kind in kinds:
        _check_kind(kind)
        if kind not in POLICY_KINDS:
            continue
        name = _kind_name(kind, options)
        _k, opts, _p = parse_name(name)
        for z in town.zones.values():
            world = z.scenario.world
            if world is None or not any(s.role == "npc" for s in world.seats.values()):
                continue
            key = (z.scenario.content_hash, kind)
            if key in seen:
                continue
            seen.add(key)
            plan_for(kind, z.scenario, opts or PlanOptions(), quiet=quiet)
            n += 1
    return n


def _people_routines(town: TownSpec, n: int, seed: int) -> list[tuple[str, tuple[StepSpec, ...]]]:
    quests = list(town.quests.values())
    if not quests:
        raise ValueError(f"town {town.name!r} declares no quests for its people to do")
    rng = np.random.default_rng([seed, 9])
    return [(q.id, draw_intentions(town, q.steps, "person", rng)) for q in (quests[i % len(quests)] for i in range(n))]


def _occurrence_record(rec: Any, npc: str, seat: str, kind: str, index: int, tick_hz: float) -> dict[str, Any]:
    """Today's arena measures of one occurrence, from the NPC's seat."""
    agents = rec.outcome["agents"]
    metrics = rec.metrics["agents"]
    me = agents[seat]
    people = [a for sid, a in agents.items() if a["role"] == "person"]
    hz = float(rec.tick_hz)
    intentions = {sid: a["intention"] for sid, a in agents.items() if a["intention"] is not None}
    return {
        "kind": kind,
        "index": index,
        "zone": rec.zone,
        "scenario": rec.scenario,
        "npc": npc,
        "success": bool(me["goal_reached"]),
        "person_success": bool(all(a["goal_reached"] for a in people)),
        "joint_success": bool(me["goal_reached"] and all(a["goal_reached"] for a in people)),
        "team_reward": float(sum(a["reward"] for a in agents.values())),
        "seconds": len(rec.ticks) / hz,
        "time_to_goal_s": me["tick_reached"] / hz if me["goal_reached"] and me["tick_reached"] is not None else None,
        "npc_ticks_blocking": int(metrics[seat]["ticks_blocking"]),
        "npc_ticks_blocked": int(metrics[seat]["ticks_blocked"]),
        "deadlock": bool(rec.metrics["episode"]["deadlock"]),
        "npc_bumps": int(metrics[seat]["bumps"]),
        "reason": rec.reason,
        "profile": "+".join(f"{k}={intentions[k]}" for k in sorted(intentions)) or "-",
        "tracking": {},
    }


def play_town_run(config: TownArenaConfig, town: TownSpec, kind: str, index: int, seed: int) -> dict[str, Any]:
    """One run of the town with every NPC played by ``kind``.

    Returns:
        ``{kind, index, seed, hours, occurrences: [...], <TOWN_METRICS>, hash}``:
        ``occurrences`` holds the per-occurrence records of the NPCs' seats, ``hash``
        the town's trajectory hash at the end.

    Raises:
        ValueError: if the kind is unknown or the town has no quests for its people.
    """
    _check_kind(kind)
    npcs = [n for n, spec in town.npcs.items() if spec.role == "npc"]
    if not npcs:
        raise ValueError(f"town {town.name!r} declares no NPCs (npcs: with role npc) to compare")
    name = _kind_name(kind, config.options)
    world = TownWorld(town, seed, kinds={n: name for n in npcs})
    people = [f"person_{i}" for i in range(config.people)]
    spawns = [s for mp in town.levels.values() for s in mp.spawns]
    waiting = list(zip(people, _people_routines(town, config.people, seed), strict=True))
    ticks = max(1, round(config.minutes * 60 * town.tick_hz))
    bumps = dict.fromkeys(npcs, 0)
    spent: dict[str, Counter[tuple[str, str]]] = {"npc": Counter(), "people": Counter()}
    for _ in range(ticks):
        before = {
            pid: (ag.walker.blocked_ticks, ag.walker.waiting_ticks, world.people[pid].cell)
            for pid, ag in world.agents.items()
        }
        while waiting:  # people arrive as the spawn points have room
            pid, (_qid, steps) = waiting[0]
            free = [sp for sp in spawns if world.free_spawn_cell(sp) is not None]
            if not free:
                break
            world.add_agent(
                pid, kind=config.players, routine=steps, role="person", spawn=free[len(waiting) % len(free)]
            )
            waiting.pop(0)
        for e in world.step({}):
            if isinstance(e, OnLevel) and e.event["type"] == "bumped" and e.event["agent"] in bumps:
                bumps[e.event["agent"]] += 1
        for pid, b in before.items():
            spent["npc" if pid in bumps else "people"][_time_part(world, pid, b, world.tick)] += 1
    hours = world.tick / town.tick_hz / 3600
    occ: list[dict[str, Any]] = []
    for rec in world.records:
        for pid, seat in rec.participants.items():
            if pid in bumps and rec.seats[seat]["role"] == "npc":
                occ.append(_occurrence_record(rec, pid, seat, kind, len(occ), town.tick_hz))
                bumps[pid] += occ[-1]["npc_bumps"]

    def per_hour(values: Sequence[float]) -> float:
        return float(np.mean(values)) / hours if values else math.nan

    ag = world.agents
    hz = town.tick_hz
    heads = {"npc": len(npcs), "people": sum(1 for p in people if p in ag)}
    time = {
        who: {f"{part}:{place}": n / hz / hours / max(1, heads[who]) for (part, place), n in sorted(c.items())}
        for who, c in spent.items()
    }
    endings = Counter(f"{o['zone']}:{o['reason']}" for o in occ)
    return {
        "kind": kind,
        "index": index,
        "seed": seed,
        "hours": hours,
        "occurrences": occ,
        "npc_errands_per_hour": per_hour([ag[n].routine.completed for n in npcs]),
        "npc_blocked_s_per_hour": per_hour([ag[n].walker.blocked_ticks / hz for n in npcs]),
        "npc_bumps_per_hour": per_hour([bumps[n] for n in npcs]),
        "people_errands_per_hour": per_hour([ag[p].routine.completed for p in people if p in ag]),
        "people_blocked_s_per_hour": per_hour([ag[p].walker.blocked_ticks / hz for p in people if p in ag]),
        "occurrences_per_hour": len(world.records) / hours,
        "time": time,
        "npc_endings": dict(sorted(endings.items())),
        "hash": world.trajectory_hash(),
    }


def run_town_arena(config: TownArenaConfig, *, progress: bool = True) -> list[dict[str, Any]]:
    """Every kind on the same run seeds (see the module docstring).

    Returns:
        Run records (:func:`play_town_run`), ordered by kind (as in ``config.kinds``) then run.

    Raises:
        ValueError: if a kind is unknown, ``runs``, ``people`` or ``minutes`` is not positive.
        scenarios.errors.ScenarioError: if the town file is invalid.
    """
    if config.runs < 1 or config.minutes <= 0 or config.people < 0:
        raise ValueError(f"runs and minutes must be positive (got {config.runs}, {config.minutes:g})")
    for k in config.kinds:
        _check_kind(k)
    town = load_town(config.town)
    prepare_town_plans(town, config.kinds, config.options, quiet=not progress)
    total = len(config.kinds) * config.runs
    line = ProgressLine(f"town arena {town.name}", enabled=progress, width=80)
    out: list[dict[str, Any]] = []
    for k in config.kinds:
        for i in range(config.runs):
            line(f"[{'#' * (30 * len(out) // total):<30}] {len(out)}/{total} runs ({k}, run {i})", force=True)
            out.append(play_town_run(config, town, k, i, episode_seed(config.seed, i)))
    line(f"[{'#' * 30}] {total}/{total} runs", force=True)
    line.end()
    return out


def summarize_town(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per kind: the occurrence measures (:func:`npc_agent.arena_stats.summarize`) and the town measures.

    Returns:
        ``{kinds: {kind: {occurrences: {metric: {mean, lo, hi, n}}, town: {metric: {...}}}},
        tests: [{a, b, n, <metric>: {diff, p}}]}``: the tests pair runs by index (the same seeds).
    """
    occ = [o for r in runs for o in r["occurrences"]]
    per_occ = summarize(occ)["controllers"] if occ else {}
    kinds: dict[str, Any] = {}
    for r in runs:
        kinds.setdefault(r["kind"], {"occurrences": per_occ.get(r["kind"], {}), "town": {}})
    for k, entry in kinds.items():
        mine = [r for r in runs if r["kind"] == k]
        entry["town"] = {m: mean_ci([r[m] for r in mine]) for m in TOWN_METRICS}
        entry["runs"] = len(mine)
        entry["occurrences_n"] = sum(len(r["occurrences"]) for r in mine)
        entry["time"] = {
            who: {
                k: float(np.mean([r["time"][who].get(k, 0.0) for r in mine]))
                for k in sorted({k for r in mine for k in r["time"][who]})
            }
            for who in ("npc", "people")
            if all("time" in r for r in mine)
        }
        endings: Counter[str] = Counter()
        for r in mine:
            endings.update(r.get("npc_endings", {}))
        entry["npc_endings"] = dict(sorted(endings.items()))
    tests = []
    for a, b in combinations(kinds, 2):
        ra = {r["index"]: r for r in runs if r["kind"] == a}
        rb = {r["index"]: r for r in runs if r["kind"] == b}
        common = sorted(set(ra) & set(rb))
        t: dict[str, Any] = {"a": a, "b": b, "n": len(common)}
        for m in TOWN_METRICS:
            diff, p = _wilcoxon(ra, rb, common, m)
            t[m] = {"diff": diff, "p": p}
        tests.append(t)
    return {"kinds": kinds, "tests": tests}


def format_town_table(summary: dict[str, Any]) -> str:
    """The summary as two plain-text tables (occurrences, town) and the paired tests."""
    occ_cols = [
        ("npc ok %", "success", 0, True),
        ("people ok %", "person_success", 0, True),
        ("joint %", "joint_success", 0, True),
        ("team_reward", "team_reward", 1, False),
        ("time s", "seconds", 1, False),
        ("blocking", "npc_ticks_blocking", 1, False),
        ("blocked", "npc_ticks_blocked", 1, False),
        ("deadlock %", "deadlock", 0, True),
        ("bumps", "npc_bumps", 2, False),
    ]
    town_cols = [
        ("errands/h", "npc_errands_per_hour", 1),
        ("blocked s/h", "npc_blocked_s_per_hour", 1),
        ("bumps/h", "npc_bumps_per_hour", 1),
        ("people errands/h", "people_errands_per_hour", 1),
        ("people blocked s/h", "people_blocked_s_per_hour", 1),
        ("occurrences/h", "occurrences_per_hour", 1),
    ]

    def table(head: list[str], rows: list[list[str]]) -> list[str]:
        widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
        return ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in [head, *rows]]

    kinds = summary["kinds"]
    lines = ["per occurrence in the NPC's seat (mean [95% interval])"]
    lines += table(
        ["kind", "n", *(c[0] for c in occ_cols)],
        [
            [k, str(e["occurrences_n"]), *(_cell(e["occurrences"].get(m, _NONE), d, p) for _, m, d, p in occ_cols)]
            for k, e in kinds.items()
        ],
    )
    lines += ["", "town level, per NPC and hour of town time (mean [95% interval] over runs)"]
    lines += table(
        ["kind", "runs", *(c[0] for c in town_cols)],
        [[k, str(e["runs"]), *(_cell(e["town"][m], d) for _, m, d in town_cols)] for k, e in kinds.items()],
    )
    lines += ["", "where the time goes, s per NPC / per person and hour (mean over runs; by part, then place)"]
    for k, e in kinds.items():
        for who, parts in e.get("time", {}).items():
            total: Counter[str] = Counter()
            for key, v in parts.items():
                total[key.split(":", 1)[0]] += v
            line = "  ".join(f"{part} {total[part]:.0f}" for part in TIME_PARTS if total[part] >= 0.5)
            lines.append(f"  {k} {who}: {line}")
            top = sorted(
                ((v, key) for key, v in parts.items() if not key.startswith(("walking", "still"))), reverse=True
            )
            lines.append("    " + ", ".join(f"{key} {v:.0f}" for v, key in top[:8] if v >= 0.5))
        ends = e.get("npc_endings", {})
        if ends:
            lines.append(f"  {k} NPC occurrences ended: " + ", ".join(f"{key} {n}" for key, n in ends.items()))
    lines += ["", "paired tests over the same run seeds (a - b, Wilcoxon p)"]
    for t in summary["tests"]:
        parts = [f"{label} {t[m]['diff']:+.1f} (p={t[m]['p']:.3g})" for label, m, _d in town_cols]
        lines.append(f"  {t['a']} vs {t['b']} (n={t['n']}): " + "; ".join(parts))
    return "\n".join(lines)
