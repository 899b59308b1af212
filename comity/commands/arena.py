"""``comity arena``: NPC controllers against scripted players, paired episodes, statistics.

Prepares (compiles and solves, cached on disk) each policy controller, plays
``--episodes`` episodes per controller with the same seeds for all of them, and
prints per controller the NPC's, the people's and the joint success, the global
reward (also split by the people's true intentions), the episode time, ticks
blocking and blocked and deadlocks — mean and 95% interval — then paired tests
(McNemar exact on success, Wilcoxon on reward). ``--json`` prints the summary and the
records; ``--plot`` writes a PNG; ``--log-dir`` writes a session log per episode.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from comity.commands._scenario_args import add_people_model_argument, command_error

__all__ = ["HELP", "add_arguments", "run"]

HELP = "run NPC controllers against scripted players"
DESCRIPTION = (
    "Play paired episodes (the same seeds for every controller) of a scenario with each NPC controller "
    "against scripted players; print success, reward, time, blocking and deadlocks with 95% intervals "
    "and paired significance tests. Progress on stderr."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity arena``'s options to ``parser``."""
    parser.add_argument(
        "--scenario", default="elevator", metavar="NAME", help="scenario name or path (default elevator)"
    )
    parser.add_argument(
        "--npc",
        default="pogsmdp,pomdp,mdp,reactive",
        metavar="K,K",
        help="controllers (default pogsmdp,pomdp,mdp,reactive)",
    )
    parser.add_argument(
        "--players",
        default="scripted:polite",
        metavar="P",
        help="the population of the other seats: a shipped one (polite, rude, hesitant, slow, noisy, "
        "brisk_hesitant; also as scripted:NAME) or a population.yaml (default scripted:polite)",
    )
    parser.add_argument("--episodes", type=int, default=100, metavar="N", help="episodes per controller (default 100)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="the run's seed (default 0)")
    parser.add_argument("--workers", type=int, default=1, metavar="W", help="worker processes (default 1)")
    parser.add_argument("--backend", default="local", choices=("local", "ray"), help="local process pool or ray")
    parser.add_argument("--log-dir", metavar="D", help="write a session log per episode here")
    add_people_model_argument(parser)
    parser.add_argument("--set", action="append", default=[], metavar="K=V", help="override a scenario parameter")
    parser.add_argument(
        "--solver", default="perseus", metavar="NAME", help="solver of the policy NPCs (default perseus)"
    )
    parser.add_argument("--time-limit", type=float, default=30.0, metavar="S", help="solver seconds (default 30)")
    parser.add_argument("--no-courtesy", action="store_true", help="policy NPCs do not step aside while waiting")
    parser.add_argument(
        "--no-shield",
        action="store_true",
        help="policy NPCs without the social safety layer (npc_agent.shield): to measure what it prevents",
    )
    parser.add_argument(
        "--unmodelled",
        type=float,
        default=0.0,
        metavar="W",
        help="weight in [0, 1) of the heavy-tailed unmodelled-delay component mixed into every person "
        "delay of the policy NPCs' models (default 0: the authored delays)",
    )
    town = parser.add_argument_group(
        "town mode", "NPC kinds compared in one persistent town (npc_agent.town_arena), instead of one scenario"
    )
    town.add_argument(
        "--town",
        nargs="?",
        const="harbour",
        metavar="TOWN",
        help="run the town arena in this town (a shipped town's name or a town file; default harbour)",
    )
    town.add_argument("--minutes", type=float, default=10.0, metavar="M", help="town minutes a run lasts (default 10)")
    town.add_argument(
        "--kinds", default="pogsmdp,reactive", metavar="K,K", help="NPC kinds compared (default pogsmdp,reactive)"
    )
    town.add_argument("--people", type=int, default=8, metavar="N", help="scripted town people (default 8)")
    town.add_argument("--runs", type=int, default=3, metavar="R", help="runs per kind, paired by seed (default 3)")
    parser.add_argument("--json", action="store_true", help="print the summary and records as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr (preparing, the episode bar)")
    parser.add_argument("--plot", metavar="FILE.png", help="write a plot of the summary")
    parser.add_argument(
        "--track-plot", metavar="FILE.png", help="write the posterior on each person's true goal over time"
    )


def _error(msg: str) -> int:
    return command_error("arena", msg)


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def run(args: argparse.Namespace) -> int:
    """Run ``comity arena``. Returns 0, or 2 on bad input."""
    from comity.commands._scenario_args import ScenarioArgumentError, load_scenario_args, parse_overrides
    from npc_agent.arena import ArenaConfig, run_arena
    from npc_agent.arena_stats import format_table, summarize
    from npc_agent.controller import KINDS, PlanOptions
    from planner.core.errors import PlannerError
    from scenarios.people_model import people_model_info

    if args.town is not None:
        return _run_town(args)
    try:
        overrides = parse_overrides(args.set)
    except ScenarioArgumentError as exc:
        return _error(str(exc))
    npcs = tuple(k.strip() for k in args.npc.split(",") if k.strip())
    for k in npcs:
        if k not in KINDS and not k.startswith("scripted:"):
            return _error(f"--npc: unknown controller {k!r} (one of: {', '.join(KINDS)})")
    if not npcs:
        return _error("--npc: no controller given")
    from npc_agent.population_file import load_population
    from scenarios.errors import ScenarioError

    players = "scripted:polite" if args.players == "scripted" else args.players
    try:
        population = load_population(players)
    except ValueError as exc:
        return _error(f"--players: {exc}")
    except ScenarioError as exc:
        return _error(f"--players: {exc}")
    if not 0.0 <= args.unmodelled < 1.0:
        return _error(f"--unmodelled {args.unmodelled}: expected a weight in [0, 1)")
    if args.plot or args.track_plot:
        from game_server.analysis.plots import plots_unavailable

        why = plots_unavailable()  # before any episode is played
        if why is not None:
            return _error(f"--{'plot' if args.plot else 'track-plot'}: {why}")
    if args.episodes < 1 or args.workers < 1:
        return _error("--episodes and --workers must be at least 1")
    try:
        sc = load_scenario_args(args, with_world=True, attr="set")
    except ScenarioArgumentError as exc:
        return _error(str(exc))
    if sc.world is None:
        return _error(f"scenario {sc.name!r} has no map/world section: the arena cannot play it")
    try:
        population.check(sc.world)
    except ScenarioError as exc:
        return _error(f"--players: {exc}")
    cfg = ArenaConfig(
        scenario=args.scenario,
        npcs=npcs,
        players=players,
        episodes=args.episodes,
        seed=args.seed,
        workers=args.workers,
        backend=args.backend,
        log_dir=args.log_dir,
        overrides=overrides,
        options=PlanOptions(
            solver=args.solver,
            time_limit=args.time_limit,
            courtesy=not args.no_courtesy,
            shield=not args.no_shield,
            unmodelled=args.unmodelled,
        ),
        keep_series=bool(args.track_plot),
    )
    try:
        records = run_arena(cfg, scenario=sc, progress=not args.quiet)
    except (ValueError, PlannerError) as exc:
        return _error(str(exc))
    summary = summarize(records)
    if args.json:
        out = {
            "scenario": sc.name,
            "content_hash": sc.log_hash,
            "plan_hash": sc.content_hash,
            "people_model": people_model_info(sc, players),
            "overrides": overrides,
            "players": players,
            "population": {"name": population.name, "file": population.file, "content_hash": population.content_hash},
            "episodes": args.episodes,
            "seed": args.seed,
            "summary": summary,
            "records": records,
        }
        print(json.dumps(_clean(out)))
    else:
        print(f"{sc.name} ({', '.join(f'{k}={v}' for k, v in overrides.items()) or 'defaults'}) vs {players}, "
              f"{args.episodes} paired episodes, seed {args.seed}")  # fmt: skip
        if sc.people_model is not None:
            pm = sc.people_model
            print(f"policy NPCs plan with people model {pm['path']} (sha256 {pm['sha256'][:12]})")
        print(format_table(summary))
    if args.plot:
        from npc_agent.arena_plot import plot_summary

        try:
            plot_summary(summary, args.plot, title=f"{sc.name} vs {players} ({args.episodes} episodes)")
        except OSError as exc:
            return _error(f"--plot {args.plot}: {exc}")
    if args.track_plot:
        from npc_agent.arena_plot import plot_tracking

        first = npcs[0]
        try:
            plot_tracking(
                {f"{sc.name} ({first} NPC)": [r for r in records if r["kind"] == first]},
                args.track_plot,
                {f"{sc.name} ({first} NPC)": sc.tick_hz},
            )
        except OSError as exc:
            return _error(f"--track-plot {args.track_plot}: {exc}")
    return 0


def _run_town(args: argparse.Namespace) -> int:
    """``comity arena --town``: the town arena (:mod:`npc_agent.town_arena`). Returns 0, or 2 on bad input."""
    from npc_agent.controller import KINDS, PlanOptions
    from npc_agent.population_file import load_population
    from npc_agent.town_arena import TownArenaConfig, format_town_table, run_town_arena, summarize_town
    from planner.core.errors import PlannerError
    from scenarios.errors import ScenarioError

    kinds = tuple(k.strip() for k in args.kinds.split(",") if k.strip())
    if not kinds:
        return _error("--kinds: no NPC kind given")
    for k in kinds:
        if k not in KINDS and not k.startswith("scripted:"):
            return _error(f"--kinds: unknown NPC kind {k!r} (one of: {', '.join(KINDS)}, or scripted:PRESET)")
    players = "scripted:polite" if args.players == "scripted" else args.players
    try:
        load_population(players)
    except (ValueError, ScenarioError) as exc:
        return _error(f"--players: {exc}")
    if args.minutes <= 0 or args.runs < 1 or args.people < 0:
        return _error("--minutes and --runs must be positive, --people at least 0")
    cfg = TownArenaConfig(
        town=args.town,
        kinds=kinds,
        minutes=args.minutes,
        people=args.people,
        players=players if players.startswith("scripted:") else f"scripted:{players}",
        runs=args.runs,
        seed=args.seed,
        options=PlanOptions(
            solver=args.solver, time_limit=args.time_limit, courtesy=not args.no_courtesy, shield=not args.no_shield
        ),
    )
    try:
        runs = run_town_arena(cfg, progress=not args.quiet)
    except ScenarioError as exc:
        return _error(str(exc))
    except (ValueError, PlannerError) as exc:
        return _error(str(exc))
    summary = summarize_town(runs)
    if args.json:
        out = {
            "town": args.town,
            "kinds": list(kinds),
            "minutes": args.minutes,
            "people": args.people,
            "players": cfg.players,
            "runs": args.runs,
            "seed": args.seed,
            "summary": summary,
            "records": runs,
        }
        print(json.dumps(_clean(out)))
    else:
        print(
            f"town {args.town}: {', '.join(kinds)} for every NPC, {args.people} people ({cfg.players}), "
            f"{args.minutes:g} town minutes, {args.runs} paired runs, seed {args.seed}"
        )
        print(format_town_table(summary))
    return 0
