"""Maps: legend parsing, regions, shortest-path fields, and bad maps named by their line."""

from __future__ import annotations

import pytest

from game_server.world.maps import UNREACHABLE, Action, GameMap
from planner.timing.delays import Deterministic
from scenarios.errors import ScenarioError
from scenarios.source import parse_yaml
from scenarios.world_spec import parse_world

GOOD = """\
map:
  rows: |
    #######
    #A..#.#
    #.#...#
    #...#G#
    #######
  legend:
    "#": wall
    ".": floor
    A: {tile: floor, spawn: start}
    G: {tile: floor, region: goal}
  regions:
    top: {rect: [1, 1, 3, 1]}
    corner: {cells: [[5, 1]]}
world:
  seats:
    a: {role: person, spawn: start, goal: {region: goal}}
"""


def spec_of(text: str):
    return parse_world(parse_yaml(text, "map.yaml"), {"tick": Deterministic(1.0)})


def test_legend_and_regions_become_cells():
    s = spec_of(GOOD)
    assert s.map.width == 7 and s.map.height == 5
    assert s.map.spawns["start"] == ((1, 1),)
    assert s.map.regions["goal"] == ((5, 3),)
    assert s.map.regions["top"] == ((1, 1), (2, 1), (3, 1))
    assert s.map.regions["corner"] == ((5, 1),)
    assert s.map.tiles[0][0] == "wall" and s.map.tiles[1][2] == "floor"


def test_distance_field_is_the_shortest_path_around_walls():
    gm = GameMap(spec_of(GOOD).map)
    field = gm.distance_field("goal")
    assert field[gm.index(5, 3)] == 0
    assert field[gm.index(5, 2)] == 1
    assert field[gm.index(1, 1)] == 6  # around the inner walls
    assert field[gm.index(0, 0)] == UNREACHABLE
    assert gm.distance_field("goal") is field  # cached
    arr = gm.distance_array("goal")
    assert arr.shape == (5, 7) and arr[0, 0] == -1


def test_step_table_stops_at_walls():
    gm = GameMap(spec_of(GOOD).map)
    i = gm.index(1, 1)
    assert gm.step_to[i][Action.NORTH] == -1
    assert gm.step_to[i][Action.EAST] == gm.index(2, 1)
    assert gm.step_to[i][Action.STAY] == i


def error_of(text: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as e:
        spec_of(text)
    return e.value


def test_ragged_rows_name_the_row_and_its_line():
    bad = GOOD.replace("    #.#...#\n", "    #.#..#\n")
    e = error_of(bad)
    assert e.line == 5 and e.path == "map.rows[2]"
    assert "ragged map: row 2 has 6 columns, row 0 has 7" in str(e)
    assert str(e).startswith("map.yaml:5:")


def test_unknown_glyph_names_line_and_file_column():
    bad = GOOD.replace("    #...#G#\n", "    #..?#G#\n")
    e = error_of(bad)
    assert (e.line, e.column) == (6, 8)  # the block's indentation (4) plus the row's column (4)
    assert "unknown glyph '?' at column 4 of row 3" in e.message


def test_map_errors_in_a_file_name_the_column_of_the_character_in_the_file(tmp_path):
    path = tmp_path / "deep.yaml"
    # indented six columns under its key: only the file says so
    path.write_text(GOOD.replace("\n    #", "\n      #").replace("#...#G#", "#..?#G#"))
    with pytest.raises(ScenarioError) as e:
        parse_world(parse_yaml(path.read_text(), str(path)), {})
    assert (e.value.line, e.value.column) == (6, 10)
    assert str(e.value).startswith(f"{path}:6:10: map.rows[3]: unknown glyph '?'")
    path.write_text(GOOD.replace("    #.#...#\n", "    #.#..#\n"))
    with pytest.raises(ScenarioError) as e:
        parse_world(parse_yaml(path.read_text(), str(path)), {})
    assert (e.value.line, e.value.column) == (5, 5)  # a ragged row: where the row starts


def test_map_errors_in_a_list_of_rows_name_the_file_column():
    rows = '  rows:\n    - "#######"\n    - "#A..#.#"\n    - "#.#...#"\n    - "#..?#G#"\n    - "#######"\n'
    bad = GOOD[: GOOD.index("  rows: |")] + rows + GOOD[GOOD.index("  legend:") :]
    e = error_of(bad)
    assert e.line == 6 and e.path == "map.rows[3]"
    assert e.column == 11  # after "- " and the quote the row starts at column 8


def test_unknown_tile_in_legend_is_named():
    e = error_of(GOOD.replace('".": floor', '".": lava'))
    assert e.path == "map.legend...tile" and "unknown tile 'lava'" in e.message
    assert e.line == 10


def test_missing_spawn_names_the_seat():
    e = error_of(GOOD.replace("spawn: start, goal", "spawn: finish, goal"))
    assert e.path == "world.seats.a.spawn" and e.line == 18
    assert "missing spawn 'finish'" in e.message


def test_unreachable_goal_region_is_an_error_naming_the_goal():
    bad = GOOD.replace("    #A..#.#\n    #.#...#\n    #...#G#\n", "    #A..#.#\n    #.#.###\n    #...#G#\n")
    e = error_of(bad)
    assert e.path == "world.seats.a.goal" and e.line == 18
    assert "unreachable goal: region 'goal'" in e.message


def test_unknown_region_is_named():
    e = error_of(GOOD.replace("goal: {region: goal}", "goal: {region: nowhere}"))
    assert e.path == "world.seats.a.goal.region"
    assert "unknown region 'nowhere'" in e.message


def test_region_outside_the_map_is_named():
    e = error_of(GOOD.replace("cells: [[5, 1]]", "cells: [[9, 1]]"))
    assert e.path == "map.regions.corner.cells[0]" and "outside the 7x5 map" in e.message
