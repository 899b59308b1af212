"""Replay: re-simulating real server logs tick for tick, and catching edited or cut ones."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path

import pytest
from serverkit import TIMEOUT, join, play_logged_episode, recv_until, send
from websockets.exceptions import ConnectionClosed

from game_server.replay import ReplayError, verify_log
from game_server.session_log import read_log


@pytest.fixture(scope="module")
def server_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return asyncio.run(asyncio.wait_for(play_logged_episode(tmp_path_factory.mktemp("logs")), 6 * TIMEOUT))


def _rewrite(src: Path, dst: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    lines = src.read_text().splitlines(keepends=True)
    dst.write_text("".join(edit(lines)))
    return dst


def test_a_real_server_log_replays_tick_for_tick(server_log: Path) -> None:
    report = verify_log(server_log)
    assert report.ok, report.mismatch
    assert report.complete and report.ticks == report.hashed > 0


def test_the_log_holds_chat_and_every_agents_action(server_log: Path) -> None:
    log = read_log(server_log)
    assert any(c["text"] == "after you" for t in log.ticks for c in t["chat"])
    assert all(set(t["actions"]) == set(log.header["seats"]) for t in log.ticks)


def test_one_changed_action_is_reported_at_its_tick(server_log: Path, tmp_path: Path) -> None:
    log = read_log(server_log)
    # the first tick where the person moved: make them stay instead
    target = next(t for t in log.ticks if any(e.get("type") == "moved" for e in t["events"]))
    mover = next(e["agent"] for e in target["events"] if e.get("type") == "moved")

    def edit(lines: list[str]) -> list[str]:
        out = []
        for line in lines:
            rec = json.loads(line)
            if rec["kind"] == "tick" and rec["tick"] == target["tick"]:
                rec["actions"][mover] = "stay"
                line = json.dumps(rec) + "\n"
            out.append(line)
        return out

    report = verify_log(_rewrite(server_log, tmp_path / "edited.jsonl", edit))
    assert not report.ok
    assert report.mismatch is not None and report.mismatch.tick == target["tick"]
    assert report.mismatch.what == "hash"


def test_a_cut_log_is_incomplete_after_its_last_whole_tick(server_log: Path, tmp_path: Path) -> None:
    def cut(lines: list[str]) -> list[str]:
        keep = lines[:6]
        return [*keep, lines[6][: len(lines[6]) // 2]]

    report = verify_log(_rewrite(server_log, tmp_path / "cut.jsonl", cut))
    assert not report.ok and report.truncated and not report.complete
    assert report.mismatch is not None and report.mismatch.what == "missing"
    assert report.mismatch.tick == report.ticks + 1


def test_a_log_missing_its_last_ticks_disagrees_with_its_footer(server_log: Path, tmp_path: Path) -> None:
    def drop(lines: list[str]) -> list[str]:
        ticks = [i for i, ln in enumerate(lines) if json.loads(ln)["kind"] == "tick"]
        return [ln for i, ln in enumerate(lines) if i != ticks[-1]]

    report = verify_log(_rewrite(server_log, tmp_path / "short.jsonl", drop))
    assert not report.ok and report.mismatch is not None and report.mismatch.what == "missing"


def test_a_log_of_another_scenario_version_is_a_clear_mismatch(server_log: Path, tmp_path: Path) -> None:
    def rehash(lines: list[str]) -> list[str]:
        head = json.loads(lines[0])
        head["content_hash"] = "0" * 64
        return [json.dumps(head) + "\n", *lines[1:]]

    with pytest.raises(ReplayError, match="scenario mismatch"):
        verify_log(_rewrite(server_log, tmp_path / "other.jsonl", rehash))


def test_the_server_test_kit_logs_replay_too(tmp_path: Path) -> None:
    from serverkit import run, running_server

    async def main() -> None:
        async with running_server(tmp_path, max_ticks=15) as server:
            ws, _welcome = await join(server, "ann")
            await send(ws, type="act", action="east")
            end = await recv_until(ws, lambda m: m["type"] == "episode_end")
            for q in end["questionnaire"]:
                await send(ws, type="answer", item=q["item"], value=q["min"])
            with contextlib.suppress(ConnectionClosed, TimeoutError):
                while True:
                    await asyncio.wait_for(ws.recv(), TIMEOUT)

    run(main())
    logs = list((tmp_path / "logs").glob("*.jsonl"))
    assert logs and all(verify_log(p).ok for p in logs)


def test_comity_replay_verify_exits_0_for_a_good_log_and_1_for_an_edited_one(
    server_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from comity.cli import main as comity

    assert comity(["replay", "--verify", str(server_log)]) == 0
    assert "every state hash matches" in capsys.readouterr().out
    lines = server_log.read_text().splitlines(keepends=True)
    rec = json.loads(lines[3])
    rec["hash"] = "0" * 32
    edited = tmp_path / "edited.jsonl"
    edited.write_text("".join([*lines[:3], json.dumps(rec) + "\n", *lines[4:]]))
    assert comity(["replay", "--verify", "--json", str(edited)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is False and report["mismatch"]["tick"] == rec["tick"] and report["mismatch"]["line"] == 4


def test_comity_replay_plain_prints_every_tick(server_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from comity.cli import main as comity

    assert comity(["replay", "--plain", "--speed", "0", str(server_log)]) == 0
    out = capsys.readouterr().out.splitlines()
    ticks = read_log(server_log).ticks
    assert out[0].startswith("start: scenario elevator")
    assert sum(line.startswith("tick ") for line in out) == len(ticks)
    assert out[-1].startswith("end:")


def test_comity_replay_names_a_missing_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from comity.cli import main as comity

    assert comity(["replay", str(tmp_path / "none.jsonl")]) == 2
    assert capsys.readouterr().err.startswith("comity replay: error:")


@pytest.mark.skipif(__import__("shutil").which("tmux") is None, reason="tmux is not installed")
def test_the_terminal_replay_pauses_steps_and_quits_by_keys(server_log: Path) -> None:
    import subprocess
    import sys
    import time

    def tmux(*args: str) -> str:
        return subprocess.run(["tmux", *args], check=True, capture_output=True, text=True).stdout

    def line_no(session: str) -> int | None:
        for row in tmux("capture-pane", "-p", "-t", session).splitlines():
            if "tick line " in row:
                return int(row.split("tick line ")[1].split("/")[0])
        return None

    def wait(session: str, pred, what: str) -> int:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            n = line_no(session)
            if n is not None and pred(n):
                return n
            time.sleep(0.05)
        raise AssertionError(f"timed out waiting for {what}:\n" + tmux("capture-pane", "-p", "-t", session))

    session = f"comity-replay-{server_log.stem[-6:]}"
    cmd = f"{sys.executable} -m comity.cli replay {server_log} --speed 0.25"
    tmux("new-session", "-d", "-s", session, "-x", "120", "-y", "30", cmd)
    try:
        wait(session, lambda n: n >= 1, "playback to start")
        tmux("send-keys", "-t", session, " ")  # pause
        time.sleep(0.3)
        paused = line_no(session)
        time.sleep(1.0)
        assert line_no(session) == paused
        tmux("send-keys", "-t", session, "n")
        wait(session, lambda n: n == paused + 1, "a step forward")
        tmux("send-keys", "-t", session, "p")
        tmux("send-keys", "-t", session, "p")
        wait(session, lambda n: n == paused - 1, "two steps back")
        tmux("send-keys", "-t", session, "?")
        deadline = time.monotonic() + TIMEOUT
        while "Replay keys" not in tmux("capture-pane", "-p", "-t", session) and time.monotonic() < deadline:
            time.sleep(0.05)
        shown = tmux("capture-pane", "-p", "-t", session)
        assert "Replay keys" in shown and "On the map" in shown and "  @  you" not in shown
        tmux("send-keys", "-t", session, "x")  # any key closes the help, and playback shows again
        wait(session, lambda n: n == paused - 1, "the replay after its help")
        tmux("send-keys", "-t", session, "q")
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            if subprocess.run(["tmux", "has-session", "-t", session], capture_output=True).returncode != 0:
                break
            time.sleep(0.05)
        else:
            raise AssertionError("q did not quit the replay")
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)


def test_comity_replay_from_a_tick_starts_there(server_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from comity.cli import main as comity

    assert comity(["replay", "--plain", "--speed", "0", "--from", "10", str(server_log)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("tick 10 |")
