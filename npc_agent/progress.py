"""One progress line on stderr, as terminals and log files each want it.

On a terminal the line is rewritten in place (``\\r``); into a file or a pipe (CI logs,
``2> run.log``) each update is a whole line of its own, at most one every few seconds,
so the file holds readable lines rather than one line of carriage returns. The
solver's and verifier's progress (``comity verify``, preparing an NPC) and the arena's
episode bar all print through :class:`ProgressLine`.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressLine"]


class ProgressLine:
    """A progress line that is rewritten on a terminal and appended to in a file.

    Args:
        prefix: put before every message (``"solving elevator"`` -> ``"solving elevator: ..."``).
        stream: where to write (default ``sys.stderr`` at call time).
        interval: seconds between updates on a terminal.
        file_interval: seconds between updates into a file or pipe.
        enabled: ``False`` writes nothing (``--quiet``).
        width: the terminal line is cut and padded to this many columns.
    """

    def __init__(
        self,
        prefix: str = "",
        *,
        stream: TextIO | None = None,
        interval: float = 0.0,
        file_interval: float = 5.0,
        enabled: bool = True,
        width: int = 100,
    ) -> None:
        self.prefix = prefix
        self._stream = stream
        self.interval = interval
        self.file_interval = file_interval
        self.enabled = enabled
        self.width = width
        self.shown = False  # something was written since the last end()
        self._open = False  # a terminal line waits for its newline
        self._last = -float("inf")

    @property
    def stream(self) -> TextIO:
        """The stream written to."""
        return self._stream if self._stream is not None else sys.stderr

    def _tty(self) -> bool:
        try:
            return bool(self.stream.isatty())
        except (AttributeError, ValueError):
            return False

    def __call__(self, msg: str, *, force: bool = False) -> None:
        """Show ``msg`` (unless the last update was too recent and ``force`` is not set)."""
        if not self.enabled:
            return
        tty = self._tty()
        now = time.monotonic()
        if not force and now - self._last < (self.interval if tty else self.file_interval):
            return
        self._last = now
        text = f"{self.prefix}: {msg}" if self.prefix else msg
        if tty:
            self.stream.write("\r" + text[: self.width].ljust(self.width))
            self._open = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self.shown = True

    def end(self) -> None:
        """Close the line (a newline on a terminal, if one is open); the next update starts afresh."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
        self._open = False
        self.shown = False
        self._last = -float("inf")
