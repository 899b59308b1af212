"""The town file: the shipped town loads; bad town files give errors naming file, line and field."""

from __future__ import annotations

from pathlib import Path

import pytest

from scenarios.errors import ScenarioError
from scenarios.town import TOWNS_DIR, list_towns, load_town, load_town_text

HARBOUR = TOWNS_DIR / "harbour.yaml"


def test_shipped_town_loads_with_levels_and_zones() -> None:
    town = load_town("harbour")
    assert "harbour" in list_towns()
    ground = town.levels["ground"]
    assert (ground.width, ground.height) >= (80, 40) and ground.width >= 80 and ground.height >= 40
    assert set(town.levels) == {"ground", "upper"}
    assert len(town.zones) >= 6
    assert {z.scenario.name for z in town.zones.values()} == {"elevator", "narrow_bridge", "queue", "auto_door"}
    lift, up = town.zones["lift_ground"], town.zones["lift_upper"]
    assert (lift.level, up.level, lift.link_to, up.link_to) == ("ground", "upper", "lift_upper", "lift_ground")
    # a zone's walkable cells carry the scenario's tiles on the town's map
    for z in town.zones.values():
        mp = town.levels[z.level]
        sm = z.scenario.world.map
        for x, y in z.area:
            lx, ly = z.to_local((x, y))
            assert mp.tiles[y][x] == sm.tiles[ly][lx]
    # overrides reach the zone's scenario; 2 Hz zones in a 4 Hz town
    assert town.zones["grocer"].scenario.parameters["people"] == 3
    assert town.zones["bridge_south"].scenario.parameters["gate_time"] == "30 s"
    assert town.tick_hz == 4 and town.zones["bakery"].scenario.world.tick_hz == 2


def _line_of(text: str, needle: str, nth: int = 0) -> int:
    lines = [i + 1 for i, t in enumerate(text.splitlines()) if needle in t]
    return lines[nth]


def _broken(tmp_path: Path, old: str, new: str, count: int = 1) -> tuple[str, Path]:
    text = HARBOUR.read_text(encoding="utf-8")
    assert old in text, old
    bad = text.replace(old, new, count)
    path = tmp_path / "bad_town.yaml"
    path.write_text(bad, encoding="utf-8")
    return bad, path


@pytest.mark.parametrize(
    ("old", "new", "needle", "field", "words"),
    [
        # the lift moved one cell east: its map no longer agrees with the town's tiles
        (
            "    at: [4, 2]\n    triggers:\n      - {region: lobby",
            "    at: [5, 2]\n    triggers:\n      - {region: lobby",
            "at: [5, 2]",
            "zones.lift_ground.at",
            "the maps disagree",
        ),
        ("    at: [34, 30]", "    at: [70, 30]", "at: [70, 30]", "zones.bridge_south.at", "does not fit"),
        (
            "    scenario: narrow_bridge\n    set:",
            "    scenario: narow_bridge\n    set:",
            "narow_bridge",
            "zones.bridge_south.scenario",
            "no such scenario",
        ),
        (
            "{region: west_end, seats: [npc_0]}",
            "{region: west_end, seats: [npc_9]}",
            "npc_9",
            "zones.bridge_north.triggers[0].seats[0]",
            "no seat 'npc_9'",
        ),
        (
            "{region: east_end, seats: [player_0]}",
            "{region: east_bridge, seats: [player_0]}",
            "east_bridge",
            "zones.bridge_north.triggers[1].region",
            "unknown region 'east_bridge'",
        ),
        (
            "set: {people: 3, close_time: 50 s}",
            "set: {people: 30, close_time: 50 s}",
            "people: 30",
            "zones.grocer.set",
            "above the maximum",
        ),
        ("tick_hz: 4 ", "tick_hz: 3 ", "scenario: elevator", "zones.lift_ground.scenario", "does not divide"),
        (
            "link: {region: cabin, to: lift_upper}",
            "link: {region: cabin, to: lift_attic}",
            "lift_attic",
            "zones.lift_ground.link.to",
            "no zone 'lift_attic'",
        ),
        ("cooldown: 4 s", "cooldown: 4", "cooldown: 4", "zones.bridge_north.cooldown", "expected a duration"),
        (
            "    idle: {lift_door: closed}",
            "    idle: {lift_door: shut}",
            "lift_door: shut",
            "zones.lift_ground.idle.lift_door",
            "no state 'shut'",
        ),
        (
            "    at: [20, 2]\n    triggers:\n      - {region: office_door",
            "    at: [20, 2]\n    triggerz:\n      - {region: office_door",
            "triggerz",
            "zones.post_office.triggerz",
            "unknown field 'triggerz'",
        ),
    ],
)
def test_bad_town_files_name_file_line_and_field(
    tmp_path: Path, old: str, new: str, needle: str, field: str, words: str
) -> None:
    bad, path = _broken(tmp_path, old, new)
    with pytest.raises(ScenarioError) as info:
        load_town_text(bad, str(path))
    e = info.value
    assert e.file == str(path)
    assert e.path == field, str(e)
    assert words in e.message, str(e)
    assert e.line == _line_of(bad, needle), str(e)


def test_ragged_level_row_names_its_own_line(tmp_path: Path) -> None:
    text = HARBOUR.read_text(encoding="utf-8")
    row = "        #...#_______#.......#CCCCCCCCCCC#.......~~~~~~~~~~~~...............................#\n"
    assert row in text
    bad = text.replace(row, row[:-3] + "\n", 1)
    path = tmp_path / "ragged.yaml"
    path.write_text(bad, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_town_text(bad, str(path))
    e = info.value
    assert e.path == "levels.ground.map.rows[3]" and "ragged map" in e.message, str(e)
    assert e.line == _line_of(bad, row[:-3].strip()), str(e)
    assert str(e).startswith(f"{path}:{e.line}:")


def test_overlapping_zones_and_small_ground_are_refused(tmp_path: Path) -> None:
    bad, path = _broken(tmp_path, "    at: [4, 26]", "    at: [20, 2]")
    with pytest.raises(ScenarioError, match=r"zones\.grocer\.at: .*(overlaps zone 'bakery'|disagree)"):
        load_town_text(bad, str(path))
    small = (
        "name: tiny\ntick_hz: 4\nlevels:\n  ground:\n    map:\n      rows: |\n"
        "        ####\n        #..#\n        ####\n      legend: {'#': wall, '.': floor}\nzones: {}\n"
    )
    with pytest.raises(ScenarioError) as info:
        load_town_text(small, "tiny.yaml")
    assert info.value.path == "levels.ground.map.rows" and "at least 80x40" in info.value.message
    assert info.value.line == 6


def test_missing_town_and_bounded_text() -> None:
    with pytest.raises(ScenarioError, match="no such town file or shipped town"):
        load_town("atlantis")
    with pytest.raises(ScenarioError, match="at most"):
        load_town_text("name: x\n" + "#" * 1_100_000, "huge.yaml")
    with pytest.raises(ScenarioError, match="a town needs 'levels'"):
        load_town_text("name: x\ntick_hz: 4\nzones: {}\n", "x.yaml")


def test_shipped_town_has_npcs_with_routines_and_quests() -> None:
    town = load_town("harbour")
    assert len(town.npcs) >= 4
    assert len({n.kind for n in town.npcs.values()}) >= 3
    for n in town.npcs.values():
        assert len(n.routine) >= 2 and len({s.zone for s in n.routine if s.zone}) >= 1
    parcel = town.quests["parcel"]
    assert [s.zone for s in parcel.steps] == ["lift_ground", "lift_upper", "post_office"]
    assert parcel.steps[1].intention == "exit" and not parcel.steps[1].need_goal


@pytest.mark.parametrize(
    ("old", "new", "field", "words"),
    [
        (
            "{zone: bakery, wait: 4 s,",
            "{zone: bakehouse, wait: 4 s,",
            "npcs.baker.routine[0].zone",
            "no zone 'bakehouse'",
        ),
        (
            "{to: [70, 20], level: ground,",
            "{to: [60, 20], level: ground,",
            "npcs.baker.routine[3].to",
            "not a walkable",
        ),
        ("{to: [70, 20], level: ground,", "{to: [70, 20], level: attic,", "npcs.baker.routine[3].level", "no level"),
        ("wait: 4 s, text", "wait: soon, text", "npcs.baker.routine[0].wait", "expected"),
        (
            "    kind: reactive\n    spawn: homes",
            "    kind: reactive\n    spawn: garden",
            "npcs.baker.spawn",
            "no spawn",
        ),
        (
            "{zone: grocer, intention: queuing, text",
            "{zone: grocer, intention: hungry, text",
            "quests.groceries.steps[0].intention",
            "no seat with intention value 'hungry'",
        ),
        (
            '{zone: bridge_north, text: "Cross the north bridge to the houses"}',
            '{zone: bridge_north, intention: exit, text: "Cross"}',
            "quests.bread.steps[1].intention",
            "values: cross, wait",
        ),
        ("    text: Take the parcel", "    txt: Take the parcel", "quests.parcel.txt", "unknown field 'txt'"),
    ],
)
def test_bad_npcs_and_quests_name_file_line_and_field(
    tmp_path: Path, old: str, new: str, field: str, words: str
) -> None:
    bad, path = _broken(tmp_path, old, new)
    with pytest.raises(ScenarioError) as info:
        load_town_text(bad, str(path))
    e = info.value
    assert (e.file, e.path) == (str(path), field), str(e)
    assert words in e.message, str(e)
    assert e.line > 150 and str(e).startswith(f"{path}:{e.line}:")
