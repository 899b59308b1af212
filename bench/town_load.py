"""Load test of one town (``comity serve --town``) on loopback: N clients and M NPCs at 10 Hz.

One command, prints a table::

    .venv/bin/python bench/town_load.py                          # 200 clients, 20 town NPCs, 10 Hz, 20 s
    .venv/bin/python bench/town_load.py --clients 50 100 200 --town-npcs 20 --seconds 30

For each N it writes a bench copy of the shipped harbour town under ``out/`` (room
for everyone: ``max_people`` raised, and cells spread over the ground floor's open
streets made the spawn, since a town joins people only at its spawn's cells, in
reading order; see :func:`bench_town`), starts ``comity serve
--town`` on it in a subprocess (``--tick-hz``, no per-address limits, a tick trace),
and starts the clients in another: N websocket clients that walk (half of them
*people*, who change direction every two seconds, half *bots*, who move every half
second) and, with ``--npcs M``, M *NPC clients*: clients joined with role ``npc``
(with the server's NPC secret) that wander every tick. The town's own NPCs
(``--town-npcs``, default 20: the town file's five and copies of them, same kinds
pogsmdp/pomdp/reactive/scripted and routines) are driven by the town itself: they
walk their errands with the path planner and play their seats with their solved
policies (warmed up before the first tick). Walkers go into zones and start
occurrences as people do.

Measured as ``bench/load.py`` does, with its code (its lean websocket client, its
stall meter and its classification of late ticks): the server and the stall meter
are pinned to the first core, the clients to the others; a tick is late when it
starts more than a quarter period after it was due; a late tick is *explained* by
the machine freezing (the virtual machine paused by its host, seen by the
``SCHED_FIFO`` stall meter) when its lateness less the frozen time is within the
quarter period; "net %" is the share of ticks late and not explained. State latency
is the client's receipt time minus the server's tick time stamped in the state.
Memory is the server's resident set at the end of the window (and its peak).
"tick ms" is the server's mean wall-clock time inside a tick over the whole run (its
town log's footer): beside "srv cpu%" it shows when the server was waiting for a CPU
(a tick busy most of its period on a third of a core: other processes' share, which
their nice values do not lower across sessions when the kernel groups tasks by
session, ``/proc/sys/kernel/sched_autogroup_enabled``).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

try:  # bench/load.py: its lean client, stall meter and tick classification are reused as they are
    from bench import load
except ImportError:  # run as a script: bench/ is on the path
    import load  # type: ignore[no-redef]

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]
SECRET = "town-bench-npc-secret-0123"
MOVES = ("north", "south", "east", "west")


def bench_town(out: Path, capacity: int, npcs: int = 0) -> Path:
    """A copy of the shipped harbour town with room for ``capacity`` people, spread out (written under ``out``).

    A town joins people only at its spawn's cells, in reading order, so the bench
    makes every third cell of every third row of the ground floor's open street
    (outside every zone) a cell of the spawn ``square``: the crowd starts spread over
    the whole town rather than packed in one place. ``max_people`` is raised. When
    ``npcs`` is more than the town file's NPCs, copies of them (same kind and routine,
    ``courier_2`` ...) are added, spawning on the square, until the town drives ``npcs``.
    """
    from scenarios.town import TOWNS_DIR, load_town

    src = TOWNS_DIR / "harbour.yaml"
    zones = [z.area for z in load_town(src).zones.values() if z.level == "ground"]
    text = src.read_text()
    text = re.sub(r"(?m)^max_people:\s*\d+", f"max_people: {capacity}", text, count=1)
    lines = text.splitlines()
    rows_at = next(i for i, line in enumerate(lines) if line.strip() == "rows: |") + 1
    y = 0
    while lines[rows_at + y].strip().startswith("#"):
        row = lines[rows_at + y]
        indent = len(row) - len(row.lstrip())
        cells = list(row.strip())
        for x, c in enumerate(cells):
            if c == "." and x % 3 == 1 and y % 3 == 1 and not any((x, y) in a for a in zones):
                cells[x] = "s"
        lines[rows_at + y] = " " * indent + "".join(cells)
        y += 1
    lines += _npc_copies(lines, npcs)
    path = out / "harbour_bench.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _npc_copies(lines: list[str], total: int) -> list[str]:
    """Lines of the ``npcs:`` entries (the town file's last section) copied until there are ``total``."""
    start = next(i for i, line in enumerate(lines) if line.rstrip() == "npcs:") + 1
    blocks: list[list[str]] = []
    for line in lines[start:]:
        if re.match(r"^  [a-z_]+:\s*$", line):
            blocks.append([line])
        elif blocks and (line.startswith("    ") or not line.strip()):
            blocks[-1].append(line)
        elif line.strip() and not line.startswith(" "):
            break
    extra: list[str] = []
    n = len(blocks)
    for k in range(max(0, total - n)):
        block = blocks[k % n]
        copy = k // n + 2
        name = block[0].strip().rstrip(":")
        for line in block:
            if line is block[0]:
                line = f"  {name}_{copy}:"
            elif line.strip().startswith("name:"):
                line = f"{line.rstrip()} {copy}"
            elif line.strip().startswith("spawn:"):
                line = line[: line.index("spawn:")] + "spawn: square"
            extra.append(line)
    return extra


# ---------------------------------------------------------------------- the clients


async def _worker(url: str, people: int, npcs: int, warmup: float, seconds: float, hz: float) -> dict:
    load._raise_fd_limit()
    host, port = url.removeprefix("ws://").rsplit(":", 1)
    lat: list[float] = []
    counts = {"states": 0, "errors": 0, "joined": 0, "refused": 0}
    window = [0.0, 0.0]
    samples: list[str] = []
    rng = random.Random(7)

    def on_text(payload: bytes) -> None:
        now = time.time()
        if payload.startswith(b'{"type":"town_state"'):
            if window[0] <= now <= window[1]:
                counts["states"] += 1
                i = payload.rfind(b'"time":')
                if i >= 0:
                    lat.append(now - float(payload[i + 7 : payload.find(b",", i)]))
        elif payload.startswith(b'{"type":"town_welcome"'):
            counts["joined"] += 1
        elif payload.startswith(b'{"type":"error"'):
            counts["errors"] += 1
            if len(samples) < 5:
                samples.append(payload.decode(errors="replace")[:200])
            if b"town_full" in payload or b"too_many" in payload:
                counts["refused"] += 1

    walkers: list[tuple[str, load._LeanClient]] = []
    sem = asyncio.Semaphore(20)

    async def one(kind: str, i: int) -> None:
        async with sem:
            c = await load._lean_connect(host, int(port), on_text)
            hello = {"type": "hello", "name": f"{kind}{i}"}
            if kind == "npc":
                hello |= {"role": "npc", "secret": SECRET}
            c.send(json.dumps(hello))
            walkers.append((kind, c))
            await asyncio.sleep(0.02)

    kinds = [("person" if i % 2 == 0 else "bot", i) for i in range(people)] + [("npc", i) for i in range(npcs)]
    t0 = time.time()
    failed = [r for r in await asyncio.gather(*(one(k, i) for k, i in kinds), return_exceptions=True) if r]
    counts["errors"] += len(failed)
    connect_s = time.time() - t0
    heading = {id(c): rng.choice(MOVES) for _k, c in walkers}

    async def walking() -> None:
        n = 0
        while True:
            await asyncio.sleep(1.0 / hz)
            n += 1
            for kind, c in walkers:
                if kind == "npc" or (kind == "bot" and n % max(1, round(hz / 2)) == 0):
                    c.send(json.dumps({"type": "act", "action": rng.choice(MOVES)}))
                elif kind == "person" and n % max(1, round(hz / 4)) == 0:
                    if n % max(1, round(2 * hz)) == 0:
                        heading[id(c)] = rng.choice(MOVES)
                    c.send(json.dumps({"type": "act", "action": heading[id(c)]}))

    task = asyncio.create_task(walking())
    await asyncio.sleep(warmup)
    window[:] = [time.time(), time.time() + seconds]
    cpu0 = time.process_time()
    print(f"MEASURING {window[0]:.6f}", flush=True)
    await asyncio.sleep(seconds)
    cpu1 = time.process_time()
    print(f"DONE {time.time():.6f}", flush=True)
    await asyncio.sleep(0.2)
    task.cancel()
    lat.sort()

    def q(p: float) -> float:
        return lat[min(len(lat) - 1, int(p * len(lat)))] * 1000 if lat else float("nan")

    for _k, c in walkers:
        if c.transport is not None:
            c.transport.close()
    return {
        "clients": people,
        "npc_clients": npcs,
        "joined": counts["joined"],
        "refused": counts["refused"],
        "connect_s": connect_s,
        "states_per_s": counts["states"] / seconds,
        "expected_per_s": counts["joined"] * hz,
        "p50_ms": q(0.50),
        "p99_ms": q(0.99),
        "max_ms": lat[-1] * 1000 if lat else float("nan"),
        "errors": counts["errors"] - counts["refused"],
        "client_cpu_pct": 100 * (cpu1 - cpu0) / seconds,
        "error_samples": samples,
    }


# ---------------------------------------------------------------------- orchestration


def _start_server(
    town: Path, hz: float, log_dir: str, trace: str, cpus: set[int] | None
) -> tuple[subprocess.Popen, int]:
    cmd = [sys.executable, "-m", "comity", "serve", "--town", str(town), "--port", "0", "--tick-hz", str(hz)]
    cmd += ["--log-dir", log_dir, "--grace", "5", "--quiet", "--tick-trace", trace, "--npc-secret", SECRET]
    cmd += ["--max-people-per-address", "0", "--hello-rate", "0"]  # every client comes from 127.0.0.1
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True, preexec_fn=load._pinned(cpus, load._raise_fd_limit)
    )
    assert proc.stderr is not None
    deadline = time.time() + 120
    while time.time() < deadline:
        line = proc.stderr.readline()
        m = re.search(r"on ws://[^:]+:(\d+)", line)
        if m:
            return proc, int(m.group(1))
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise RuntimeError(f"the server did not start: {proc.stderr.read()}")


def _window_ticks(trace: str, t0: float, t1: float) -> list[tuple[float, float]]:
    """``(start, lateness)`` of the traced ticks that started in ``[t0, t1]``."""
    out = []
    for line in Path(trace).read_text().splitlines():
        parts = line.split()
        if len(parts) == 2:
            start, late = float(parts[0]), float(parts[1])
            if t0 <= start <= t1:
                out.append((start, late))
    return out


def _town_npcs(run_dir: Path) -> int:
    """NPCs the town itself drives (its ``agent_added`` events)."""
    logs = sorted(run_dir.glob("town-*/town.jsonl"))
    if not logs:
        return 0
    return sum(1 for line in logs[-1].read_text().splitlines() if '"type":"agent_added"' in line)


def _tick_busy_ms(run_dir: Path) -> float | None:
    """The server's mean wall-clock milliseconds inside a tick (its town log footer), or ``None``."""
    logs = sorted(run_dir.glob("town-*/town.jsonl"))
    lines = logs[-1].read_text().splitlines() if logs else []
    rec = json.loads(lines[-1]) if lines and '"kind":"footer"' in lines[-1] else {}
    timing = rec.get("timing") or {}
    return 1000 * timing["busy_s"] / timing["ticks"] if timing.get("ticks") else None


def _one(n: int, args: argparse.Namespace) -> dict:
    out = Path(args.out)
    log_dir = tempfile.mkdtemp(prefix=f"comity-town-load-{n}-", dir=out)
    town = bench_town(Path(log_dir), n + args.npcs + args.town_npcs + 16, args.town_npcs)
    server_cpus, client_cpus = load._cores() if args.pin else (None, None)
    trace = str(Path(log_dir) / "ticks.txt")
    server, port = _start_server(town, args.hz, log_dir, trace, server_cpus)
    stall_path = str(Path(log_dir) / "stalls.txt")
    meter = subprocess.Popen(
        [sys.executable, str(Path(load.__file__)), "--meter", stall_path],
        cwd=ROOT,
        preexec_fn=load._pinned(server_cpus),
    )
    try:
        worker = subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--worker",
                f"ws://127.0.0.1:{port}",
                str(n),
                str(args.npcs),
                str(args.warmup),
                str(args.seconds),
                str(args.hz),
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            preexec_fn=load._pinned(client_cpus),
            text=True,
        )
        assert worker.stdout is not None
        cpu0 = rss = None
        result: dict = {}
        for line in worker.stdout:
            if line.startswith("MEASURING"):
                cpu0, t0, w0 = load._cpu_seconds(server.pid), time.time(), float(line.split()[1])
            elif line.startswith("DONE"):
                cpu1, t1, w1 = load._cpu_seconds(server.pid), time.time(), float(line.split()[1])
                rss = load._rss_mb(server.pid)
            elif line.startswith("{"):
                result = json.loads(line)
        worker.wait(60)
        if cpu0 is None or rss is None or not result:
            raise RuntimeError("the client worker failed")
        result["server_cpu_pct"] = 100 * (cpu1 - cpu0) / (t1 - t0)
        result["server_rss_mb"], result["server_peak_mb"] = rss
    finally:
        meter.kill()
        meter.wait()
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(60)
        except subprocess.TimeoutExpired:
            server.kill()
    ticks = _window_ticks(trace, w0, w1)
    rec = load._read_meter(stall_path)
    late, explained = load.classify_ticks(ticks, rec.stalls, 0.25 / args.hz)
    fifo = rec.policy == "fifo"
    result.update(
        ticks=len(ticks),
        expected_ticks=int(args.seconds * args.hz),
        late=late,
        late_pct=100 * late / max(1, len(ticks)),
        net_late_pct=100 * (late - explained) / max(1, len(ticks)) if fifo else None,
        meter_policy=rec.policy,
        town_npcs=_town_npcs(Path(log_dir)),
        tick_busy_ms=_tick_busy_ms(Path(log_dir)),
        **load._stall_summary(rec.stalls, w0, w1),
    )
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table (``--json``: the rows as JSON)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clients", type=int, nargs="+", default=[200], help="websocket clients (people and bots)")
    parser.add_argument("--town-npcs", type=int, default=20, help="NPCs the town drives (its file's and copies)")
    parser.add_argument("--npcs", type=int, default=0, help="NPC clients (websocket clients with role npc)")
    parser.add_argument("--hz", type=float, default=10.0, help="town ticks a second")
    parser.add_argument("--seconds", type=float, default=20.0, help="measurement window")
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument("--out", default=str(ROOT / "out"), help="parent of the temporary run folders")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--worker", nargs=6, help=argparse.SUPPRESS)
    parser.add_argument("--no-pin", dest="pin", action="store_false", help="do not pin server and clients to cores")
    args = parser.parse_args(argv)
    if args.worker:
        url, n, m, warm, secs, hz = args.worker
        print(json.dumps(asyncio.run(_worker(url, int(n), int(m), float(warm), float(secs), float(hz)))))
        return 0
    Path(args.out).mkdir(parents=True, exist_ok=True)
    rows = []
    for n in args.clients:
        print(
            f"running the town with {n} clients, {args.town_npcs} town NPCs and {args.npcs} NPC clients...",
            file=sys.stderr,
            flush=True,
        )
        rows.append(_one(n, args))
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    load_avg = os.getloadavg()
    print(
        f"one town (harbour, bench copy) on loopback: {args.hz:g} Hz, {args.seconds:g} s window, "
        f"{os.cpu_count()} cores, load average {load_avg[0]:.1f} at the end"
    )
    print(
        f"{'clients':>7} {'NPC cl.':>7} {'town NPCs':>9} {'joined':>6} {'ticks':>6} {'of':>5} {'late %':>7} "
        f"{'net %':>6} {'p50 ms':>7} {'p99 ms':>7} {'states/s':>9} {'of':>6} {'srv cpu%':>8} {'cli cpu%':>8} "
        f"{'srv MB':>7} {'peak MB':>7} {'errors':>6} {'tick ms':>7}"
    )
    for r in rows:
        net = "-" if r["net_late_pct"] is None else f"{r['net_late_pct']:.2f}"
        print(
            f"{r['clients']:7d} {r['npc_clients']:7d} {r['town_npcs']:9d} {r['joined']:6d} {r['ticks']:6d} "
            f"{r['expected_ticks']:5d} {r['late_pct']:7.2f} {net:>6} {r['p50_ms']:7.1f} {r['p99_ms']:7.1f} "
            f"{r['states_per_s']:9.0f} {r['expected_per_s']:6.0f} {r['server_cpu_pct']:8.0f} "
            f"{r['client_cpu_pct']:8.0f} {r['server_rss_mb']:7.0f} {r['server_peak_mb']:7.0f} {r['errors']:6d} "
            f"{'-' if r['tick_busy_ms'] is None else format(r['tick_busy_ms'], '7.1f'):>7}"
        )
    print(f"platform stalls in each window (stall meter at {rows[0]['meter_policy']} priority):")
    for r in rows:
        print(
            f"  {r['clients']:5d} clients: {r['stalls']} stalls over 2 ms, {r['stalls_over_25ms']} over 25 ms, "
            f"longest {r['longest_stall_ms']:.0f} ms, {r['frozen_pct']:.1f} % of the window frozen"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
