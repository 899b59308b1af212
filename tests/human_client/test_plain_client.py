"""``comity client --plain`` over a real server: commands on stdin, state lines out, answers sent."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from linedriver import LineDriver

from game_server.session_log import read_log

TIMEOUT = 20.0


def test_plain_mode_moves_talks_and_answers_from_stdin(tmp_path: Path) -> None:
    from comity.commands.play import LocalServer
    from comity.commands.serve import build_server

    server = build_server(
        port=0,
        log_dir=str(tmp_path),
        tick_hz=20,
        max_ticks=60,
        questionnaire_timeout_s=TIMEOUT,
        overrides={"door_time": "25 s"},
    )
    local = LocalServer(server)
    port = local.start()
    driver = LineDriver(
        [sys.executable, "-m", "comity", "client", f"ws://127.0.0.1:{port}", "--plain", "--name", "sr"], TIMEOUT
    )
    proc, wait_for, type_line = driver.proc, driver.wait_for, driver.type_line

    try:
        wait_for("joined instance i1 of elevator as player_0")
        first = wait_for("you player_0 at (2, 1)")
        type_line("south")
        moved = wait_for("you player_0 at (2, 2)")
        assert first != moved
        type_line("say hello there")
        wait_for("sr: hello there")
        type_line("help")
        wait_for("e is interact, not east")
        wait_for("On the map")
        wait_for("  R  Robot (the NPC)")
        wait_for("What you were asked")
        wait_for("Why it ended")
        wait_for("Question 1 of 5")
        typed = wait_for("Type a number from")
        assert "left/right" not in typed
        for i in range(5):
            type_line("x" if i == 0 else "2")
            if i == 0:
                wait_for("please type a number")
                type_line("2")
        proc.wait(TIMEOUT)
        assert proc.returncode == 0
    finally:
        proc.kill()
        local.stop()
    (log_path,) = tmp_path.glob("*.jsonl")
    log = read_log(log_path)
    assert [a["value"] for a in log.answers] == [2] * 5


def _cpu_seconds(argv: list[str], stdin: int) -> tuple[int, float, float]:
    """Run ``argv`` to its end; its exit code, wall seconds and CPU seconds (user + system)."""
    start = time.monotonic()
    proc = subprocess.Popen(argv, stdin=stdin, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, time.monotonic() - start, usage.ru_utime + usage.ru_stime


def test_plain_mode_at_the_end_of_its_input_waits_without_spinning(tmp_path: Path) -> None:
    """stdin at EOF from the start: the client plays the episode out idle, then leaves."""
    from comity.commands.play import LocalServer
    from comity.commands.serve import build_server

    server = build_server(port=0, log_dir=str(tmp_path), tick_hz=4, questionnaire="", overrides={"door_time": "5 s"})
    local = LocalServer(server)
    port = local.start()
    argv = [sys.executable, "-m", "comity", "client", f"ws://127.0.0.1:{port}", "--plain", "--name", "eof"]
    try:
        code, wall, cpu = _cpu_seconds(argv, subprocess.DEVNULL)
    finally:
        local.stop()
    assert code == 0
    assert wall > 4.5  # it stayed for the episode (5 s of world time at 4 Hz)...
    # ...without spinning on the closed input: starting Python and the client takes ~0.3 s
    # of CPU; the spinning client took 1.1 s over a 4 s episode on a loaded 2-core machine
    assert cpu < 0.8, f"{cpu:.2f} s of CPU over {wall:.1f} s"
