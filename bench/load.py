"""Load test of the game server on loopback: N clients at 10 Hz.

One command, prints a table::

    .venv/bin/python bench/load.py                       # 100, 500, 1000 clients; shared and naive
    .venv/bin/python bench/load.py --clients 1000 --modes shared --seconds 20
    .venv/bin/python bench/load.py --idle-stalls 20         # the machine's freezes, no server

For each (mode, N) it starts ``comity serve`` in a subprocess, starts N websocket
clients in another subprocess (one player and ``--per-instance - 1`` observers per
instance, since the default scenario has one person seat), lets them warm up,
measures for ``--seconds``, then stops the server with SIGTERM. The modes:
``shared`` is the server as it ships (a state encoded once per instance and framed
once for its observers, written to each idle client at once, queued for a busy one);
``naive`` encodes each client's state separately and awaits each send in turn
inside the tick (``bench/naive_broadcast.py``, outside the server), for comparison.

The server writes each tick's wall-clock time and lateness into its session log;
only the ticks inside the measurement window count (not the connection phase or
the warm-up). Beside them runs a *stall meter* (``--meter``), pinned with the
server to the first core (the clients get the others): a process at ``SCHED_FIFO``
priority that asks to wake every millisecond and records every wake-up more than
2 ms late. When it is late, nothing on that core could run: the virtual machine
itself was paused by its host (on these shared machines both vCPUs freeze for
20-250 ms, about twice a second, with or without load; see ``--idle-stalls``; the
kernel's ``hrtimer: interrupt took ... ns`` lines are the same thing). A late tick
is *explained by a stall* when its lateness minus the time the meter saw frozen
between the tick's due time and its start is within the quarter period; the rest
are the server's own late ticks (including those delayed by the backlog after a
stall). Without the right to real-time priority the meter would wait behind the
server itself, so the net column is then left empty.

Columns: ticks in the window, late ticks (their share that started more than a
quarter period late), the same net of the machine's freezes, state latency p50/p99
(client receipt time minus the server's tick time stamped in ``state.time``; same
machine, same clock), states received a second (and expected), server CPU and
that of its event-loop thread alone, and client CPU (percent of one core over the
window), the server's CPU time per state delivered in microseconds, server
resident memory (now and peak) in MB, and errors.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import bisect
import contextlib
import dataclasses
import json
import os
import re
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Final

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]


def _raise_fd_limit() -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))


def _cpu_seconds(pid: int, tid: int | None = None) -> float:
    """CPU seconds of process ``pid`` (or of its thread ``tid``)."""
    path = f"/proc/{pid}/stat" if tid is None else f"/proc/{pid}/task/{tid}/stat"
    fields = Path(path).read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks


def _rss_mb(pid: int) -> tuple[float, float]:
    text = Path(f"/proc/{pid}/status").read_text()
    rss = int(re.search(r"VmRSS:\s+(\d+)", text).group(1)) / 1024  # type: ignore[union-attr]
    hwm = int(re.search(r"VmHWM:\s+(\d+)", text).group(1)) / 1024  # type: ignore[union-attr]
    return rss, hwm


# ---------------------------------------------------------------------- client worker


class _LeanClient(asyncio.Protocol):
    """A minimal websocket client (RFC 6455 framing by hand) so that receiving 10 000
    states a second costs the load generator little CPU; the server sees a normal client.

    Args:
        on_text: called with each text frame's payload (bytes).
    """

    def __init__(self, on_text) -> None:
        self.on_text = on_text
        self.buf = bytearray()
        self.ready = asyncio.get_running_loop().create_future()
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport

    def connection_lost(self, exc) -> None:  # type: ignore[override]
        if not self.ready.done():
            self.ready.set_exception(ConnectionError("closed during the handshake"))

    def data_received(self, data: bytes) -> None:
        self.buf += data
        if not self.ready.done():
            end = self.buf.find(b"\r\n\r\n")
            if end < 0:
                return
            head = bytes(self.buf[:end])
            del self.buf[: end + 4]
            if not head.startswith(b"HTTP/1.1 101"):
                self.ready.set_exception(ConnectionError(head.split(b"\r\n", 1)[0].decode()))
                return
            self.ready.set_result(None)
        buf, pos, n = self.buf, 0, len(self.buf)
        while n - pos >= 2:
            b0, ln, h = buf[pos], buf[pos + 1] & 0x7F, 2
            if ln == 126:
                if n - pos < 4:
                    break
                ln, h = int.from_bytes(buf[pos + 2 : pos + 4], "big"), 4
            elif ln == 127:
                if n - pos < 10:
                    break
                ln, h = int.from_bytes(buf[pos + 2 : pos + 10], "big"), 10
            if n - pos < h + ln:
                break
            payload = bytes(buf[pos + h : pos + h + ln])
            pos += h + ln
            op = b0 & 0x0F
            if op == 1:
                self.on_text(payload)
            elif op == 9:
                self.frame(0xA, payload)  # pong
            elif op == 8 and self.transport is not None:
                self.transport.close()
        del buf[:pos]

    def frame(self, op: int, payload: bytes) -> None:
        mask = os.urandom(4)
        ln = len(payload)
        head = bytes([0x80 | op]) + (bytes([0x80 | ln]) if ln < 126 else bytes([0x80 | 126]) + ln.to_bytes(2, "big"))
        body = bytes(c ^ mask[i % 4] for i, c in enumerate(payload))
        if self.transport is not None and not self.transport.is_closing():
            self.transport.write(head + mask + body)

    def send(self, text: str) -> None:
        self.frame(1, text.encode())


async def _lean_connect(host: str, port: int, on_text) -> _LeanClient:
    loop = asyncio.get_running_loop()
    _, proto = await loop.create_connection(lambda: _LeanClient(on_text), host, port)
    key = base64.b64encode(os.urandom(16)).decode()
    assert proto.transport is not None
    proto.transport.write(
        f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    await asyncio.wait_for(proto.ready, 30)
    return proto


async def _worker(url: str, n: int, per: int, warmup: float, seconds: float, hz: float) -> dict:
    _raise_fd_limit()
    host, port = url.removeprefix("ws://").rsplit(":", 1)
    lat: list[float] = []
    counts = {"states": 0, "other": 0, "errors": 0}
    window = [0.0, 0.0]

    def on_text(payload: bytes) -> None:
        now = time.time()
        if payload.startswith(b'{"type":"state"'):
            if window[0] <= now <= window[1]:
                counts["states"] += 1
                i = payload.find(b'"time":')
                if i >= 0:
                    lat.append(now - float(payload[i + 7 : payload.find(b",", i)]))
        else:
            counts["other"] += 1
            if payload.startswith(b'{"type":"error"'):
                counts["errors"] += 1

    conns: list[_LeanClient] = []
    players: list[_LeanClient] = []
    groups = max(1, n // per)
    sem = asyncio.Semaphore(50)

    async def group(g: int) -> None:
        async with sem:
            welcome: asyncio.Future[bytes] = asyncio.get_running_loop().create_future()

            def first(payload: bytes) -> None:
                if not welcome.done() and payload.startswith(b'{"type":"welcome"'):
                    welcome.set_result(payload)
                on_text(payload)

            player = await _lean_connect(host, int(port), first)
            player.send(json.dumps({"type": "hello", "name": f"p{g}"}))
            inst = json.loads(await asyncio.wait_for(welcome, 30))["instance"]
            conns.append(player)
            players.append(player)
            for o in range(per - 1):
                ob = await _lean_connect(host, int(port), on_text)
                ob.send(json.dumps({"type": "hello", "name": f"o{g}-{o}", "role": "observer", "instance": inst}))
                conns.append(ob)

    async def actors() -> None:  # each player moves or stays twice a second
        moves = ('{"type":"act","action":"stay"}', '{"type":"act","action":"west"}')
        i = 0
        while True:
            await asyncio.sleep(0.5)
            i += 1
            for c in players:
                c.send(moves[i % 2])

    t0 = time.time()
    failed = [r for r in await asyncio.gather(*(group(g) for g in range(groups)), return_exceptions=True) if r]
    counts["errors"] += len(failed)
    connect_s = time.time() - t0
    acting = asyncio.create_task(actors())
    await asyncio.sleep(warmup)
    window[:] = [time.time(), time.time() + seconds]
    cpu0 = time.process_time()
    print(f"MEASURING {window[0]:.6f}", flush=True)
    await asyncio.sleep(seconds)
    cpu1 = time.process_time()
    print(f"DONE {time.time():.6f}", flush=True)
    await asyncio.sleep(0.2)
    lat.sort()

    def q(p: float) -> float:
        return lat[min(len(lat) - 1, int(p * len(lat)))] * 1000 if lat else float("nan")

    acting.cancel()
    for c in conns:
        if c.transport is not None:
            c.transport.close()
    return {
        "clients": len(conns),
        "connect_s": connect_s,
        "states_per_s": counts["states"] / seconds,
        "expected_per_s": len(conns) * hz,
        "p50_ms": q(0.50),
        "p99_ms": q(0.99),
        "max_ms": lat[-1] * 1000 if lat else float("nan"),
        "errors": counts["errors"],
        "client_cpu_pct": 100 * (cpu1 - cpu0) / seconds,
    }


# ---------------------------------------------------------------------- orchestration


def _long_scenario(out: str) -> str:
    """The elevator with a one-hour episode cap, so no episode ends during a run."""
    text = (ROOT / "scenarios" / "data" / "elevator.yaml").read_text()
    text = re.sub(r"max_seconds:\s*\d+", "max_seconds: 3600", text)
    path = Path(out) / "elevator_long.yaml"
    path.write_text(text.replace("name: elevator", "name: elevator_long", 1))
    return str(path)


def _cores() -> tuple[set[int] | None, set[int] | None]:
    """The cores for the server (and its stall meter) and for the load generator.

    With two or more cores the server gets the first and the clients the rest, so the
    two do not compete and the meter watches the server's own core; with one, nothing
    is pinned.
    """
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        return None, None
    return {cpus[0]}, set(cpus[1:])


def _pinned(cpus: set[int] | None, then=None):
    def pre() -> None:
        if cpus is not None:
            os.sched_setaffinity(0, cpus)
        if then is not None:
            then()

    return pre


def _start_server(
    mode: str, hz: float, log_dir: str, sets: list[str], scenario: str, cpus: set[int] | None = None
) -> tuple[subprocess.Popen, int]:
    serve = ["-m", "comity", "serve"] if mode == "shared" else [str(Path(__file__).with_name("naive_broadcast.py"))]
    cmd = [sys.executable, *serve, "--port", "0", "--tick-hz", str(hz), "--log-dir", log_dir]
    cmd += ["--scenario", scenario, "--grace", "5", "--npc", "scripted", "--quiet"]  # as measured: scripted NPC
    cmd += ["--max-instances-per-address", "0", "--hello-rate", "0"]  # every client comes from 127.0.0.1
    for s in sets:
        cmd += ["--set", s]
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True, preexec_fn=_pinned(cpus, _raise_fd_limit))
    assert proc.stderr is not None
    deadline = time.time() + 60
    while time.time() < deadline:
        line = proc.stderr.readline()
        m = re.search(r"listening on ws://[^:]+:(\d+)", line)
        if m:
            return proc, int(m.group(1))
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise RuntimeError(f"the server did not start: {proc.stderr.read()}")


#: The server setups compared (``shared``: ``comity serve``; ``naive``: ``bench/naive_broadcast.py``).
MODES: Final = ("shared", "naive")

#: The stall meter asks to wake this often, and records a wake-up later than the slack.
METER_PERIOD_S: Final = 0.001
METER_SLACK_S: Final = 0.002
#: Every this many wake-ups the meter times a fixed piece of work (about 50 µs): the core's speed.
METER_PROBE_EVERY: Final = 10
#: A probe this many times slower than the core's best (its 10th percentile) counts as slow.
SLOW_RATIO: Final = 1.5


def _probe_work() -> int:
    x = 0
    for i in range(1500):
        x += i * i
    return x


def _meter(path: str) -> None:
    """Run the stall meter until killed, writing to ``path``.

    Lines: ``# policy fifo|normal``; ``START END`` (wall-clock) for each wake-up more than
    :data:`METER_SLACK_S` late, the machine frozen; ``p TIME SECONDS`` for each speed
    probe, the time a fixed piece of work took (a core that runs but slower, because
    the host shares it, shows there and not as a stall).

    It runs at ``SCHED_FIFO`` priority where the user may (root does), so no process in
    the guest delays it: a late wake-up means the whole virtual machine was not running.
    """
    policy = "fifo"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    except (AttributeError, PermissionError, OSError):
        policy = "normal"
        with contextlib.suppress(OSError):
            os.nice(-20)
    clock = time.perf_counter
    offset = time.time() - clock()
    with open(path, "w", buffering=1) as out:
        out.write(f"# policy {policy}\n")
        due = clock()
        n = 0
        while True:
            due += METER_PERIOD_S
            delay = due - clock()
            if delay > 0:
                time.sleep(delay)
            now = clock()
            if now - due > METER_SLACK_S:
                out.write(f"{due + offset:.6f} {now + offset:.6f}\n")
                due = now
            n += 1
            if n % METER_PROBE_EVERY == 0:
                t = clock()
                _probe_work()
                out.write(f"p {t + offset:.6f} {clock() - t:.7f}\n")


@dataclasses.dataclass
class MeterRecord:
    """What the stall meter wrote: its priority, the freezes and the speed probes."""

    policy: str
    stalls: list[tuple[float, float]]
    probes: list[tuple[float, float]]


def _read_meter(path: str) -> MeterRecord:
    rec = MeterRecord("?", [], [])
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if line.startswith("# policy"):
            rec.policy = parts[-1]
        elif len(parts) == 3 and parts[0] == "p":
            rec.probes.append((float(parts[1]), float(parts[2])))
        elif len(parts) == 2:
            rec.stalls.append((float(parts[0]), float(parts[1])))
    return rec


def _slow_summary(probes: list[tuple[float, float]], t0: float, t1: float) -> dict:
    """The speed probes in ``[t0, t1]``: the core's best time, and the share of probes much slower."""
    ds = sorted(d for t, d in probes if t0 <= t <= t1)
    if not ds:
        return {"probe_us": float("nan"), "slow_pct": float("nan")}
    best = ds[len(ds) // 10]
    return {"probe_us": 1e6 * best, "slow_pct": 100 * sum(1 for d in ds if d > SLOW_RATIO * best) / len(ds)}


def frozen_between(stalls: list[tuple[float, float]], a: float, b: float) -> float:
    """Seconds of ``[a, b]`` covered by the sorted, disjoint ``stalls`` intervals."""
    i = max(0, bisect.bisect_right(stalls, (a, float("inf"))) - 1)
    total = 0.0
    while i < len(stalls) and stalls[i][0] < b:
        total += max(0.0, min(b, stalls[i][1]) - max(a, stalls[i][0]))
        i += 1
    return total


def classify_ticks(
    ticks: list[tuple[float, float]], stalls: list[tuple[float, float]], threshold_s: float
) -> tuple[int, int]:
    """Count the late ticks and those of them explained by platform stalls.

    Args:
        ticks: ``(start, lateness)`` of each tick, wall-clock seconds.
        stalls: sorted, disjoint ``(start, end)`` intervals when the machine was frozen.
        threshold_s: a tick later than this is late.

    Returns:
        ``(late, explained)``: a late tick is explained when its lateness less the frozen
        time between its due time and its start is within ``threshold_s``.
    """
    late = explained = 0
    for start, lateness in ticks:
        if lateness <= threshold_s:
            continue
        late += 1
        if lateness - frozen_between(stalls, start - lateness, start) <= threshold_s:
            explained += 1
    return late, explained


def _window_ticks(log_dir: str, t0: float, t1: float) -> list[tuple[float, float]]:
    """``(time, lateness)`` of every tick line of the logs in ``log_dir`` that ran in ``[t0, t1]``."""
    out = []
    for p in Path(log_dir).glob("*.jsonl"):
        for line in p.read_text().splitlines():
            if not line.startswith('{"kind":"tick"'):
                continue
            with contextlib.suppress(ValueError, KeyError):
                rec = json.loads(line)
                if t0 <= rec["time"] <= t1:
                    out.append((rec["time"], rec["late_ms"] / 1000))
    return out


def _stall_summary(stalls: list[tuple[float, float]], t0: float, t1: float) -> dict:
    inside = [(max(a, t0), min(b, t1)) for a, b in stalls if b > t0 and a < t1]
    lengths = [b - a for a, b in inside]
    return {
        "stalls": len(lengths),
        "stalls_over_25ms": sum(1 for x in lengths if x > 0.025),
        "longest_stall_ms": 1000 * max(lengths, default=0.0),
        "frozen_pct": 100 * sum(lengths) / max(1e-9, t1 - t0),
    }


def _one(mode: str, n: int, args: argparse.Namespace) -> dict:
    log_dir = tempfile.mkdtemp(prefix=f"comity-load-{mode}-{n}-", dir=args.out)
    server_cpus, client_cpus = _cores() if args.pin else (None, None)
    server, port = _start_server(mode, args.hz, log_dir, args.set, _long_scenario(args.out), server_cpus)
    stall_path = str(Path(log_dir) / "stalls.txt")
    meter = subprocess.Popen(
        [sys.executable, __file__, "--meter", stall_path], cwd=ROOT, preexec_fn=_pinned(server_cpus)
    )
    try:
        worker = subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--worker",
                f"ws://127.0.0.1:{port}",
                str(n),
                str(args.per_instance),
                str(args.warmup),
                str(args.seconds),
                str(args.hz),
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            preexec_fn=_pinned(client_cpus),
            text=True,
        )
        assert worker.stdout is not None
        cpu0 = rss = None
        for line in worker.stdout:
            if line.startswith("MEASURING"):
                cpu0, t0, w0 = _cpu_seconds(server.pid), time.time(), float(line.split()[1])
                main0 = _cpu_seconds(server.pid, server.pid)
            elif line.startswith("DONE"):
                cpu1, t1, w1 = _cpu_seconds(server.pid), time.time(), float(line.split()[1])
                main1 = _cpu_seconds(server.pid, server.pid)
                rss = _rss_mb(server.pid)
            elif line.startswith("{"):
                result = json.loads(line)
        worker.wait(60)
        if cpu0 is None or rss is None:
            raise RuntimeError("the client worker failed")
        result["server_cpu_pct"] = 100 * (cpu1 - cpu0) / (t1 - t0)
        result["loop_cpu_pct"] = 100 * (main1 - main0) / (t1 - t0)
        result["server_us_per_state"] = 1e6 * (cpu1 - cpu0) / max(1.0, result["states_per_s"] * (t1 - t0))
        result["server_rss_mb"], result["server_peak_mb"] = rss
    finally:
        meter.kill()
        meter.wait()
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(60)
        except subprocess.TimeoutExpired:
            server.kill()
    ticks = _window_ticks(log_dir, w0, w1)
    rec = _read_meter(stall_path)
    policy, stalls = rec.policy, rec.stalls
    late, explained = classify_ticks(ticks, stalls, 0.25 / args.hz)
    result.update(
        mode=mode,
        n=n,
        late=late,
        ticks=len(ticks),
        late_pct=100 * late / max(1, len(ticks)),
        # a meter below real-time priority waits behind the server itself: its stalls cannot excuse a tick
        net_late=late - explained if policy == "fifo" else None,
        net_late_pct=100 * (late - explained) / max(1, len(ticks)) if policy == "fifo" else None,
        meter_policy=policy,
        **_stall_summary(stalls, w0, w1),
        **_slow_summary(rec.probes, w0, w1),
    )
    result["_trace"] = (w0, w1, ticks, stalls, rec.probes)  # for the plot; not printed
    return result


def _idle_stalls(seconds: float, out: Path) -> int:
    """The stall meter alone on each core in turn (no server, no clients): the machine's own freezes."""
    out.mkdir(parents=True, exist_ok=True)
    print(f"stall meter alone, {seconds:g} s on each core, load average {os.getloadavg()[0]:.1f}:")
    for cpu in sorted(os.sched_getaffinity(0)):
        path = str(out / f"idle-stalls-cpu{cpu}.txt")
        meter = subprocess.Popen([sys.executable, __file__, "--meter", path], cwd=ROOT, preexec_fn=_pinned({cpu}))
        time.sleep(0.5)
        t0 = time.time()
        time.sleep(seconds)
        t1 = time.time()
        meter.kill()
        meter.wait()
        rec = _read_meter(path)
        r = {**_stall_summary(rec.stalls, t0, t1), **_slow_summary(rec.probes, t0, t1)}
        print(
            f"  core {cpu} ({rec.policy} priority): {r['stalls']} stalls over 2 ms, {r['stalls_over_25ms']} over "
            f"25 ms, longest {r['longest_stall_ms']:.0f} ms, {r['frozen_pct']:.1f} % of the time frozen; "
            f"{r['slow_pct']:.1f} % of speed probes over {SLOW_RATIO:g}x the best ({r['probe_us']:.0f} µs)"
        )
    return 0


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def _plot(rows: list[dict], path: Path, threshold_s: float) -> None:
    """Each run's tick lateness over its window, with the stall meter's freezes shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 1, figsize=(12, 2.2 * len(rows)), squeeze=False, sharex=True)
    for ax, r in zip(axes[:, 0], rows, strict=True):
        w0, w1, ticks, stalls, probes = r["_trace"]
        for a, b in stalls:
            if b > w0 and a < w1:
                ax.axvspan(a - w0, b - w0, color="tab:red", alpha=0.25, lw=0)
        inside = [(t, d) for t, d in probes if w0 <= t <= w1]
        if inside:
            best = sorted(d for _, d in inside)[len(inside) // 10]
            ratio = [d / best for _, d in inside]
            smooth = [statistics.median(ratio[max(0, i - 5) : i + 5]) for i in range(len(ratio))]
            speed = ax.twinx()
            speed.plot([t - w0 for t, _ in inside], smooth, lw=0.7, color="tab:gray", alpha=0.8)
            speed.set_ylabel("core slowness\n(probe / best, 100 ms median)", color="tab:gray", fontsize=7)
            speed.set_ylim(0, max(4.0, SLOW_RATIO * 2))
        ax.plot([t - w0 for t, _ in ticks], [1000 * x for _, x in ticks], ".", ms=1.5, color="tab:blue")
        ax.axhline(1000 * threshold_s, color="k", lw=0.8, ls="--")
        ax.set_ylabel("late (ms)")
        ax.set_title(
            f"{r['mode']}, {r['clients']} clients: {r['late_pct']:.2f} % late, {_pct(r['net_late_pct'])} % net of "
            f"freezes (red: machine frozen, {r['frozen_pct']:.1f} % of the window)",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("seconds into the measurement window")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table (``--json`` prints the rows as JSON)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clients", type=int, nargs="+", default=[100, 500, 1000])
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    parser.add_argument("--per-instance", type=int, default=10, help="clients per instance (1 player + observers)")
    parser.add_argument("--hz", type=float, default=10.0)
    parser.add_argument("--seconds", type=float, default=10.0, help="measurement window")
    parser.add_argument("--warmup", type=float, default=2.0)
    parser.add_argument("--set", action="append", default=["door_time=3000 s"], help="scenario parameter")
    parser.add_argument("--out", default=str(ROOT / "out"), help="parent of the temporary log directories")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--png", default=str(ROOT / "out" / "load.png"), help="plot of each run's tick lateness")
    parser.add_argument("--worker", nargs=6, help=argparse.SUPPRESS)
    parser.add_argument("--meter", help=argparse.SUPPRESS)
    parser.add_argument(
        "--idle-stalls",
        type=float,
        metavar="SECONDS",
        help="run only the stall meter, once on each core in turn, with no server, and print the freezes",
    )
    parser.add_argument(
        "--no-pin",
        dest="pin",
        action="store_false",
        help="do not pin the server (and the stall meter) to the first core and the clients to the others",
    )
    args = parser.parse_args(argv)
    if args.meter:
        _meter(args.meter)
        return 0
    if args.idle_stalls:
        return _idle_stalls(args.idle_stalls, Path(args.out))
    if args.worker:
        url, n, per, warm, secs, hz = args.worker
        print(json.dumps(asyncio.run(_worker(url, int(n), int(per), float(warm), float(secs), float(hz)))))
        return 0
    Path(args.out).mkdir(parents=True, exist_ok=True)
    rows = []
    for n in args.clients:
        for mode in args.modes:
            print(f"running {mode} with {n} clients...", file=sys.stderr, flush=True)
            rows.append(_one(mode, n, args))
    if args.png:
        try:
            _plot(rows, Path(args.png), 0.25 / args.hz)
            print(f"wrote {args.png}", file=sys.stderr)
        except ImportError:
            print("no plot: matplotlib is not installed (pip install -e '.[plots]')", file=sys.stderr)
    for r in rows:
        r.pop("_trace", None)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    head = (
        f"{'mode':7} {'clients':>7} {'ticks':>6} {'late %':>7} {'net %':>6} {'p50 ms':>7} {'p99 ms':>7} "
        f"{'states/s':>9} {'of':>6} "
        f"{'srv cpu%':>8} {'loop %':>6} {'us/state':>8} {'cli cpu%':>8} {'srv MB':>7} {'peak MB':>7} {'errors':>6}"
    )
    load = os.getloadavg()
    print(
        f"load on loopback: {args.hz:g} Hz, {args.per_instance} clients/instance, {args.seconds:g} s window, "
        f"{os.cpu_count()} cores, load average {load[0]:.1f} at the end"
    )
    print(head)
    for r in rows:
        print(
            f"{r['mode']:7} {r['clients']:7d} {r['ticks']:6d} {r['late_pct']:7.2f} {_pct(r['net_late_pct']):>6} "
            f"{r['p50_ms']:7.1f} {r['p99_ms']:7.1f} "
            f"{r['states_per_s']:9.0f} {r['expected_per_s']:6.0f} {r['server_cpu_pct']:8.0f} "
            f"{r['loop_cpu_pct']:6.0f} {r['server_us_per_state']:8.1f} "
            f"{r['client_cpu_pct']:8.0f} {r['server_rss_mb']:7.0f} {r['server_peak_mb']:7.0f} {r['errors']:6d}"
        )
    print(f"platform stalls in each window (the machine frozen; stall meter at {rows[0]['meter_policy']} priority):")
    if rows[0]["meter_policy"] != "fifo":
        print("  (below real-time priority the meter waits behind the server: no late tick counts as explained)")
    for r in rows:
        print(
            f"  {r['mode']:7} {r['clients']:5d} clients: {r['stalls']} stalls over 2 ms, {r['stalls_over_25ms']} over "
            f"25 ms, longest {r['longest_stall_ms']:.0f} ms, {r['frozen_pct']:.1f} % of the window frozen; "
            f"{r['slow_pct']:.1f} % of speed probes over {SLOW_RATIO:g}x the best"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
