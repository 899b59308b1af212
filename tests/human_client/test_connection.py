"""The client's connection reconnects by itself after a drop and gets its avatar back."""

from __future__ import annotations

import asyncio
from pathlib import Path

from game_server import protocol
from human_client.connection import Connection, Status

TIMEOUT = 10.0
SECRET = "a-test-secret-of-24-chrs"  # the protocol takes 16 to 128 URL-safe characters


async def _next(conn: Connection, kind: type | str) -> object:
    async def loop() -> object:
        while True:
            msg = await conn.incoming.get()
            if (isinstance(kind, str) and isinstance(msg, Status) and msg.kind == kind) or (
                isinstance(kind, type) and isinstance(msg, kind)
            ):
                return msg

    return await asyncio.wait_for(loop(), TIMEOUT)


def test_after_a_dropped_connection_the_client_reconnects_with_its_token(tmp_path: Path) -> None:
    from comity.commands.serve import build_server

    async def main() -> None:
        server = build_server(port=0, log_dir=str(tmp_path), tick_hz=20, overrides={"door_time": "25 s"})
        await server.start()
        try:
            conn = Connection(f"ws://127.0.0.1:{server.port}", "ann")
            runner = asyncio.create_task(conn.run())
            first = await _next(conn, protocol.Welcome)
            assert isinstance(first, protocol.Welcome)
            for client in list(server.clients):  # the network drops
                client.ws.transport.abort()
            await _next(conn, "reconnecting")
            again = await _next(conn, protocol.Welcome)
            assert isinstance(again, protocol.Welcome)
            assert again.player_id == first.player_id and again.instance == first.instance
            assert again.token == first.token
            await _next(conn, protocol.State)
            await conn.bye()
            await asyncio.wait_for(runner, TIMEOUT)
        finally:
            await server.stop()

    asyncio.run(main())


def test_a_server_that_is_not_there_ends_in_a_closed_status(tmp_path: Path) -> None:
    async def main() -> None:
        conn = Connection("ws://127.0.0.1:9", "ann", give_up_s=0.5)
        await asyncio.wait_for(conn.run(), TIMEOUT)
        statuses = []
        while not conn.incoming.empty():
            statuses.append(conn.incoming.get_nowait())
        assert statuses[-1] == Status("closed", statuses[-1].detail)  # type: ignore[union-attr]
        assert "cannot connect to ws://127.0.0.1:9" in statuses[-1].detail  # type: ignore[union-attr]

    asyncio.run(main())


def test_a_held_key_is_coalesced_into_at_most_a_dozen_acts_a_second() -> None:
    sent: list[str] = []

    class Recorder(Connection):
        async def send(self, msg: protocol.ClientMessage) -> bool:
            assert isinstance(msg, protocol.Act)
            sent.append(msg.action)
            return True

    async def main() -> None:
        conn = Recorder("ws://unused", "ann")
        for i in range(30):  # a key repeating at 100 Hz for 0.3 s, last press "east"
            await conn.act("north" if i < 29 else "east")
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.2)

    asyncio.run(main())
    assert 2 <= len(sent) <= 6
    assert sent[0] == "north" and sent[-1] == "east"  # the newest action is never lost


def test_an_unusable_address_closes_at_once_instead_of_hanging() -> None:
    async def main() -> Status:
        conn = Connection("ws://127.0.0.1:99999", "x")
        await asyncio.wait_for(conn.run(), TIMEOUT)
        return await _next(conn, "closed")  # type: ignore[return-value]

    closed = asyncio.run(main())
    assert "cannot connect" in closed.detail and "99999" in closed.detail


def test_bye_while_the_handshake_never_comes_closes_at_once() -> None:
    import socket
    import time

    silent = socket.socket()  # accepts the TCP connection, never answers the websocket handshake
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)

    async def main() -> float:
        conn = Connection(f"ws://127.0.0.1:{silent.getsockname()[1]}", "x")
        runner = asyncio.create_task(conn.run())
        await asyncio.sleep(0.5)
        start = time.monotonic()
        await conn.bye()
        await asyncio.wait_for(runner, TIMEOUT)
        await _next(conn, "closed")
        return time.monotonic() - start

    try:
        assert asyncio.run(main()) < 1.0
    finally:
        silent.close()


def test_url_problems_are_named() -> None:
    from human_client.connection import url_problem

    assert url_problem("ws://127.0.0.1:8765") is None
    assert url_problem("ws://[::1]:8765") is None
    assert "out of range" in (url_problem("ws://127.0.0.1:99999") or "")
    assert "bad port" in (url_problem("ws://127.0.0.1:http") or "")
    assert "not a ws://" in (url_problem("http://x") or "")
    assert "no host" in (url_problem("ws://:8765") or "")


def test_a_person_takes_the_npc_seat_only_with_the_servers_secret(tmp_path: Path) -> None:
    from comity.commands.serve import build_server

    async def main() -> None:
        server = build_server(
            port=0, log_dir=str(tmp_path), tick_hz=20, overrides={"door_time": "25 s"}, limits={"npc_secret": SECRET}
        )
        await server.start()
        try:
            url = f"ws://127.0.0.1:{server.port}"
            player = Connection(url, "ann")
            player_task = asyncio.create_task(player.run())
            welcome = await _next(player, protocol.Welcome)
            assert isinstance(welcome, protocol.Welcome)

            intruder = Connection(url, "eve", "npc", welcome.instance, give_up_s=0.5)
            intruder_task = asyncio.create_task(intruder.run())
            refused = await _next(intruder, protocol.Error)
            assert isinstance(refused, protocol.Error) and refused.code == "npc_not_allowed"
            await intruder.bye()
            await asyncio.wait_for(intruder_task, TIMEOUT)

            npc = Connection(url, "bob", "npc", welcome.instance, secret=SECRET)
            npc_task = asyncio.create_task(npc.run())
            seated = await _next(npc, protocol.Welcome)
            assert isinstance(seated, protocol.Welcome)
            assert seated.instance == welcome.instance and seated.player_id == "npc_0"
            for conn, task in ((npc, npc_task), (player, player_task)):
                await conn.bye()
                await asyncio.wait_for(task, TIMEOUT)
        finally:
            await server.stop()

    asyncio.run(main())
