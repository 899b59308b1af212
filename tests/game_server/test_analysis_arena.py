"""``comity analyze`` on an arena run's logs reproduces the arena's own figures, and every arena log replays."""

from __future__ import annotations

from pathlib import Path

import pytest

from game_server.analysis.report import analyze
from game_server.replay import verify_log
from npc_agent.arena_stats import ARENA_ONLY, METRICS


@pytest.fixture(scope="module")
def arena_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, list[Path]]:
    from npc_agent.arena import ArenaConfig, run_arena
    from npc_agent.arena_stats import summarize

    log_dir = tmp_path_factory.mktemp("arena")
    cfg = ArenaConfig(scenario="elevator", npcs=("reactive", "scripted:rude"), episodes=8, seed=3, log_dir=str(log_dir))
    records = run_arena(cfg, progress=False)
    return summarize(records), sorted(log_dir.glob("*.jsonl"))


def test_every_arena_log_replays_tick_for_tick(arena_run: tuple[dict, list[Path]]) -> None:
    _summary, logs = arena_run
    assert len(logs) == 16
    for p in logs:
        rep = verify_log(p)
        assert rep.ok and rep.hashed == rep.ticks, (p, rep.mismatch)


def test_analyze_reproduces_the_arena_means_and_intervals(arena_run: tuple[dict, list[Path]]) -> None:
    summary, logs = arena_run
    report = analyze(logs)
    assert report.design == "paired by seed"
    for kind, row in summary["controllers"].items():
        for measure in (m for m in METRICS if m not in ARENA_ONLY):  # one name for each measure in both
            theirs = measure
            want = row[measure]
            got = report.objective[kind].get(measure)
            if want["n"] == 0:
                assert got is None
                continue
            assert got["n"] == want["n"], (kind, theirs)
            assert got["estimate"] == pytest.approx(want["mean"], abs=1e-12), (kind, theirs)
            assert (got["low"], got["high"]) == pytest.approx((want["lo"], want["hi"]), abs=1e-6), (kind, theirs)


def test_analyze_reproduces_the_arenas_paired_tests(arena_run: tuple[dict, list[Path]]) -> None:
    summary, logs = arena_run
    report = analyze(logs)
    tests = {c["measure"]: c for c in report.comparisons}
    (pair,) = summary["tests"]
    for field, mine in (("joint_success", "joint_success"), ("success", "success")):
        got = tests[mine]
        assert got["test"] == "mcnemar_exact"
        assert got["p"] == pytest.approx(pair[field]["p"])
        a_only, b_only = (pair[field]["a_only"], pair[field]["b_only"])
        if report.groups == (pair["a"], pair["b"]):
            assert (got["effect"]["b"], got["effect"]["c"]) == (a_only, b_only)
        else:
            assert (got["effect"]["b"], got["effect"]["c"]) == (b_only, a_only)
    reward = tests["team_reward"]
    if "skipped" in reward:
        assert pair["wilcoxon_p"] == 1.0
    else:
        assert reward["test"] == "wilcoxon" and reward["p"] == pytest.approx(pair["wilcoxon_p"])
