"""The arena: NPC controllers against scripted players, in paired episodes.

Every controller plays the same episodes: episode ``i`` of an arena run with seed
``S`` uses the world seed :func:`episode_seed` ``(S, i)`` for every controller, so
the people's intentions and delays are drawn alike and controllers can be compared
pair by pair (:mod:`npc_agent.arena_stats`). An episode is a pure function of the
scenario, the controller, the players and its seed: policies are prepared (compiled
and solved, cached) once in the parent process before any episode, the NPC's policy
is deterministic, and every seat's controller draws from its own generator
``default_rng([seed, 2, seat index])``, so a scripted person draws the same type,
delays and moves whichever NPC plays beside them (pairs differ only by what the NPC
does, and by the people's reactions to it). So
results do not depend on the backend or the number of workers.

Backends: ``local`` (a ``concurrent.futures`` process pool, ``fork`` where the
platform has it, else ``spawn``; ``workers=1`` runs in this process) and ``ray``
(``ray.init()`` locally unless ``RAY_ADDRESS`` is set; needs the ``ray`` extra).

Each episode can be written as a session log (``game_server.session_log``): header,
one ``tick`` line a tick with the NPC's last decision (belief marginals, action,
value, goal posterior) in ``beliefs``, and a footer with the outcome and metrics — so
an arena run is analysed and replayed like a study.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from game_server.abstract_log import TrajectoryRecorder
from game_server.controllers import ControllerContext
from game_server.model_trajectory import modelled_return
from game_server.world import World
from npc_agent.controller import KINDS, POLICY_KINDS, Plan, PlanOptions, PolicyController, ReactiveController, prepare
from npc_agent.factory import npc_controller
from npc_agent.population import fill_seats
from npc_agent.progress import ProgressLine
from npc_agent.shield import choke_cells, social_events
from npc_agent.tracking import score_track
from scenarios.people_model import people_model_info

if TYPE_CHECKING:
    from game_server.session_log import SessionLog
    from npc_agent.cache import PolicyCache
    from scenarios.loader import Scenario
    from scenarios.world_spec import WorldSpec

__all__ = [
    "ArenaConfig",
    "BACKENDS",
    "SHIELDED_REACTIVE",
    "episode_seed",
    "play_arena_episode",
    "prepare_plans",
    "ray_init_options",
    "run_arena",
]

BACKENDS = ("local", "ray")
#: The reactive rule with the shield below it (:class:`npc_agent.controller.ReactiveController` ``shield=True``).
SHIELDED_REACTIVE = "reactive+shield"


@dataclass(frozen=True, slots=True)
class ArenaConfig:
    """One arena run.

    Attributes:
        scenario: scenario name or path.
        npcs: controller kinds (:data:`npc_agent.controller.KINDS`, or :data:`SHIELDED_REACTIVE`).
        players: scripted preset for every other seat (``scripted:polite``...).
        episodes: episodes per controller.
        seed: the run's seed.
        workers: processes (1: in this process).
        backend: ``local`` or ``ray``.
        log_dir: write a session log per episode here (``None``: none).
        overrides: scenario parameter overrides (``--set``).
        options: compile/solve options of the policy controllers.
        keep_series: keep each episode's per-tick posterior series (for plots).
    """

    scenario: str
    npcs: tuple[str, ...] = KINDS
    players: str = "scripted:polite"
    episodes: int = 100
    seed: int = 0
    workers: int = 1
    backend: str = "local"
    log_dir: str | None = None
    overrides: Mapping[str, str] = field(default_factory=dict)
    options: PlanOptions = PlanOptions()
    keep_series: bool = False


def episode_seed(seed: int, index: int) -> int:
    """The world seed of episode ``index`` of a run with ``seed`` (the same for every controller)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1, dtype=np.uint32)[0])


def prepare_plans(
    scenario: Scenario,
    npcs: Sequence[str],
    options: PlanOptions,
    *,
    cache: PolicyCache | None = None,
    quiet: bool = False,
) -> dict[str, Plan]:
    """Compile and solve (cached) every policy kind in ``npcs``.

    Raises:
        ValueError: if a kind is unknown.
    """
    plans = {}
    for kind in npcs:
        if kind not in KINDS and kind != SHIELDED_REACTIVE and not kind.startswith("scripted:"):
            raise ValueError(f"unknown NPC controller {kind!r} (one of: {', '.join(KINDS)})")
        if kind in POLICY_KINDS:
            plans[kind] = prepare(kind, scenario, options, cache=cache, quiet=quiet)
    return plans


def _npc_seat(spec: WorldSpec) -> str:
    for sid, seat in spec.seats.items():
        if seat.role == "npc":
            return sid
    raise ValueError(f"scenario {spec.name!r} has no NPC seat")


def _open_log(
    log_dir: str, scenario: Scenario, kind: str, index: int, seed: int, players: str, world: World
) -> SessionLog:
    from game_server.session_log import SessionLog, software_versions
    from npc_agent.population_file import load_population

    pop = load_population(players)
    log = SessionLog.create(log_dir, scenario.name, f"arena-{kind.replace(':', '_')}-{index:05d}")
    log.header(
        scenario=scenario.name,
        content_hash=scenario.log_hash,
        seed=seed,
        instance=f"arena-{kind}-{index}",
        tick_hz=float(world.tick_hz),
        conditions={
            "npc": kind,
            "players": players,
            "population": {"name": pop.name, "file": pop.file, "content_hash": pop.content_hash},
            "overrides": dict(scenario.overrides),
            "arena": True,
            "people_model": people_model_info(scenario, players),
        },
        versions=dict(software_versions()),
        seats={
            aid: {"role": world.roles[aid], "kind": "npc" if world.roles[aid] == "npc" else "scripted"}
            for aid in world.agent_ids
        },
        questionnaire=[],
        map=list(world.map_rows()),
        hash=world.trajectory_hash(),
    )
    return log


def play_arena_episode(
    scenario: Scenario,
    plans: Mapping[str, Plan],
    kind: str,
    players: str,
    index: int,
    seed: int,
    *,
    log_dir: str | None = None,
    keep_series: bool = False,
) -> dict[str, Any]:
    """Play one episode and return its record (JSON-able).

    Args:
        scenario: the loaded scenario.
        plans: prepared plans (for the policy kinds).
        kind: the NPC controller kind.
        players: the scripted preset for the other seats.
        index: the episode's index in the run.
        seed: its world seed.
        log_dir: write a session log there.
        keep_series: include the per-tick posterior series in the record.

    Returns:
        ``{kind, index, seed, success, person_success, joint_success, team_reward,
        seconds, time_to_goal_s, npc_ticks_blocking, npc_ticks_blocked, deadlock, reason,
        intentions, profile, decisions, resyncs, npc_bumps, choke_ticks, tracking,
        people_types}``: ``resyncs`` counts the NPC's belief updates resynchronised after
        an observation of zero probability under its model; ``npc_bumps`` and
        ``choke_ticks`` are :func:`npc_agent.shield.social_events` summed over the
        ticks; ``people_types`` is each scripted seat's person type this episode.
    """
    spec = scenario.world
    npc_id = _npc_seat(spec)
    world = World(spec, seed)
    if kind == SHIELDED_REACTIVE:  # the hand-written rule with the policies' social safety layer below it
        npc: Any = ReactiveController(npc_id, shield=True)
    else:
        name = kind if kind in KINDS else "reactive:" + kind.partition(":")[2]
        npc = npc_controller(name, ControllerContext(npc_id, scenario), plans)  # plans prepared before any episode
    controllers = {npc_id: npc, **fill_seats(spec, [npc_id], default=players)}
    # every seat its own generator (as in the server): a person draws the same type, delays and moves
    # whichever NPC plays, so the episodes of two controllers are paired in the people too
    rngs = {sid: np.random.default_rng([seed, 2, i]) for i, sid in enumerate(world.agent_ids)}
    log = _open_log(log_dir, scenario, kind, index, seed, players, world) if log_dir else None
    recorder = TrajectoryRecorder(world) if spec.grounding.abstraction is not None else None
    goals_series: dict[str, list[dict[str, float]]] = {}
    model_series: dict[str, list[dict[str, float]]] = {}
    decisions = bumps = choke_ticks = 0
    chokes = choke_cells(world)
    items = list(controllers.items())
    while not world.done:
        actions = {sid: c.act(world, rngs[sid]) for sid, c in items}
        d = getattr(npc, "last_decision", None)
        if d is not None:
            for pid, post in (d.get("goals") or {}).items():
                goals_series.setdefault(pid, []).append(post)
            if d.get("tick") == world.tick and "action" in d:
                decisions += 1
                for var, post in (d.get("intentions") or {}).items():
                    model_series.setdefault(var, []).append(post)
        bump, holding = social_events(world, npc_id, actions, chokes)
        bumps += bump
        choke_ticks += holding
        if recorder is not None:
            recorder.before(actions, d)
        events = world.step(actions)
        if recorder is not None:
            recorder.after()
        if log is not None:
            snap = world.snapshot()
            log.write(
                {
                    "kind": "tick",
                    "tick": int(world.tick),
                    "actions": {k: v.name.lower() for k, v in actions.items()},
                    "positions": {e["id"]: e["pos"] for e in snap["entities"]},
                    "objects": snap["objects"],
                    "events": [e.to_dict() for e in events],
                    "chat": [],
                    "hash": world.trajectory_hash(),
                    "beliefs": {npc_id: d} if d is not None else None,
                }
            )
    outcome = world.outcome()
    metrics = world.metrics()
    agents = outcome["agents"]
    people = [a for a in agents.values() if a["role"] == "person"]
    hz = float(world.tick_hz)
    me = agents[npc_id]
    intentions = {aid: a["intention"] for aid, a in agents.items() if a["intention"] is not None}
    tracking: dict[str, Any] = {}
    for aid, true in intentions.items():
        entry: dict[str, Any] = {"true": true}
        if aid in goals_series:
            s = score_track(goals_series[aid], true)
            entry["goal_tracker"] = {"first_accuracy": s.first_accuracy, "convergence_tick": s.convergence}
            if keep_series:
                entry["goal_tracker"]["p_true"] = list(s.p_true)
        var = spec.seats[aid].intention
        if var in model_series:
            s = score_track(model_series[var], true)
            entry["model"] = {"first_accuracy": s.first_accuracy, "convergence_decision": s.convergence}
            if keep_series:
                entry["model"]["p_true"] = list(s.p_true)
        tracking[aid] = entry
    rec = {
        "kind": kind,
        "index": index,
        "seed": seed,
        "success": bool(me["goal_reached"]),
        "person_success": bool(all(a["goal_reached"] for a in people)),
        "joint_success": bool(me["goal_reached"] and all(a["goal_reached"] for a in people)),
        "team_reward": float(sum(a["reward"] for a in agents.values())),
        "seconds": world.tick / hz,
        "time_to_goal_s": me["tick_reached"] / hz if me["goal_reached"] and me["tick_reached"] is not None else None,
        "npc_ticks_blocking": int(metrics["agents"][npc_id]["ticks_blocking"]),
        "npc_ticks_blocked": int(metrics["agents"][npc_id]["ticks_blocked"]),
        "deadlock": bool(metrics["episode"]["deadlock"]),
        "reason": outcome["reason"],
        "intentions": intentions,
        "profile": "+".join(intentions[k] for k in sorted(intentions)) or "-",
        "decisions": decisions,
        "resyncs": npc.resyncs if isinstance(npc, PolicyController) else 0,
        "npc_bumps": bumps,
        "choke_ticks": choke_ticks,
        "tracking": tracking,
        "people_types": {
            sid: c.person_type for sid, c in controllers.items() if getattr(c, "person_type", None) is not None
        },
    }
    if recorder is not None:  # the scenario's own return along the episode (game_server.model_trajectory)
        rec["modelled"] = modelled_return(recorder.trajectory("", {}, scenario), scenario.model)
        rec["modelled_return"] = rec["modelled"]["total"]
    if log is not None:
        log.footer(outcome=outcome, metrics=metrics, ticks=int(world.tick), reason="arena", finished=True, record=rec)
    return rec


# ---------------------------------------------------------------------------- backends
_STATE: dict[str, Any] = {}


def _init_worker(scenario: Scenario, plans: Mapping[str, Plan], players: str, log_dir: str | None, keep: bool) -> None:
    _STATE.update(scenario=scenario, plans=plans, players=players, log_dir=log_dir, keep=keep)


def _run_task(task: tuple[str, int, int]) -> dict[str, Any]:
    kind, index, seed = task
    s = _STATE
    return play_arena_episode(
        s["scenario"], s["plans"], kind, s["players"], index, seed, log_dir=s["log_dir"], keep_series=s["keep"]
    )


def ray_init_options(workers: int, environ: Mapping[str, str]) -> dict[str, Any]:
    """The arguments of ``ray.init`` for the arena's Ray backend.

    With ``RAY_ADDRESS`` set (``auto``, ``ray://HOST:10001`` or a GCS ``HOST:PORT``) the
    arena joins that cluster and uses the CPUs it has: Ray refuses ``num_cpus`` (and a
    dashboard) when connecting to an existing cluster. Without it, a local cluster of
    ``workers`` CPUs is started for the run.
    """
    address = (environ.get("RAY_ADDRESS") or "").strip()
    if address:
        return {"address": address, "log_to_driver": False}
    return {"num_cpus": workers, "include_dashboard": False, "log_to_driver": False}


def _run_ray(tasks: list[tuple[str, int, int]], state: tuple, workers: int, tick: Callable[[], None]) -> list[dict]:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray: ray is not installed (pip install 'comity[ray]')") from None
    if not ray.is_initialized():
        ray.init(**ray_init_options(workers, os.environ))
    state_ref = ray.put(state)

    @ray.remote
    def run_chunk(st: tuple, chunk: list[tuple[str, int, int]]) -> list[dict]:
        _init_worker(*st)
        return [_run_task(t) for t in chunk]

    size = max(1, len(tasks) // (workers * 4))
    chunks = [tasks[i : i + size] for i in range(0, len(tasks), size)]
    pending = [run_chunk.remote(state_ref, c) for c in chunks]
    out: list[dict] = []
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for r in ray.get(done):
            out.extend(r)
            for _ in r:
                tick()
    return out


def run_arena(
    config: ArenaConfig,
    *,
    scenario: Scenario | None = None,
    plans: Mapping[str, Plan] | None = None,
    cache: PolicyCache | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run every controller on the same episodes.

    Args:
        config: the run.
        scenario: the loaded scenario (default: load ``config.scenario`` with its overrides).
        plans: prepared plans (default: :func:`prepare_plans`, cached).
        cache: the policy cache for preparing.
        progress: a progress bar on stderr.

    Returns:
        Episode records (see :func:`play_arena_episode`), ordered by controller (as in
        ``config.npcs``) then episode index.

    Raises:
        ValueError: if a controller, the backend or the worker count is bad, or the
            scenario has no world.
    """
    from scenarios.loader import load_scenario

    if config.backend not in BACKENDS:
        raise ValueError(f"unknown backend {config.backend!r} (one of: {', '.join(BACKENDS)})")
    if config.workers < 1 or config.episodes < 1:
        raise ValueError(f"workers and episodes must be at least 1 (got {config.workers}, {config.episodes})")
    sc = scenario if scenario is not None else load_scenario(config.scenario, dict(config.overrides))
    if sc.world is None:
        raise ValueError(f"scenario {sc.name!r} has no map/world section: the arena cannot play it")
    if plans is None:
        plans = prepare_plans(sc, config.npcs, config.options, cache=cache, quiet=not progress)
    tasks = [(k, i, episode_seed(config.seed, i)) for k in config.npcs for i in range(config.episodes)]
    total = len(tasks)
    count = [0]
    line = ProgressLine(f"arena {sc.name}", enabled=progress, width=80)

    def tick() -> None:
        count[0] += 1
        n = count[0]
        if n == total or n % max(1, total // 50) == 0:
            line(f"[{'#' * (30 * n // total):<30}] {n}/{total} episodes", force=n == total)

    state = (sc, dict(plans), config.players, config.log_dir, config.keep_series)
    out: list[dict[str, Any]] = []
    if config.backend == "ray":
        out = _run_ray(tasks, state, config.workers, tick)
    elif config.workers == 1:
        _init_worker(*state)
        for t in tasks:
            out.append(_run_task(t))
            tick()
    else:
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        with ProcessPoolExecutor(config.workers, mp_context=ctx, initializer=_init_worker, initargs=state) as ex:
            futs = [ex.submit(_run_task, t) for t in tasks]
            for f in as_completed(futs):
                out.append(f.result())
                tick()
    line.end()
    order = {k: j for j, k in enumerate(config.npcs)}
    out.sort(key=lambda r: (order[r["kind"]], r["index"]))
    return out
