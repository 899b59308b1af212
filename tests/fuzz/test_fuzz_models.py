"""Fuzzing the model inputs a stranger may hand in: ``.pomdp`` files, scenario YAML and
the expression language. Every mutant must load or fail with a located error of the
module's own kind, never a traceback, and every one is refused or loaded in bounded
time (the limits in ``planner.io.pomdp_reader``, ``scenarios.source`` and
``planner.pogsmdp.expr``)."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.core.errors import ModelError, ParseError
from planner.io.pomdp_reader import parse_pomdp
from planner.pogsmdp.expr import ExprError, parse_condition, parse_number
from scenarios.errors import ScenarioError
from scenarios.loader import DATA_DIR, load_scenario_text

pytestmark = pytest.mark.fuzz

FUZZ = settings(
    max_examples=120, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck), database=None
)

_HEADER = "discount: 0.95\nvalues: reward\nstates: {s}\nactions: {a}\nobservations: {z}\n"
_BODY = ["T: * identity", "T: 0 : * : * 1", "O: * uniform", "R: * : * : * : * 1", "start: uniform", "T: 0\n1 0\n0 1"]


@FUZZ
@given(
    # (a header of millions of states is valid but slow to expand: it is left to bench/, not fuzzed here)
    st.sampled_from(["2", "1", "0", "-1", "10000001", "99999999999", "a b", "a a", "1e3", "100000"]),
    st.sampled_from(["2", "1000", "3", "x y z"]),
    st.sampled_from(["2", "1000", "1"]),
    st.lists(st.sampled_from(_BODY + ["", "#", "T:", "O: * : * : * 2", "R: 9 : 9 : 9 : 9 1e999"]), max_size=6),
)
def test_pomdp_mutants_fail_only_with_located_errors(states: str, actions: str, observations: str, body: list) -> None:
    text = _HEADER.format(s=states, a=actions, z=observations) + "\n".join(body) + "\n"
    try:
        parse_pomdp(text, "mutant.pomdp").validate()
    except (ParseError, ModelError) as exc:
        assert str(exc)
        if isinstance(exc, ParseError):
            assert exc.file == "mutant.pomdp"


ELEVATOR = (DATA_DIR / "elevator.yaml").read_text().splitlines()
#: YAML that attacks the parser itself (aliases, nesting, numbers) or the expression language.
_YAML_JUNK = [
    "&a [*a]",
    "&x [1, 2, 3]",
    "*x",
    "[" * 200 + "]" * 200,
    "{a: " * 80 + "1" + "}" * 80,
    "9" * 400,
    "-" + "1" * 70 + ".5e9",
    "!!python/object:os.system 'true'",
    "!!binary aGk=",
    '"${0/0}"',
    '"${1e400}"',
    '"${' + "(" * 60 + "1" + ")" * 60 + '}"',
    "'1/0 > 0'",
    "'" + "not " * 60 + "door == open'",
    "'door == open and ' ",
    '"\\ud800"',
    "'\u202e'",
]


@st.composite
def scenario_mutant(draw: st.DrawFn) -> str:
    lines = list(ELEVATOR)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        if ":" in lines[i] and not lines[i].lstrip().startswith("#"):
            key = lines[i].split(":", 1)[0]
            lines[i] = f"{key}: {draw(st.sampled_from(_YAML_JUNK))}"
        else:
            lines.insert(i, f"junk_{i}: {draw(st.sampled_from(_YAML_JUNK))}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(scenario_mutant())
def test_scenario_mutants_fail_only_with_located_errors(text: str) -> None:
    try:
        load_scenario_text(text, "mutant.yaml", with_world=True)
    except ScenarioError as exc:
        assert exc.file == "mutant.yaml" and exc.message


_EXPR_TOKENS = ["(", ")", "not", "and", "or", "==", "<", "+", "-", "*", "/", "0", "1", "1e999", "door", "open"]
_EXPR_TOKENS += ["closed", "floor", "in", "[", "]", ",", "any", "all", "count", ":", "i", "{i}", "true", "9" * 50]


@FUZZ
@given(st.lists(st.sampled_from(_EXPR_TOKENS), max_size=60), st.integers(0, 120))
def test_expression_mutants_fail_only_with_expr_errors(tokens: list, depth: int) -> None:
    text = "(" * depth + " ".join(tokens) + ")" * depth
    variables = {"door": ["open", "closed"], "floor": ["0", "1", "2"]}
    for parse in (lambda: parse_condition(text, variables, indices={"i": ["0", "1"]}), lambda: parse_number(text, {})):
        try:
            parse()
        except ExprError as exc:
            assert exc.message
