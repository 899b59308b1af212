"""The arena: paired episodes, determinism across workers and backends, stats, logs, the CLI."""

from __future__ import annotations

import json
import math

import pytest

from comity.cli import main
from game_server.session_log import read_log
from npc_agent.arena import ArenaConfig, episode_seed, run_arena
from npc_agent.arena_stats import mean_ci, paired_tests, summarize, wilson
from npc_agent.controller import prepare


def config(**kw):
    base = dict(
        scenario="elevator", npcs=("pogsmdp", "pomdp", "reactive"), episodes=6, seed=5, overrides={"noise": "0.4"}
    )
    base.update(kw)
    return ArenaConfig(**base)


def strip(records):
    return [{k: v for k, v in r.items()} for r in records]


def test_arena_results_do_not_depend_on_the_worker_count(elevator_04, elevator_plans):
    one = run_arena(config(workers=1), scenario=elevator_04, plans=elevator_plans, progress=False)
    two = run_arena(config(workers=2), scenario=elevator_04, plans=elevator_plans, progress=False)
    assert strip(one) == strip(two)
    assert [r["kind"] for r in one] == ["pogsmdp"] * 6 + ["pomdp"] * 6 + ["reactive"] * 6


def test_arena_results_are_the_same_on_ray(elevator_04, elevator_plans):
    pytest.importorskip("ray", reason="needs the ray extra: pip install -e '.[ray]'")
    local = run_arena(config(episodes=3), scenario=elevator_04, plans=elevator_plans, progress=False)
    ray_ = run_arena(
        config(episodes=3, backend="ray", workers=2), scenario=elevator_04, plans=elevator_plans, progress=False
    )
    assert strip(local) == strip(ray_)


def test_every_controller_plays_the_same_seeds(elevator_04, elevator_plans):
    recs = run_arena(config(episodes=4), scenario=elevator_04, plans=elevator_plans, progress=False)
    by_index = {}
    for r in recs:
        by_index.setdefault(r["index"], set()).add((r["seed"], r["profile"]))
    assert all(len(v) == 1 for v in by_index.values())
    assert recs[0]["seed"] == episode_seed(5, 0)


def test_arena_episodes_are_logged_like_a_study(tmp_path, elevator_04, elevator_plans):
    run_arena(
        config(episodes=2, npcs=("pogsmdp",), log_dir=str(tmp_path)),
        scenario=elevator_04,
        plans=elevator_plans,
        progress=False,
    )
    logs = sorted(tmp_path.glob("*.jsonl"))
    assert len(logs) == 2
    c = read_log(logs[0])
    assert c.header["conditions"]["npc"] == "pogsmdp"
    assert c.footer is not None and c.footer["outcome"]["agents"]["npc_0"]
    ticks = [r for r in c.records if r["kind"] == "tick"]
    assert ticks and "intent" in ticks[0]["beliefs"]["npc_0"]["intentions"]
    from game_server.replay import verify_log

    report = verify_log(logs[0])
    assert report.ok and report.ticks == report.hashed == len(ticks)


def test_pogsmdp_beats_the_memoryless_pomdp_when_passengers_exit(elevator_04, npc_cache):
    """The models compared as planned: without the social safety layer below them (with it, a
    memoryless POMDP that walks to the door and is refused steps aside and ties against polite people)."""
    from dataclasses import replace

    from tests.npc_agent.conftest import TEST_OPTIONS

    opts = replace(TEST_OPTIONS, shield=False)
    plans = {k: prepare(k, elevator_04, opts, cache=npc_cache, quiet=True) for k in ("pogsmdp", "pomdp")}
    recs = run_arena(config(episodes=12, npcs=("pogsmdp", "pomdp")), scenario=elevator_04, plans=plans, progress=False)
    s = summarize(recs)
    assert (
        s["controllers"]["pogsmdp"]["by_profile"]["exit"]["mean"]
        > s["controllers"]["pomdp"]["by_profile"]["exit"]["mean"]
    )
    t = s["tests"][0]
    assert (t["a"], t["b"]) == ("pogsmdp", "pomdp") and t["reward_diff"] > 0


def test_paired_tests_use_discordant_pairs_and_signed_ranks():
    recs = []
    for i in range(10):
        recs.append(
            {
                "kind": "a",
                "index": i,
                "team_reward": 100.0,
                "joint_success": True,
                "success": True,
                "person_success": True,
            }
        )
        ok = i < 2
        recs.append(
            {
                "kind": "b",
                "index": i,
                "team_reward": 100.0 if ok else -20.0,
                "joint_success": ok,
                "success": ok,
                "person_success": True,
            }
        )
    (t,) = paired_tests(recs)
    assert t["joint_success"]["a_only"] == 8 and t["joint_success"]["b_only"] == 0
    assert t["joint_success"]["p"] == pytest.approx(2 / 2**8)
    assert t["wilcoxon_p"] < 0.05
    assert t["person_success"]["p"] == 1.0


def test_intervals_cover_the_mean():
    lo, hi = wilson(5, 10)
    assert lo < 0.5 < hi
    s = mean_ci([1.0, 2.0, 3.0, None])
    assert s["n"] == 3 and s["lo"] < 2.0 < s["hi"]
    assert math.isnan(mean_ci([])["mean"])


def test_comity_arena_prints_json_and_a_plot(tmp_path, capsys, monkeypatch, npc_cache):
    monkeypatch.setenv("COMITY_CACHE", str(npc_cache.root))
    png = tmp_path / "a.png"
    track = tmp_path / "t.png"
    rc = main(["arena", "--scenario", "elevator", "--npc", "reactive,pomdp", "--episodes", "3", "--set", "noise=0.4",
               "--time-limit", "8", "--json", "--plot", str(png), "--track-plot", str(track)])  # fmt: skip
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["summary"]["controllers"]) == {"reactive", "pomdp"}
    assert len(out["records"]) == 6
    assert png.stat().st_size > 1000 and track.stat().st_size > 1000
    assert "p_true" in out["records"][0]["tracking"]["player_0"]["goal_tracker"]


def test_comity_arena_without_matplotlib_names_the_extra_before_playing(capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    assert main(["arena", "--npc", "reactive", "--episodes", "2", "--plot", "x.png"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'comity[plots]'" in err and "Traceback" not in err
    assert "episodes" not in err  # refused before a single episode was played


def test_comity_arena_quiet_writes_no_progress(capsys):
    assert main(["arena", "--npc", "reactive", "--episodes", "2", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "reactive" in captured.out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--npc", "telepath"], "unknown controller"),
        (["--players", "robots"], "unknown population 'robots'"),
        (["--players", "scripted:grumpy"], "unknown population"),
        (["--players", "missing/people.yaml"], "does not exist"),
        (["--unmodelled", "1.5"], "weight in [0, 1)"),
        (["--set", "noise"], "KEY=VALUE"),
        (["--scenario", "no_such_scenario"], "no_such_scenario"),
        (["--episodes", "0"], "at least 1"),
    ],
)
def test_comity_arena_bad_input_is_a_located_error(capsys, argv, message):
    assert main(["arena", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comity arena: error:") and message in err
    assert "Traceback" not in err


def test_ray_joins_an_existing_cluster_from_ray_address_without_sizing_it():
    from npc_agent.arena import ray_init_options

    assert ray_init_options(3, {}) == {"num_cpus": 3, "include_dashboard": False, "log_to_driver": False}
    joined = ray_init_options(3, {"RAY_ADDRESS": "127.0.0.1:6379"})
    assert joined == {"address": "127.0.0.1:6379", "log_to_driver": False}  # Ray refuses num_cpus here


def test_comity_arena_on_an_existing_ray_cluster_gives_the_local_records(tmp_path, capsys):
    """A cluster started here; ``comity arena --backend ray`` in another process joins it through RAY_ADDRESS."""
    import os
    import subprocess
    import sys

    ray = pytest.importorskip("ray", reason="needs the ray extra: pip install -e '.[ray]'")
    argv = ["arena", "--npc", "reactive", "--episodes", "4", "--seed", "3", "--json", "--quiet"]
    assert main(argv) == 0
    local = json.loads(capsys.readouterr().out)["records"]
    started = not ray.is_initialized()  # an earlier test's run may have started one in this process
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        env = dict(os.environ, RAY_ADDRESS=ray.get_runtime_context().gcs_address)
        out = subprocess.run(
            [sys.executable, "-m", "comity", *argv, "--backend", "ray", "--workers", "2"],
            capture_output=True,
            text=True,
            env=env,
            timeout=240,
        )
    finally:
        if started:
            ray.shutdown()
    assert out.returncode == 0, out.stderr[-2000:]
    remote = json.loads(out.stdout)["records"]
    assert strip(remote) == strip(local)
