"""Issue 13's attacks, each replayed against the real server on loopback.

A hostile client must not hurt anyone else: bad text is refused, the NPC seat needs
the operator's secret, nothing private leaks, the limits hold with an error saying
why, a full disk ends episodes cleanly, and pings are rate limited.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import json
import urllib.request
from pathlib import Path
from typing import Any

import pytest
from serverkit import NPC_SECRET, TIMEOUT, join, recv_json, recv_until, run, running_server, send, url
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

from game_server import lobby as lobby_module
from game_server import session_log
from game_server.instance import Phase
from game_server.session_log import read_log


async def _drain(ws: ClientConnection) -> list[dict[str, Any]]:
    """Every frame until the server closes the connection."""
    out: list[dict[str, Any]] = []
    with contextlib.suppress(ConnectionClosed, TimeoutError):
        while True:
            out.append(json.loads(await asyncio.wait_for(ws.recv(), TIMEOUT)))
    return out


def _http(server: Any, path: str) -> tuple[int, str, list[tuple[str, str]]]:
    with urllib.request.urlopen(f"http://127.0.0.1:{server.port}{path}", timeout=TIMEOUT) as r:
        return r.status, r.read().decode(), list(r.getheaders())


async def _get(server: Any, path: str) -> tuple[int, str, list[tuple[str, str]]]:
    return await asyncio.get_running_loop().run_in_executor(None, _http, server, path)


# ---------------------------------------------------------------- 1. text that cannot be encoded


@pytest.mark.parametrize(
    ("kind", "text", "what"),
    [
        ("say", "\ud800", "lone surrogate"),
        ("emote", "waves\udfff", "lone surrogate"),
        ("say", "hi\u202egnp.exe", "bidirectional"),
        ("say", "bell\x85", "control character"),
    ],
)
def test_unencodable_or_deceptive_text_is_refused_and_the_episode_goes_on_for_everyone(
    tmp_path: Path, kind: str, text: str, what: str
) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ann, welcome = await join(server, "ann")
            watcher, _ = await join(server, "watcher", role="observer", instance=welcome["instance"])
            await ann.send(json.dumps({"type": kind, "text": text}))  # ensure_ascii: the surrogate as \ud800
            err = await recv_until(ann, lambda m: m["type"] == "error")
            assert err["code"] == "invalid" and err["field"] == "text" and what in err["message"]
            await send(ann, type="say", text="still here")
            chat = await recv_until(watcher, lambda m: m["type"] == "chat")
            assert chat["text"] == "still here"
            first = (await recv_until(watcher, lambda m: m["type"] == "state"))["tick"]
            later = (await recv_until(watcher, lambda m: m["type"] == "state" and m["tick"] > first + 5))["tick"]
            assert later > first and server.lobby.instances[welcome["instance"]].phase == Phase.RUNNING
            await ann.close()
            await watcher.close()

    run(main())


def test_a_name_with_a_lone_surrogate_is_refused_before_it_takes_a_seat(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server, connect(url(server)) as ws:
            await ws.send(json.dumps({"type": "hello", "name": "\ud800"}))
            err = await recv_json(ws)
            assert err["type"] == "error" and err["field"] == "name" and "surrogate" in err["message"]
            assert not server.lobby.instances  # no seat, no instance
            await send(ws, type="hello", name="ann")
            assert (await recv_until(ws, lambda m: m["type"] != "state"))["type"] == "welcome"

    run(main())


def test_a_failure_in_the_first_broadcast_ends_the_episode_with_a_reason_instead_of_hanging(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, start_on_action=True) as server:
            ann, welcome = await join(server, "ann")
            inst = server.lobby.instances[welcome["instance"]]

            def broken() -> dict:
                raise UnicodeEncodeError("utf-8", "\ud800", 0, 1, "surrogates not allowed")

            inst.world.snapshot = broken  # the first state, as the last seat fills
            await send(ann, type="act", action="stay")
            await _drain(ann)
            assert ann.close_code == 1011 and inst.phase == Phase.CLOSED
            assert inst._task is not None and inst._task.done() and inst._task.exception() is None
        (log,) = (tmp_path / "logs").glob("*.jsonl")
        assert read_log(log).footer["reason"] == "internal_error"

    run(main())


# ---------------------------------------------------------------- 2. the NPC seat needs authority


def test_the_npc_seat_of_someone_elses_episode_needs_the_npc_secret(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ann, welcome = await join(server, "ann")
            for extra in ({}, {"secret": "not-the-secret-0000"}):
                _, err = await join(server, "mallory", role="npc", **extra)
                assert err["type"] == "error" and err["code"] == "npc_not_allowed" and err["field"] == "secret"
            inst = server.lobby.instances[welcome["instance"]]
            assert inst.seats["npc_0"].member is None and inst.seats["npc_0"].controller is not None
            bot, ok = await join(server, "operator-npc", role="npc", secret=NPC_SECRET)
            assert ok["type"] == "welcome" and ok["player_id"] == "npc_0"
            await ann.close()
            await bot.close()

    run(main())


def test_allow_npc_takeover_lets_anyone_take_the_npc_seat(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, allow_npc_takeover=True) as server:
            ann, _ = await join(server, "ann")
            bot, ok = await join(server, "anyone", role="npc")
            assert ok["type"] == "welcome" and ok["player_id"] == "npc_0"
            await ann.close()
            await bot.close()

    run(main())


def test_the_questionnaire_never_waits_for_a_client_in_the_npc_seat(tmp_path: Path) -> None:
    questions = ({"item": "polite", "text": "Polite?", "min": 1, "max": 5},)

    async def main() -> None:
        async with running_server(tmp_path, max_ticks=15, questionnaire=questions) as server:
            ann, welcome = await join(server, "ann")
            bot, _ = await join(server, "npc", role="npc", secret=NPC_SECRET, instance=welcome["instance"])
            end_bot = await recv_until(bot, lambda m: m["type"] == "episode_end")
            assert end_bot["questionnaire"] == []  # the NPC seat is not asked
            await recv_until(ann, lambda m: m["type"] == "episode_end")
            await send(bot, type="answer", item="polite", value=1)
            err = await recv_until(bot, lambda m: m["type"] == "error")
            assert err["code"] == "no_questionnaire"
            await send(ann, type="answer", item="polite", value=5)
            await _drain(ann)  # closed at once: nobody else is waited for
            inst = server.lobby.instances[welcome["instance"]]
            assert inst.phase == Phase.CLOSED and inst.reason == "answered"
            await bot.close()

    run(main())


# ---------------------------------------------------------------- 3. nothing private leaks


def test_no_frame_carries_a_goal_reached_event_before_the_episode_ends(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, tick_hz=100.0, max_ticks=300, rate=500, burst=500) as server:
            ann, welcome = await join(server, "ann")
            inst = server.lobby.instances[welcome["instance"]]
            watcher, _ = await join(server, "watcher", role="observer", instance=inst.id)
            bot, ok = await join(server, "npc", role="npc", secret=NPC_SECRET, instance=inst.id)
            assert ok["type"] == "welcome"
            frames: dict[str, list[dict[str, Any]]] = {"ann": [], "watcher": [], "npc": []}

            async def read(name: str, ws: ClientConnection, agent: str | None) -> None:
                while True:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), TIMEOUT))
                    frames[name].append(msg)
                    if msg["type"] == "episode_end":
                        return
                    if agent is not None and msg["type"] == "state":  # walk to the goal over the wire
                        target = inst.world.quest(agent)["target"]
                        step = inst.world.step_toward(agent, target)
                        await send(ws, type="act", action=step.name.lower())

            await asyncio.gather(
                read("ann", ann, "player_0"), read("watcher", watcher, None), read("npc", bot, "npc_0")
            )
            for ws in (ann, watcher, bot):
                await ws.close()
            sent = [m for ms in frames.values() for m in ms if m["type"] != "episode_end"]
            assert sent and all(e.get("type") != "goal_reached" for m in sent for e in m.get("events", ()))
            assert all("goal_reached" not in json.dumps(m) for m in sent)
            (log,) = (tmp_path / "logs").glob("*.jsonl")
            logged = [e for t in read_log(log).ticks for e in t["events"]]
            assert any(e["type"] == "goal_reached" for e in logged)  # it happened: only the log has it

    run(main())


# ---------------------------------------------------------------- 4. limits per address


def test_an_address_may_open_only_so_many_episodes_at_once(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, max_instances_per_address=3, max_ticks=40) as server:
            players = [await join(server, f"p{i}") for i in range(3)]
            assert all(w["type"] == "welcome" for _, w in players)
            _, err = await join(server, "p3")
            assert err["type"] == "error" and err["code"] == "too_many_instances" and "at most 3" in err["message"]
            await players[0][0].send('{"type":"bye"}')
            await _drain(players[0][0])
            _, still = await join(server, "p4")  # a player who left: the episode runs on with a scripted player
            assert still["type"] == "error" and still["code"] == "too_many_instances"
            await recv_until(players[1][0], lambda m: m["type"] == "episode_end")
            again, ok = await join(server, "p5")  # one ended: there is room again
            assert ok["type"] == "welcome"
            _, text, _ = await _get(server, "/metrics")
            assert "comity_hellos_refused_total 2" in text
            for ws, _ in [*players[1:], (again, ok)]:
                await ws.close()

    run(main())


def test_hellos_from_one_address_are_rate_limited_with_an_error_saying_why(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, hello_rate=0.5, hello_burst=3) as server:
            codes = []
            for i in range(5):
                ws, w = await join(server, f"o{i}", role="observer")
                codes.append(w.get("code", w["type"]))
                await ws.close()
            assert codes[:3] == ["welcome"] * 3 and codes[3:] == ["rate_limited"] * 2

    run(main())


# ---------------------------------------------------------------- 5. a full disk


def test_a_full_disk_ends_running_episodes_cleanly_and_refuses_new_ones_until_it_recovers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    real_write = session_log.os_write

    def full(fd: int, data: bytes | memoryview) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    async def main() -> None:
        async with running_server(tmp_path) as server:
            ann, welcome = await join(server, "ann")
            watcher, _ = await join(server, "watcher", role="observer", instance=welcome["instance"])
            await recv_until(ann, lambda m: m["type"] == "state" and m["tick"] > 2)
            monkeypatch.setattr(session_log, "os_write", full)
            await asyncio.gather(_drain(ann), _drain(watcher))
            for ws in (ann, watcher):
                assert ws.close_code == 1011 and "session log cannot be written" in ws.close_reason
            inst = server.lobby.instances[welcome["instance"]]
            assert inst.phase == Phase.CLOSED and inst._task is not None and inst._task.done()
            _, refused = await join(server, "bob")
            assert refused["type"] == "error" and refused["code"] == "logs_unavailable"
            assert "No space left" in refused["message"]
            status, body, _ = await _get(server, "/healthz")
            assert status == 200 and body.startswith("degraded:")
            _, metrics, _ = await _get(server, "/metrics")
            assert "comity_logs_degraded 1" in metrics and "comity_log_write_failures_total 1" in metrics
            for _ in range(50):  # the count of clients follows the closed connections
                if len(server.clients) == 1:
                    break
                await asyncio.sleep(0.05)
            assert len(server.clients) == 1  # only bob's refused connection is still open
            monkeypatch.setattr(session_log, "os_write", real_write)
            monkeypatch.setattr(lobby_module, "LOG_PROBE_S", 0.0)
            server.lobby._probe_at = 0.0
            carol, ok = await join(server, "carol")
            assert ok["type"] == "welcome"
            await recv_until(carol, lambda m: m["type"] == "state")
            _, metrics, _ = await _get(server, "/metrics")
            assert "comity_logs_degraded 0" in metrics
            await carol.close()

    with caplog.at_level("ERROR"):
        run(main())
    assert any("session logs cannot be written" in r.getMessage() for r in caplog.records)
    cut = [read_log(p) for p in (tmp_path / "logs").glob("*.jsonl")]
    assert any(c.footer is None and c.ticks and c.chain.ok for c in cut)  # intact up to its last line


def test_a_log_that_cannot_be_created_refuses_the_episode_and_the_server_keeps_serving(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            (tmp_path / "logs").mkdir(exist_ok=True)
            (tmp_path / "logs").chmod(0o500)
            try:
                probe = tmp_path / "logs" / "probe"
                try:
                    probe.write_text("x")  # root ignores permissions: nothing to test then
                    probe.unlink()
                    pytest.skip("running as a user the directory's permissions do not stop")
                except PermissionError:
                    pass
                ann, _ = await join(server, "ann")
                await _drain(ann)
                assert ann.close_code == 1011 and "session log" in ann.close_reason
                _, refused = await join(server, "bob")
                assert refused["code"] == "logs_unavailable"
                status, _, _ = await _get(server, "/healthz")
                assert status == 200
            finally:
                (tmp_path / "logs").chmod(0o700)

    run(main())


# ---------------------------------------------------------------- 6. pings, and watching a closed episode


def test_a_ping_flood_is_closed_with_1008(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, ping_rate=1.0, ping_burst=10) as server:
            ws, _ = await join(server, "ann")
            answered = 0
            with contextlib.suppress(ConnectionClosed):
                waiters = [await ws.ping() for _ in range(200)]
                done, _ = await asyncio.wait(waiters, timeout=TIMEOUT / 5)
                answered = sum(1 for w in done if not w.cancelled() and w.exception() is None)
            await _drain(ws)
            assert ws.close_code == 1008 and "ping" in (ws.close_reason or "")
            assert answered <= 11  # the burst of 10 and what refilled meanwhile; none after the close
            again, ok = await join(server, "bob")  # the server still serves
            assert ok["type"] == "welcome"
            await again.close()

    run(main())


def test_watching_an_episode_that_is_over_is_refused(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, max_ticks=5, questionnaire=()) as server:
            ann, welcome = await join(server, "ann")
            await recv_until(ann, lambda m: m["type"] == "episode_end")
            await _drain(ann)
            _, err = await join(server, "late", role="observer", instance=welcome["instance"])
            assert err["type"] == "error" and err["code"] == "episode_over" and err["field"] == "instance"

    run(main())


# ---------------------------------------------------------------- /metrics (issue 16)


def test_metrics_have_one_content_type_and_parse_as_prometheus_text(tmp_path: Path) -> None:
    from prometheus_client.parser import text_string_to_metric_families

    async def main() -> None:
        async with running_server(tmp_path) as server:
            ann, _ = await join(server, "ann")
            await recv_until(ann, lambda m: m["type"] == "state")
            status, text, headers = await _get(server, "/metrics")
            await ann.close()
        assert status == 200
        types = [v for k, v in headers if k.lower() == "content-type"]
        assert types == ["text/plain; version=0.0.4; charset=utf-8"]
        families = {f.name: f for f in text_string_to_metric_families(text)}
        assert families["comity_clients"].samples[0].value == 1
        assert {s.labels["phase"] for s in families["comity_instances"].samples} == {
            "waiting",
            "running",
            "ended",
            "closed",
        }
        assert "comity_logs_degraded" in families

    run(main())
