"""Playback: a cursor over a logged episode, drawn with the client's own renderer."""

from __future__ import annotations

from pathlib import Path

import pytest

from game_server.session_log import read_log
from human_client.playback import Playback, belief_lines
from npc_agent.arena import ArenaConfig, run_arena


@pytest.fixture(scope="module")
def arena_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One logged elevator episode of the reactive NPC against a scripted passenger."""
    log_dir = tmp_path_factory.mktemp("logs")
    run_arena(
        ArenaConfig(scenario="elevator", npcs=("reactive",), episodes=1, seed=3, log_dir=str(log_dir)),
        progress=False,
    )
    (log,) = sorted(log_dir.glob("*.jsonl"))
    return log


def test_playback_steps_forward_and_back_and_draws_the_map(arena_log: Path) -> None:
    pb = Playback(read_log(arena_log))
    assert pb.current() is None
    assert pb.plain_line().startswith("start: scenario elevator")
    pb.step(3)
    assert pb.current()["tick"] == 3
    pb.step(-1)
    assert pb.current()["tick"] == 2
    screen = pb.screen(100, 30)
    assert len(screen) == 30 and all(len(row) == 100 for row in screen)
    assert any("#" in row for row in screen)
    pb.seek_tick(10**9)
    assert pb.at_end
    assert pb.plain_line().startswith(f"tick {pb.current()['tick']} |")


def test_playback_speeds_stay_within_the_list(arena_log: Path) -> None:
    pb = Playback(read_log(arena_log))
    for _ in range(20):
        pb.faster(True)
    assert pb.speed == max(Playback.SPEEDS)
    for _ in range(20):
        pb.faster(False)
    assert pb.speed == min(Playback.SPEEDS)


def test_the_belief_is_drawn_as_bars_with_the_true_intention_marked() -> None:
    lines = belief_lines({"npc_0": {"exit": 0.75, "stay": 0.25}}, {"player_0": "exit"}, width=8)
    assert lines[0] == "Belief of npc_0:"
    assert lines[1].startswith("*exit") and lines[1].endswith("######")
    assert lines[2].startswith(" stay") and "0.25" in lines[2]
    decision = {"tick": 8, "action": "wait", "value": 77.0, "intentions": {"intent": {"exit": 0.9, "stay": 0.1}}}
    lines = belief_lines({"npc_0": decision}, {"player_0": "stay"}, width=10)
    assert lines[:3] == ["Belief of npc_0 (intent):", " exit       0.90 #########", "*stay       0.10 #"]
    assert " NPC action: wait" in lines and not any("tick" in ln or "77" in ln for ln in lines)
