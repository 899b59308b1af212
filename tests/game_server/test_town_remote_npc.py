"""A remote *policy* NPC in the town (``comity npc --town``): the real town server on loopback, real websockets.

``comity serve --town --npc-kinds courier=remote`` lets a connection hold the courier;
with ``occurrences: true`` in its ``hello`` it is told of every occurrence the courier is
cast into and gets that occurrence's own ``state`` frames. The lockstep tests do not start
the town's tick task: the test steps the town (``host.tick()``) once the remote NPC has
answered the last frame, so a run is a function of the seed and of what clients send.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from serverkit import NPC_SECRET, TIMEOUT, run
from townkit import join, recv_until, running_town, send, url
from websockets.exceptions import ConnectionClosed

from comity.cli import main as comity
from game_server import protocol
from game_server.analysis.metrics import episode_record
from game_server.controllers import ControllerContext, build_controller
from game_server.replay import verify_log
from game_server.session_log import read_log
from game_server.town.town_log import read_town_log
from game_server.town.world import TownWorld
from game_server.world import World
from npc_agent.remote import ShadowWorld
from npc_agent.remote_town import RemoteTownNPC
from scenarios.loader import load_scenario
from scenarios.town import TOWNS_DIR, load_town
from tests.conftest import QUICK_SOLVE, quick_town_kinds

pytestmark = pytest.mark.usefixtures("town_plans")  # the NPCs' plans are solved before the servers start

POLICY = f"pogsmdp:{QUICK_SOLVE}"
#: A lockstep run steps the town as fast as the remote NPC answers, far above the 4 Hz a town runs at:
#: its acts would pass the server's message bucket (20 a second), sized for real time.
FAST = {"rate": 10_000.0, "burst": 10_000.0}


async def _settled(server, npc: RemoteTownNPC, task: asyncio.Task) -> None:
    """Wait until the remote NPC has read every occurrence frame sent and the server has every act it sent."""
    host = server.host
    loop = asyncio.get_running_loop()
    deadline = loop.time() + TIMEOUT
    while True:
        p = host.people.get("courier")
        if p is not None and npc.states_read == p.occurrence_states and p.acts == npc.acts_sent:
            return
        if task.done():
            task.result()  # its error, if it failed
            return
        if loop.time() > deadline:
            raise AssertionError(f"the remote NPC did not answer: {npc.states_read=} {npc.acts_sent=}")
        await asyncio.sleep(0.001)


async def _hold(server, npc: RemoteTownNPC) -> asyncio.Task:
    """Start the remote NPC (prepared) and wait until it holds the courier."""
    task = asyncio.create_task(npc.run())
    loop = asyncio.get_running_loop()
    deadline = loop.time() + TIMEOUT
    while "courier" not in server.host.people or npc.welcome is None:
        if task.done():
            task.result()
        assert loop.time() < deadline, "the remote NPC never held the courier"
        await asyncio.sleep(0.005)
    return task


async def _lockstep(server, npc: RemoteTownNPC, task: asyncio.Task, max_ticks: int) -> None:
    for _ in range(max_ticks):
        if task.done():
            break
        server.host.tick()
        await _settled(server, npc, task)
    await asyncio.wait_for(task, TIMEOUT)


def _occurrence_log(run_dir: Path, zone: str, number: int) -> Path:
    (path,) = run_dir.glob(f"*-{zone}-{number}-*.jsonl")
    return path


def _frame(tick: int, positions: dict, objects: list, events: list) -> protocol.State:
    entities = tuple({"id": a, "pos": list(p)} for a, p in positions.items())
    return protocol.State(tick, "npc_0", entities, tuple(objects), tuple(events))


def test_a_remote_policy_npc_plays_two_town_occurrences_and_its_moves_are_its_policys(tmp_path):
    async def main():
        async with running_town(tmp_path, ticking=False, kinds={"courier": "remote"}, limits=FAST) as server:
            npc = RemoteTownNPC(
                url(server), "courier", POLICY, town=load_town("harbour"), secret=NPC_SECRET, occurrences=2
            )
            npc.prepare()  # every zone seat's controller, before it holds the NPC
            task = await _hold(server, npc)
            await _lockstep(server, npc, task, 2000)
            return npc, server.host.run_dir

    npc, run_dir = run(main())
    first, second = npc.played
    # the courier's routine: board the lift downstairs (the NPC seat), then get off upstairs (a person's seat)
    assert (first.start.zone, first.start.seat, first.controller_name) == ("lift_ground", "npc_0", POLICY)
    assert (second.start.zone, second.start.seat, second.controller_name) == (
        "lift_upper",
        "player_0",
        "scripted:polite",
    )
    assert second.start.intention == "exit"  # its routine's intention for that step, told to its holder only
    assert first.end is not None and first.end.goal_reached and second.end is not None
    assert first.decisions and first.decisions[0]["start"]["from"].startswith("situation")  # belief from what it saw
    assert npc.refused == {}  # no late or foreign act

    log1 = _occurrence_log(run_dir, "lift_ground", first.start.number)
    occ = read_log(log1)
    assert occ.header["conditions"]["npc"] == "remote:pogsmdp" and occ.header["conditions"]["npc_client"] == "pogsmdp"
    assert occ.header["seats"]["npc_0"]["controller"] == "client:pogsmdp"
    assert verify_log(log1).ok
    assert episode_record(occ).condition == "remote:pogsmdp"  # comity analyze's group of this occurrence
    # the seat's moves are what the same controller chooses given the logged situation, tick by tick
    sc = load_scenario("elevator")
    ctl = build_controller(POLICY, ControllerContext("npc_0", sc, observed_start=True))
    shadow = ShadowWorld(sc.world, 0, "npc_0")
    start = World(sc.world, occ.header["seed"])
    start.place({s: tuple(c) for s, c in occ.header["placements"].items()}, intentions=occ.header["intentions"])
    snap = start.snapshot()
    w = shadow.start(_frame(0, {e["id"]: e["pos"] for e in snap["entities"]}, snap["objects"], []))
    rng = np.random.default_rng(0)  # a policy's moves draw nothing
    chosen = [ctl.act(w, rng).name.lower()]
    for t in occ.ticks[:-1]:
        w = shadow.sync(_frame(t["tick"], t["positions"], t["objects"], t["events"]))
        chosen.append(ctl.act(w, rng).name.lower())
    logged = [t["actions"]["npc_0"] for t in occ.ticks]
    assert chosen == logged and len(set(logged)) > 1

    log2 = read_log(_occurrence_log(run_dir, "lift_upper", second.start.number))
    assert log2.header["seats"]["player_0"]["controller"] == "client:pogsmdp"
    assert log2.header["conditions"]["npc"] == "scripted:polite"  # the lift's NPC seat upstairs was an extra
    events = [e["event"] for e in read_town_log(run_dir / "town.jsonl").events]
    held = [e for e in events if e["type"] == "npc_held"]
    assert held and held[-1]["controller"] == "pogsmdp" and held[-1]["occurrences"] is True
    started = [e for e in events if e["type"] == "occurrence_started" and "courier" in e["cast"]]
    assert started[0]["kinds"]["courier"] == "remote:pogsmdp"


def _noise_free_lift_town(tmp_path: Path) -> Path:
    """The harbour with the downstairs lift's cue noise at 0: the remote NPC's shadow world draws its
    observation noise from a generator of its own (the occurrence's seed is not sent), so only a
    noise-free zone can be compared move for move with the same NPC in-process."""
    text = (TOWNS_DIR / "harbour.yaml").read_text()
    zone = "  lift_ground:\n    scenario: elevator\n"
    assert text.count(zone) == 1
    path = tmp_path / "harbour.yaml"
    path.write_text(text.replace(zone, zone + "    set: {noise: 0}\n"))
    return path


def test_the_same_policy_npc_in_process_and_remote_plays_the_same_occurrence_on_the_same_seed(tmp_path):
    town_file = _noise_free_lift_town(tmp_path)
    spec = load_town(town_file)
    kinds = {**quick_town_kinds(str(town_file)), "ferryman": "reactive"}  # no other planning NPC to solve for
    local = TownWorld(spec, 5, kinds={**kinds, "courier": POLICY})
    while not any("courier" in r.participants for r in local.records):
        local.step({})
        assert local.tick < 2000
    ref = next(r for r in local.records if "courier" in r.participants)

    async def main():
        async with running_town(
            tmp_path, ticking=False, town=str(town_file), seed=5, kinds={**kinds, "courier": "remote"}, limits=FAST
        ) as server:
            npc = RemoteTownNPC(url(server), "courier", POLICY, town=spec, secret=NPC_SECRET, occurrences=1)
            npc.prepare()
            task = await _hold(server, npc)
            await _lockstep(server, npc, task, 2000)
            return npc, server.host.run_dir

    npc, run_dir = run(main())
    (play,) = npc.played
    assert (play.start.zone, play.start.number) == (ref.zone, ref.number) == ("lift_ground", ref.number)
    occ = read_log(_occurrence_log(run_dir, ref.zone, ref.number))
    assert [t["actions"] for t in occ.ticks] == [t["actions"] for t in ref.ticks]
    assert [t["hash"] for t in occ.ticks] == [t["hash"] for t in ref.ticks]
    assert occ.footer["outcome"] == ref.outcome and occ.footer["reason"] == ref.reason
    assert occ.header["seats"]["npc_0"]["controller"] == "client:pogsmdp"  # and it was the remote that played


def _act_in(occ: Any, action: str, seat: str) -> dict[str, Any]:
    """An ``act`` naming the running occurrence ``occ`` and ``seat``."""
    return {"type": "act", "action": action, "zone": occ.zone.id, "number": occ.number, "seat": seat}


def test_a_hostile_holder_changes_no_occurrence_and_no_log(tmp_path):
    # the same town run twice: with nobody holding the courier (its seats stand still, its routine walks
    # it), and with a hostile holder sending garbage, acts for occurrences and seats it does not play,
    # then a flood; every occurrence comes out the same, tick for tick
    ticks = 320
    ref = TownWorld(load_town("harbour"), 0, kinds={**quick_town_kinds(), "courier": "remote"})
    for _ in range(ticks):
        ref.step({})
    want = {(r.zone, r.number): [t["hash"] for t in r.ticks] for r in ref.records}
    assert len(want) >= 5 and any("courier" in r.participants for r in ref.records)

    async def main():
        async with running_town(tmp_path, ticking=False, kinds={"courier": "remote"}) as server:
            host = server.host
            ws, w = await join(server, "courier", role="npc", secret=NPC_SECRET, occurrences=True)
            assert w["type"] == "town_welcome" and w["player_id"] == "courier"
            codes: list[str] = []
            for i in range(ticks):
                host.tick()
                if i % 40 == 5 and not ws.close_code:
                    others = [o for o in host.town.occurrences().values() if "courier" not in o.seat_of]
                    bad = [{"type": "act", "action": "east", "zone": "bakery", "number": 10**6, "seat": "npc_0"}]
                    if others:  # a running occurrence of someone else's, its NPC seat
                        bad.append(_act_in(others[0], "west", "npc_0"))
                    mine = [o for o in host.town.occurrences().values() if "courier" in o.seat_of]
                    if mine:  # its own occurrence, a seat it does not play
                        bad.append(_act_in(mine[0], "north", "player_9"))
                    for m in bad:
                        await ws.send(json.dumps(m))
                    await ws.send("{not json")
                    await ws.send(json.dumps({"type": "act", "action": "north", "zone": "x"}))  # zone without the rest
                    for _ in bad + [0, 0]:
                        codes.append((await recv_until(ws, lambda m: m["type"] == "error"))["code"])
                    # the server's message bucket (20 a second, bursts of 40) refills: these are refused for
                    # what they say, not for their rate (the flood below is that)
                    await asyncio.sleep(0.3)
                if i == 250:  # a flood: refused past the bucket, then the connection is closed

                    async def drain() -> None:  # read what the server sends, so that its close gets through
                        with contextlib.suppress(ConnectionClosed):
                            while True:
                                await ws.recv()

                    reader = asyncio.create_task(drain())
                    with contextlib.suppress(ConnectionClosed):
                        for _ in range(400):
                            await ws.send(json.dumps({"type": "act", "action": "zzz"}))
                            await asyncio.sleep(0)
                    await asyncio.wait_for(reader, TIMEOUT)
                    assert ws.close_code == 1008
                    await asyncio.sleep(0.05)
                    assert host.people["courier"].member is None  # dropped (held for a reconnect): the routine walks it
                await asyncio.sleep(0)
            return codes, host.run_dir

    codes, run_dir = run(main())
    assert {"wrong_occurrence", "bad_json", "invalid"} <= set(codes)
    assert "not_your_seat" in codes
    got = {}
    for path in run_dir.glob("*.jsonl"):
        if path.name == "town.jsonl":
            continue
        log = read_log(path)
        c = log.header["conditions"]
        got[(c["zone"], c["occurrence"])] = [t["hash"] for t in log.ticks]
        assert verify_log(path).ok
    assert got == want
    assert read_town_log(run_dir / "town.jsonl").raw.chain.ok


def test_comity_npc_town_plays_an_occurrence_from_a_subprocess_and_says_why_it_cannot_hold_an_npc(tmp_path, capsys):
    # the town steps (lockstep) once the subprocess holds the courier and has answered each frame
    env = {**os.environ, "COMITY_NPC_SECRET": NPC_SECRET}

    def comity_npc(server, *args: str):
        return asyncio.create_subprocess_exec(
            *(sys.executable, "-m", "comity", "npc", url(server), "--town", "harbour", *args),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=env,
        )

    async def main():
        async with running_town(tmp_path, ticking=False, kinds={"courier": "remote"}, limits=FAST) as server:
            host = server.host
            proc = await comity_npc(server, "--name", "courier", "--policy", POLICY, "--occurrences", "1", "--json")
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 3 * TIMEOUT  # its start: imports, plans from the cache
            while "courier" not in host.people:
                assert loop.time() < deadline and proc.returncode is None, "comity npc never held the courier"
                await asyncio.sleep(0.01)
            ended = 0
            while proc.returncode is None and host.town.tick < 2000:
                was = host.people["courier"].playing if "courier" in host.people else None
                host.tick()
                ended += was is not None and was.occurrence.done  # its last frame: nothing to answer
                deadline = loop.time() + TIMEOUT
                while (
                    "courier" in host.people
                    and host.people["courier"].acts + ended < host.people["courier"].occurrence_states
                ):
                    assert loop.time() < deadline, "comity npc did not answer"
                    await asyncio.sleep(0.001)
                await asyncio.sleep(0)
            out, err = await asyncio.wait_for(proc.communicate(), TIMEOUT)
            assert proc.returncode == 0, err.decode()
            (line,) = out.decode().splitlines()
            played = json.loads(line)
            assert (played["zone"], played["seat"], played["controller"]) == ("lift_ground", "npc_0", POLICY)
            assert (
                played["goal_reached"] is True
                and played["decisions"] > 0
                and played["frames"] == played["world_ticks"] + 1
            )
            # the command's own refusal (in a thread: it runs its own event loop), exit code 2
            argv = ["npc", url(server), "--town", "harbour", "--name", "baker", "--policy", "reactive"]
            code = await asyncio.wait_for(asyncio.to_thread(comity, [*argv, "--secret", NPC_SECRET]), TIMEOUT)
            return played, host.run_dir, code

    played, run_dir, code = run(main())
    err = capsys.readouterr().err
    assert code == 2 and "npc_not_client" in err and "--npc-kinds baker=remote" in err
    log = read_log(_occurrence_log(run_dir, played["zone"], played["number"]))
    assert log.header["seats"]["npc_0"]["controller"] == "client:pogsmdp"
    assert log.header["conditions"]["npc"] == "remote:pogsmdp"


def test_the_refusals_of_a_remote_npc_name_what_is_wrong(tmp_path):
    async def refused(server, name: str, secret: str = NPC_SECRET) -> str:
        npc = RemoteTownNPC(url(server), name, "reactive", town=load_town("harbour"), secret=secret)
        with pytest.raises(ValueError) as err:
            await asyncio.wait_for(npc.run(), TIMEOUT)
        return str(err.value)

    async def main():
        async with running_town(tmp_path, kinds={"courier": "remote"}) as server:
            assert "npc_not_allowed" in await refused(server, "courier", "wrong-secret-0123456789")
            msg = await refused(server, "nobody")  # told before it connects: the town file has no such NPC
            assert "no NPC 'nobody'" in msg and "courier" in msg
            _n, w = await join(server, "nobody", role="npc", secret=NPC_SECRET, occurrences=True)
            assert w["code"] == "no_town_npc" and "courier" in w["message"]
            msg = await refused(server, "ferryman")
            assert "npc_not_client" in msg and "--npc-kinds ferryman=remote" in msg
            ws, w = await join(server, "courier", role="npc", secret=NPC_SECRET, occurrences=True)
            assert w["type"] == "town_welcome"
            assert "npc_taken" in await refused(server, "courier")
            _p, w = await join(server, "ann", occurrences=True)  # a person cannot ask for occurrences
            assert w["type"] == "error" and w["code"] == "invalid" and w["field"] == "role"
            await send(ws, type="act", action="north", zone="lift_ground", number=0, seat="npc_0")
            err = await recv_until(ws, lambda m: m["type"] == "error")
            assert err["code"] == "wrong_occurrence" and err["field"] == "zone"

    run(main())


def test_the_occurrence_messages_validate_and_round_trip():
    start = protocol.OccurrenceStart(
        "lift_ground",
        3,
        "elevator",
        "ab" * 16,
        {"noise": "0"},
        "npc_0",
        "npc",
        None,
        {"npc_0": "npc", "player_0": "person"},
        4.0,
        ("###", "#.#"),
        (4, 2),
        "ground",
        42,
    )
    assert protocol.parse_server(protocol.encode(start)) == start
    end = protocol.OccurrenceEnd("lift_ground", 3, "npc_0", "end_condition", True, {"agents": {}}, {}, 32, 80)
    assert protocol.parse_server(protocol.encode(end)) == end
    act = protocol.Act("north", "lift_ground", 3, "npc_0")
    assert protocol.parse_client(protocol.encode(act)) == act
    with pytest.raises(protocol.ProtocolError) as err:
        protocol.parse_client('{"type": "act", "action": "north", "seat": "npc_0"}')
    assert err.value.field == "zone" and "go together" in err.value.message
    hello = protocol.parse_client('{"type": "hello", "name": "courier", "role": "npc", "occurrences": true}')
    assert hello.occurrences is True
    with pytest.raises(protocol.ProtocolError):
        protocol.parse_server(json.dumps({**protocol.to_dict(end), "goal_reached": "yes"}))


def test_comity_npc_town_refuses_bad_options_before_connecting(capsys):
    assert comity(["npc", "ws://127.0.0.1:9", "--town"]) == 2
    assert "--town needs --name ID" in capsys.readouterr().err
    assert comity(["npc", "ws://127.0.0.1:9", "--occurrences", "2"]) == 2
    assert "--occurrences: only with --town" in capsys.readouterr().err
    assert comity(["npc", "ws://127.0.0.1:9", "--town", "--name", "courier", "--policy", "pogsmdp:bogus=1"]) == 2
    assert "bogus=1" in capsys.readouterr().err
    assert comity(["npc", "ws://127.0.0.1:9", "--town", "no_such_town", "--name", "courier"]) == 2
    assert "no such town file" in capsys.readouterr().err


def test_a_remote_npc_stopped_lets_go_of_the_town_npc_at_once(tmp_path):
    # Ctrl-C (the task cancelled) says bye: the courier is released now, not after the grace period,
    # so a restarted comity npc holds it again at once
    async def main():
        async with running_town(tmp_path, ticking=False, kinds={"courier": "remote"}, grace=60.0) as server:
            npc = RemoteTownNPC(url(server), "courier", "reactive", town=load_town("harbour"), secret=NPC_SECRET)
            npc.prepare()
            task = await _hold(server, npc)
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task
            loop = asyncio.get_running_loop()
            deadline = loop.time() + TIMEOUT
            while "courier" in server.host.people:
                assert loop.time() < deadline, "the courier is still held"
                await asyncio.sleep(0.01)
            again = RemoteTownNPC(url(server), "courier", "reactive", town=npc.town, secret=NPC_SECRET)
            again.prepare()
            (await _hold(server, again)).cancel()

    run(main())
