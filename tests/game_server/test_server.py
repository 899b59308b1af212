"""The game server over real websocket connections on loopback, with the real World."""

from __future__ import annotations

import asyncio
from pathlib import Path

from serverkit import NPC_SECRET, TIMEOUT, join, recv_json, recv_until, run, running_server, send, url
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from game_server.controllers import ControllerContext, SeatControllers, register_controller
from game_server.instance import Phase
from game_server.session_log import read_log
from game_server.world import Action

DIRECTIONS = ("north", "south", "east", "west")


def _pos(state: dict, agent: str) -> list[int]:
    return next(e["pos"] for e in state["entities"] if e["id"] == agent)


async def _move_somewhere(ws, me: str) -> tuple[list[int], list[int]]:
    """Try each direction until the avatar moves; returns (before, after)."""
    state = await recv_until(ws, lambda m: m["type"] == "state")
    start = _pos(state, me)
    for direction in DIRECTIONS * 2:
        await send(ws, type="act", action=direction)
        for _ in range(3):
            state = await recv_until(ws, lambda m: m["type"] == "state")
        if _pos(state, me) != start:
            return start, _pos(state, me)
    return start, start


def test_a_player_is_welcomed_with_avatar_map_quest_and_token(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, welcome = await join(server, "ann")
            assert welcome["type"] == "welcome"
            assert welcome["player_id"] and welcome["map"] and welcome["tick_hz"] > 0
            assert len(welcome["token"]) >= 16 and welcome["instance"] == "i1"
            assert "quest" in welcome
            state = await recv_until(ws, lambda m: m["type"] == "state")
            assert state["you"] == welcome["player_id"]
            assert any(e["id"] == welcome["player_id"] for e in state["entities"])
            await ws.close()

    run(main())


def test_a_players_move_shows_in_later_states(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, welcome = await join(server, "ann")
            before, after = await _move_somewhere(ws, welcome["player_id"])
            assert before != after
            await ws.close()

    run(main())


def test_the_npc_moves_are_visible_in_state(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, welcome = await join(server, "ann")
            npc = next(a for a, kind in welcome["seats"].items() if kind == "npc")
            seen = set()
            for _ in range(30):
                state = await recv_until(ws, lambda m: m["type"] == "state")
                seen.add(tuple(_pos(state, npc)))
            assert len(seen) > 1
            await ws.close()

    run(main())


def test_two_people_chat_when_one_takes_the_npc_seat(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ann, w1 = await join(server, "ann")
            bob, w2 = await join(server, "bob", role="npc", secret=NPC_SECRET, instance=w1["instance"])
            assert w2["type"] == "welcome" and w2["role"] == "npc" and w2["player_id"] != w1["player_id"]
            await send(ann, type="say", text="after you")
            await send(bob, type="emote", text="bows")
            got_ann = await recv_until(bob, lambda m: m["type"] == "chat" and m["kind"] == "say")
            got_bob = await recv_until(ann, lambda m: m["type"] == "chat" and m["kind"] == "emote")
            assert (got_ann["name"], got_ann["text"], got_ann["from"]) == ("ann", "after you", w1["player_id"])
            assert (got_bob["name"], got_bob["text"]) == ("bob", "bows")
            await ann.close()
            await bob.close()
        log = read_log(next((tmp_path / "logs").glob("*.jsonl")))
        said = [c["text"] for t in log.ticks for c in t["chat"]]
        assert "after you" in said and "bows" in said

    run(main())


def test_a_reconnect_with_the_token_gets_the_same_avatar_back(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, welcome = await join(server, "ann")
            before, after = await _move_somewhere(ws, welcome["player_id"])
            await ws.close()  # dropped without bye: the seat is held
            ws2, again = await join(server, "ann", token=welcome["token"])
            assert again["type"] == "welcome"
            assert again["player_id"] == welcome["player_id"] and again["instance"] == welcome["instance"]
            state = await recv_until(ws2, lambda m: m["type"] == "state")
            assert state["you"] == welcome["player_id"]
            assert _pos(state, welcome["player_id"]) == after  # the avatar stayed where it was
            await ws2.close()

    run(main())


def test_a_forged_token_cannot_take_any_avatar(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, welcome = await join(server, "ann")
            thief, refused = await join(server, "eve", token="A" * 24)
            assert refused["type"] == "error" and refused["code"] == "bad_token" and refused["field"] == "token"
            # the connection stays: eve can still join normally, in a seat of her own
            await send(thief, type="hello", name="eve")
            mine = await recv_until(thief, lambda m: m["type"] == "welcome")
            assert mine["player_id"] != welcome["player_id"] or mine["instance"] != welcome["instance"]
            await ws.close()
            await thief.close()

    run(main())


def test_a_dropped_seat_is_released_after_the_grace_period(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, grace_s=0.2) as server:
            ws, welcome = await join(server, "ann")
            await recv_until(ws, lambda m: m["type"] == "state")
            await ws.close()
            await asyncio.sleep(0.6)
            late, refused = await join(server, "ann", token=welcome["token"])
            assert refused["type"] == "error" and refused["code"] == "bad_token"
            await late.close()

    run(main())


def test_an_observer_sees_states_without_an_avatar(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, welcome = await join(server, "ann")
            eye, seen = await join(server, "eye", role="observer", instance=welcome["instance"])
            assert seen["player_id"] is None
            state = await recv_until(eye, lambda m: m["type"] == "state")
            assert state["you"] is None and state["entities"]
            await send(eye, type="act", action="north")
            refused = await recv_until(eye, lambda m: m["type"] == "error")
            assert refused["code"] == "observer"
            await ws.close()
            await eye.close()

    run(main())


def test_a_client_that_never_reads_does_not_slow_the_others(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, tick_hz=50) as server:
            ann, welcome = await join(server, "ann")
            lazy, _ = await join(server, "lazy", role="observer", instance=welcome["instance"])
            lazy.transport.pause_reading()  # never reads again
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 0.5
            states = 0
            while loop.time() < deadline:
                msg = await recv_json(ann)
                states += msg["type"] == "state"
            assert states >= 8  # ann kept getting fresh states (25 would be the full rate)
            lazy.transport.abort()
            await ann.close()

    run(main())


def test_the_episode_ends_with_the_questionnaire_and_the_answers_are_logged(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, max_ticks=10) as server:
            ws, welcome = await join(server, "ann")
            end = await recv_until(ws, lambda m: m["type"] == "episode_end")
            assert end["metrics"] and end["questionnaire"]
            early = [q["item"] for q in end["questionnaire"]]
            await send(ws, type="act", action="north")
            assert (await recv_until(ws, lambda m: m["type"] == "error"))["code"] == "episode_over"
            await send(ws, type="answer", item=early[0], value=99)
            assert (await recv_until(ws, lambda m: m["type"] == "error"))["field"] == "value"
            for item in early:
                await send(ws, type="answer", item=item, value=2)
            with contextlib_suppress():
                while True:
                    await recv_json(ws)
            assert ws.close_code == 1000
            inst = server.lobby.instances[welcome["instance"]]
            assert inst.phase == Phase.CLOSED
        log = read_log(next((tmp_path / "logs").glob("*.jsonl")))
        assert [a["item"] for a in log.answers] == early
        assert log.footer is not None and log.footer["reason"] == "answered"
        assert log.header is not None and log.header["seats"][welcome["player_id"]]["participant"].startswith("P-")
        assert "127.0.0.1" not in (tmp_path / "logs").joinpath(Path(log.path).name).read_text()

    run(main())


def contextlib_suppress():
    import contextlib

    return contextlib.suppress(ConnectionClosed, TimeoutError)


def test_shutdown_writes_every_footer_and_closes_with_1001(tmp_path: Path) -> None:
    async def main() -> None:
        server_cm = running_server(tmp_path)
        server = await server_cm.__aenter__()
        ws, welcome = await join(server, "ann")
        await recv_until(ws, lambda m: m["type"] == "state" and m["tick"] >= 3)
        await server_cm.__aexit__(None, None, None)
        with contextlib_suppress():
            while True:
                await recv_json(ws)
        assert ws.close_code == 1001
        log = read_log(next((tmp_path / "logs").glob("*.jsonl")))
        assert log.footer is not None and log.footer["reason"] == "shutdown" and log.ticks

    run(main())


def test_healthz_answers_200(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
            writer.write(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
            await writer.drain()
            line = await asyncio.wait_for(reader.readline(), TIMEOUT)
            assert line.startswith(b"HTTP/1.1 200")
            writer.close()
            async with connect(url(server)) as ws:  # websockets still served beside it
                await send(ws, type="hello", name="ann")
                assert (await recv_json(ws))["type"] == "welcome"

    run(main())


async def _http_get(port: int, path: str) -> tuple[str, dict[str, str], str]:
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    writer.write(f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n".encode())
    await writer.drain()
    head = (await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), TIMEOUT)).decode()
    status, *rest = head.strip().split("\r\n")
    headers = {k.lower(): v.strip() for k, v in (h.split(":", 1) for h in rest)}
    body = (await asyncio.wait_for(reader.readexactly(int(headers["content-length"])), TIMEOUT)).decode()
    writer.close()
    return status, headers, body


def _samples(text: str) -> dict[str, float]:
    return {k: float(v) for line in text.splitlines() if not line.startswith("#") for k, v in [line.rsplit(" ", 1)]}


def test_metrics_report_clients_instances_and_ticks_in_prometheus_text(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            _, _, before = await _http_get(server.port, "/metrics")
            assert _samples(before)["comity_clients"] == 0
            ws, _ = await join(server, "ann")
            await recv_until(ws, lambda m: m["type"] == "state" and m["tick"] >= 3)
            status, headers, body = await _http_get(server.port, "/metrics")
            assert status.startswith("HTTP/1.1 200") and headers["content-type"].startswith("text/plain")
            assert "# TYPE comity_ticks_total counter" in body
            first = _samples(body)
            assert first["comity_clients"] == 1 and first["comity_connections_total"] == 1
            assert first['comity_instances{phase="running"}'] == 1 and first["comity_ticks_total"] >= 3
            await recv_until(ws, lambda m: m["type"] == "state" and m["tick"] >= first["comity_ticks_total"] + 2)
            later = _samples((await _http_get(server.port, "/metrics"))[2])
            assert later["comity_ticks_total"] > first["comity_ticks_total"]
            assert later["comity_ticks_late_total"] <= later["comity_ticks_total"]
            await ws.close()

    run(main())


def test_metrics_keep_the_ticks_of_instances_the_lobby_has_forgotten(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, max_ticks=10, grace_s=0.1) as server:
            ws, welcome = await join(server, "ann")
            await recv_until(ws, lambda m: m["type"] == "episode_end")
            await ws.close()  # without answering: the instance closes once the grace period is over
            inst = server.lobby.instances[welcome["instance"]]
            while inst.phase != Phase.CLOSED:
                await asyncio.sleep(0.05)
            ticks = inst.stats.ticks
            server.lobby.prune(keep_s=-1.0)
            assert welcome["instance"] not in server.lobby.instances
            m = _samples((await _http_get(server.port, "/metrics"))[2])
            assert m["comity_ticks_total"] == ticks >= 10
            assert m['comity_instances{phase="closed"}'] == 1 and m['comity_instances{phase="running"}'] == 0

    run(main())


class _North:
    """A registered NPC kind that walks north and logs a fixed belief (a real controller of the contract)."""

    built: list[ControllerContext] = []

    def __init__(self, name: str, context: ControllerContext) -> None:
        _North.built.append(context)

    def act(self, world, rng) -> Action:
        return Action.NORTH

    def belief(self) -> dict[str, float]:
        return {"exit": 0.25, "stay": 0.75}


def test_a_registered_npc_kind_drives_the_npc_seat_built_for_its_scenario_and_logs_its_belief(tmp_path: Path) -> None:
    from serverkit import world_factory

    register_controller("test-north", _North)
    _, scenario = world_factory()
    controllers = SeatControllers("test-north", "scripted:polite", scenario)

    async def main() -> None:
        async with running_server(tmp_path, tick_hz=50, controllers=controllers) as server:
            ws, welcome = await join(server, "ann")
            npc = next(a for a, kind in welcome["seats"].items() if kind == "npc")
            first = await recv_until(ws, lambda m: m["type"] == "state")
            start = _pos(first, npc)
            state = await recv_until(ws, lambda m: m["type"] == "state" and m["tick"] >= first["tick"] + 10)
            assert _pos(state, npc) != start  # its moves were applied
            await ws.close()
        log = read_log(next((tmp_path / "logs").glob("*.jsonl")))
        assert log.ticks[-1]["beliefs"] == {npc: {"exit": 0.25, "stay": 0.75}}
        assert _North.built[-1].seat == npc and _North.built[-1].scenario is scenario

    run(main())


def test_a_remote_npc_connects_as_role_npc_and_the_episode_waits_for_it(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, seats={"npc_0": "remote"}) as server:
            ann, welcome = await join(server, "ann")
            assert welcome["phase"] == "waiting"
            inst = server.lobby.instances[welcome["instance"]]
            await asyncio.sleep(0.1)
            assert inst.phase == Phase.WAITING and inst.stats.ticks == 0
            bot, seat = await join(server, "npc-process", role="npc", secret=NPC_SECRET)
            assert seat["player_id"] == "npc_0" and seat["phase"] == "running"
            start = _pos(await recv_until(bot, lambda m: m["type"] == "state"), "npc_0")
            for _ in range(10):
                await send(bot, type="act", action="north")
                state = await recv_until(ann, lambda m: m["type"] == "state")
            assert _pos(state, "npc_0") != start  # ann sees the remote NPC's moves
            await ann.close()
            await bot.close()

    run(main())


def test_the_pogsmdp_npc_plays_in_the_server_and_logs_its_belief(tmp_path: Path) -> None:
    from serverkit import world_factory

    from comity.commands.serve import seat_controllers

    _, scenario = world_factory(overrides={})  # the shipped door timer: the NPC must board in time
    controllers = seat_controllers("pogsmdp", scenario=scenario)

    async def main() -> None:
        async with running_server(tmp_path, tick_hz=50, controllers=controllers, overrides={}) as server:
            ws, welcome = await join(server, "ann")
            seen = set()
            while True:
                msg = await recv_until(ws, lambda m: m["type"] in ("state", "episode_end"))
                if msg["type"] == "episode_end":
                    break
                seen.add(tuple(_pos(msg, "npc_0")))
            assert len(seen) > 1  # the policy NPC moved
            await ws.close()
        log = read_log(next((tmp_path / "logs").glob("*.jsonl")))
        assert any(t["beliefs"] and t["beliefs"].get("npc_0") for t in log.ticks)

    run(main())


def test_a_failing_tick_ends_that_episode_with_a_footer_and_the_server_carries_on(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, welcome = await join(server, "ann")
            await recv_until(ws, lambda m: m["type"] == "state")
            inst = server.lobby.instances[welcome["instance"]]

            def broken(actions: object) -> list:
                raise RuntimeError("a bug in the world")

            inst.world.step = broken
            with contextlib_suppress():
                while True:
                    await recv_json(ws)
            assert ws.close_code == 1011 and "internal error" in ws.close_reason and inst.phase == Phase.CLOSED
            other, again = await join(server, "bob")
            assert again["type"] == "welcome" and again["instance"] != welcome["instance"]
            await other.close()
        logs = [read_log(p) for p in (tmp_path / "logs").glob("*.jsonl")]
        assert any(log.footer and log.footer["reason"] == "internal_error" for log in logs)

    run(main())


def test_a_person_who_drops_at_the_end_can_come_back_to_answer_or_the_footer_follows_the_grace(
    tmp_path: Path,
) -> None:
    async def main() -> None:
        async with running_server(tmp_path, max_ticks=10, grace_s=0.5) as server:
            ws, welcome = await join(server, "ann")
            end = await recv_until(ws, lambda m: m["type"] == "episode_end")
            await ws.close()
            back, again = await join(server, "ann", token=welcome["token"])  # within the grace period
            assert again["type"] == "welcome"
            assert (await recv_until(back, lambda m: m["type"] == "episode_end"))["questionnaire"]
            await send(back, type="answer", item=end["questionnaire"][0]["item"], value=3)
            await back.close()
            inst = server.lobby.instances[welcome["instance"]]
            await asyncio.wait_for(inst.wait_closed(), TIMEOUT)  # long before the questionnaire timeout
        log = read_log(next((tmp_path / "logs").glob("*.jsonl")))
        assert len(log.answers) == 1 and log.footer is not None and log.footer["reason"] == "participants_left"

    run(main())


def test_with_no_questionnaire_a_client_acting_to_the_end_reads_episode_end_then_a_normal_close(
    tmp_path: Path,
) -> None:
    async def play(ws) -> tuple[list[str], int]:
        seen: list[str] = []
        try:
            while True:
                msg = await recv_json(ws)
                seen.append(msg["type"])
                if msg["type"] == "state":  # act on every state, to the very last one
                    await send(ws, type="act", action="north")
        except ConnectionClosed as exc:
            assert exc.rcvd is not None, seen
            return seen, exc.rcvd.code

    async def main() -> None:
        async with running_server(tmp_path, max_ticks=8, questionnaire=(), seats={"npc_0": "remote"}) as server:
            ann, _ = await join(server, "ann")
            bot, _ = await join(server, "npc-process", role="npc", secret=NPC_SECRET)
            for seen, code in await asyncio.gather(play(ann), play(bot)):
                assert "episode_end" in seen and code == 1000
                assert all(t != "state" for t in seen[seen.index("episode_end") :])

    run(main())


def test_a_remote_npc_process_gets_episode_end_when_nobody_answers_a_questionnaire(tmp_path: Path) -> None:
    from serverkit import world_factory

    from npc_agent.remote import RemoteNPC

    class North:
        def act(self, world, rng):
            from game_server.world.maps import Action

            return Action.NORTH

    async def main() -> None:
        _, scenario = world_factory()
        async with running_server(tmp_path, max_ticks=8, questionnaire=(), seats={"npc_0": "remote"}) as server:
            ann, _ = await join(server, "ann")
            npc = RemoteNPC(url(server), scenario, North(), timeout=TIMEOUT, secret=NPC_SECRET)
            end = await npc.run()
            assert end is not None and end.questionnaire == ()
            await ann.close()

    run(main())


def test_with_start_on_action_a_person_sees_the_scene_and_nothing_ticks_until_they_act(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, start_on_action=True) as server:
            ann, welcome = await join(server, "ann")
            assert welcome["phase"] == "waiting" and welcome["start_on_action"] is True
            preview = await recv_until(ann, lambda m: m["type"] == "state")
            assert preview["tick"] == 0 and preview["you"] == "player_0" and preview["entities"]
            inst = server.lobby.instances[welcome["instance"]]
            await asyncio.sleep(0.2)  # 10 periods at 50 Hz
            assert inst.phase == Phase.WAITING and inst.stats.ticks == 0 and inst.log is None
            await send(ann, type="act", action="stay")
            later = await recv_until(ann, lambda m: m["type"] == "state" and m["tick"] > 0)
            assert later["tick"] >= 1 and inst.phase == Phase.RUNNING
            await ann.close()

    run(main())


def test_without_start_on_action_the_welcome_says_so_and_no_preview_is_sent(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ann, welcome = await join(server, "ann")
            assert welcome["start_on_action"] is False and welcome["phase"] == "running"
            await ann.close()

    run(main())


def test_observers_share_one_state_frame_and_one_that_never_reads_does_not_hold_the_others(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, tick_hz=50) as server:
            ann, welcome = await join(server, "ann")
            eyes = [(await join(server, f"eye{i}", role="observer", instance=welcome["instance"]))[0] for i in range(3)]
            lazy, _ = await join(server, "lazy", role="observer", instance=welcome["instance"])
            lazy.transport.pause_reading()  # never reads again
            ticks = []
            for eye in eyes:
                await recv_until(eye, lambda m: m["type"] == "state")
                states = [await recv_until(eye, lambda m: m["type"] == "state") for _ in range(10)]
                assert all(s["you"] is None for s in states)
                ticks.append({s["tick"]: s for s in states})
            common = set.intersection(*(set(t) for t in ticks))
            assert common  # the same tick reached every observer, as the same frame
            tick = max(common)
            assert ticks[0][tick] == ticks[1][tick] == ticks[2][tick]
            lazy.transport.abort()
            for ws in (ann, *eyes):
                await ws.close()

    run(main())


def test_each_tick_line_records_when_it_ran_and_how_late(tmp_path: Path) -> None:
    async def main() -> dict[int, float]:
        async with running_server(tmp_path) as server:
            ws, _ = await join(server, "ann")
            seen: dict[int, float] = {}
            while len(seen) < 5:
                state = await recv_until(ws, lambda m: m["type"] == "state")
                seen[state["tick"]] = state["time"]
            await ws.close()
            return seen

    seen = run(main())
    log = read_log(next((tmp_path / "logs").glob("*.jsonl")))
    by_tick = {t["tick"]: t for t in log.ticks}
    both = [tick for tick in seen if tick in by_tick]
    assert len(both) >= 3
    for tick in both:  # the state a client gets carries the time its tick line records
        assert by_tick[tick]["time"] == round(seen[tick], 4)
    times = [t["time"] for t in log.ticks]
    assert times == sorted(times) and all(t["late_ms"] >= 0 for t in log.ticks)
