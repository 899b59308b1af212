"""The curses client driven in a real terminal (tmux): the avatar moves, the door's
countdown shows, the last frame and an account of the episode come before the
questionnaire (the server logs the answers); the screen uses the terminal's real
width; the help's legend names the glyphs the map draws; q leaves a connection
that never opens."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from game_server.session_log import read_log

TIMEOUT = 20.0
pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


def _tmux(*args: str) -> str:
    return subprocess.run(["tmux", *args], check=True, capture_output=True, text=True).stdout


def _screen(session: str) -> list[str]:
    return _tmux("capture-pane", "-p", "-t", session).splitlines()


def _wait_for(session: str, pred, what: str) -> list[str]:
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        lines = _screen(session)
        if pred(lines):
            return lines
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}; screen:\n" + "\n".join(_screen(session)))


def _at(lines: list[str]) -> tuple[int, int] | None:
    for y, line in enumerate(lines[:12]):
        x = line.find("@")
        if x >= 0:
            return x, y
    return None


def _start(tmp_path: Path, **kw):
    from comity.commands.play import LocalServer
    from comity.commands.serve import build_server

    server = build_server(port=0, log_dir=str(tmp_path), questionnaire_timeout_s=TIMEOUT, **kw)
    local = LocalServer(server)
    return local, local.start()


def _client(session: str, url: str, cols: int, rows: int) -> None:
    cmd = f"{sys.executable} -m comity client {url} --name tmuxer; echo CLIENT-EXITED $?; sleep 30"
    _tmux("new-session", "-d", "-s", session, "-x", str(cols), "-y", str(rows), cmd)


def _kill(session: str) -> None:
    subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)


def _has(text: str):
    return lambda lines: any(text in x for x in lines)


def test_in_80x24_the_avatar_moves_the_door_counts_down_and_the_end_is_accounted_for(tmp_path: Path) -> None:
    # 10 ticks a second: the door (10 s of world time at the elevator's 4 Hz) closes after 4 s
    local, port = _start(tmp_path, tick_hz=10, overrides={"door_time": "10 s"})
    session = f"comity-test-{port}"
    _client(session, f"ws://127.0.0.1:{port}", 80, 24)
    try:
        lines = _wait_for(session, lambda s: _at(s) is not None and _has("joined")(s), "the map")
        assert all(len(x) <= 80 for x in lines)
        _wait_for(session, _has("lift_door: open ("), "the door's countdown")
        start = _at(lines)
        moved = None
        for key in ("Left", "Right", "Up", "Down", "a", "d"):
            _tmux("send-keys", "-t", session, key)
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline and moved is None:
                pos = _at(_screen(session))
                if pos is not None and pos != start:
                    moved = pos
                time.sleep(0.05)
            if moved:
                break
        assert moved is not None and moved != start, "the avatar never moved"
        final = _wait_for(session, _has("Episode over:"), "the final frame")
        assert _has("lift door closed")(final), final
        assert _has("lift_door: closed")(final) and any("####+####" in x for x in final), "the door is not shown shut"
        _tmux("send-keys", "-t", session, "Enter")
        account = _wait_for(session, _has("Why it ended"), "the account of the episode")
        for part in ("What you were asked", "What happened", "What the NPC did", "Robot", "lift door closed"):
            assert _has(part)(account), (part, account)
        _tmux("send-keys", "-t", session, "Enter")
        for i in range(5):
            _wait_for(session, _has(f"Question {i + 1} of"), f"question {i + 1}")
            _tmux("send-keys", "-t", session, "4", "Enter")
        _wait_for(session, _has("Thank you"), "the thank-you screen")
        _tmux("send-keys", "-t", session, "q")
        _wait_for(session, _has("CLIENT-EXITED 0"), "the client to exit")
    finally:
        _kill(session)
        local.stop()
    (log_path,) = tmp_path.glob("*.jsonl")
    log = read_log(log_path)
    assert [a["value"] for a in log.answers] == [4] * 5
    assert log.footer is not None and log.footer["reason"] == "answered"


def test_a_wide_terminal_shows_the_whole_quest_and_the_legend_names_what_the_map_draws(tmp_path: Path) -> None:
    local, port = _start(
        tmp_path, scenario="narrow_bridge", tick_hz=1, overrides={"p_cross": "0"}, start_on_action=True
    )
    session = f"comity-test-{port}"
    _client(session, f"ws://127.0.0.1:{port}", 120, 30)
    try:
        quest = "Cross to the west bank before the gate closes; let the robot cross first"
        lines = _wait_for(session, _has("joined"), "the map")
        lines = _wait_for(session, _has(quest), "the whole quest on one line")
        assert max(len(x.rstrip()) for x in lines) > 80
        _tmux("send-keys", "-t", session, "?")
        legend = _wait_for(session, _has("On the map"), "the help")
        text = "\n".join(legend)
        for glyph, what in (("@", "you"), ("R", "Robot (the NPC)"), ("~", "water"), ("=", "bridge"), ("#", "wall")):
            assert f"  {glyph}  {what}" in text, (glyph, text)
        assert "'  gate: gate open" in text
        assert "N the NPC" not in text and "+ door" not in text
        _tmux("send-keys", "-t", session, "x")
        _wait_for(session, _has(quest), "the map again")
        _tmux("send-keys", "-t", session, "q")
        _wait_for(session, _has("CLIENT-EXITED 0"), "the client to exit")
    finally:
        _kill(session)
        local.stop()


def test_q_leaves_a_connection_that_never_opens(tmp_path: Path) -> None:
    silent = socket.socket()  # accepts TCP connections but never answers the websocket handshake
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    port = silent.getsockname()[1]
    session = f"comity-test-silent-{port}"
    _client(session, f"ws://127.0.0.1:{port}", 80, 24)
    try:
        _wait_for(session, _has("connecting"), "the connecting screen")
        sent = time.monotonic()
        _tmux("send-keys", "-t", session, "q")
        _wait_for(session, _has("CLIENT-EXITED 0"), "the client to exit")
        assert time.monotonic() - sent < 3.0  # not the 5 s handshake timeout times three tries
    finally:
        _kill(session)
        silent.close()
