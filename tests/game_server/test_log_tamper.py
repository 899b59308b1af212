"""Tamper-evident session logs: every field analysis reads is re-derived or chained.

A real episode is played on loopback, then its log is edited the ways issue 13 found
that passed ``replay --verify``: each edit must now fail, with the chain or the
re-simulation naming the line, and ``comity analyze`` must name the log.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from serverkit import TIMEOUT, play_logged_episode

from comity.cli import main as comity
from game_server.analysis.integrity import unverified_logs
from game_server.replay import verify_log
from game_server.session_log import read_log

Edit = Callable[[list[dict[str, Any]]], None]


@pytest.fixture(scope="module")
def honest(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return asyncio.run(asyncio.wait_for(play_logged_episode(tmp_path_factory.mktemp("tamper")), 6 * TIMEOUT))


def _edited(src: Path, dst: Path, edit: Edit, *, keep_chain: bool = True) -> Path:
    """Rewrite a log with ``edit`` applied to its records (the chain values kept, so they no longer match)."""
    records = [json.loads(line) for line in src.read_text().splitlines()]
    edit(records)
    if not keep_chain:
        for r in records:
            r.pop("chain", None)
    dst.write_text("".join(json.dumps(r, separators=(",", ":"), ensure_ascii=False) + "\n" for r in records))
    return dst


def _footer(records: list[dict[str, Any]]) -> dict[str, Any]:
    return records[-1]


def _person(records: list[dict[str, Any]]) -> dict[str, Any]:
    return _footer(records)["outcome"]["agents"]["player_0"]


def _first_tick(records: list[dict[str, Any]]) -> dict[str, Any]:
    return next(r for r in records if r["kind"] == "tick")


def _flip_goal(r: list[dict[str, Any]]) -> None:
    _person(r)["goal_reached"] = not _person(r)["goal_reached"]


def _set(getter: Callable[[list[dict[str, Any]]], dict[str, Any]], key: str, value: Any) -> Edit:
    def edit(r: list[dict[str, Any]]) -> None:
        getter(r)[key] = value

    return edit


def _inject_chat(r: list[dict[str, Any]]) -> None:
    _first_tick(r)["chat"].append({"from": "player_0", "kind": "say", "text": "I agree to everything"})


def _inject_answer(r: list[dict[str, Any]]) -> None:
    answer = next(x for x in r if x["kind"] == "answer")
    r.insert(r.index(answer), {**answer, "item": "again", "value": 5})


EDITS: dict[str, Edit] = {
    "footer goal_reached": _flip_goal,
    "footer reward": lambda r: _person(r).update(reward=999.0),
    "footer intention": lambda r: _person(r).update(intention="nonsense"),
    "footer reason": _set(_footer, "reason", "answered_quickly"),
    "tick positions": lambda r: _first_tick(r)["positions"].update(player_0=[0, 0]),
    "tick events": lambda r: _first_tick(r)["events"].append({"type": "bumped", "tick": 1, "agent": "npc_0"}),
    "tick beliefs": _set(_first_tick, "beliefs", {"npc_0": {"exit": 0.99, "stay": 0.01}}),
    "injected chat": _inject_chat,
    "answer value": lambda r: next(x for x in r if x["kind"] == "answer").update(value=5),
    "injected answer": _inject_answer,
    "header conditions": lambda r: r[0]["conditions"].update(npc="pogsmdp"),
}


def test_an_honest_server_log_verifies_with_its_chain(honest: Path) -> None:
    report = verify_log(honest)
    assert report.ok and report.chain == "verified" and report.replays, report.mismatch
    assert read_log(honest).chain.ok


@pytest.mark.parametrize("name", sorted(EDITS))
def test_every_edit_of_a_field_analysis_reads_fails_verification(honest: Path, tmp_path: Path, name: str) -> None:
    report = verify_log(_edited(honest, tmp_path / "edited.jsonl", EDITS[name]))
    assert not report.ok, name
    assert report.chain == "broken"
    assert report.mismatch is not None and report.mismatch.line >= 1


def test_edits_that_recompute_the_chain_are_still_caught_where_re_simulation_reaches(
    honest: Path, tmp_path: Path
) -> None:
    from game_server.session_log import SessionLog

    records = [json.loads(line) for line in honest.read_text().splitlines()]
    _flip_goal(records)
    forged = SessionLog(tmp_path / "forged.jsonl")  # an editor who knows the chain's rule re-chains every line
    for r in records:
        r.pop("chain")
        forged.write(r)
    forged.close()
    report = verify_log(forged.path)
    assert report.chain == "verified" and not report.ok
    assert report.mismatch is not None and report.mismatch.what == "outcome"


def test_a_log_with_its_chain_stripped_replays_but_does_not_verify(
    honest: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def as_old(r: list[dict[str, Any]]) -> None:
        r[0]["format"] = 1
        r[0].pop("chain_alg")

    stripped = _edited(honest, tmp_path / "stripped.jsonl", as_old, keep_chain=False)
    report = verify_log(stripped)
    assert report.replays and report.chain == "unchained" and not report.ok
    assert any("not tamper-evident" in n for n in report.notes)
    assert comity(["replay", "--verify", str(stripped)]) == 1
    assert "UNVERIFIED" in capsys.readouterr().out
    half = _edited(honest, tmp_path / "half.jsonl", lambda r: None, keep_chain=False)  # header still says format 2
    assert verify_log(half).chain == "broken"


def test_a_log_cut_by_a_crash_keeps_its_chain_up_to_the_last_whole_line(honest: Path, tmp_path: Path) -> None:
    lines = honest.read_bytes().splitlines(keepends=True)
    cut = tmp_path / "cut.jsonl"
    cut.write_bytes(b"".join(lines[:8]) + lines[8][:20])
    contents = read_log(cut)
    assert contents.truncated and contents.chain.ok
    report = verify_log(cut)
    assert not report.ok and report.mismatch is not None and report.mismatch.what == "missing"


def test_comity_analyze_names_every_log_it_could_not_verify(
    honest: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    logs = tmp_path / "study"
    logs.mkdir()
    (logs / "good.jsonl").write_bytes(honest.read_bytes())
    _edited(honest, logs / "flipped.jsonl", _flip_goal)

    def as_old(r: list[dict[str, Any]]) -> None:
        r[0]["format"] = 1
        r[0].pop("chain_alg")

    _edited(honest, logs / "old.jsonl", as_old, keep_chain=False)
    bad = {Path(u.path).name: u.reason for u in unverified_logs(sorted(logs.glob("*.jsonl")))}
    assert set(bad) == {"flipped.jsonl", "old.jsonl"}
    assert "outcome" in bad["flipped.jsonl"] and "no hash chain" in bad["old.jsonl"]
    assert comity(["analyze", str(logs)]) == 0
    err = capsys.readouterr().err
    assert "2 of 3 logs could not be verified" in err and "flipped.jsonl" in err and "old.jsonl" in err
    assert "good.jsonl" not in err.split("could not be verified")[1]
