"""The curses client in a town (``comity serve --town``), driven in a real terminal (tmux) at 80x24 and 120x40.

The viewport follows the player on the large map, the panel names the place, the
encounter and who is near (another person joined with a real websocket client),
local chat goes both ways, and ``x`` looks around.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import shutil
import sys
import time
from pathlib import Path

import pytest
from test_tmux_client import _has, _kill, _tmux, _wait_for
from websockets.sync.client import connect

pytestmark = [
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed"),
    pytest.mark.usefixtures("town_plans"),  # the NPCs' plans are solved before the server starts
]


def _start_town(tmp_path: Path):
    from comity.commands._town_serve import build_town_server
    from comity.commands.play import LocalServer
    from tests.conftest import quick_town_kinds

    server = build_town_server(
        port=0, log_dir=str(tmp_path), tick_hz=10.0, limits={"hello_rate": 0}, kinds=quick_town_kinds()
    )
    local = LocalServer(server)
    return server, local, local.start()


def _at(lines: list[str]) -> tuple[int, int] | None:
    for y, line in enumerate(lines):
        x = line.find("@")
        if x >= 0:
            return x, y
    return None


@pytest.mark.parametrize("cols,rows", [(80, 24), (120, 40)])
def test_the_town_client_follows_the_player_shows_who_is_near_chats_and_looks(tmp_path: Path, cols, rows) -> None:
    server, local, port = _start_town(tmp_path)
    session = f"comity-town-{port}"
    cmd = f"{sys.executable} -m comity client ws://127.0.0.1:{port} --name tmuxer; echo CLIENT-EXITED $?; sleep 30"
    _tmux("new-session", "-d", "-s", session, "-x", str(cols), "-y", str(rows), cmd)
    stack = contextlib.ExitStack()
    try:
        lines = _wait_for(session, lambda s: _at(s) is not None and _has("harbour - ground (14,20)")(s), "the town")
        assert all(len(x) <= cols for x in lines) and len(lines) <= rows
        assert _has("Zone: the streets")(lines) and _has("Near:")(lines)  # the town's NPCs may be passing by
        map_width = max(len(x.split(" harbour")[0].rstrip()) for x in lines[:3])
        assert map_width >= (61 if cols >= 120 else 50)
        start = _at(lines)
        _tmux("send-keys", "-t", session, "Up")
        lines = _wait_for(session, _has("harbour - ground (14,19)"), "a move north")
        assert _at(lines) is not None  # the viewport keeps the player on screen
        bob = stack.enter_context(connect(f"ws://127.0.0.1:{port}"))
        bob.send(json.dumps({"type": "hello", "name": "bob"}))
        lines = _wait_for(session, _has("P bob - 1 south"), "bob in the panel")
        me = _at(lines)
        assert start is not None and me is not None and lines[me[1] + 1][me[0]] == "P"  # bob drawn below us
        bob.send(json.dumps({"type": "say", "text": "hi there"}))
        _wait_for(session, _has("bob: hi there"), "bob's chat")
        _tmux("send-keys", "-t", session, "t")
        _tmux("send-keys", "-t", session, "-l", "morning bob")
        _tmux("send-keys", "-t", session, "Enter")
        _wait_for(session, _has("tmuxer: morning bob"), "our own chat")
        deadline = time.monotonic() + 10
        heard = False
        while time.monotonic() < deadline and not heard:
            msg = json.loads(bob.recv(timeout=10))
            heard = msg["type"] == "chat" and msg["text"] == "morning bob"
        assert heard, "bob did not hear it"
        _tmux("send-keys", "-t", session, "x")
        lines = _wait_for(session, _has("[look] harbour, ground: the streets"), "the look")
        assert _has("Here: bob (a person), 1 south")(lines)
        _tmux("send-keys", "-t", session, "q")
        _wait_for(session, _has("CLIENT-EXITED 0"), "the client to exit")
    finally:
        stack.close()
        _kill(session)
        local.stop()
    town_log = next(tmp_path.glob("town-harbour-*/town.jsonl"))
    said = [json.loads(x) for x in town_log.read_text().splitlines() if '"kind":"chat"' in x]
    assert [c["text"] for c in said] == ["hi there", "morning bob"]


def test_comity_play_town_starts_a_local_town_and_the_client_in_it(tmp_path: Path) -> None:
    # the user's way in: one command, a local town with its NPCs, the client at 80x24; q ends both
    session = f"comity-play-town-{time.monotonic_ns()}"
    logs = tmp_path / "logs"
    from tests.conftest import quick_town_kinds

    kinds = ",".join(f"{n}={k}" for n, k in quick_town_kinds().items())  # the session's solved plans (town_plans)
    cache = shlex.quote(os.environ["COMITY_CACHE"])  # tmux runs the command in its own server's environment
    play = (
        f"COMITY_CACHE={cache} {sys.executable} -m comity play --town --name tess --log-dir {logs} --npc-kinds {kinds}"
    )
    cmd = f"{play}; echo PLAY-EXITED $?; sleep 30"
    _tmux("new-session", "-d", "-s", session, "-x", "80", "-y", "24", cmd)
    try:
        lines = _wait_for(session, _has("harbour - ground"), "the town")
        assert _at(lines) is not None and _has("Quest:")(lines)  # you, on the map, with a quest
        _tmux("send-keys", "-t", session, "Down")
        _wait_for(session, lambda s: _has("harbour - ground")(s) and not _has("(14,20)")(s), "a move")
        _tmux("send-keys", "-t", session, "q")
        _wait_for(session, _has("PLAY-EXITED 0"), "comity play to exit")
    finally:
        _kill(session)
    from game_server.town.town_log import read_town_log
    from scenarios.town import load_town

    town = read_town_log(next(logs.glob("town-harbour-*/town.jsonl")))
    joined = [e["event"] for e in town.events if e["event"]["type"] == "joined" and e["event"]["role"] == "person"]
    npcs = set(load_town("harbour").npcs)  # the town's own (the stroller is a scripted person)
    assert [e["person"] for e in joined if e["person"] not in npcs] == ["p1"]  # tess
    assert town.raw.chain.ok and town.raw.footer is not None  # the local town was shut down, its log closed
