"""``comity replay``: play a session log back in the terminal, or check it by re-simulation.

Playback draws each logged tick with the client's own renderer
(:mod:`human_client.render`) and the NPC's belief beside the map. Keys: space
pauses, right/left or n/p step a tick, + and - change the speed, q quits.
``--verify`` rebuilds the world from the header (scenario, content hash, overrides,
seed) and steps it with the logged actions, comparing every tick's state hash.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from typing import Any

__all__ = ["DESCRIPTION", "HELP", "add_arguments", "run"]

HELP = "play back a logged session (or --verify it by re-simulation)"
DESCRIPTION = (
    "Play a session log back in the terminal (space pause, arrows or n/p step, +/- speed, q quit), "
    "or --verify: re-simulate it from the header's scenario, seed and the logged actions, check every "
    "tick's state hash, positions, objects and events and the footer's outcome, and check the log's hash "
    "chain. Exit 0 for a log that verifies, 1 for one that differs, is incomplete or has no hash chain "
    "(written before format 2, or stripped), 2 for bad input."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity replay``'s options to ``parser``."""
    parser.add_argument("logs", nargs="+", metavar="LOG.jsonl", help="session log(s); several only with --verify")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed multiplier (default 1)")
    parser.add_argument("--from", dest="start", type=int, default=0, metavar="TICK", help="start at this tick")
    parser.add_argument(
        "--verify", action="store_true", help="re-simulate and check every tick, the outcome and the hash chain"
    )
    parser.add_argument("--plain", action="store_true", help="print one line a tick instead of the full screen")
    parser.add_argument("--scenario", default=None, metavar="PATH", help="scenario file to use instead of the header's")
    parser.add_argument("--json", action="store_true", help="with --verify: print the reports as JSON")


def _error(msg: str) -> int:
    print(f"comity replay: error: {msg}", file=sys.stderr)
    return 2


def _verify(args: argparse.Namespace) -> int:
    from game_server.replay import ReplayError, verify_log
    from game_server.session_log import LogError

    reports: list[dict[str, Any]] = []
    worst = 0
    for path in args.logs:
        if _is_town(path):
            code = _verify_town(path, reports, json_out=args.json)
            if code == 2 and not args.json:
                return 2
            worst = max(worst, code)
            continue
        try:
            rep = verify_log(path, scenario_path=args.scenario)
        except (ReplayError, LogError) as exc:
            if args.json:
                reports.append({"path": path, "ok": False, "error": str(exc)})
                worst = max(worst, 1 if isinstance(exc, ReplayError) and "mismatch" in str(exc) else 2)
                continue
            print(f"comity replay: error: {exc}", file=sys.stderr)
            worst = max(worst, 1 if isinstance(exc, ReplayError) and "mismatch" in str(exc) else 2)
            continue
        except OSError as exc:
            return _error(f"cannot read {path}: {exc}")
        reports.append(rep.to_dict())
        if not rep.ok:
            worst = max(worst, 1)
        if not args.json:
            if rep.ok:
                print(f"{path}: ok, {rep.ticks} ticks re-simulated, every state hash matches, hash chain intact")
            elif rep.replays and rep.chain == "unchained":
                print(f"{path}: UNVERIFIED: {rep.ticks} ticks re-simulated and matching, but the log has no hash chain")
            else:
                m = rep.mismatch
                where = f"tick {m.tick} (line {m.line})" if m else "?"
                print(f"{path}: FAILED at {where}: {m.message if m else 'unknown'}")
            for note in rep.notes:
                print(f"  note: {note}")
    if args.json:
        print(json.dumps(reports if len(reports) != 1 else reports[0], indent=2))
    return worst


def _is_town(path: str) -> bool:
    """Whether ``path`` is a town log; ``False`` if unreadable."""
    from game_server.town.town_log import is_town_log_file

    return is_town_log_file(path)


def _verify_town(path: str, reports: list[dict[str, Any]], *, json_out: bool) -> int:
    """``--verify`` of a town log: its chain and records, then every occurrence log it names."""
    from game_server.replay import verify_town_log
    from game_server.session_log import LogError

    try:
        rep = verify_town_log(path)
    except LogError as exc:
        if json_out:
            reports.append({"path": path, "ok": False, "error": str(exc)})
        else:
            print(f"comity replay: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if not json_out:
            print(f"comity replay: error: cannot read {path}: {exc}", file=sys.stderr)
        return 2
    reports.append(rep.to_dict())
    if not json_out:
        n = len(rep.occurrences)
        if rep.ok:
            print(
                f"{path}: ok, town log hash chain intact, {rep.frames} position frames, {rep.events} events; "
                f"{n} occurrence log{'s' if n != 1 else ''} re-simulated, every state hash matches"
            )
        else:
            print(f"{path}: FAILED: " + "; ".join(rep.problems))
        for occ in rep.occurrences:
            print(f"  {occ.path}: {'ok' if occ.ok else 'FAILED'}, {occ.ticks} ticks")
    return 0 if rep.ok else 1


def _plain(pb: Any, speed: float) -> int:
    delay = 0.0 if speed <= 0 else 1.0 / (pb.tick_hz * speed)
    print(pb.plain_line())
    while not pb.at_end:
        pb.step(1)
        print(pb.plain_line(), flush=True)
        if delay:
            time.sleep(delay)
    if pb.contents.truncated:
        print("(the log's last line was cut)")
    footer = pb.contents.footer
    print(f"end: {json.dumps(footer.get('reason')) if footer else 'no footer (incomplete log)'}")
    return 0


#: The replay's keys, on its help screen (``?``).
REPLAY_KEYS = (
    "Replay keys",
    "  space        pause / play",
    "  n or right   one tick line forward (pauses)",
    "  p or left    one tick line back (pauses)",
    "  + / -        faster / slower",
    "  ?            this help (any key closes it)",
    "  q or Esc     quit",
)


def _curses(pb: Any) -> int:  # pragma: no cover - needs a terminal (tested through tmux)
    import curses

    from human_client.legend import legend_lines

    def main(screen: Any) -> int:
        curses.curs_set(0)
        screen.keypad(True)
        last = time.monotonic()
        helping = False
        while True:
            h, w = screen.getmaxyx()
            if helping:
                lines = [*REPLAY_KEYS, "", *legend_lines(pb.model())]
                lines = [x[: w - 1].ljust(w - 1) for x in lines[:h]] + [" " * (w - 1)] * max(0, h - len(lines))
            else:
                lines = pb.screen(w - 1, h)
            for y, line in enumerate(lines):
                with contextlib.suppress(curses.error):  # the bottom-right cell cannot be written
                    screen.addstr(y, 0, line)
            screen.refresh()
            period = 1.0 / (pb.tick_hz * pb.speed)
            screen.timeout(max(10, int(period * 1000)) if not (pb.paused or helping) else -1)
            key = screen.getch()
            if helping:
                helping = key == -1  # any key closes the help
                continue
            if key in (ord("q"), 27):
                return 0
            if key == ord("?"):
                helping = True
                continue
            if key == ord(" "):
                pb.paused = not pb.paused
            elif key in (curses.KEY_RIGHT, ord("n")):
                pb.paused = True
                pb.step(1)
            elif key in (curses.KEY_LEFT, ord("p")):
                pb.paused = True
                pb.step(-1)
            elif key in (ord("+"), ord("=")):
                pb.faster(True)
            elif key == ord("-"):
                pb.faster(False)
            now = time.monotonic()
            if not pb.paused and now - last >= period:
                last = now
                if pb.at_end:
                    pb.paused = True
                else:
                    pb.step(1)

    return int(curses.wrapper(main))


def run(args: argparse.Namespace) -> int:
    """Run ``comity replay``. Returns 0 (ok), 1 (a log differs or is incomplete) or 2 (bad input)."""
    from game_server.session_log import LogError, read_log
    from human_client.playback import Playback

    if args.verify:
        return _verify(args)
    if len(args.logs) != 1:
        return _error("play back one log at a time (several logs only with --verify)")
    if args.speed <= 0 and not args.plain:
        return _error(f"--speed must be positive, got {args.speed}")
    try:
        contents = read_log(args.logs[0])
    except LogError as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"cannot read {args.logs[0]}: {exc}")
    if contents.header is None:
        return _error(f"{args.logs[0]}: the log has no header")
    pb: Any
    if contents.header.get("log") == "town":
        from game_server.town.town_log import read_town_log
        from human_client.town_playback import TownPlayback

        try:
            pb = TownPlayback(read_town_log(args.logs[0]), speed=args.speed if args.speed > 0 else 1.0)
        except LogError as exc:
            return _error(str(exc))
    else:
        pb = Playback(contents, speed=args.speed if args.speed > 0 else 1.0)
    if args.start:
        pb.seek_tick(args.start)
    if args.plain or not sys.stdout.isatty():
        try:
            return _plain(pb, args.speed)
        except BrokenPipeError:  # the reader (| head) went away
            sys.stderr.close()
            return 0
    return _curses(pb)
