"""``comity analyze``: study statistics and plots from session logs.

Per condition: objective measures (success, joint success, time, reward, blocking,
deadlocks, intention-recognition accuracy) with 95% intervals; questionnaire subscale
scores with Cronbach's alpha; comparisons between conditions with the test the
design calls for (paired: Wilcoxon / McNemar; independent: Mann-Whitney / Fisher /
Kruskal-Wallis) and effect sizes; with more than two conditions, pairwise post-hoc
tests with Holm-adjusted p-values. ``--csv`` writes one row per episode for R or
pandas, ``--summary-csv`` one row per test.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["DESCRIPTION", "HELP", "add_arguments", "run"]

HELP = "study statistics and plots from session logs"
DESCRIPTION = (
    "Analyse session logs: per-condition objective measures with 95% intervals, questionnaire "
    "subscales with Cronbach's alpha, and comparisons between conditions (paired or independent, "
    "as the logs show) with effect sizes. LOGS may be files or directories (every *.jsonl inside)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``comity analyze``'s options to ``parser``."""
    parser.add_argument("logs", nargs="+", metavar="LOGS", help="session logs (.jsonl) or directories of them")
    parser.add_argument("--by", default="condition", help="group by this episode field (default condition)")
    parser.add_argument("--plots", default=None, metavar="DIR", help="write PNG plots into DIR")
    parser.add_argument("--csv", default=None, metavar="FILE", help="write one row per episode to FILE ('-': stdout)")
    parser.add_argument(
        "--summary-csv",
        default=None,
        metavar="FILE",
        help="write one row per statistical test (incl. pairwise post-hoc tests with Holm p) to FILE",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def _error(msg: str) -> int:
    print(f"comity analyze: error: {msg}", file=sys.stderr)
    return 2


def _clean(x: Any) -> Any:
    if isinstance(x, float) and (math.isnan(x) or math.isinf(x)):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def _expand(items: list[str]) -> list[Path]:
    """The session logs ``items`` name: files, every ``*.jsonl`` below a directory; a town log
    stands for its occurrences' logs (a town log itself is not an episode)."""
    from game_server.town.town_log import is_town_log_file, read_town_log

    out: list[Path] = []
    for item in items:
        p = Path(item)
        found = sorted(p.rglob("*.jsonl")) if p.is_dir() else [p]
        for f in found:
            if not is_town_log_file(f):
                out.append(f)
            elif not p.is_dir():  # named on its own: its occurrences (in a directory they are found anyway)
                out.extend(read_town_log(f).occurrence_logs)
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``comity analyze``. Returns 0, or 2 on bad input."""
    from game_server.analysis.report import analyze, format_table, to_csv, to_summary_csv
    from game_server.session_log import LogError

    try:
        paths = _expand(args.logs)
    except LogError as exc:
        return _error(str(exc))
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        return _error(f"no such log: {', '.join(missing)}")
    if not paths:
        return _error("no .jsonl logs found in " + ", ".join(args.logs))
    if args.plots:
        from game_server.analysis.plots import plots_unavailable

        why = plots_unavailable()  # before any log is read
        if why is not None:
            return _error(f"--plots: {why}")
    print(f"comity analyze: reading {len(paths)} logs", file=sys.stderr)
    try:
        report = analyze(paths, by=args.by)
    except LogError as exc:
        return _error(str(exc))
    except ValueError as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"cannot read a log: {exc}")
    if args.csv:
        text = to_csv(report)
        if args.csv == "-":
            sys.stdout.write(text)
        else:
            Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
            Path(args.csv).write_text(text, encoding="utf-8")
    if args.summary_csv:
        Path(args.summary_csv).parent.mkdir(parents=True, exist_ok=True)
        Path(args.summary_csv).write_text(to_summary_csv(report), encoding="utf-8")
    plots: list[str] = []
    if args.plots:
        from game_server.analysis.plots import plot_all

        plots = [str(p) for p in plot_all(report, args.plots)]
    if args.json:
        d = report.to_dict()
        d["plots"] = plots
        print(json.dumps(_clean(d), indent=2))
    elif args.csv != "-":
        print(format_table(report))
        for p in plots:
            print(f"plot: {p}")
    for note in report.notes:
        print(f"comity analyze: note: {note}", file=sys.stderr)
    return 0
