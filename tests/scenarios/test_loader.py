"""The scenario loader: shipped scenarios, parameters and overrides, located errors."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from planner.pogsmdp.compile import compile_model
from scenarios.durations import DurationError, TimeBase, parse_duration
from scenarios.errors import ScenarioError
from scenarios.loader import list_scenarios, load_scenario, load_scenario_text
from scenarios.schema_check import load_schema

BROKEN = sorted((Path(__file__).parent / "broken").glob("*.yaml"))


def test_shipped_scenarios_are_listed():
    names = list_scenarios()
    for n in ("teleporting_tiger", "elevator", "narrow_bridge", "queue"):
        assert n in names


@pytest.mark.parametrize("name", ["teleporting_tiger", "elevator", "narrow_bridge", "queue"])
def test_every_shipped_scenario_loads_into_a_frozen_record(name):
    s = load_scenario(name)
    assert s.name == name
    assert len(s.content_hash) == 64
    assert s.model.variables and s.model.actions
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "other"  # type: ignore[misc]


@pytest.mark.parametrize("name", ["teleporting_tiger", "elevator", "narrow_bridge"])
def test_every_small_shipped_scenario_compiles_both_ways(name):
    s = load_scenario(name)
    for tm in ("phase", "memoryless"):
        c = compile_model(s.model, time_model=tm)
        assert c.report["states"] >= 2


@pytest.mark.parametrize("people", ["1", "3"])
def test_queue_model_scales_with_people_without_its_world(people):
    s = load_scenario("queue", {"people": people}, with_world=False)
    assert s.world is None
    assert len([v for v in s.model.variables if v.hidden]) == int(people)


def test_override_changes_the_observation_noise():
    lo = compile_model(load_scenario("elevator").model)
    hi = compile_model(load_scenario("elevator", {"noise": "0.4"}).model)
    px = lo.pomdp.observations.index("cue=px,position=outside")
    s = lo.pomdp.states.index(
        "door=open,robot=outside,passenger=inside,intent=exit,door_closes_clock=0,passenger_exits_clock=0"
    )
    # the first step's reached states: the probability of px given intent == exit
    assert lo.pomdp.O[0][[s], [px]][0] == pytest.approx(0.9)
    assert hi.pomdp.O[0][[s], [px]][0] == pytest.approx(0.6)


def test_override_enters_the_content_hash_and_the_parameters():
    a = load_scenario("elevator")
    b = load_scenario("elevator", {"noise": "0.4"})
    assert a.content_hash != b.content_hash
    assert b.parameters["noise"] == 0.4
    assert a.parameters["noise"] == 0.1
    assert load_scenario("elevator").content_hash == a.content_hash


def test_override_of_an_unknown_parameter_names_it():
    with pytest.raises(ScenarioError, match="nois: no such parameter"):
        load_scenario("elevator", {"nois": "0.4"})


def test_override_of_the_wrong_type_is_rejected():
    with pytest.raises(ScenarioError, match="expected a number"):
        load_scenario("elevator", {"noise": "loud"})


def test_override_outside_the_declared_bounds_is_rejected():
    with pytest.raises(ScenarioError, match="above the maximum"):
        load_scenario("elevator", {"noise": "0.9"})


def test_duration_parameter_can_be_overridden():
    s = load_scenario("elevator", {"door_time": "12 s"})
    assert s.model.event("door_closes").delay.mean() == pytest.approx(12.0)


def test_missing_scenario_is_a_clear_error():
    with pytest.raises(ScenarioError, match="no such scenario"):
        load_scenario("no_such_scenario_anywhere")


@pytest.mark.parametrize("path", BROKEN, ids=[p.stem for p in BROKEN])
def test_broken_scenario_names_file_line_and_field(path):
    header = path.read_text().splitlines()[0]
    m = re.match(r"# expect: (\d+): ([^:]*): (.*)$", header)
    assert m, f"{path.name} needs an '# expect: LINE: PATH: TEXT' header"
    line, field, text = int(m.group(1)), m.group(2), m.group(3)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert err.file == str(path)
    assert err.line == line, str(err)
    assert err.path == field, str(err)
    assert text in err.message, str(err)
    assert str(path) in str(err) and f":{line}:" in str(err)


def test_broken_fixtures_cover_at_least_ten_mistakes():
    assert len(BROKEN) >= 10


def test_indices_replicate_entries_and_errors_point_at_the_template():
    text = """
model:
  indices: {i: "1..3"}
  variables:
    "seen_{i}": {values: ["no", "yes"]}
  actions:
    wait: {}
    "look_{i}": {set: {"seen_{i}": "yes"}}
  agents:
    npc:
      kind: npc
      rewards: [{for_each: i, when: "seen_{i} == yes", reward: 1}]
"""
    s = load_scenario_text(text)
    assert s.model.variable_names == ("seen_1", "seen_2", "seen_3")
    assert [a.name for a in s.model.actions] == ["wait", "look_1", "look_2", "look_3"]
    assert len(s.model.agent("npc").terms) == 3
    bad = text.replace('{set: {"seen_{i}": "yes"}}', '{set: {"seen_{i}": "maybe"}}')
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(bad)
    assert info.value.line == 8
    assert info.value.path == "model.actions.look_1.set.seen_1"


def test_quantifiers_count_over_an_index():
    text = """
model:
  indices: {i: [a, b]}
  variables:
    "in_{i}": {values: ["no", "yes"], initial: "yes"}
  actions:
    wait: {}
  terminal: "count(j: in_{j} == yes) >= 2"
"""
    text = text.replace("count(j: in_{j}", "count(j: in_{j}")
    with pytest.raises(ScenarioError, match="unknown index 'j'"):
        load_scenario_text(text)
    s = load_scenario_text(text.replace("{i: [a, b]}", "{i: [a, b], j: [a, b]}"))
    c = compile_model(s.model)
    assert c.states.terminal.all()


def test_parameters_compute_inside_text():
    text = """
parameters:
  n: 3
model:
  variables:
    x: {range: [0, "${n - 1}"]}
  actions:
    wait: {}
"""
    s = load_scenario_text(text)
    assert s.model.variable("x").values == ("0", "1", "2")


def test_durations_accept_units_and_reject_bare_numbers():
    assert parse_duration("250 ms") == pytest.approx(0.25)
    assert parse_duration("12 ticks", TimeBase(tick_hz=4)) == pytest.approx(3.0)
    assert parse_duration("3 steps", TimeBase(step_seconds=2.0)) == pytest.approx(6.0)
    assert parse_duration("1.5 min") == pytest.approx(90.0)
    with pytest.raises(DurationError, match='expected a duration like "8 s"'):
        parse_duration(8)
    with pytest.raises(DurationError):
        parse_duration("8 parsecs")


def test_schema_is_published_json_schema():
    schema = load_schema()
    assert schema["$schema"].startswith("https://json-schema.org/")
    assert "model" in schema["properties"]


@pytest.mark.parametrize("name", ["teleporting_tiger", "elevator", "narrow_bridge", "queue"])
def test_a_standard_json_schema_validator_accepts_the_shipped_scenarios(name):
    import fastjsonschema

    from scenarios.loader import DATA_DIR, prepare_document

    check = fastjsonschema.compile(load_schema())
    doc, _, _ = prepare_document((DATA_DIR / f"{name}.yaml").read_text())
    check(doc.data)
    with pytest.raises(fastjsonschema.JsonSchemaException):
        check({**doc.data, "model": {**doc.data["model"], "variables": {}}})


def test_a_non_mapping_document_is_rejected():
    with pytest.raises(ScenarioError, match="a scenario is a mapping"):
        load_scenario_text("- just\n- a list\n")
