"""Which logs an analysis could not verify (re-simulation and hash chain).

Rules: every log ``comity analyze`` reads is verified with
:func:`game_server.replay.verify_log` (the world re-simulated from the logged
actions, the re-derivable fields compared, the hash chain checked). A log that
fails, cannot be re-simulated (its scenario is gone or changed) or has no hash
chain (format 1, or stripped) is still analysed, but named in the report's notes
with the reason, so an edited outcome never passes silently.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Unverified", "unverified_logs", "unverified_note"]


@dataclass(frozen=True, slots=True)
class Unverified:
    """One log that did not verify.

    Attributes:
        path: the log.
        reason: why, in a few words (``no hash chain``, ``footer outcome differ: ...``).
    """

    path: str
    reason: str


def unverified_logs(paths: Sequence[str | Path]) -> list[Unverified]:
    """Verify every log; those that do not verify, with the reason.

    Args:
        paths: the logs.

    Returns:
        The logs that did not verify, in the order given (empty when all did).
    """
    from game_server.replay import ReplayError, verify_log
    from game_server.session_log import LogError

    out: list[Unverified] = []
    cache: dict[object, object] = {}
    for p in paths:
        try:
            rep = verify_log(p, cache=cache)
        except (ReplayError, LogError) as exc:
            out.append(Unverified(str(p), f"cannot be re-simulated: {getattr(exc, 'message', exc)}"))
            continue
        except OSError as exc:
            out.append(Unverified(str(p), f"cannot be read: {exc}"))
            continue
        if rep.ok:
            continue
        if rep.replays and rep.chain == "unchained":
            why = "no hash chain (written before format 2, or stripped)"
        elif rep.mismatch is not None:
            m = rep.mismatch
            why = f"{m.what} at line {m.line}: {m.message}"
        else:
            why = "incomplete"
        out.append(Unverified(str(p), why))
    return out


def unverified_note(bad: Sequence[Unverified], total: int) -> str | None:
    """The report note naming the logs that did not verify (``None`` if every one did)."""
    if not bad:
        return None
    listed = "; ".join(f"{Path(u.path).name} ({u.reason[:160]})" for u in bad)
    return f"{len(bad)} of {total} logs could not be verified (their numbers are included): {listed}"
