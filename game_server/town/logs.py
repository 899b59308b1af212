"""Write a town occurrence as today's per-encounter session log, so replay and analysis read it unchanged.

One occurrence's :class:`~game_server.town.occurrence.OccurrenceRecord` becomes one
JSON Lines log in the format of :mod:`game_server.session_log` (header, one tick
line per world tick, footer, hash chain). The header adds what a town occurrence
has that a server instance does not: ``placements`` (where each seat started) and
``intentions`` (the seats whose intention a quest or routine set; the replay
applies both with :meth:`game_server.world.World.place`) and, in
``conditions``, the town, zone, occurrence number, the extras' controller and who
played the NPC seat (``npc``: a town agent's kind, ``remote:pogsmdp`` for a remote NPC
that reported its policy, with ``npc_client``). A
tick's ``time`` is town time (town ticks over the town's rate): the town has no clock.
"""

from __future__ import annotations

import os
from pathlib import Path

from game_server.session_log import SessionLog, software_versions
from game_server.town.occurrence import OccurrenceRecord
from scenarios.errors import ScenarioError
from scenarios.loader import load_scenario, resolve_scenario_path

__all__ = ["write_occurrence_log"]


def _conditions(record: OccurrenceRecord, town: str, extras: str) -> dict[str, object]:
    """The header's conditions: the town, zone, occurrence and extras; ``npc``, the kind that played the
    scenario's NPC seat (``pogsmdp:...`` for a town agent, ``remote:pogsmdp`` for a remote NPC that
    reported its policy, ``client`` for a person, the extras' controller for an extra), as a
    per-encounter log's ``conditions.npc``, so ``comity analyze`` groups by it; ``npc_client``, the
    controller a client holding the NPC seat reported."""
    cond: dict[str, object] = {"town": town, "zone": record.zone, "occurrence": record.number, "extras": extras}
    npc = next((s for s in record.seats.values() if s["role"] == "npc"), None)
    if npc is not None:
        cond["npc"] = npc["kind"]
        controller = str(npc["controller"])
        if controller.startswith("client:"):
            cond["npc_client"] = controller.split(":", 1)[1]
    return cond


def write_occurrence_log(
    record: OccurrenceRecord, log_dir: str | os.PathLike[str], *, town: str, town_hz: float, extras: str
) -> Path:
    """Write one finished occurrence as a session log under ``log_dir``.

    Args:
        record: a finished occurrence's record (``end_tick`` set).
        log_dir: the directory (created if missing).
        town: the town's name (for the instance id and the conditions).
        town_hz: the town's ticks a second (a tick line's ``time``).
        extras: the controller name the extras were built with.

    Returns:
        The log's path.

    Raises:
        ValueError: if the occurrence has not ended.
        LogWriteError: if the directory or the file cannot be written.
        ScenarioError: if the scenario cannot be loaded for its map.
    """
    if record.end_tick is None or record.outcome is None:
        raise ValueError(f"zone {record.zone!r} occurrence {record.number} has not ended")
    Path(log_dir).mkdir(parents=True, exist_ok=True)
    try:  # a shipped scenario is named, any other by its path
        shipped = resolve_scenario_path(record.scenario).resolve() == Path(record.scenario_path).resolve()
    except ScenarioError:
        shipped = False
    name = record.scenario if shipped else record.scenario_path
    scenario = load_scenario(record.scenario_path, record.overrides)
    assert scenario.world is not None
    instance = f"{town}-{record.zone}-{record.number}"
    log = SessionLog.create(log_dir, record.scenario, instance)
    try:
        log.header(
            scenario=name,
            content_hash=record.content_hash,
            seed=record.seed,
            instance=instance,
            tick_hz=record.tick_hz,
            overrides=dict(record.overrides),
            conditions=_conditions(record, town, extras),
            versions=software_versions(),
            seats={
                seat: {
                    "role": s["role"],
                    "kind": "town",
                    "participant": s["participant"],
                    "controller": s["controller"],
                }
                for seat, s in record.seats.items()
            },
            questionnaire=[],
            map=list(scenario.world.map.rows),
            hash=record.hash,
            placements=record.placements,
            intentions=record.intentions,
        )
        changes = list(record.seat_changes)
        for t in record.ticks:
            while changes and changes[0]["tick"] < t["tick"]:
                c = changes.pop(0)
                log.write(
                    {
                        "kind": "seat",
                        "tick": c["tick"],
                        "seat": c["seat"],
                        "event": c["event"],
                        "participant": c["participant"],
                        "controller": c.get("controller", "local"),
                    }
                )
            log.write(
                {
                    "kind": "tick",
                    "tick": t["tick"],
                    "time": t["town_tick"] / town_hz,
                    "late_ms": 0.0,
                    "actions": t["actions"],
                    "positions": t["positions"],
                    "objects": t["objects"],
                    "events": t["events"],
                    "chat": [],
                    "hash": t["hash"],
                    "beliefs": t.get("beliefs"),
                }
            )
        log.footer(
            outcome=record.outcome,
            metrics=record.metrics,
            ticks=len(record.ticks),
            reason=record.reason,
            finished=True,
            timing={"town_start_tick": record.start_tick, "town_end_tick": record.end_tick},
        )
    finally:
        log.close()
    return log.path
