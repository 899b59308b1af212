"""The town log: one JSON Lines file per town run, beside the run's per-occurrence session logs.

A town run's folder (``LOG_DIR/town-NAME-YYYYmmdd-HHMMSS-XXXX/``) holds ``town.jsonl``
and one session log per finished occurrence (:func:`game_server.town.logs.write_occurrence_log`,
today's per-encounter format, so ``comity replay --verify`` and ``comity analyze``
read them unchanged). The town log is written by :class:`TownLog` with the session
log's writer (:class:`game_server.session_log.SessionLog`): each line whole, flushed
at once, hash-chained, so a crash loses at most the line being written and
:func:`read_town_log` still reads the rest and checks the chain.

Its lines, each a JSON object with a ``kind``:

``header``     ``log: "town"``, ``format``, ``chain_alg``, ``started``, the town's
               ``town`` name, ``file`` and ``content_hash`` (SHA-256 of the town file),
               ``seed``, ``tick_hz`` (the town's clock), ``wall_hz`` (ticks a second the
               server ran), ``positions_every`` (ticks between position lines),
               ``levels`` (level -> static map rows), ``zones`` (``[{id, scenario, level, at}]``),
               ``versions``
``event``      ``{tick, event}``: a town event other than street moves and zone-internal
               events (``joined``, ``left``, ``occurrence_started``, ``occurrence_ended``
               with the occurrence's ``log`` file name, ``rode``, quest events)
``chat``       ``{tick, from, name, how, text, heard_by}``: a ``say`` or ``emote`` (``how``) and
               the town ids within the chat radius
``positions``  ``{tick, time, people, extras, zones}``: the town's snapshot
               (:meth:`TownWorld.snapshot`) every ``positions_every`` ticks, and
               once more at the end
``footer``     ``{ticks, reason, occurrences, running, joins, timing}``
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from game_server.session_log import LogError, SessionLog, SessionLogContents, read_log, software_versions

__all__ = [
    "TOWN_LOG_NAME",
    "TownLog",
    "TownLogContents",
    "is_town_log",
    "new_run_dir",
    "read_town_log",
    "town_file_hash",
]

#: The town log's file name inside its run folder.
TOWN_LOG_NAME: Final = "town.jsonl"


def new_run_dir(log_dir: str | os.PathLike[str], town: str) -> Path:
    """Create a new, empty run folder ``town-NAME-YYYYmmdd-HHMMSS-XXXX`` under ``log_dir``.

    Raises:
        OSError: if it cannot be created.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    for _ in range(10):
        path = Path(log_dir) / f"town-{town}-{stamp}-{secrets.token_hex(2)}"
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f"no free run folder name under {log_dir}")


def town_file_hash(path: str) -> str:
    """SHA-256 of the town file's bytes (``""`` if it cannot be read)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


class TownLog:
    """Writer of one town run's ``town.jsonl``.

    Args:
        run_dir: the run's folder (:func:`new_run_dir`).
        fsync_every: fsync every this many lines (0: never; each line is flushed).

    Raises:
        LogWriteError: if the file cannot be created.
    """

    def __init__(self, run_dir: str | os.PathLike[str], *, fsync_every: int = 0) -> None:
        self.run_dir = Path(run_dir)
        self.log = SessionLog(self.run_dir / TOWN_LOG_NAME, fsync_every=fsync_every)
        #: the town tick of the last ``positions`` line written (``None`` before the first)
        self.last_positions: int | None = None

    @property
    def path(self) -> Path:
        """The file."""
        return self.log.path

    @property
    def closed(self) -> bool:
        """Whether the log is closed (its footer written, or a write failed)."""
        return self.log.closed

    def header(self, town: Any, *, seed: int, wall_hz: float, positions_every: int) -> None:
        """Write the header from a :class:`~game_server.town.world.TownWorld`.

        Raises:
            LogWriteError: if it cannot be written.
        """
        spec = town.town
        self.log.header(
            log="town",
            town=spec.name,
            file=Path(spec.file).name,
            content_hash=town_file_hash(spec.file),
            seed=seed,
            tick_hz=town.tick_hz,
            wall_hz=wall_hz,
            positions_every=positions_every,
            levels={name: list(mp.rows) for name, mp in spec.levels.items()},
            zones=[
                {"id": z.id, "scenario": z.scenario.name, "level": z.level, "at": list(z.at)}
                for z in spec.zones.values()
            ],
            versions=software_versions(),
        )

    def event(self, tick: int, event: Mapping[str, Any]) -> None:
        """Write one town event (raises :class:`LogWriteError` as :meth:`SessionLog.write`)."""
        self.log.write({"kind": "event", "tick": tick, "event": dict(event)})

    def chat(self, tick: int, line: Mapping[str, Any]) -> None:
        """Write one chat line ``{from, name, how, text, heard_by}`` (``how``: ``say`` or ``emote``)."""
        self.log.write({"kind": "chat", "tick": tick, **line})

    def positions(self, tick: int, town_time: float, snapshot: Mapping[str, Any]) -> None:
        """Write the town's snapshot (people, extras, zones) at ``tick``."""
        self.last_positions = tick
        self.log.write(
            {
                "kind": "positions",
                "tick": tick,
                "time": round(town_time, 4),
                "people": snapshot["people"],
                "extras": snapshot["extras"],
                "zones": snapshot["zones"],
            }
        )

    def footer(self, **fields: Any) -> None:
        """Write the footer and close the log."""
        self.log.footer(**fields)


@dataclass(frozen=True, slots=True)
class TownLogContents:
    """A town log as read back.

    Attributes:
        raw: the session-log reader's contents (header, records, footer, chain status).
        events: the ``event`` records.
        chat: the ``chat`` records.
        positions: the ``positions`` records (the frames of a playback).
        occurrence_logs: the occurrence logs the ``occurrence_ended`` events name, as paths beside the town log.
    """

    raw: SessionLogContents
    events: tuple[dict[str, Any], ...] = ()
    chat: tuple[dict[str, Any], ...] = ()
    positions: tuple[dict[str, Any], ...] = ()
    occurrence_logs: tuple[Path, ...] = field(default=())

    @property
    def header(self) -> dict[str, Any]:
        """The header (a town log always has one)."""
        assert self.raw.header is not None
        return self.raw.header


def is_town_log(header: Mapping[str, Any] | None) -> bool:
    """Whether a log's header is a town log's."""
    return bool(header) and header.get("log") == "town"  # type: ignore[union-attr]


def is_town_log_file(path: str | os.PathLike[str]) -> bool:
    """Whether the file at ``path`` is a town log (its first line a header with ``log: "town"``);
    ``False`` if it cannot be read or is not JSON."""
    try:
        with open(path, "rb") as f:
            first = json.loads(f.readline() or b"{}")
    except (OSError, ValueError):
        return False
    return isinstance(first, dict) and first.get("kind") == "header" and is_town_log(first)


def read_town_log(path: str | os.PathLike[str]) -> TownLogContents:
    """Read a town log (a last line cut by a crash is accepted) and check what it holds.

    Args:
        path: ``town.jsonl``.

    Returns:
        Its records by kind; the hash chain's status is ``contents.raw.chain``.

    Raises:
        LogError: if it is not a town log, a line is not a record, or a record misses
            a field (naming the line).
        OSError: if the file cannot be read.
    """
    raw = read_log(path)
    if not is_town_log(raw.header):
        raise LogError(str(path), 1, 'not a town log (its header has no "log": "town")')
    header = raw.header or {}
    for name in ("town", "seed", "tick_hz", "levels", "positions_every"):
        if name not in header:
            raise LogError(str(path), 1, f"the header misses field {name!r}")
    need = {"event": ("tick", "event"), "chat": ("tick", "from", "text"), "positions": ("tick", "people", "zones")}
    for lineno, rec in enumerate(raw.records, start=2):
        for name in need.get(rec["kind"], ()):
            if name not in rec:
                raise LogError(str(path), lineno, f"a {rec['kind']} record misses field {name!r}")
    events = tuple(r for r in raw.records if r["kind"] == "event")
    folder = Path(path).parent
    logs = tuple(
        folder / str(e["event"]["log"])
        for e in events
        if e["event"].get("type") == "occurrence_ended" and e["event"].get("log")
    )
    return TownLogContents(
        raw,
        events,
        tuple(r for r in raw.records if r["kind"] == "chat"),
        tuple(r for r in raw.records if r["kind"] == "positions"),
        logs,
    )
