"""Load time of every shared .pomdp file and of RockSample(7, 8), as a table.

    .venv/bin/python bench/load_models.py [--repeat 3] [--json out/load_models.json]

For each file in models/seed and models/benchmarks, and for RockSample(7, 8)
(12545 states, 13 actions, 2 observations; generated and written to
out/rocksample_7_8.pomdp when that file is missing), prints the model's size, the
file's size, the best of ``--repeat`` load times, the write time and whether the
written file reads back equal. The goal: RockSample(7, 8) loads in under 10 s.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from planner.core.errors import PlannerError
from planner.generators import rocksample
from planner.io.pomdp_reader import read_pomdp
from planner.io.pomdp_writer import write_pomdp

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
ROCKSAMPLE = ROOT / "out" / "rocksample_7_8.pomdp"


def _files() -> list[Path]:
    files = sorted((MODELS / "seed").glob("*.pomdp")) + sorted((MODELS / "benchmarks").glob("*.pomdp"))
    if not ROCKSAMPLE.exists():
        print(f"writing {ROCKSAMPLE.relative_to(ROOT)} ...", file=sys.stderr)
        ROCKSAMPLE.parent.mkdir(parents=True, exist_ok=True)
        write_pomdp(rocksample(7, 8), ROCKSAMPLE)
    return [*files, ROCKSAMPLE]


def main(argv: list[str] | None = None) -> int:
    """Time the loads and print the table.

    Args:
        argv: command-line arguments (default ``sys.argv[1:]``).

    Returns:
        0, or 2 when a file fails to load (the error is printed).
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="loads per file; the best time is reported")
    ap.add_argument("--json", help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    rows = []
    header = (
        f"{'file':34} {'states':>7} {'actions':>7} {'obs':>4} {'MB':>6} {'load s':>8} {'write s':>8} {'round trip':>10}"
    )
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        for path in _files():
            print(f"loading {path.name} ...", file=sys.stderr)
            try:
                best = float("inf")
                for _ in range(max(1, args.repeat)):
                    t0 = time.perf_counter()
                    m = read_pomdp(path)
                    best = min(best, time.perf_counter() - t0)
                out = Path(tmp) / path.name
                t0 = time.perf_counter()
                write_pomdp(m, out)
                wtime = time.perf_counter() - t0
                same = read_pomdp(out).equals(m)
            except PlannerError as e:
                print(f"bench/load_models.py: error: {e}", file=sys.stderr)
                return 2
            row = {
                "file": path.name,
                "states": m.n_states,
                "actions": m.n_actions,
                "observations": m.n_observations,
                "megabytes": path.stat().st_size / 1e6,
                "load_seconds": best,
                "write_seconds": wtime,
                "round_trip": same,
            }
            rows.append(row)
            print(
                f"{row['file']:34} {m.n_states:7d} {m.n_actions:7d} {m.n_observations:4d} "
                f"{row['megabytes']:6.2f} {best:8.3f} {wtime:8.3f} {'equal' if same else 'DIFFERS':>10}"
            )
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
