"""Session logs: one JSON Lines file per episode, written as it happens.

A log is a sequence of JSON objects, one a line, each with a ``"kind"``:

``header``   first line: format version, scenario name and content hash, seed,
             conditions (NPC kind, tick rate, ...), software versions, seats with
             pseudonymous participant ids (never IP addresses), start time
``tick``     one a tick: actions, positions, objects, events, chat, and ``beliefs``
             (the NPC's posterior over each intention, or ``null`` without one)
``seat``     a seat changed hands (a person joined, left, took the NPC's seat)
``answer``   one questionnaire answer
``footer``   last line: outcome, metrics, ticks, why it ended

The server writes the typed records below (:class:`HeaderRecord`, :class:`TickRecord`,
:class:`SeatRecord`, :class:`AnswerRecord`, :class:`FooterRecord`); :meth:`SessionLog.write`
also takes a plain dict with a ``"kind"`` (the arena and tests write those).

Rules: a file is created exclusively (never overwritten) under a unique name;
each line is written whole and flushed at once (``fsync_every=N`` adds an
``os.fsync`` every N lines), so a ``kill -9`` loses at most the line being
written. :func:`read_log` accepts a log whose last line is cut and says so.

Tamper evidence (format 2): every line ends with ``"chain":"<hex>"``, the SHA-256 of
the previous line's chain value (64 zeros before the header) followed by the line's
own bytes up to that field. :func:`read_log` recomputes the chain and reports it in
:attr:`SessionLogContents.chain`: ``verified``, ``unchained`` (a format 1 log, written
before the chain existed, or one whose chain was stripped: it replays but is not
tamper-evident) or ``broken`` (naming the first line that does not match). A cut last
line does not break the chain of the lines before it.

A write that fails (a full disk, a dead device) raises :class:`LogWriteError`; the
module-level :data:`os_write` is the one place bytes reach the file, so a test can
make it fail.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import os
import secrets
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal, TypeAlias

__all__ = [
    "CHAIN_ALG",
    "LOG_FORMAT",
    "AnswerRecord",
    "ChainStatus",
    "FooterRecord",
    "HeaderRecord",
    "LogError",
    "LogRecord",
    "LogWriteError",
    "SeatRecord",
    "SessionLog",
    "SessionLogContents",
    "TickRecord",
    "read_log",
    "software_versions",
    "unique_log_path",
]

#: Format version written in every header (1: no hash chain; 2: every line chained).
LOG_FORMAT: Final = 2
#: The chain's hash, named in the header's ``chain`` field.
CHAIN_ALG: Final = "sha256"
#: The chain value before the first line.
CHAIN_START: Final = "0" * 64
_CHAIN_KEY: Final = b',"chain":"'

#: Where every byte of a log is written: ``os_write(fd, data) -> bytes written``.
#: Tests replace it to simulate a full disk (``errno.ENOSPC``).
os_write: Callable[[int, bytes | memoryview], int] = os.write


class LogWriteError(OSError):
    """A session log line could not be written (disk full, device gone, ...).

    Attributes:
        path: the log file.
    """

    def __init__(self, path: str, exc: OSError) -> None:
        self.path = path
        super().__init__(exc.errno, f"cannot write session log {path}: {exc.strerror or exc}")


class LogError(ValueError):
    """A session log cannot be read: a line (other than a cut last line) is not a JSON object.

    Attributes:
        file: the path read.
        line: 1-based line number.
        message: what was wrong.
    """

    def __init__(self, file: str, line: int, message: str) -> None:
        self.file = file
        self.line = line
        self.message = message
        super().__init__(f"{file}:{line}: {message}")


@functools.cache
def software_versions() -> dict[str, str]:
    """Versions of Python, comity, websockets and numpy, for log headers (looked up once)."""
    import platform

    out = {"python": platform.python_version()}
    for name in ("comity", "websockets", "numpy"):
        try:
            from importlib.metadata import version

            out[name] = version(name)
        except Exception:  # not installed as a distribution
            out[name] = "unknown"
    return out


def unique_log_path(log_dir: str | os.PathLike[str], scenario: str, instance: str) -> Path:
    """A fresh file name under ``log_dir``: ``<scenario>-<UTC time>-<instance>-<random>.jsonl``.

    Args:
        log_dir: the directory (created if missing).
        scenario: the scenario name.
        instance: the instance id.

    Returns:
        A path that did not exist when chosen (creation is still exclusive).
    """
    d = Path(log_dir)
    d.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in scenario) or "scenario"
    return d / f"{safe}-{stamp}-{instance}-{secrets.token_hex(3)}.jsonl"


# ---------------------------------------------------------------- typed records


@dataclass(frozen=True, slots=True)
class HeaderRecord:
    """The first line: what was played, with what, by whom (pseudonymously).

    Attributes:
        scenario: scenario name.
        content_hash: the scenario's content hash.
        seed: the world seed.
        instance: the instance id.
        tick_hz: ticks a second.
        conditions: study conditions (NPC kind, overrides, ...).
        versions: software versions.
        seats: agent id -> ``{role, kind, participant, controller}``.
        questionnaire: the items asked at the end.
        map: the map rows.
        hash: the world's trajectory hash before the first tick.
    """

    scenario: str
    content_hash: str
    seed: int
    instance: str
    tick_hz: float
    conditions: Mapping[str, Any]
    versions: Mapping[str, str]
    seats: Mapping[str, Mapping[str, Any]]
    questionnaire: tuple[Mapping[str, Any], ...]
    map: tuple[str, ...]
    hash: str
    kind: Literal["header"] = "header"


@dataclass(frozen=True, slots=True)
class TickRecord:
    """One tick: what was done and what came of it.

    Attributes:
        tick: the world tick after the step.
        time: the server's wall-clock time of the tick.
        late_ms: how late the tick started.
        actions: agent id -> action applied.
        positions: agent id -> ``[x, y]``.
        objects: the objects' dicts.
        events: the tick's events.
        chat: lines said before the step (``from``, ``kind``, ``text``).
        hash: the world's trajectory hash after the step.
        beliefs: NPC id -> its belief, or ``None``.
    """

    tick: int
    time: float
    late_ms: float
    actions: Mapping[str, str]
    positions: Mapping[str, Any]
    objects: list[Any]
    events: list[Any]
    chat: list[Mapping[str, Any]]
    hash: str
    beliefs: Mapping[str, Any] | None
    kind: Literal["tick"] = "tick"


@dataclass(frozen=True, slots=True)
class SeatRecord:
    """A seat changed hands (``join``, ``rejoin``, ``drop``, ``bye``, ``expired``), or its
    local controller drew a person type (``person_type``).

    ``controller`` is ``client`` (``client:KIND`` when the client's hello named its
    controller), ``local`` or ``none``. ``person_type`` is the type a local scripted
    player of a population drew for this episode (``polite``, ``brisk`` of
    ``brisk_hesitant``...; the arena's ``people_types``), written with event
    ``person_type`` on the tick it first acts and again whenever a new local
    controller of the seat draws one; ``None`` on the other events.
    """

    tick: int
    seat: str
    event: str
    participant: str | None
    controller: str
    person_type: str | None = None
    kind: Literal["seat"] = "seat"


@dataclass(frozen=True, slots=True)
class AnswerRecord:
    """One questionnaire answer."""

    participant: str | None
    seat: str
    item: str
    value: int
    kind: Literal["answer"] = "answer"


@dataclass(frozen=True, slots=True)
class FooterRecord:
    """The last line: how the episode came out and why it ended."""

    outcome: Any
    metrics: Mapping[str, Any]
    ticks: int
    reason: str
    finished: bool
    timing: Mapping[str, Any]
    kind: Literal["footer"] = "footer"


LogRecord: TypeAlias = HeaderRecord | TickRecord | SeatRecord | AnswerRecord | FooterRecord


def record_dict(record: LogRecord | Mapping[str, Any]) -> dict[str, Any]:
    """The JSON object of a record: ``kind`` first, then its fields in declaration order."""
    if isinstance(record, Mapping):
        return dict(record)
    out: dict[str, Any] = {"kind": record.kind}
    for f in dataclasses.fields(record):
        if f.name != "kind":
            out[f.name] = getattr(record, f.name)
    return out


def _chain_next(prev: str, content: bytes) -> str:
    return hashlib.sha256(prev.encode() + content).hexdigest()


# ---------------------------------------------------------------- writer


class SessionLog:
    """Writer of one episode's log.

    Args:
        path: the file to create; it must not exist.
        fsync_every: call ``os.fsync`` every this many lines (0: never; flush only).

    Raises:
        FileExistsError: if ``path`` exists (logs are never overwritten).
        LogWriteError: if the file cannot be created (disk full, no permission, ...).
    """

    def __init__(self, path: str | os.PathLike[str], *, fsync_every: int = 0) -> None:
        self.path = Path(path)
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o644)
        except FileExistsError:
            raise
        except OSError as exc:
            raise LogWriteError(str(self.path), exc) from None
        self._fsync_every = fsync_every
        self._lines = 0
        self.chain = CHAIN_START
        self.closed = False
        self.has_footer = False

    @classmethod
    def create(
        cls, log_dir: str | os.PathLike[str], scenario: str, instance: str, *, fsync_every: int = 0
    ) -> SessionLog:
        """Create a log under a unique name in ``log_dir`` (retrying on a name clash).

        Raises:
            FileExistsError: if no free name was found in ten tries.
            LogWriteError: if the directory or the file cannot be created.
        """
        for _ in range(10):
            try:
                return cls(unique_log_path(log_dir, scenario, instance), fsync_every=fsync_every)
            except FileExistsError:
                continue
        raise FileExistsError(f"could not find a free log name in {log_dir}")

    def write(self, record: LogRecord | Mapping[str, Any]) -> None:
        """Append one line, chained to the one before (one ``os.write`` of the whole line, so it is never interleaved).

        Args:
            record: a typed record, or a JSON-serialisable mapping with a ``"kind"``
                (and no ``"chain"``, which the writer adds).

        Raises:
            ValueError: if the log is closed, or ``record`` is not JSON-serialisable.
            LogWriteError: if the line cannot be written; the log is then closed and
                writes nothing more (its last complete line still reads back).
        """
        if self.closed:
            raise ValueError(f"session log {self.path} is closed")
        obj = record_dict(record)
        if "chain" in obj:
            raise ValueError("a record must not carry its own 'chain' field")
        content = json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()
        chain = _chain_next(self.chain, content)
        data = content[:-1] + _CHAIN_KEY + chain.encode() + b'"}\n'
        view = memoryview(data)
        try:
            while view:
                n = os_write(self._fd, view)
                view = view[n:]
            self._lines += 1
            if self._fsync_every and self._lines % self._fsync_every == 0:
                os.fsync(self._fd)
        except OSError as exc:
            self._abandon()
            raise LogWriteError(str(self.path), exc) from None
        self.chain = chain

    def _abandon(self) -> None:
        """Close the file after a failed write, without writing again."""
        self.closed = True
        with contextlib.suppress(OSError):
            os.close(self._fd)

    def header(self, **fields: Any) -> None:
        """Write the header line (``kind``, ``format``, ``chain`` algorithm and the wall time are added).

        Raises:
            LogWriteError: as :meth:`write`.
        """
        self.write({"kind": "header", "format": LOG_FORMAT, "chain_alg": CHAIN_ALG, "started": time.time(), **fields})

    def write_header(self, record: HeaderRecord) -> None:
        """Write a typed header (as :meth:`header`).

        Raises:
            LogWriteError: as :meth:`write`.
        """
        fields = record_dict(record)
        del fields["kind"]
        self.header(**fields)

    def footer(self, **fields: Any) -> None:
        """Write the footer line and close the log (a second footer is ignored).

        Raises:
            LogWriteError: as :meth:`write`.
        """
        if self.has_footer or self.closed:
            return
        self.write({"kind": "footer", "ended": time.time(), **fields})
        self.has_footer = True
        self.close()

    def write_footer(self, record: FooterRecord) -> None:
        """Write a typed footer (as :meth:`footer`).

        Raises:
            LogWriteError: as :meth:`write`.
        """
        fields = record_dict(record)
        del fields["kind"]
        self.footer(**fields)

    def close(self) -> None:
        """Close the file (fsync first); closing twice is harmless.

        Raises:
            LogWriteError: if the final fsync fails (the file is closed all the same).
        """
        if self.closed:
            return
        self.closed = True
        try:
            os.fsync(self._fd)
        except OSError as exc:
            raise LogWriteError(str(self.path), exc) from None
        finally:
            os.close(self._fd)


# ---------------------------------------------------------------- reader


@dataclass(frozen=True, slots=True)
class ChainStatus:
    """Whether a log's hash chain holds.

    Attributes:
        state: ``verified`` (every complete line chained and matching), ``unchained``
            (no chain: a format 1 log or one with its chain stripped; it replays but is
            not tamper-evident) or ``broken``.
        line: the first line that does not match (0 unless ``broken``).
        message: a sentence saying what was found.
        head: the chain value of the last complete line (empty unless ``verified``).
    """

    state: Literal["verified", "unchained", "broken"]
    line: int = 0
    message: str = ""
    head: str = ""

    @property
    def ok(self) -> bool:
        """The chain is present and holds."""
        return self.state == "verified"


@dataclass(frozen=True, slots=True)
class SessionLogContents:
    """A log as read back.

    Attributes:
        path: the file.
        header: the header record (``None`` if the file had none).
        records: every record after the header, footer included, in file order.
        footer: the footer record (``None`` if the episode did not finish writing one).
        truncated: the last line was cut (no newline and not valid JSON) and was dropped.
        ticks: the tick records.
        answers: the answer records.
        chain: the hash chain's status.
    """

    path: str
    header: dict[str, Any] | None
    records: tuple[dict[str, Any], ...]
    footer: dict[str, Any] | None
    truncated: bool
    ticks: tuple[dict[str, Any], ...] = field(default=())
    answers: tuple[dict[str, Any], ...] = field(default=())
    chain: ChainStatus = field(default=ChainStatus("unchained", 0, "not checked"))


def _lines(path: Path) -> Iterator[tuple[int, bytes, bool]]:
    data = path.read_bytes()
    parts = data.split(b"\n")
    complete_last = data.endswith(b"\n")
    if complete_last:
        parts = parts[:-1]
    for i, raw in enumerate(parts, start=1):
        yield i, raw, (i == len(parts) and not complete_last)


class _ChainCheck:
    """Recomputes the chain line by line; the first failure sticks."""

    def __init__(self, chained: bool) -> None:
        self.chained = chained
        self.prev = CHAIN_START
        self.failed: ChainStatus | None = None

    def line(self, lineno: int, raw: bytes, obj: Mapping[str, Any]) -> None:
        if self.failed is not None:
            return
        has = "chain" in obj
        if not self.chained:
            if has:
                self.failed = ChainStatus(
                    "broken", lineno, f"line {lineno} carries a chain but the header declares none"
                )
            return
        value = obj.get("chain")
        cut = raw.rfind(_CHAIN_KEY)
        if not isinstance(value, str) or cut < 0 or raw[cut:] != _CHAIN_KEY + value.encode() + b'"}':
            self.failed = ChainStatus("broken", lineno, f"line {lineno} has no chain value at its end")
            return
        want = _chain_next(self.prev, raw[:cut] + b"}")
        if not secrets.compare_digest(want, value):
            self.failed = ChainStatus(
                "broken", lineno, f"line {lineno} was changed, removed or reordered (its chain value does not match)"
            )
            return
        self.prev = value

    def status(self) -> ChainStatus:
        if self.failed is not None:
            return self.failed
        if not self.chained:
            return ChainStatus("unchained", 0, "the log has no hash chain (format 1, or the chain was stripped)")
        return ChainStatus("verified", 0, "every line's chain value matches", self.prev)


def read_log(path: str | os.PathLike[str]) -> SessionLogContents:
    """Read a session log, accepting a last line cut by a crash, and check its hash chain.

    Args:
        path: the ``.jsonl`` file.

    Returns:
        The header, the records, the footer, whether the last line was cut and the
        chain's status (a broken chain is reported there, not raised).

    Raises:
        LogError: if a line other than a cut last line is not a JSON object with a
            ``"kind"``, or the first record is not a header.
        OSError: if the file cannot be read.
    """
    p = Path(path)
    header: dict[str, Any] | None = None
    records: list[dict[str, Any]] = []
    truncated = False
    check = _ChainCheck(False)
    for lineno, raw, is_cut in _lines(p):
        try:
            obj = json.loads(raw)
        except (ValueError, RecursionError) as exc:
            if is_cut:
                truncated = True
                break
            raise LogError(str(p), lineno, f"not valid JSON: {str(exc)[:80]}") from None
        if not isinstance(obj, dict) or not isinstance(obj.get("kind"), str):
            raise LogError(str(p), lineno, "each line must be a JSON object with a 'kind'")
        if lineno == 1:
            if obj["kind"] != "header":
                raise LogError(str(p), 1, f"the first line must be the header, got kind {obj['kind']!r}")
            header = obj
            fmt = obj.get("format")
            check = _ChainCheck(obj.get("chain_alg") is not None or (isinstance(fmt, int) and fmt >= 2))
            if check.chained and obj.get("chain_alg") != CHAIN_ALG:
                check.failed = ChainStatus("broken", 1, f"unknown chain algorithm {obj.get('chain_alg')!r}")
        else:
            records.append(obj)
        check.line(lineno, raw, obj)
    footer = records[-1] if records and records[-1]["kind"] == "footer" else None
    return SessionLogContents(
        str(p),
        header,
        tuple(records),
        footer,
        truncated,
        tuple(r for r in records if r["kind"] == "tick"),
        tuple(r for r in records if r["kind"] == "answer"),
        check.status(),
    )
