"""Fuzzing the wire protocol against the real server, with an honest player beside it.

Each hypothesis example is one hostile connection: mutated messages, unicode edge
cases, binary and fragmented frames, messages out of order, forged and replayed
tokens, other players' instance ids, pings. The run asserts that no traceback is
logged, that every hostile connection ends within the timeout with a close code a
hostile client deserves (never 1011), that no instance task died, and that the
honest player's states kept coming at its tick rate the whole time.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
import urllib.request
from pathlib import Path
from typing import Any

import pytest
from fuzzkit import TIMEOUT, HonestPlayer, ServerThread, no_tracebacks
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

pytestmark = pytest.mark.fuzz

TICK_HZ = 10.0

#: Strings that have broken servers: lone surrogates, controls, bidi overrides,
#: noncharacters, byte-order marks, combining marks, astral characters, long runs.
UNICODE_EDGES = [
    "\ud800",
    "\udfff",
    "a\udc00b",
    "\x00",
    "\x1b[2J",
    "\x7f",
    "\x85",
    "\u202e",
    "\u2066x\u2069",
    "\u200f",
    "\ufeff",
    "\ufffe",
    "\uffff",
    "\U0010ffff",
    "e\u0301\u0301\u0301\u0301",
    "\U0001f600" * 70,
    "ﷺ" * 100,
    "x" * 281,
    "",
    " ",
]

_VALID: dict[str, dict[str, Any]] = {
    "hello": {"type": "hello", "name": "fuzz"},
    "act": {"type": "act", "action": "north"},
    "say": {"type": "say", "text": "hi"},
    "emote": {"type": "emote", "text": "waves"},
    "answer": {"type": "answer", "item": "polite", "value": 3},
    "bye": {"type": "bye"},
}

_json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
    | st.sampled_from(UNICODE_EDGES),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=8), kids, max_size=3),
    max_leaves=8,
)

_fields = st.sampled_from(["type", "name", "token", "role", "instance", "action", "text", "item", "value", "secret"])


@st.composite
def mutated(draw: st.DrawFn) -> str:
    """A valid message with one field replaced, removed or added."""
    msg = dict(_VALID[draw(st.sampled_from(sorted(_VALID)))])
    how = draw(st.sampled_from(["replace", "remove", "add", "unicode"]))
    key = draw(_fields)
    if how == "remove":
        msg.pop(key, None)
    elif how == "unicode":
        msg[draw(st.sampled_from(["name", "text", "item"]))] = draw(st.sampled_from(UNICODE_EDGES)) + draw(
            st.text(max_size=5)
        )
    else:
        msg[key] = draw(_json_values)
    return json.dumps(msg, allow_nan=True)  # ensure_ascii: surrogates travel as \\ud800 escapes


_raw_text = st.one_of(
    st.text(max_size=200),
    st.sampled_from(["", "{", "[]", "null", "1e999", '{"type":', '{"type":"hello","name":"a"' * 40, "[" * 5000]),
)

#: A token of the right shape that no seat holds.
_forged_token = st.text(
    alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-", min_size=16, max_size=64
)

#: A say, emote or hello whose text is a unicode edge case (with some ordinary text around it).
_edgy = st.tuples(
    st.sampled_from([("say", "text"), ("emote", "text"), ("hello", "name"), ("answer", "item")]),
    st.sampled_from(UNICODE_EDGES),
    st.text(max_size=4),
).map(lambda t: ("text", json.dumps({**_VALID[t[0][0]], t[0][1]: t[2] + t[1]})))

STEPS = st.one_of(
    _edgy,
    mutated().map(lambda t: ("text", t)),
    _raw_text.map(lambda t: ("text", t)),
    st.binary(max_size=200).map(lambda b: ("binary", b)),
    st.lists(st.text(max_size=30), min_size=2, max_size=5).map(lambda parts: ("fragments", parts)),
    st.sampled_from(sorted(_VALID)).map(lambda k: ("valid", k)),  # in whatever order they come
    _forged_token.map(lambda t: ("forged_token", t)),
    st.sampled_from(["player", "npc", "observer"]).map(lambda r: ("their_instance", r)),
    st.just(("replay_token", None)),
    st.integers(1, 30).map(lambda n: ("pings", n)),
)

#: What a hostile connection may be closed with: normal, policy (flood, pings, no hello), too big.
ALLOWED_CLOSE = {1000, 1001, 1008, 1009}


async def _hostile(url: str, steps: list[tuple[str, Any]], honest_instance: str | None, seated: bool) -> int | None:
    """Play one hostile connection (``seated``: say a valid hello first); returns its close code."""
    token: str | None = None
    async with connect(url, max_size=2**20) as ws:

        async def send(frame: Any) -> None:
            with contextlib.suppress(ConnectionClosed):
                await ws.send(frame)

        if seated:
            await send(json.dumps(_VALID["hello"]))

        for kind, arg in steps:
            if kind == "text" or kind == "binary":
                await send(arg)
            elif kind == "fragments":
                await send(iter(arg))  # one message, several websocket frames
            elif kind == "valid":
                await send(json.dumps(_VALID[arg]))
            elif kind == "forged_token":
                await send(json.dumps({"type": "hello", "name": "forger", "token": arg}))
            elif kind == "their_instance" and honest_instance is not None:
                await send(json.dumps({"type": "hello", "name": "intruder", "role": arg, "instance": honest_instance}))
            elif kind == "replay_token" and token is not None:
                await send(json.dumps({"type": "hello", "name": "replay", "token": token}))
            elif kind == "pings":
                with contextlib.suppress(ConnectionClosed):
                    for _ in range(arg):
                        await ws.ping()
            with contextlib.suppress(TimeoutError, ConnectionClosed, ValueError):
                while True:  # read what the server said (a welcome gives us a token to replay later)
                    msg = json.loads(await asyncio.wait_for(ws.recv(), 0.02))
                    if isinstance(msg, dict) and msg.get("type") == "welcome" and msg.get("player_id"):
                        token = msg["token"]
        await send('{"type":"bye"}')
        with contextlib.suppress(ConnectionClosed, TimeoutError):
            while True:
                await asyncio.wait_for(ws.recv(), TIMEOUT)
        return ws.close_code


def _healthz(port: int) -> int:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=TIMEOUT) as r:
        return r.status


def test_hostile_connections_hurt_nobody(tmp_path: Path) -> None:
    # the questionnaire is skipped so that an episode that ends frees its instance at once
    box = ServerThread(tmp_path, tick_hz=TICK_HZ, questionnaire=(), rate=200, burst=200)
    server = box.start()
    url = f"ws://127.0.0.1:{server.port}"
    honest = HonestPlayer(url)
    codes: list[int | None] = []
    try:
        with no_tracebacks() as tracebacks:
            honest.start()
            deadline = time.monotonic() + TIMEOUT
            while honest.welcome is None and time.monotonic() < deadline:
                time.sleep(0.02)
            assert honest.welcome is not None, honest.errors
            honest_instance = honest.welcome["instance"]
            time.sleep(0.5)
            began = time.monotonic()

            @settings(
                max_examples=60,
                deadline=None,
                derandomize=True,
                suppress_health_check=list(HealthCheck),
                database=None,
            )
            @given(st.lists(STEPS, min_size=1, max_size=8), st.booleans())
            def fuzz(steps: list[tuple[str, Any]], seated: bool) -> None:
                code = asyncio.run(asyncio.wait_for(_hostile(url, steps, honest_instance, seated), 3 * TIMEOUT))
                codes.append(code)
                assert code in ALLOWED_CLOSE, (code, steps)

            fuzz()
            ended = time.monotonic()
            assert _healthz(server.port) == 200
        assert not tracebacks.records, [r.getMessage() for r in tracebacks.records]
        # the honest player kept its tick rate while the fuzzer ran (episode after episode)
        assert honest.closed is None, honest.closed
        assert honest.rate(began, ended) >= 0.5 * TICK_HZ, honest.rate(began, ended)
        assert honest.worst_gap(began) < 2.0, honest.worst_gap(began)
        assert honest.ticks == sorted(honest.ticks)
        tasks = box.call(lambda: [(i.id, i._task) for i in server.lobby.instances.values()])
        for iid, task in tasks:
            assert task is not None
            if task.done():
                assert task.exception() is None, iid
        stats = box.call(lambda: server.lobby.instances[honest_instance].stats)
        assert stats.ticks >= 0.5 * TICK_HZ * (ended - began)
    finally:
        honest.stop()
        box.stop()
    assert len(codes) == 60


async def _many_hellos(url: str, n: int) -> list[str]:
    out = []
    for i in range(n):
        ws: ClientConnection
        async with connect(url) as ws:
            await ws.send(json.dumps({"type": "hello", "name": f"flood{i}"}))
            msg = json.loads(await asyncio.wait_for(ws.recv(), TIMEOUT))
            out.append(msg.get("code") or msg["type"])
    return out


def test_an_instance_flood_is_capped_and_the_honest_player_keeps_its_rate(tmp_path: Path) -> None:
    """Issue 13's defect 4 as a fuzz-suite run: one address asks for 200 instances in a hurry."""
    box = ServerThread(tmp_path, tick_hz=TICK_HZ, questionnaire=())
    server = box.start()
    url = f"ws://127.0.0.1:{server.port}"
    honest = HonestPlayer(url)
    try:
        honest.start()
        time.sleep(0.5)
        began = time.monotonic()
        answers = asyncio.run(asyncio.wait_for(_many_hellos(url, 200), 6 * TIMEOUT))
        time.sleep(1.0)
        ended = time.monotonic()
        live = box.call(lambda: sum(1 for i in server.lobby.instances.values() if i.phase.name == "RUNNING"))
        assert answers.count("welcome") <= 20 and {"rate_limited", "too_many_instances"} & set(answers)
        assert live <= 17  # the flood's instances (at most 16 per address) and the honest player's
        assert honest.rate(began, ended) >= 0.5 * TICK_HZ and honest.worst_gap(began) < 2.0
    finally:
        honest.stop()
        box.stop()
