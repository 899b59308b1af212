"""Replay of session logs: the re-simulation check.

Rules of this module:

- A log is all replay needs. The header names the scenario (name, content hash,
  parameter overrides), the seed and the seats; every tick line carries the actions
  applied to every agent (people, NPCs and scripted players alike), the chat said
  before it and ``hash``, the world's :meth:`~game_server.world.World.trajectory_hash`
  after it.
- :func:`verify_log` rebuilds the World from the scenario and the seed, steps it with
  the logged actions and compares, after every tick, the hash, the positions, the
  objects and the events, and at the end the footer's outcome, metrics and tick count.
  What re-simulation cannot re-derive (chat, answers, beliefs, seat changes, the
  header's conditions, the footer's reason, times) is covered by the log's hash
  chain (:mod:`game_server.session_log`): a log verifies only if both hold, so a log
  whose chain was stripped (or one written before the chain, format 1) replays but
  does not verify. It never raises for a bad log: the first difference becomes a
  :class:`Mismatch` in the :class:`VerifyReport`.
- Playing a log back on screen is the client's job (:mod:`human_client.playback`).

The hash leaves out the world's *observation* generator: an NPC drawing a noisy
observation never changes the trajectory, and replay does not re-run the NPC.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from game_server.jsonable import json_safe
from game_server.session_log import SessionLogContents, read_log
from game_server.world import World, WorldError
from scenarios.errors import ScenarioError
from scenarios.loader import Scenario, load_scenario

__all__ = [
    "Mismatch",
    "ReplayError",
    "TownVerifyReport",
    "VerifyReport",
    "load_world_for",
    "log_overrides",
    "verify_log",
    "verify_town_log",
]

#: Float tolerance when comparing logged metrics with re-simulated ones.
_TOL: Final = 1e-9


class ReplayError(ValueError):
    """A log cannot be replayed at all: no header, or its scenario cannot be found or loaded.

    Attributes:
        file: the log.
        message: what was wrong.
    """

    def __init__(self, file: str, message: str) -> None:
        self.file = file
        self.message = message
        super().__init__(f"{file}: {message}")


@dataclass(frozen=True, slots=True)
class Mismatch:
    """The first place a log and its re-simulation disagree.

    Attributes:
        tick: the tick (0: the initial state or the header).
        line: 1-based line number in the log (0 when not tied to a line).
        what: ``hash``, ``scenario``, ``tick``, ``action``, ``missing``, ``metrics`` ...
        message: a sentence saying what differs.
    """

    tick: int
    line: int
    what: str
    message: str


@dataclass(frozen=True, slots=True)
class VerifyReport:
    """The result of re-simulating one log.

    Attributes:
        path: the log.
        ok: every tick matched and the log is complete.
        ticks: tick lines checked.
        hashed: tick lines that carried a hash.
        truncated: the last line was cut.
        complete: a footer is present and its tick count matches the tick lines.
        mismatch: the first difference (``None`` when ``ok``).
        notes: other remarks (e.g. ticks without a hash in an old log).
        chain: the hash chain's state: ``verified``, ``unchained`` (format 1, or
            stripped) or ``broken``; ``ok`` needs ``verified``.
        replays: the re-simulation matched every re-derived field and the log is
            complete (whatever the chain says).
    """

    path: str
    ok: bool
    ticks: int
    hashed: int
    truncated: bool
    complete: bool
    mismatch: Mismatch | None = None
    notes: tuple[str, ...] = ()
    chain: str = "unchained"
    replays: bool = False

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict."""
        return {
            "path": self.path,
            "ok": self.ok,
            "replays": self.replays,
            "chain": self.chain,
            "ticks": self.ticks,
            "hashed": self.hashed,
            "truncated": self.truncated,
            "complete": self.complete,
            "mismatch": None
            if self.mismatch is None
            else {
                "tick": self.mismatch.tick,
                "line": self.mismatch.line,
                "what": self.mismatch.what,
                "message": self.mismatch.message,
            },
            "notes": list(self.notes),
        }


def log_overrides(header: Mapping[str, Any]) -> dict[str, str]:
    """The scenario parameter overrides a log was played with (header or its conditions)."""
    raw = header.get("overrides")
    if raw is None:
        raw = (header.get("conditions") or {}).get("overrides") or {}
    return {str(k): str(v) for k, v in dict(raw).items()}


def _line_numbers(contents: SessionLogContents) -> list[int]:
    """1-based line numbers of the tick records (the header is line 1)."""
    out = []
    for i, rec in enumerate(contents.records, start=2):
        if rec.get("kind") == "tick":
            out.append(i)
    return out


def load_world_for(
    contents: SessionLogContents, scenario_path: str | None = None, cache: dict[Any, Any] | None = None
) -> tuple[Scenario, World]:
    """Rebuild the scenario and a fresh World exactly as the log's header describes.

    Args:
        contents: a log read with :func:`read_log`.
        scenario_path: a scenario file to use instead of the header's scenario name.
        cache: loaded scenarios by (name, overrides), shared across calls (one analysis).

    Returns:
        ``(scenario, world)``.

    Raises:
        ReplayError: if the log has no header, the scenario cannot be loaded, it has no
            world, or its content hash differs from the header's.
    """
    header = contents.header
    if header is None:
        raise ReplayError(contents.path, "the log has no header")
    name = scenario_path or header.get("scenario")
    if not name:
        raise ReplayError(contents.path, "header field 'scenario' is missing")
    overrides = log_overrides(header)
    key = (str(name), tuple(sorted(overrides.items())))
    try:
        sc = cache[key] if cache is not None and key in cache else load_scenario(str(name), overrides)
    except ScenarioError as exc:
        raise ReplayError(contents.path, f"cannot load scenario {name!r} with overrides {overrides}: {exc}") from None
    if cache is not None:
        cache[key] = sc
    want = header.get("content_hash")
    if want and sc.content_hash != want:
        raise ReplayError(
            contents.path,
            f"scenario mismatch: the log was played with {header.get('scenario')!r} content hash {want}, "
            f"but {name!r} now has content hash {sc.content_hash} (the scenario file changed; pass the "
            "original file with --scenario)",
        )
    if sc.world is None:
        raise ReplayError(contents.path, f"scenario {sc.name!r} has no world section")
    seed = header.get("seed")
    if not isinstance(seed, int):
        raise ReplayError(contents.path, f"header field 'seed' must be an integer, got {seed!r}")
    world = World(sc.world, seed)
    placements = header.get("placements")
    if placements:  # a town occurrence starts where its people stood, with their quests' intentions
        try:
            world.place(
                {str(s): (int(c[0]), int(c[1])) for s, c in dict(placements).items()},
                intentions={str(s): str(v) for s, v in dict(header.get("intentions") or {}).items()},
            )
        except (ValueError, TypeError, IndexError, KeyError) as exc:
            raise ReplayError(contents.path, f"header field 'placements' cannot be applied: {exc}") from None
    return sc, world


def _metrics_differ(logged: Any, resim: Any, path: str = "") -> str | None:
    if isinstance(logged, Mapping) and isinstance(resim, Mapping):
        for k in logged:
            if k not in resim:
                return f"{path}{k} is not in the re-simulated metrics"
            d = _metrics_differ(logged[k], resim[k], f"{path}{k}.")
            if d:
                return d
        return None
    if isinstance(logged, float | int) and isinstance(resim, float | int) and not isinstance(logged, bool):
        if math.isclose(float(logged), float(resim), rel_tol=_TOL, abs_tol=_TOL):
            return None
        return f"{path.rstrip('.')}: logged {logged}, re-simulated {resim}"
    if logged != resim:
        return f"{path.rstrip('.')}: logged {logged!r}, re-simulated {resim!r}"
    return None


def _plain(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples as lists, keys as strings)."""
    return json.loads(json.dumps(value, separators=(",", ":"), ensure_ascii=False, allow_nan=False))


def _tick_differs(rec: Mapping[str, Any], world: Any, events: list[Any]) -> tuple[str, str] | None:
    """The first re-derivable field of a tick line that differs from the re-simulation: ``(what, message)``."""
    snap = world.snapshot()
    if "positions" in rec:
        want = {e["id"]: e["pos"] for e in snap.get("entities", [])}
        if _plain(rec["positions"]) != _plain(want):
            return "positions", f"logged positions {rec['positions']}, re-simulated {want}"
    if "objects" in rec and _plain(rec["objects"]) != _plain(snap.get("objects", [])):
        return "objects", "the logged objects differ from the re-simulated ones"
    if "events" in rec:
        got = _plain([e.to_dict() if hasattr(e, "to_dict") else e for e in events])
        if _plain(rec["events"]) != got:
            return "events", f"logged events {rec['events']}, re-simulated {got}"
    return None


def verify_log(
    path: str | Path, *, scenario_path: str | None = None, cache: dict[Any, Any] | None = None
) -> VerifyReport:
    """Re-simulate a log, compare every re-derivable field, and check its hash chain.

    Args:
        path: the ``.jsonl`` log.
        scenario_path: a scenario file to use instead of the header's scenario name.
        cache: loaded scenarios shared across calls (see :func:`load_world_for`).

    Returns:
        The report: ``ok`` only if every tick's hash, positions, objects and events
        matched, the tick numbers follow on, the log is complete (footer present, tick
        count as the footer says, last line not cut), the footer's outcome and metrics
        equal the re-simulated ones, and the hash chain is present and holds.

    Raises:
        ReplayError: if the log has no header or its scenario cannot be loaded or
            differs from the logged content hash.
        LogError: if a line other than a cut last line is not a JSON object.
        OSError: if the file cannot be read.
    """
    contents = read_log(path)
    _sc, world = load_world_for(contents, scenario_path, cache)
    header = contents.header or {}
    ticks = contents.ticks
    lines = _line_numbers(contents)
    notes: list[str] = []
    hashed = 0
    chain = contents.chain

    def report(m: Mismatch | None, complete: bool) -> VerifyReport:
        replays = m is None and complete
        if replays and not chain.ok:
            m = Mismatch(0, chain.line, "chain", chain.message)
        if chain.state == "unchained":
            notes.append(
                "not tamper-evident: the log has no hash chain (written before format 2, or the chain was "
                "stripped); only the re-simulated fields were checked"
            )
        elif chain.state == "broken" and m is not None and m.what != "chain":
            notes.append(f"the hash chain is broken too: {chain.message}")
        return VerifyReport(
            str(path),
            replays and chain.ok,
            len(ticks),
            hashed,
            contents.truncated,
            complete,
            m,
            tuple(notes),
            chain.state,
            replays,
        )

    h0 = header.get("hash")
    if h0 is not None:
        got = world.trajectory_hash()
        if got != h0:
            return report(Mismatch(0, 1, "hash", f"initial state differs: header hash {h0}, re-simulated {got}"), False)
    for rec, lineno in zip(ticks, lines, strict=True):
        tick = rec.get("tick")
        want_tick = int(world.tick) + 1
        if tick != want_tick:
            return report(
                Mismatch(want_tick, lineno, "tick", f"expected tick {want_tick}, the log has {tick!r}"), False
            )
        if world.done:
            return report(
                Mismatch(tick, lineno, "tick", f"the world ended at tick {world.tick}, the log goes on"), False
            )
        for c in rec.get("chat") or ():
            sender = c.get("from") if isinstance(c, Mapping) else None
            if sender:
                with contextlib.suppress(WorldError, ValueError):  # the live world refused it too
                    (world.emote if c.get("kind") == "emote" else world.say)(sender, str(c.get("text", "")))
        actions = rec.get("actions")
        if not isinstance(actions, Mapping):
            return report(Mismatch(tick, lineno, "action", "tick line has no 'actions' object"), False)
        try:
            events = world.step(dict(actions))
        except (WorldError, ValueError, TypeError) as exc:
            return report(Mismatch(tick, lineno, "action", f"the logged actions are not valid: {exc}"), False)
        want = rec.get("hash")
        if want is not None:
            hashed += 1
            got = world.trajectory_hash()
            if got != want:
                return report(
                    Mismatch(
                        tick, lineno, "hash", f"state after tick {tick} differs: logged {want}, re-simulated {got}"
                    ),
                    False,
                )
        diff = _tick_differs(rec, world, events)
        if diff is not None:
            return report(Mismatch(tick, lineno, diff[0], f"tick {tick}: {diff[1]}"), False)
    if hashed < len(ticks):
        notes.append(f"{len(ticks) - hashed} of {len(ticks)} tick lines carry no hash (only actions were replayed)")
    footer = contents.footer
    last = int(world.tick)
    if contents.truncated or footer is None:
        why = "its last line is cut" if contents.truncated else "it has no footer"
        return report(
            Mismatch(last + 1, len(contents.records) + 2, "missing", f"the log is incomplete: {why} after tick {last}"),
            False,
        )
    footer_line = len(contents.records) + 1
    if footer.get("ticks") is not None and footer["ticks"] != last:
        return report(
            Mismatch(
                last + 1,
                footer_line,
                "missing",
                f"the footer says {footer['ticks']} ticks but the log has tick lines up to {last}",
            ),
            False,
        )
    try:
        resim = {"metrics": _plain(json_safe(world.metrics())), "outcome": _plain(json_safe(world.outcome()))}
    except Exception as exc:  # the live world failed the same way: its footer says so
        resim = {"metrics": {"error": str(exc)}, "outcome": None}
    for key in ("metrics", "outcome"):
        if key not in footer:
            continue
        logged = _plain(footer[key])
        diff_f = _metrics_differ(logged, resim[key])
        if diff_f is None and (extra := _metrics_differ(resim[key], logged)) is not None:
            diff_f = f"the log lacks what re-simulation gives ({extra})"
        if diff_f is None and type(logged) is not type(resim[key]):
            diff_f = f"logged {logged!r}, re-simulated {resim[key]!r}"
        if diff_f:
            return report(Mismatch(last, footer_line, key, f"footer {key} differ: {diff_f}"), False)
    return report(None, True)


@dataclass(frozen=True, slots=True)
class TownVerifyReport:
    """The result of checking one town log and the occurrence logs it names.

    Attributes:
        path: the town log.
        ok: its hash chain holds, it has its footer, its last line is whole, and every
            occurrence log it names exists and verifies (:func:`verify_log`).
        chain: the town log's chain state (``verified``, ``unchained``, ``broken``).
        complete: the footer is present.
        truncated: the last line was cut.
        frames: ``positions`` lines (the frames a playback shows).
        events: ``event`` lines.
        occurrences: the report of each occurrence log, in the order they ended.
        problems: what is wrong, one sentence each (empty when ``ok``).
    """

    path: str
    ok: bool
    chain: str
    complete: bool
    truncated: bool
    frames: int
    events: int
    occurrences: tuple[VerifyReport, ...] = ()
    problems: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (the occurrences' reports as :meth:`VerifyReport.to_dict`)."""
        return {
            "path": self.path,
            "ok": self.ok,
            "chain": self.chain,
            "complete": self.complete,
            "truncated": self.truncated,
            "frames": self.frames,
            "events": self.events,
            "occurrences": [r.to_dict() for r in self.occurrences],
            "problems": list(self.problems),
        }


def verify_town_log(path: str | Path) -> TownVerifyReport:
    """Check a town log's chain and records, and re-simulate every occurrence log it names.

    Args:
        path: ``town.jsonl`` of a town run (the occurrence logs sit beside it).

    Returns:
        The report (a broken chain, a missing footer or an occurrence log that is missing
        or does not verify are ``problems``, not exceptions).

    Raises:
        LogError: if it is not a town log or a record is malformed (naming the line).
        OSError: if it cannot be read.
    """
    from game_server.town.town_log import read_town_log

    town = read_town_log(path)
    raw = town.raw
    problems = []
    if not raw.chain.ok:
        problems.append(f"the town log's hash chain is {raw.chain.state}: {raw.chain.message}")
    if raw.footer is None:
        problems.append("the town log has no footer (the server did not shut down cleanly)")
    if raw.truncated:
        problems.append("the town log's last line was cut")
    reports = []
    cache: dict[Any, Any] = {}
    for occ in town.occurrence_logs:
        if not occ.is_file():
            problems.append(f"occurrence log {occ.name} is missing")
            continue
        try:
            rep = verify_log(occ, cache=cache)
        except (ReplayError, ValueError) as exc:
            problems.append(f"occurrence log {occ.name} cannot be replayed: {exc}")
            continue
        reports.append(rep)
        if not rep.ok:
            m = rep.mismatch
            problems.append(f"occurrence log {occ.name} does not verify: {m.message if m else 'incomplete'}")
    return TownVerifyReport(
        str(path),
        not problems,
        raw.chain.state,
        raw.footer is not None,
        raw.truncated,
        len(town.positions),
        len(town.events),
        tuple(reports),
        tuple(problems),
    )
