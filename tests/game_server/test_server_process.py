"""``comity serve`` in a subprocess: SIGTERM shuts down gracefully, SIGKILL loses at most a line."""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from serverkit import TIMEOUT, recv_until, run, send
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from game_server.session_log import read_log

ROOT = Path(__file__).resolve().parents[2]


def _serve(
    log_dir: Path, *extra: str, door_time: str = "25 s", env: dict[str, str] | None = None
) -> tuple[subprocess.Popen, int]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "comity", "serve", "--port", "0", "--tick-hz", "50", "--log-dir", str(log_dir)]
        + ["--set", f"door_time={door_time}", "--npc", "scripted", *extra],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stderr is not None
    for line in proc.stderr:
        m = re.search(r"listening on ws://[^:]+:(\d+)", line)
        if m:
            return proc, int(m.group(1))
    proc.kill()
    raise AssertionError(f"comity serve did not start (exit {proc.wait()})")


def test_comity_serve_prints_the_npc_secret_and_only_it_takes_the_npc_seat(tmp_path: Path) -> None:
    proc, port = _serve(tmp_path)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        m = re.search(r"NPC secret (\S+)", line)
        assert m, line
        secret = m.group(1)

        async def main() -> None:
            ws = await _play_a_while(port, 2)
            async with connect(f"ws://127.0.0.1:{port}") as bad:
                await send(bad, type="hello", name="mallory", role="npc")
                assert (await recv_until(bad, lambda m: True))["code"] == "npc_not_allowed"
            async with connect(f"ws://127.0.0.1:{port}") as npc:
                await send(npc, type="hello", name="npc", role="npc", secret=secret)
                assert (await recv_until(npc, lambda m: m["type"] != "state"))["type"] == "welcome"
            await ws.close()

        run(main())
    finally:
        proc.terminate()
        proc.wait(TIMEOUT)


def test_comity_serve_takes_the_npc_secret_from_the_environment(tmp_path: Path) -> None:
    secret = "from-the-environment-42"
    proc, _port = _serve(tmp_path, env={**os.environ, "COMITY_NPC_SECRET": secret})
    try:
        assert proc.stderr is not None
        assert f"NPC secret {secret} " in proc.stderr.readline()
    finally:
        proc.terminate()
        proc.wait(TIMEOUT)


async def _play_a_while(port: int, ticks: int) -> object:
    ws = await connect(f"ws://127.0.0.1:{port}")
    await send(ws, type="hello", name="ann")
    for i in range(ticks):
        if i % 5 == 0:
            await send(ws, type="say", text=f"line {i}")
        await send(ws, type="act", action=("north", "west", "east", "south")[i % 4])
        await recv_until(ws, lambda m: m["type"] == "state")
    return ws


def test_sigkill_mid_episode_leaves_a_log_whose_every_line_parses(tmp_path: Path) -> None:
    proc, port = _serve(tmp_path)
    try:

        async def main() -> None:
            ws = await _play_a_while(port, 20)
            os.kill(proc.pid, signal.SIGKILL)
            with contextlib.suppress(ConnectionClosed, TimeoutError):
                await asyncio.wait_for(ws.recv(), TIMEOUT)

        run(main())
    finally:
        proc.kill()
        proc.wait(TIMEOUT)
    (log_path,) = tmp_path.glob("*.jsonl")
    log = read_log(log_path)  # raises on any bad line but a cut last one
    assert log.header is not None and log.header["scenario"] == "elevator"
    assert len(log.ticks) >= 15 and log.footer is None
    assert any(c["text"] == "line 0" for t in log.ticks for c in t["chat"])


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_or_sigint_writes_the_footer_and_closes_clients_with_1001(tmp_path: Path, sig: int) -> None:
    proc, port = _serve(tmp_path)
    try:

        async def main() -> int | None:
            ws = await _play_a_while(port, 5)
            proc.send_signal(sig)
            with contextlib.suppress(ConnectionClosed, TimeoutError):
                while True:
                    await asyncio.wait_for(ws.recv(), TIMEOUT)
            return ws.close_code

        assert run(main()) == 1001
        assert proc.wait(TIMEOUT) == 0
    finally:
        proc.kill()
    (log_path,) = tmp_path.glob("*.jsonl")
    log = read_log(log_path)
    assert not log.truncated and log.footer is not None and log.footer["reason"] == "shutdown"


def test_the_console_shows_joins_episodes_and_their_outcomes(tmp_path: Path) -> None:
    proc, port = _serve(tmp_path, "--questionnaire", "", door_time="2 s")
    assert proc.stderr is not None
    try:

        async def main() -> None:
            async with connect(f"ws://127.0.0.1:{port}") as ws:
                await send(ws, type="hello", name="ann")
                await recv_until(ws, lambda m: m["type"] == "episode_end")

        run(main())
        lines = []
        for line in proc.stderr:
            lines.append(line)
            if "episode over" in line:
                break
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(TIMEOUT)
    text = "".join(lines)
    assert "i1: ann joined as player_0 (human)" in text
    assert "i1: episode started" in text
    assert re.search(r"i1: episode over after [0-9.]+ s \(.+\): Robot \(npc\) (reached its goal|did not); ann", text)
