"""The NPC as its own process over the wire protocol, against a real server on loopback."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys

import pytest

from comity.commands.serve import build_server
from game_server.session_log import read_log
from npc_agent.controller import PolicyController, ReactiveController
from npc_agent.remote import RemoteNPC

TIMEOUT = float(os.environ.get("COMITY_TEST_TIMEOUT", "10"))
#: The operator's NPC secret (``comity serve`` prints its own; ``comity npc --secret`` passes it).
SECRET = "operator-secret-0123456789"


async def serve_and(tmp_path, coro_factory, *, npc="remote", open_instance=True, pass_server=False):
    server = build_server(
        "elevator",
        port=0,
        log_dir=str(tmp_path / "logs"),
        tick_hz=40.0,  # ten times the scenario's rate: the episode takes under a second
        npc=npc,
        seats="player_0=scripted",
        seed=3,
        overrides={"noise": "0.4"},
        questionnaire_timeout_s=1.0,
        limits={"npc_secret": SECRET},
    )
    await server.start()

    if open_instance:
        server.lobby.new_instance()  # nobody human: open the instance the NPC joins (it waits for the NPC)
    try:
        url = f"ws://127.0.0.1:{server.port}"
        coro = coro_factory(url, server) if pass_server else coro_factory(url)
        return await asyncio.wait_for(coro, 6 * TIMEOUT)
    finally:
        await server.stop()


def test_remote_pogsmdp_npc_plays_a_whole_episode_over_a_websocket(tmp_path, elevator_04, elevator_plans):
    npc = PolicyController(elevator_plans["pogsmdp"], "npc_0")

    async def play(url):
        client = RemoteNPC(url, elevator_04, npc, seed=1, secret=SECRET)
        end = await client.run()
        return client, end

    client, end = asyncio.run(serve_and(tmp_path, play))
    assert client.welcome is not None and client.welcome.player_id == "npc_0"
    assert client.ended_tick is not None
    (log,) = (tmp_path / "logs").glob("*.jsonl")
    footer = read_log(log).footer  # the server's own account of the episode
    agents = footer["outcome"]["agents"]
    assert agents["npc_0"]["goal_reached"]
    assert agents["player_0"]["goal_reached"]
    assert footer["metrics"]["agents"]["npc_0"]["ticks_blocking"] == 0
    ticks = [d["tick"] for d in client.decisions]
    assert len(ticks) >= 6 and all(b - a >= 4 for a, b in zip(ticks, ticks[1:], strict=False))


def test_remote_npc_refuses_a_server_running_another_scenario(tmp_path, npc_cache):
    from scenarios.loader import load_scenario

    other = load_scenario("queue")

    async def play(url):
        return await RemoteNPC(url, other, ReactiveController("npc_0"), secret=SECRET).run()

    with pytest.raises(ValueError, match="plays 'elevator'"):
        asyncio.run(serve_and(tmp_path, play))


def test_remote_npc_refuses_a_town_server_saying_how_to_join_a_town_as_an_npc(tmp_path, npc_cache, town_plans):
    from comity.commands._town_serve import build_town_server
    from scenarios.loader import load_scenario
    from tests.conftest import quick_town_kinds

    async def main():
        kinds = quick_town_kinds()
        server = build_town_server("harbour", port=0, log_dir=None, limits={"npc_secret": SECRET}, kinds=kinds)
        await server.start()
        try:
            url = f"ws://127.0.0.1:{server.port}"
            npc = RemoteNPC(url, load_scenario("queue"), ReactiveController("npc_0"), secret=SECRET)
            return await asyncio.wait_for(npc.run(), 6 * TIMEOUT)
        finally:
            await server.stop()

    with pytest.raises(ValueError, match="hosts the town 'harbour'.*comity npc URL --town --name NAME.*--role npc"):
        asyncio.run(main())


def test_comity_npc_process_takes_the_npc_seat(tmp_path, npc_cache):
    async def play(url):
        env = {**os.environ, "COMITY_CACHE": str(npc_cache.root)}
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "comity", "npc", url, "--scenario", "elevator", "--policy", "reactive",
            "--set", "noise=0.4", "--json", "--secret", SECRET,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
        )  # fmt: skip
        out, err = await proc.communicate()
        return proc.returncode, out, err

    rc, out, err = asyncio.run(serve_and(tmp_path, play))
    assert rc == 0, err.decode()
    result = json.loads(out)
    assert result["ended_tick"] is not None
    (log,) = (tmp_path / "logs").glob("*.jsonl")
    contents = read_log(log)
    assert contents.footer["outcome"]["agents"]["npc_0"]["goal_reached"]
    # the log says which controller the remote NPC ran, not just "remote"
    assert contents.header["seats"]["npc_0"]["controller"] == "client:reactive"
    assert contents.header["conditions"]["npc"] == "remote:reactive"


def test_comity_npc_started_before_anyone_joined_waits_for_a_seat(tmp_path, npc_cache):
    opened = []

    async def play(url, server):
        env = {**os.environ, "COMITY_CACHE": str(npc_cache.root)}
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "comity", "npc", url, "--policy", "reactive", "--set", "noise=0.4", "--json",
            "--secret", SECRET, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
        )  # fmt: skip
        err = b""
        while b"waiting for a seat" not in err:  # refused while no instance exists...
            line = await asyncio.wait_for(proc.stderr.readline(), 6 * TIMEOUT)
            assert line, err.decode()
            err += line
        server.lobby.new_instance()  # ...until one opens (as when a person joins)
        opened.append(True)
        out, rest = await proc.communicate()
        return proc.returncode, out, err + rest

    rc, out, err = asyncio.run(serve_and(tmp_path, play, open_instance=False, pass_server=True))
    assert rc == 0, err.decode()
    assert opened and json.loads(out)["ended_tick"] is not None


def test_comity_npc_gives_up_waiting_after_wait_seconds(tmp_path, npc_cache, capsys):
    async def play(url):
        env = {**os.environ, "COMITY_CACHE": str(npc_cache.root)}
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "comity", "npc", url, "--policy", "reactive", "--set", "noise=0.4", "--wait", "1",
            "--secret", SECRET, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
        )  # fmt: skip
        out, err = await proc.communicate()
        return proc.returncode, out, err

    rc, _, err = asyncio.run(serve_and(tmp_path, play, open_instance=False))
    assert rc == 2
    assert "no_seat" in err.decode().splitlines()[-1] and "Traceback" not in err.decode()


def test_a_waiting_npc_without_the_secret_is_refused_at_once(tmp_path, elevator_04):
    async def play(url):
        client = RemoteNPC(url, elevator_04, ReactiveController("npc_0"), secret="not-the-operators-secret")
        return await client.run()  # no seat_wait_s: it would wait for ever on no_seat, never on the secret

    with pytest.raises(ValueError, match="npc_not_allowed"):
        asyncio.run(serve_and(tmp_path, play, open_instance=False))


def test_comity_npc_bad_input_is_an_error_not_a_traceback(capsys):
    from comity.cli import main

    assert main(["npc", "http://x", "--policy", "reactive"]) == 2
    assert main(["npc", "ws://127.0.0.1:9", "--policy", "telepath"]) == 2
    err = capsys.readouterr().err
    assert "comity npc: error:" in err and "Traceback" not in err
