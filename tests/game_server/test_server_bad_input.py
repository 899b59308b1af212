"""Bad input over real connections: errors that name the field, 1009 for big frames, 1008 for
floods, and nothing a client sends can crash an instance or the server (hypothesis fuzzing)."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from serverkit import TIMEOUT, join, recv_json, recv_until, run, running_server, send, url
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from game_server.instance import Phase


async def _closed_code(ws) -> int | None:
    with contextlib.suppress(ConnectionClosed, TimeoutError):
        while True:
            await asyncio.wait_for(ws.recv(), TIMEOUT)
    return ws.close_code


@pytest.mark.parametrize(
    ("frame", "code", "field"),
    [
        ("{oops", "bad_json", None),
        ("42", "not_object", None),
        ('{"type":"fly"}', "unknown_type", "type"),
        ('{"name":"ann"}', "unknown_type", "type"),
        ('{"type":"hello"}', "invalid", "name"),
        ('{"type":"hello","name":"ann","role":"admin"}', "invalid", "role"),
        ('{"type":"hello","name":"ann","colour":"red"}', "invalid", "colour"),
        ('{"type":"act","action":"north"}', "not_joined", None),
    ],
)
def test_bad_messages_get_an_error_naming_the_field_and_the_connection_stays(
    tmp_path: Path, frame: str, code: str, field: str | None
) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server, connect(url(server)) as ws:
            await ws.send(frame)
            err = await recv_json(ws)
            assert err["type"] == "error" and err["code"] == code and err["field"] == field
            await send(ws, type="hello", name="ann")
            assert (await recv_until(ws, lambda m: m["type"] != "state"))["type"] == "welcome"

    run(main())


def test_binary_frames_are_refused_with_an_error(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server, connect(url(server)) as ws:
            await ws.send(b'{"type":"hello","name":"ann"}')
            assert (await recv_json(ws))["code"] == "bad_json"

    run(main())


def test_schema_violations_after_joining_name_the_field(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, _ = await join(server, "ann")
            for frame, field in [
                ('{"type":"act","action":"jump"}', "action"),
                ('{"type":"say","text":""}', "text"),
                ('{"type":"say","text":' + json.dumps("x" * 300) + "}", "text"),
                ('{"type":"answer","item":"polite","value":3}', None),  # too early: not a schema error
                ('{"type":"hello","name":"again"}', None),
            ]:
                await ws.send(frame)
                err = await recv_until(ws, lambda m: m["type"] == "error")
                assert err["field"] == field, (frame, err)
            await send(ws, type="act", action="north")  # still fine
            await recv_until(ws, lambda m: m["type"] == "state")
            await ws.close()

    run(main())


def test_a_frame_over_the_size_limit_closes_with_1009(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path) as server:
            ws, _ = await join(server, "ann")
            await ws.send(json.dumps({"type": "say", "text": "x" * 10_000}))
            assert await _closed_code(ws) == 1009

    run(main())


def test_a_flood_is_rate_limited_then_closed_with_1008(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, rate=10, burst=10, flood_limit=20) as server:
            ws, _ = await join(server, "ann")
            for _ in range(200):
                with contextlib.suppress(ConnectionClosed):
                    await ws.send('{"type":"act","action":"north"}')
            limited = await recv_until(ws, lambda m: m["type"] == "error")
            assert limited["code"] == "rate_limited"
            assert await _closed_code(ws) == 1008
            # the others are fine
            other, welcome = await join(server, "bob")
            assert welcome["type"] == "welcome"
            await other.close()

    run(main())


def test_a_connection_without_hello_is_closed_with_1008(tmp_path: Path) -> None:
    async def main() -> None:
        async with running_server(tmp_path, hello_timeout_s=0.3) as server, connect(url(server)) as ws:
            assert await _closed_code(ws) == 1008

    run(main())


_junk = st.one_of(
    st.text(max_size=300),
    st.binary(max_size=300),
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=30),
        lambda kids: (
            st.lists(kids, max_size=4)
            | st.dictionaries(
                st.sampled_from(["type", "name", "token", "role", "instance", "action", "text", "item", "value"]),
                kids,
                max_size=5,
            )
        ),
        max_leaves=12,
    ).map(json.dumps),
    st.fixed_dictionaries(
        {"type": st.sampled_from(["hello", "act", "say", "emote", "answer", "bye", "state", "welcome"])},
        optional={
            "name": st.text(max_size=40),
            "token": st.text(max_size=70),
            "role": st.sampled_from(["player", "npc", "observer", "root"]),
            "instance": st.sampled_from(["i1", "i2", "zz", ""]),
            "action": st.sampled_from(["north", "stay", "interact", "up", ""]),
            "text": st.text(max_size=300),
            "item": st.text(max_size=40),
            "value": st.integers(-3, 12),
        },
    ).map(json.dumps),
)


def test_nothing_a_client_sends_crashes_an_instance_or_the_server(tmp_path: Path) -> None:
    from comity.commands.play import LocalServer

    async def build():
        cm = running_server(tmp_path, rate=1000, burst=1000, hello_rate=0, max_instances_per_address=0)
        return cm, await cm.__aenter__()

    # The server lives on its own thread and loop, so each example can use asyncio.run.
    holder: dict = {}

    class _Start:
        async def start(self) -> None:
            holder["cm"], holder["server"] = await build()
            self.port = holder["server"].port

        async def stop(self) -> None:
            await holder["cm"].__aexit__(None, None, None)

    local = LocalServer(_Start())
    local.start()
    server = holder["server"]
    try:

        @settings(max_examples=50, deadline=None, suppress_health_check=list(HealthCheck))
        @given(st.lists(_junk, min_size=1, max_size=6), st.booleans())
        def fuzz(frames: list, joined_first: bool) -> None:
            async def main() -> None:
                async with connect(url(server)) as ws:
                    if joined_first:
                        await send(ws, type="hello", name="fuzz")
                    for f in frames:
                        with contextlib.suppress(ConnectionClosed):
                            await ws.send(f)
                    with contextlib.suppress(ConnectionClosed):
                        await ws.send('{"type":"bye"}')
                    code = await _closed_code(ws)
                    assert code in (1000, 1008, 1009), code
                async with connect(url(server)) as probe:  # the server still serves
                    await send(probe, type="hello", name="probe", role="observer")
                    assert (await recv_json(probe))["type"] == "welcome"

            asyncio.run(asyncio.wait_for(main(), 3 * TIMEOUT))

        fuzz()
        for inst in list(server.lobby.instances.values()):
            task = inst._task
            assert task is not None
            if task.done():
                assert task.exception() is None
            assert inst.phase in (Phase.WAITING, Phase.RUNNING, Phase.ENDED, Phase.CLOSED)
    finally:
        local.stop()
