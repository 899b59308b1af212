"""Analysis of session logs: per-episode measures, design-driven comparisons, CSV, plots, the command."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import pytest

from comity.cli import main as comity
from game_server.analysis.metrics import episode_record, intention_distribution
from game_server.analysis.plots import plot_all
from game_server.analysis.report import analyze, format_table, to_csv
from game_server.session_log import SessionLog, read_log

MAP = ["#####", "#...#", "#####"]


def write_log(
    path: Path,
    *,
    condition: str,
    participant: str | None = "P1",
    repeat: int = 0,
    seed: int = 0,
    npc_reached: bool = True,
    tick_reached: int = 8,
    ticks: int = 12,
    truth: str = "exit",
    beliefs: list[float] | None = None,
    answers: dict[str, int] | None = None,
    blocking: int = 0,
    footer: bool = True,
    scenario: str = "elevator",
) -> Path:
    log = SessionLog(path)
    log.header(
        scenario=scenario,
        content_hash="x",
        seed=seed,
        tick_hz=4.0,
        conditions={
            "condition": condition,
            "npc": condition,
            "participant": participant,
            "repeat": repeat,
            "world_tick_hz": 4.0,
        },
        seats={
            "npc_0": {"role": "npc", "kind": "npc", "participant": None},
            "player_0": {"role": "person", "kind": "human", "participant": participant},
        },
        map=MAP,
    )
    beliefs = beliefs or []
    for t in range(1, ticks + 1):
        b = None
        if t <= len(beliefs):
            b = {"npc_0": {"intentions": {"intent": {"exit": beliefs[t - 1], "stay": 1 - beliefs[t - 1]}}}}
        log.write(
            {
                "kind": "tick",
                "tick": t,
                "actions": {},
                "positions": {"npc_0": [1, 1], "player_0": [3, 1]},
                "objects": [],
                "events": [],
                "chat": [],
                "beliefs": b,
            }
        )
    for item, value in (answers or {}).items():
        log.write({"kind": "answer", "participant": participant, "seat": "player_0", "item": item, "value": value})
    if footer:
        log.footer(
            outcome={
                "agents": {
                    "npc_0": {
                        "role": "npc",
                        "intention": None,
                        "goal": {"goal": "goal"},
                        "goal_reached": npc_reached,
                        "tick_reached": tick_reached if npc_reached else None,
                        "reward": 60.0 if npc_reached else -60.0,
                    },
                    "player_0": {
                        "role": "person",
                        "intention": truth,
                        "goal": {"goal": truth},
                        "goal_reached": True,
                        "tick_reached": 5,
                        "reward": 40.0,
                    },
                }
            },
            metrics={
                "agents": {
                    "npc_0": {"ticks_blocking": blocking, "personal_space_intrusions": 0},
                    "player_0": {"ticks_blocked": blocking},
                },
                "episode": {"deadlock": False, "ticks": ticks, "reason": "end_condition"},
            },
            ticks=ticks,
            reason="answered",
            finished=True,
        )
    else:
        log.close()
    return path


def test_an_episode_record_holds_success_time_reward_and_intention_recognition(tmp_path: Path) -> None:
    p = write_log(tmp_path / "a.jsonl", condition="A", beliefs=[0.5, 0.4, 0.7, 0.9], tick_reached=8, blocking=3)
    r = episode_record(read_log(p))
    assert r.complete and not r.truncated and r.condition == "A" and r.participant == "P1"
    assert r.success is True and r.person_success is True and r.joint_success is True
    assert r.time_to_goal_s == 2.0 and r.seconds == 3.0 and r.reward == 60.0
    assert r.npc_ticks_blocking == 3 and r.person_ticks_blocked == 3 and r.deadlock is False
    # 0.5 is a tie (not recognised), 0.4 wrong, 0.7 and 0.9 right
    assert r.belief_ticks == 4 and r.recognition_accuracy == 0.5
    assert r.final_p_true == 0.9 and r.mean_p_true == pytest.approx(0.625)


def test_intention_distribution_reads_every_logged_belief_shape() -> None:
    assert intention_distribution({"intentions": {"intent": {"exit": 0.2, "stay": 0.8}}}) == {"exit": 0.2, "stay": 0.8}
    assert intention_distribution({"goals": {"player_0": {"exit": 1.0}}}, "player_0") == {"exit": 1.0}
    assert intention_distribution({"exit": 0.3, "stay": 0.7}) == {"exit": 0.3, "stay": 0.7}
    assert intention_distribution({"action": "wait"}) is None


def test_a_cut_log_is_analysed_and_reported_as_incomplete(tmp_path: Path) -> None:
    good = write_log(tmp_path / "good.jsonl", condition="A")
    cut = write_log(tmp_path / "cut.jsonl", condition="A", footer=False)
    with cut.open("ab") as f:
        f.write(b'{"kind":"tick","tick":13,"act')  # a line cut by a crash
    report = analyze([good, cut])
    rec = next(r for r in report.records if r.log.endswith("cut.jsonl"))
    assert rec.truncated and not rec.complete and rec.success is None and rec.ticks == 12
    assert report.objective["A"]["episodes"]["n"] == 1
    assert any("incomplete" in n and "cut.jsonl" in n and "last line cut" in n for n in report.notes)
    assert "Note:" in format_table(report)


def _study(tmp_path: Path, paired: bool) -> list[Path]:
    paths = []
    for i in range(6):
        for cond, reached, block in (("A", True, 0), ("B", i % 3 == 0, 2 + i)):
            who = f"P{i}" if paired else f"{cond}{i}"
            paths.append(
                write_log(
                    tmp_path / f"{cond}{i}.jsonl",
                    condition=cond,
                    participant=who,
                    npc_reached=reached,
                    blocking=block,
                    answers={
                        "polite": 5 - (cond == "B") - i % 2,
                        "natural": 4,
                        "predictable": 4 - (cond == "B"),
                        "blocked": 1 + (cond == "B"),
                        "again": 4,
                    },
                )
            )
    return paths


def test_the_same_participants_in_every_condition_get_paired_tests(tmp_path: Path) -> None:
    report = analyze(_study(tmp_path, paired=True))
    assert report.design == "paired by participant"
    tests = {c["measure"]: c for c in report.comparisons}
    assert tests["success"]["test"] == "mcnemar_exact" and tests["success"]["effect"]["b"] == 4
    assert tests["npc_ticks_blocking"]["test"] == "wilcoxon"
    assert tests["npc_ticks_blocking"]["effect"]["rank_biserial"] == -1.0
    assert tests["custom.social_acceptability"]["test"] == "wilcoxon"
    assert report.objective["A"]["success"]["estimate"] == 1.0
    assert report.objective["B"]["success"]["estimate"] == pytest.approx(2 / 6)
    assert report.subjective["A"]["custom.social_acceptability"]["n"] == 6
    assert report.reliability["custom.social_acceptability"]["items"] == 5


def test_different_people_per_condition_get_independent_tests(tmp_path: Path) -> None:
    report = analyze(_study(tmp_path, paired=False))
    assert report.design == "independent"
    tests = {c["measure"]: c for c in report.comparisons}
    assert tests["success"]["test"] == "fisher_exact"
    assert tests["npc_ticks_blocking"]["test"] == "mann_whitney"
    assert tests["npc_ticks_blocking"]["effect"]["cliffs_delta"] == -1.0


def test_three_independent_conditions_get_kruskal_wallis(tmp_path: Path) -> None:
    paths = [
        write_log(
            tmp_path / f"{c}{i}.jsonl",
            condition=c,
            participant=None,
            seed=10 * i + ord(c),
            blocking=i + 3 * "ABC".index(c),
        )
        for c in "ABC"
        for i in range(4)
    ]
    report = analyze(paths)
    assert report.design == "independent"
    assert {c["test"] for c in report.comparisons if c["measure"] == "npc_ticks_blocking"} == {"kruskal_wallis"}


def test_the_csv_has_one_row_per_episode_with_answers_and_scores(tmp_path: Path) -> None:
    report = analyze(_study(tmp_path, paired=True))
    rows = list(csv.DictReader(io.StringIO(to_csv(report))))
    assert len(rows) == 12
    assert {"condition", "participant", "success", "reward", "q_polite", "s_custom.social_acceptability"} <= set(
        rows[0]
    )


def test_plots_are_small_pngs(tmp_path: Path) -> None:
    report = analyze(
        [
            write_log(
                tmp_path / f"{c}{i}.jsonl",
                condition=c,
                beliefs=[0.5, 0.6, 0.9],
                answers={"polite": 4, "natural": 3, "predictable": 4, "blocked": 2, "again": 4},
            )
            for c in "AB"
            for i in range(2)
        ]
    )
    made = plot_all(report, tmp_path / "plots")
    assert {p.name for p in made} == {"outcomes.png", "belief.png", "heatmap.png", "subscales.png"}
    for p in made:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size < 100_000


def test_comity_analyze_prints_json_and_writes_the_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "logs").mkdir()
    _study(tmp_path / "logs", paired=True)
    out_csv = tmp_path / "episodes.csv"
    assert comity(["analyze", str(tmp_path / "logs"), "--json", "--csv", str(out_csv)]) == 0
    data: dict[str, Any] = json.loads(capsys.readouterr().out)
    assert data["design"] == "paired by participant" and len(data["episodes"]) == 12
    assert out_csv.read_text().count("\n") == 13


def test_comity_analyze_names_a_missing_log_and_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert comity(["analyze", str(tmp_path / "nope.jsonl")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comity analyze: error:") and "nope.jsonl" in err
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"kind":"header"}\nnot json\n{"kind":"tick"}\n')
    assert comity(["analyze", str(bad)]) == 2
    assert "bad.jsonl:2" in capsys.readouterr().err


def test_grouping_by_two_fields_splits_each_condition_by_the_true_intention(tmp_path: Path) -> None:
    paths = [
        write_log(tmp_path / f"{c}{t}{i}.jsonl", condition=c, truth=t, participant=f"P{i}", npc_reached=(t == "stay"))
        for c in "AB"
        for t in ("exit", "stay")
        for i in range(2)
    ]
    report = analyze(paths, by="condition,true_intention")
    assert report.groups == ("A/exit", "A/stay", "B/exit", "B/stay")
    assert report.objective["A/stay"]["success"]["estimate"] == 1.0
    assert report.objective["B/exit"]["success"]["estimate"] == 0.0
    with pytest.raises(ValueError, match="not an episode field"):
        analyze(paths, by="condition,nope")


def _marks(scored: list[int]) -> dict[str, int]:
    """custom-item marks whose scored values are ``scored`` (``blocked`` is reverse-scored: 6 - mark)."""
    polite, natural, predictable, blocked, again = scored
    return {"polite": polite, "natural": natural, "predictable": predictable, "blocked": 6 - blocked, "again": again}


def test_cronbach_alpha_takes_one_row_per_participant_averaging_their_repeated_answers(tmp_path: Path) -> None:
    # scored rows of two administrations each in condition A; per-participant means
    # P1 [2,2,2,2,3], P2 [3,3,3,3,3], P3 [4,4,4,4,3]. By hand: items 1-4 have variance 1,
    # item 5 variance 0 (sum 4); totals 11, 15, 19 have variance 16;
    # alpha = 5/4 * (1 - 4/16) = 0.9375. (The six administrations as respondents: 0.921.)
    admin = {
        "P1": [[1, 2, 1, 2, 2], [3, 2, 3, 2, 4]],
        "P2": [[3, 3, 3, 3, 3], [3, 3, 3, 3, 3]],
        "P3": [[5, 5, 5, 5, 3], [3, 3, 3, 3, 3]],
    }
    means = {"P1": [2, 2, 2, 2, 3], "P2": [3, 3, 3, 3, 3], "P3": [4, 4, 4, 4, 3]}
    paths = []
    for who, rows in admin.items():
        for k, row in enumerate(rows):
            paths.append(
                write_log(tmp_path / f"A{who}{k}.jsonl", condition="A", participant=who, repeat=k, answers=_marks(row))
            )
        # condition B: one administration, equal to the participant's condition-A mean
        paths.append(write_log(tmp_path / f"B{who}.jsonl", condition="B", participant=who, answers=_marks(means[who])))
    rel = analyze(paths).reliability["custom.social_acceptability"]
    assert rel["alpha"] == pytest.approx(0.9375)
    assert (rel["n_respondents"], rel["n_administrations"], rel["items"]) == (3, 9, 5)
    assert rel["by_group"]["A"] == {"alpha": pytest.approx(0.9375), "n_respondents": 3, "n_administrations": 6}
    assert rel["by_group"]["B"] == {"alpha": pytest.approx(0.9375), "n_respondents": 3, "n_administrations": 3}
    assert "| 0.94 (A 0.94, B 0.94; 3/9) |" in format_table(analyze(paths))


def test_every_episode_succeeding_still_plots(tmp_path: Path) -> None:
    """A Wilson bound a rounding error under the rate 1.0 must not become a negative error bar."""
    paths = [write_log(tmp_path / f"a{i}.jsonl", condition="pogsmdp", seed=i, npc_reached=True) for i in range(10)]
    report = analyze(paths)
    assert report.objective["pogsmdp"]["success"]["high"] < 1.0  # the case that crashed
    made = plot_all(report, tmp_path / "plots")
    assert any(p.name.startswith("outcomes") for p in made)


def test_logs_of_two_scenarios_are_never_one_group(tmp_path: Path) -> None:
    paths = [
        write_log(tmp_path / "e.jsonl", condition="pogsmdp", scenario="elevator"),
        write_log(tmp_path / "b.jsonl", condition="pogsmdp", scenario="narrow_bridge", seed=1),
    ]
    report = analyze(paths)
    assert report.groups == ("elevator/pogsmdp", "narrow_bridge/pogsmdp")
    assert report.by == "scenario,condition"
    assert any("2 scenarios" in n for n in report.notes)
    assert analyze(paths[:1]).groups == ("pogsmdp",)


def test_analyze_without_matplotlib_names_the_extra_before_reading_logs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    path = write_log(tmp_path / "a.jsonl", condition="pogsmdp")
    assert comity(["analyze", str(path), "--plots", str(tmp_path / "plots")]) == 2
    err = capsys.readouterr().err
    assert "pip install 'comity[plots]'" in err and "matplotlib" in err
    assert "reading" not in err and "Traceback" not in err
    assert not (tmp_path / "plots").exists()
