"""Studies: counterbalancing, assignment, study files, and a study run through the real server."""

from __future__ import annotations

import asyncio
import contextlib
import re
from collections import Counter
from pathlib import Path

import pytest
from serverkit import TIMEOUT, join, recv_until, send
from websockets.exceptions import ConnectionClosed

from game_server.instance import Phase
from game_server.replay import verify_log
from game_server.session_log import read_log
from game_server.study import (
    StudyError,
    balanced_latin_square,
    cyclic_latin_square,
    load_study,
)

PILOT = Path(__file__).resolve().parents[2] / "scenarios" / "data" / "studies" / "pilot.yaml"
#: Conditions that need no compiled policy (fast): scripted boarders.
SCRIPTED_CONDITIONS = """conditions:
  - {id: polite, npc: "scripted:polite"}
  - {id: rude, npc: "scripted:rude"}
"""


def _adjacent_pairs(rows: list[list[int]]) -> Counter[tuple[int, int]]:
    return Counter((r[i], r[i + 1]) for r in rows for i in range(len(r) - 1))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 8])
def test_each_condition_appears_once_in_each_position_of_a_latin_square(n: int) -> None:
    for rows in (cyclic_latin_square(n), balanced_latin_square(n)):
        for row in rows:
            assert sorted(row) == list(range(n))
        for pos in range(n):
            column = Counter(row[pos] for row in rows)
            assert set(column) == set(range(n)) and len(set(column.values())) == 1


@pytest.mark.parametrize("n", [2, 4, 6, 8])
def test_an_even_balanced_square_has_each_ordered_pair_adjacent_exactly_once(n: int) -> None:
    rows = balanced_latin_square(n)
    assert len(rows) == n
    pairs = _adjacent_pairs(rows)
    assert set(pairs) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(pairs.values()) == {1}


@pytest.mark.parametrize("n", [3, 5])
def test_an_odd_balanced_design_uses_the_square_and_its_mirror(n: int) -> None:
    rows = balanced_latin_square(n)
    assert len(rows) == 2 * n
    assert set(_adjacent_pairs(rows).values()) == {2}


def test_the_cyclic_square_is_not_carry_over_balanced_for_four() -> None:
    assert set(_adjacent_pairs(cyclic_latin_square(4)).values()) != {1}


def test_the_pilot_counterbalances_two_conditions_over_two_episodes_each() -> None:
    study = load_study(PILOT)
    assert [c.id for c in study.conditions] == ["pogsmdp", "pomdp"] and study.design == "within"
    orders = [[c.id for c in study.order(r)] for r in range(4)]
    assert orders == [["pogsmdp", "pomdp"], ["pomdp", "pogsmdp"]] * 2
    eps = [study.episode("P7", 1, i) for i in range(study.episodes_per_participant)]
    assert [e.condition.id for e in eps] == ["pomdp", "pomdp", "pogsmdp", "pogsmdp"]
    assert [e.questionnaire for e in eps] == [False, True, False, True]  # after each condition block
    with pytest.raises(StudyError, match="played all 4"):
        study.episode("P7", 1, 4)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "study.yaml"
    p.write_text(text)
    return p


def test_between_subjects_assignment_balances_each_block_and_repeats_with_the_seed(tmp_path: Path) -> None:
    text = "scenario: elevator\ndesign: between\nseed: 5\nconditions: [{id: a}, {id: b}, {id: c}]\n"
    study = load_study(_write(tmp_path, text))
    groups = [study.order(r)[0].id for r in range(12)]
    for block in range(4):
        assert sorted(groups[3 * block : 3 * block + 3]) == ["a", "b", "c"]
    assert groups == [load_study(_write(tmp_path, text)).order(r)[0].id for r in range(12)]
    assert study.episodes_per_participant == 1


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("scenario: elevator\nconditions: []\n", "conditions"),
        ("scenario: elevator\ndesign: mixed\nconditions: [{id: a}]\n", "design"),
        ("scenario: elevator\nconditions: [{id: a}, {id: a}]\n", "conditions"),
        ("scenario: elevator\nepisodes_per_condition: 0\nconditions: [{id: a}]\n", "episodes_per_condition"),
        ("scenario: elevator\nquestionnaires: {instruments: [nope]}\nconditions: [{id: a}]\n", "instruments"),
        ("conditions: [{id: a}]\n", "scenario"),
        ("scenario: elevator\nconditions: [{npc: x}]\n", r"conditions\[0\]"),
    ],
)
def test_a_bad_study_file_is_an_error_naming_the_field(tmp_path: Path, text: str, field: str) -> None:
    with pytest.raises(StudyError, match=field):
        load_study(_write(tmp_path, text))


async def _episode(server, name: str) -> dict:  # type: ignore[no-untyped-def]
    ws, welcome = await join(server, name)
    assert welcome["type"] == "welcome", welcome
    await asyncio.sleep(0.1)  # the consent is on screen: nothing ticks until the participant acts
    assert server.lobby.instances[welcome["instance"]].phase == Phase.WAITING
    await send(ws, type="act", action="stay")
    end = await recv_until(ws, lambda m: m["type"] == "episode_end")
    for q in end["questionnaire"]:
        await send(ws, type="answer", item=q["item"], value=q["max"])
    with contextlib.suppress(ConnectionClosed, TimeoutError):
        while True:
            await asyncio.wait_for(ws.recv(), TIMEOUT)
    return {"welcome": welcome, "questions": len(end["questionnaire"])}


def test_a_study_runs_through_the_server_in_the_counterbalanced_order(tmp_path: Path) -> None:
    from comity.commands.serve import seat_controllers
    from game_server.study import build_study_server

    text = PILOT.read_text().replace("episodes_per_condition: 2", "episodes_per_condition: 1")
    text = text[: text.index("conditions:")] + SCRIPTED_CONDITIONS
    study_file = _write(tmp_path, text)
    logs = tmp_path / "logs"

    async def main() -> list[dict]:
        server = build_study_server(
            study_file,
            seat_controllers,
            port=0,
            log_dir=str(logs),
            tick_hz=200.0,
            max_ticks=30,
            questionnaire_timeout_s=TIMEOUT,
        )
        await server.start()
        try:
            out = [await _episode(server, "alpha"), await _episode(server, "alpha"), await _episode(server, "beta")]
            ws, err = await join(server, "alpha")  # played both conditions already
            assert err["type"] == "error" and "played all" in err["message"]
            await ws.close()
            return out
        finally:
            await server.stop()

    played = asyncio.run(asyncio.wait_for(main(), 6 * TIMEOUT))
    assert played[0]["welcome"]["study"]["consent"].startswith("This is a short study")
    # the consent is shown once per participant; the instructions at every episode
    second = played[1]["welcome"]["study"]
    assert "consent" not in second and second["instructions"].startswith("You are @")
    assert played[2]["welcome"]["study"]["consent"].startswith("This is a short study")  # beta's first
    assert [p["questions"] for p in played] == [29, 29, 29]
    headers = sorted((read_log(p).header for p in logs.glob("*.jsonl")), key=lambda h: h["started"])
    conds = [(h["conditions"]["participant"], h["conditions"]["condition"], h["conditions"]["row"]) for h in headers]
    assert conds == [("alpha", "polite", 0), ("alpha", "rude", 0), ("beta", "rude", 1)]
    for path in logs.glob("*.jsonl"):
        assert verify_log(path).ok
        text = path.read_text()
        assert not re.search(r"\b\d{1,3}\.\d{1,3}\.\d{1,3}\.\d{1,3}\b", text), "an IP address was logged"
        assert "localhost" not in text
        assert len(read_log(path).answers) == 29


def test_a_restarted_study_resumes_each_participants_place_from_the_logs(tmp_path: Path) -> None:
    from game_server.session_log import SessionLog
    from game_server.study import StudyPlan

    study = load_study(PILOT)
    for who, row, episode in (("alpha", 0, 0), ("alpha", 0, 1), ("beta", 1, 0)):
        log = SessionLog.create(tmp_path, "elevator", f"{who}{episode}")
        log.header(conditions={"study": "pilot", "participant": who, "row": row, "episode": episode})
        log.footer()
    other = SessionLog.create(tmp_path, "elevator", "x")
    other.header(conditions={"study": "another", "participant": "gamma", "row": 5, "episode": 0})
    plan = StudyPlan(study, None, None, None)
    assert plan.resume(tmp_path) == 3
    assert plan.next_episode("alpha").index == 2 and plan.next_episode("alpha").condition.id == "pomdp"
    assert plan.next_episode("beta").index == 1
    assert plan.next_episode("delta").row == 2  # a newcomer takes the next free row


def test_comity_serve_names_a_bad_study_file_and_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from comity.cli import main as comity

    bad = _write(tmp_path, "scenario: elevator\ndesign: mixed\nconditions: [{id: a}]\n")
    assert comity(["serve", "--study", str(bad), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comity serve: error:") and "study.yaml" in err and "design" in err


def test_conditions_with_one_npc_kind_but_different_overrides_get_their_own_scenario(tmp_path: Path) -> None:
    from game_server.controllers import SeatControllers
    from game_server.study import build_study_server

    calls: list[tuple[str, dict]] = []

    def factories(npc: str, scenario=None) -> SeatControllers:  # type: ignore[no-untyped-def]
        calls.append((npc, dict(scenario.overrides)))
        return SeatControllers(npc, "scripted:polite", scenario)

    text = (
        "scenario: elevator\ncounterbalance: none\n"
        'conditions:\n  - {id: quiet, npc: reactive, overrides: {noise: "0.0"}}\n'
        '  - {id: noisy, npc: reactive, overrides: {noise: "0.4"}}\n'
    )
    server = build_study_server(_write(tmp_path, text), factories, port=0, log_dir=None)
    assert calls == [("reactive", {"noise": "0.0"}), ("reactive", {"noise": "0.4"})]
    plan = server.lobby.study
    for cond, noise in (("quiet", "0.0"), ("noisy", "0.4")):
        config, make_world, facs, _seed = plan.setup("alpha")
        assert config.conditions["condition"] == cond and config.conditions["overrides"] == {"noise": noise}
        assert facs.npc == "reactive" and dict(facs.scenario.overrides) == {"noise": noise}
        assert make_world(1).spec is not None


def test_a_pilot_bot_walks_out_retries_blocked_moves_and_answers_within_each_scale() -> None:
    import numpy as np

    from game_server.study_bots import PilotBot

    bot = PilotBot("B1", np.random.default_rng(0))
    bot.start({"goal": "exit"})
    moves = [bot.act((2, 1)) for _ in range(12)]  # never moves: every try is retried, then counted blocked
    tried = [m for m in moves if m]
    assert tried and set(tried) == {"east"} and bot.blocked == len(tried) - 1
    bot.rate()
    for item in (
        {"item": "gs_like1", "min": 1, "max": 5},
        {"item": "gs_safe3", "min": 1, "max": 5},
        {"item": "tlx_mental", "min": 1, "max": 21},
    ):
        marks = {bot.answer(item, 30) for _ in range(50)}
        assert min(marks) >= item["min"] and max(marks) <= item["max"]
    stay = PilotBot("B2", np.random.default_rng(1))
    stay.start({"goal": "stay"})
    assert stay.act((2, 1)) == "west"


def test_with_participant_codes_only_a_listed_code_joins_and_each_code_keeps_its_row(tmp_path: Path) -> None:
    from game_server.study import StudyPlan

    text = PILOT.read_text().replace("conditions:", "participants: [K1, K2, K3]\nconditions:", 1)
    study = load_study(_write(tmp_path, text))
    assert study.participants == ("K1", "K2", "K3")
    plan = StudyPlan(study, None, None, None)
    assert plan.next_episode("K3").row == 2 and plan.next_episode("K1").row == 0
    with pytest.raises(StudyError, match="'K4' is not a participant code"):
        plan.next_episode("K4")


def test_a_duplicated_participant_code_is_an_error_naming_the_field(tmp_path: Path) -> None:
    text = "scenario: elevator\nparticipants: [A, A]\nconditions: [{id: a}]\n"
    with pytest.raises(StudyError, match="participants"):
        load_study(_write(tmp_path, text))


def test_only_the_first_episode_welcome_carries_the_consent() -> None:
    study = load_study(PILOT)
    assert set(study.to_welcome()) == {"name", "consent", "instructions"}
    assert set(study.to_welcome(consent=False)) == {"name", "instructions"}
