"""The loop from people's sessions: play the elevator in tmux as a (scripted-by-hand) person, fit, play again.

Drives the real ``comity play`` (curses client) in a tmux window like a person who
reads the quest on the screen, stands still for a while (a hesitation drawn from a
lognormal, mean 3 s) and then gets off, or rides on. Then runs ``comity fit`` on the
sessions and plays once more with ``--people-model``. Needs tmux.

    .venv/bin/python bench/people_loop.py --sessions 5 --out out/people_loop
    .venv/bin/python bench/people_loop.py --sessions 20 --npc scripted --out out/people_loop20
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

EXIT_PATH = ("Down", "Right", "Right", "Down", "Down", "Down")


def _tmux(*args: str) -> str:
    return subprocess.run(["tmux", *args], check=True, capture_output=True, text=True).stdout


def _screen(s: str) -> str:
    return _tmux("capture-pane", "-p", "-t", s)


def _wait(s: str, text: str, timeout: float = 120.0) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        scr = _screen(s)
        if text in scr:
            return scr
        time.sleep(0.1)
    raise TimeoutError(f"never saw {text!r}; screen:\n{_screen(s)}")


def play(out: Path, seed: int, rng: np.random.Generator, people_model: str | None, npc: str = "pogsmdp") -> None:
    """One ``comity play`` session (one episode) as the person, against ``npc``."""
    s = f"comity-loop-{seed}"
    cmd = [sys.executable, "-m", "comity", "play", "--seed", str(seed), "--log-dir", str(out / "sessions"),
           "--npc", npc, "--name", "loop"]  # fmt: skip
    if people_model:
        cmd += ["--people-model", people_model, "--log-dir", str(out / "after")]
    _tmux("new-session", "-d", "-s", s, "-x", "110", "-y", "32", " ".join(cmd) + " 2>>" + str(out / "stderr.txt"))
    try:
        scr = _wait(s, "Quest:", 300)
        exit_ = "Get off" in scr
        _tmux("send-keys", "-t", s, ".")  # the first key starts the episode
        if exit_:
            time.sleep(float(rng.lognormal(np.log(3.0) - 0.5 * 0.5**2, 0.5)))  # stand still, hesitating
            for k in EXIT_PATH:
                _tmux("send-keys", "-t", s, k)
                time.sleep(0.35)
        _wait(s, "Question 1 of", 120)
        for i in range(5):
            _wait(s, f"Question {i + 1} of")
            _tmux("send-keys", "-t", s, "4", "Enter")
        _wait(s, "Thank you")
        _tmux("send-keys", "-t", s, "q")
        time.sleep(0.5)
    finally:
        subprocess.run(["tmux", "kill-session", "-t", s], capture_output=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=5)
    ap.add_argument("--out", default="out/people_loop")
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--npc", default="pogsmdp", help="the NPC of the sessions fitted from (the last one is pogsmdp)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    for i in range(args.sessions):
        play(out, args.seed + i, rng, None, args.npc)
    pm = out / "people.yaml"
    subprocess.run([sys.executable, "-m", "comity", "fit", str(out / "sessions"), "--scenario", "elevator",
                    "--out", str(pm)], check=True)  # fmt: skip
    play(out, args.seed + 1000, rng, str(pm))
    print(f"sessions in {out / 'sessions'}, people model {pm}, the session played with it in {out / 'after'}")


if __name__ == "__main__":
    main()
