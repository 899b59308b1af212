"""The remote policy NPC in the town (``comity npc --town``) against the same NPC in-process, paired on town seeds.

One command, prints a table::

    .venv/bin/python bench/town_remote_npc.py                       # seeds 0 1 2, 1200 town ticks each
    .venv/bin/python bench/town_remote_npc.py --seeds 0 --ticks 600 --noise-free

For each seed the harbour runs twice for the same number of town ticks, nobody else
connected: once with the courier played in-process by ``--policy`` (a town agent of
that kind), once with ``--npc-kinds courier=remote`` on the real town server on
loopback and :class:`npc_agent.remote_town.RemoteTownNPC` holding the courier with
the same policy, stepped in lockstep (the next town tick once the remote has
answered the last frame, so the run does not depend on the machine's speed). Per
seed and side: the courier's occurrences, those in the scenario's NPC seat, goals
reached; then how many occurrences of the two runs are the same (same zone and
number, same actions every world tick) before the first that differs. The remote's
shadow world draws its own observation noise (the occurrence's seed is not sent) and a
person's seat played by a scripted convention its own generator, so runs part at the
first occurrence where a noisy cue or a scripted draw differs; ``--noise-free`` sets
the harbour's cue noise to 0 in every zone. Also the remote's time per frame
(shadow sync and decision, median and 99th percentile) and the lockstep round trip
per town tick, with the machine's load average (the machine is shared).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["main"]

QUICK = "solver=perseus,time_limit=600,precision=0.01,max_iterations=8"


def _town_file(noise_free: bool, out: Path) -> str:
    from scenarios.town import TOWNS_DIR

    if not noise_free:
        return "harbour"
    text = (TOWNS_DIR / "harbour.yaml").read_text()
    # every zone: its scenario's cue noise at 0 (a zone with a set: gets noise added to it)
    text = re.sub(r"(\n  [a-z_]+:\n    scenario: [a-z_]+\n)(    set: \{)", r"\1\2noise: 0, ", text)
    text = re.sub(r"(\n  [a-z_]+:\n    scenario: [a-z_]+\n)(?!    set:)", r"\1    set: {noise: 0}\n", text)
    path = out / "harbour.yaml"
    path.write_text(text)
    return str(path)


def _kinds(town: str, options: str) -> dict[str, str]:
    from npc_agent.controller import POLICY_KINDS
    from scenarios.town import load_town

    return {n.id: f"{n.kind}:{options}" for n in load_town(town).npcs.values() if n.kind in POLICY_KINDS}


def _in_process(town: str, seed: int, ticks: int, kinds: dict[str, str], policy: str) -> list[Any]:
    from game_server.town.world import TownWorld
    from scenarios.town import load_town

    world = TownWorld(load_town(town), seed, kinds={**kinds, "courier": policy})
    for _ in range(ticks):
        world.step({})
    return [r for r in world.records if "courier" in r.participants]


async def _remote(town: str, seed: int, ticks: int, kinds: dict[str, str], policy: str, logs: Path) -> dict[str, Any]:
    from comity.commands._town_serve import build_town_server
    from game_server.server import GameServer
    from game_server.session_log import read_log
    from npc_agent.remote_town import RemoteTownNPC
    from scenarios.town import load_town

    secret = "bench-secret-0123456789"
    server = build_town_server(
        town,
        port=0,
        log_dir=str(logs),
        seed=seed,
        kinds={**kinds, "courier": "remote"},
        limits={"npc_secret": secret, "rate": 1e6, "burst": 1e6},  # lockstep runs far above real time
    )
    await GameServer.start(server)  # the listener only: the bench steps the town
    frame_ms: list[float] = []
    npc = RemoteTownNPC(f"ws://127.0.0.1:{server.port}", "courier", policy, town=load_town(town), secret=secret)
    act = npc._act

    def timed(play: Any, state: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return act(play, state)
        finally:
            frame_ms.append(1000 * (time.perf_counter() - t0))

    npc._act = timed  # type: ignore[method-assign]
    npc.prepare()
    task = asyncio.create_task(npc.run())
    host = server.host
    while "courier" not in host.people or npc.welcome is None:
        await asyncio.sleep(0.005)
    tick_ms: list[float] = []
    try:
        for _ in range(ticks):
            t0 = time.perf_counter()
            host.tick()
            while True:
                p = host.people["courier"]
                if npc.states_read == p.occurrence_states and p.acts == npc.acts_sent:
                    break
                if task.done():
                    task.result()
                await asyncio.sleep(0)
            tick_ms.append(1000 * (time.perf_counter() - t0))
    finally:
        await server.stop()
        task.cancel()
    run_dir = host.run_dir
    records = []
    assert run_dir is not None
    for path in run_dir.glob("*.jsonl"):
        if path.name == "town.jsonl":
            continue
        log = read_log(path)
        seats = {s: v["participant"] for s, v in log.header["seats"].items()}
        if "courier" in seats.values():
            records.append(log)
    return {"logs": records, "frame_ms": frame_ms, "tick_ms": tick_ms, "refused": dict(npc.refused)}


def _summary(occ: list[tuple[str, int, str, str, bool, list[str]]]) -> tuple[int, int, int]:
    return len(occ), sum(1 for o in occ if o[3] == "npc"), sum(1 for o in occ if o[4])


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))]


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--ticks", type=int, default=1200, help="town ticks a run (default 1200: 5 town minutes)")
    parser.add_argument("--options", default=QUICK, help=f"plan options of every policy NPC (default {QUICK})")
    parser.add_argument("--noise-free", action="store_true", help="every zone's cue noise at 0")
    args = parser.parse_args(argv)
    policy = f"pogsmdp:{args.options}"
    rows = []
    frame_ms: list[float] = []
    tick_ms: list[float] = []
    with tempfile.TemporaryDirectory(prefix="town-remote-") as tmp:
        town = _town_file(args.noise_free, Path(tmp))
        kinds = _kinds(town, args.options)
        for seed in args.seeds:
            local = [
                (
                    r.zone,
                    r.number,
                    r.participants["courier"],
                    r.seats[r.participants["courier"]]["role"],
                    bool(r.outcome["agents"][r.participants["courier"]]["goal_reached"]),
                    [t["actions"] for t in r.ticks],
                )
                for r in _in_process(town, seed, args.ticks, kinds, policy)
            ]
            got = asyncio.run(_remote(town, seed, args.ticks, kinds, policy, Path(tmp) / f"logs-{seed}"))
            remote = []
            for log in got["logs"]:
                seat = next(s for s, v in log.header["seats"].items() if v["participant"] == "courier")
                c = log.header["conditions"]
                remote.append(
                    (
                        c["zone"],
                        c["occurrence"],
                        seat,
                        log.header["seats"][seat]["role"],
                        bool(log.footer["outcome"]["agents"][seat]["goal_reached"]),
                        [t["actions"] for t in log.ticks],
                    )
                )
            remote.sort(key=lambda o: o[1])
            same, first = 0, "-"
            for a, b in zip(local, remote, strict=False):
                if a[:3] != b[:3] or a[5] != b[5]:
                    first = f"{a[0]} #{a[1]}, {a[3]} seat" if a[:3] == b[:3] else f"{a[0]} #{a[1]} vs {b[0]} #{b[1]}"
                    break
                same += 1
            frame_ms += got["frame_ms"]
            tick_ms += got["tick_ms"]
            n = min(len(local), len(remote))
            rows.append((seed, _summary(local), _summary(remote), same, n, first, got["refused"]))
    la = os.getloadavg()
    noise = "cue noise 0 in every zone" if args.noise_free else "the harbour's cue noise"
    print(
        f"the courier in-process vs remote (comity npc --town, lockstep), harbour ({noise}), {args.ticks} town ticks, "
        f"{policy}; {os.cpu_count()} cores, load average {la[0]:.1f} {la[1]:.1f} {la[2]:.1f}"
    )
    print(
        "| seed | in-process: occurrences / NPC seat / goals | remote: occurrences / NPC seat / goals | "
        "same occurrences before the first that differs | the first that differs | remote acts refused |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for seed, a, b, same, n, first, refused in rows:
        refused_n = sum(refused.values())
        print(
            f"| {seed} | {a[0]} / {a[1]} / {a[2]} | {b[0]} / {b[1]} / {b[2]} | {same} of {n} | {first} | {refused_n} |"
        )
    print(
        f"remote time per occurrence frame (shadow sync + decision): median {statistics.median(frame_ms):.2f} ms, "
        f"p99 {_pct(frame_ms, 0.99):.2f} ms over {len(frame_ms)} frames; lockstep town tick incl. the round trip: "
        f"median {statistics.median(tick_ms):.2f} ms, p99 {_pct(tick_ms, 0.99):.2f} ms"
    )
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
