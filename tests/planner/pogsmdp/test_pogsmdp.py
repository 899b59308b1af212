"""The factored model records and the expression language they use."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.core.errors import ModelError
from planner.pogsmdp.expr import Const, ExprError, evaluate, evaluate_number, parse_condition, parse_number
from planner.pogsmdp.model import Action, Effect, Event, Outcome, POGSMDPModel, Variable
from planner.timing.delays import Deterministic

DOMAINS = {
    "door": ("open", "closed"),
    "npc": ("outside", "doorway", "inside"),
    "pos": ("0", "1", "2", "3"),
    "seen_1": ("no", "yes"),
    "seen_2": ("no", "yes"),
}
STATES = np.array(
    [
        [0, 0, 0, 0, 0],
        [0, 2, 3, 1, 1],
        [1, 1, 1, 1, 0],
    ]
)


def _eval(text: str, **kw) -> list[bool]:
    return evaluate(parse_condition(text, DOMAINS, **kw), STATES).tolist()


def test_equality_and_boolean_operators():
    assert _eval("door == open and npc == outside") == [True, False, False]
    assert _eval("door == closed or npc == inside") == [False, True, True]
    assert _eval("not door == open") == [False, False, True]
    assert _eval("npc != doorway") == [True, True, False]


def test_membership_and_declared_order():
    assert _eval("npc in [doorway, inside]") == [False, True, True]
    assert _eval("npc >= doorway") == [False, True, True]
    assert _eval("npc < inside") == [True, False, True]


def test_numeric_variables_compare_and_compute_as_numbers():
    assert _eval("pos + 1 >= 3") == [False, True, False]
    assert _eval("pos * 2 == 2") == [False, False, True]


def test_quantifiers_expand_over_an_index():
    idx = {"i": ["1", "2"]}
    assert _eval("any(i: seen_{i} == yes)", indices=idx) == [False, True, True]
    assert _eval("all(i: seen_{i} == yes)", indices=idx) == [False, True, False]
    assert _eval("count(i: seen_{i} == yes) == 1", indices=idx) == [False, False, True]


def test_parameters_are_numbers():
    assert _eval("pos >= limit", params={"limit": 2.0}) == [False, True, False]
    assert parse_number("1 - noise", {"noise": 0.25}) == pytest.approx(0.75)


def test_yaml_booleans_are_constant_conditions():
    assert parse_condition(True, DOMAINS) == Const(True)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("door == ajar", "'ajar' is not a value of 'door'"),
        ("doors == open", "unknown name 'doors'"),
        ("door ==", "expected a name, number or '('"),
        ("(door == open", "expected ')'"),
        ("door + 1 > 0", "non-numeric values"),
        ("pos", "expected a condition"),
        ("door == open $ 1", "unexpected character '$'"),
        ("any(k: seen_{k} == yes)", "unknown index 'k'"),
        ("seen_{i} == yes", "uses an index outside"),
    ],
)
def test_malformed_conditions_say_what_is_wrong(text, message):
    with pytest.raises(ExprError, match=message.replace("(", r"\(").replace(")", r"\)").replace("$", r"\$")):
        parse_condition(text, DOMAINS, indices={"i": ["1"]})


def test_expression_errors_carry_a_position():
    with pytest.raises(ExprError) as info:
        parse_condition("door == open and npc == flying", DOMAINS)
    assert info.value.position == len("door == open and npc == ")


def test_conditions_are_never_evaluated_as_python():
    with pytest.raises(ExprError):
        parse_condition("__import__('os').system('true')", DOMAINS)


def test_numbers_evaluate_vectorised():
    e = parse_condition("count(i: seen_{i} == yes) >= 0", DOMAINS, indices={"i": ["1", "2"]})
    assert evaluate(e, STATES).all()
    from planner.pogsmdp.expr import bind, parse

    n = bind(parse("pos * 10"), DOMAINS)
    assert evaluate_number(n, STATES).tolist() == [0.0, 30.0, 10.0]


def _model(**kw) -> POGSMDPModel:
    v = Variable("door", ("open", "closed"), (1.0, 0.0))
    cond = parse_condition("door == open", {"door": v.values})
    ev = Event("closes", cond, Deterministic(3.0), (Effect(Const(True), (Outcome(1.0, ((0, 1),)),)),), agent="guard")
    base = {"name": "m", "variables": (v,), "actions": (Action("wait"),), "events": (ev,)}
    base.update(kw)
    return POGSMDPModel(**base)


def test_model_records_are_frozen():
    m = _model()
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.name = "x"  # type: ignore[misc]


def test_duplicate_names_are_rejected():
    v = Variable("door", ("open", "closed"), (1.0, 0.0))
    with pytest.raises(ModelError, match="declared twice"):
        _model(variables=(v, v))


def test_a_persons_behaviour_can_be_removed():
    m = _model()
    assert m.events_of("guard")
    stripped = m.without_agent("guard")
    assert stripped.events == ()
    assert m.events  # the original is unchanged
    with pytest.raises(ModelError, match="no event belongs"):
        m.without_agent("nobody")


def test_variable_lookup_names_the_unknown():
    with pytest.raises(ModelError, match="unknown variable 'window'"):
        _model().variable("window")
    assert _model().variable("door").index("closed") == 1
