"""Scenario files written to hurt: each is a clean located error from ``comity compile --check``
and ``comity serve``, found quickly and without a traceback (issue 13, defect 7)."""

from __future__ import annotations

from pathlib import Path

import pytest

from comity.cli import main as comity
from planner.pogsmdp.expr import ExprError, parse_condition, parse_number
from scenarios.errors import ScenarioError
from scenarios.loader import DATA_DIR, load_scenario_text

ELEVATOR = (DATA_DIR / "elevator.yaml").read_text()


def _laughs() -> str:
    """Nine levels of nine aliases each: 9**9 strings if expanded (611 bytes of YAML)."""
    text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for prev, cur in zip("abcdefgh", "bcdefghi", strict=True):
        text += f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]\n"
    return text


HOSTILE = {
    "billion laughs": (_laughs(), "more than 100000 values"),
    "600 nested brackets": ("x: " + "[" * 600 + "]" * 600 + "\n", "nested"),
    "600 nested mappings": ("x: " + "{a: " * 600 + "1" + "}" * 600 + "\n", "nested"),
    "recursive alias": ("a: &a [*a]\n", "contains it"),
    "5000-digit integer": (ELEVATOR.replace("door_time:", "big: " + "9" * 5000 + "\n  door_time:", 1), "characters"),
    "parameter 0/0": (ELEVATOR.replace('"${1 - p_exit}"', '"${0/0}"', 1), "division by zero"),
    "terminal 1/0 > 0": (ELEVATOR.replace("terminal: door == closed", "terminal: '1/0 > 0'", 1), "division by zero"),
    "150 nested parentheses": (
        ELEVATOR.replace("terminal: door == closed", "terminal: '" + "(" * 150 + "door == closed" + ")" * 150 + "'"),
        "nested more than",
    ),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_scenario_is_a_located_error(name: str) -> None:
    text, words = HOSTILE[name]
    assert text != ELEVATOR
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(text, "evil.yaml", with_world=False)
    assert info.value.file == "evil.yaml" and words in str(info.value)


@pytest.mark.parametrize("name", ["billion laughs", "recursive alias", "parameter 0/0", "terminal 1/0 > 0"])
def test_compile_check_and_serve_refuse_it_without_a_traceback(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "evil.yaml"
    path.write_text(HOSTILE[name][0])
    assert comity(["compile", "--check", str(path)]) == 2
    assert comity(["serve", "--scenario", str(path), "--port", "0", "--no-logs"]) == 2
    err = capsys.readouterr().err
    assert "evil.yaml" in err and "Traceback" not in err


def test_a_divisor_that_can_be_zero_is_refused_naming_the_value() -> None:
    variables = {"floor": ["0", "1", "2"], "door": ["open", "closed"]}
    with pytest.raises(ExprError, match="division by zero when floor = 0"):
        parse_condition("6 / floor > 2", variables)
    assert parse_condition("6 / (floor + 1) > 2", variables) is not None


def test_numbers_must_be_finite_and_short() -> None:
    for text, words in [("1e400", "too large"), ("9" * 60, "characters"), ("1/0", "division by zero")]:
        with pytest.raises(ExprError, match=words):
            parse_number(text, {})
    with pytest.raises(ExprError, match="operators"):
        parse_condition(" + ".join(["1"] * 300) + " > 0", {})
