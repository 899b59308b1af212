"""The progress line: rewritten in place on a terminal, whole lines into a file."""

from __future__ import annotations

import io

from npc_agent.progress import ProgressLine


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_into_a_file_every_update_is_a_line_without_carriage_returns() -> None:
    out = io.StringIO()
    line = ProgressLine("solving", stream=out, file_interval=0.0)
    line("1 s")
    line("2 s")
    line.end()
    assert "\r" not in out.getvalue()
    assert out.getvalue().splitlines() == ["solving: 1 s", "solving: 2 s"]


def test_into_a_file_updates_are_thinned_but_a_forced_one_shows() -> None:
    out = io.StringIO()
    line = ProgressLine(stream=out, file_interval=3600.0)
    for i in range(100):
        line(f"{i}")
    line("done", force=True)
    assert out.getvalue().splitlines() == ["0", "done"]


def test_on_a_terminal_the_line_is_rewritten_and_ended_once() -> None:
    out = _Tty()
    line = ProgressLine("x", stream=out, width=10)
    line("a")
    line("b")
    line.end()
    assert out.getvalue() == "\r" + "x: a".ljust(10) + "\r" + "x: b".ljust(10) + "\n"


def test_a_disabled_line_writes_nothing() -> None:
    out = _Tty()
    line = ProgressLine(stream=out, enabled=False)
    line("a", force=True)
    line.end()
    assert out.getvalue() == ""
