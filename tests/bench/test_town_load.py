"""bench/town_load.py's bench town: the shipped harbour with room for the crowd, its spawn spread over the streets."""

from __future__ import annotations

from bench.town_load import bench_town
from scenarios.town import load_town


def test_the_bench_town_holds_the_crowd_spread_outside_every_zone(tmp_path):
    town = load_town(bench_town(tmp_path, 300))
    assert town.max_people == 300
    spawn = town.levels["ground"].spawns["square"]
    assert len(spawn) >= 240
    areas = set().union(*(z.area for z in town.zones.values() if z.level == "ground"))
    assert not areas & set(spawn)
    ys = [y for _x, y in spawn[:220]]
    assert max(ys) - min(ys) >= 30  # the first 220 joiners stand over most of the ground floor's height


def test_the_bench_town_copies_the_towns_npcs_up_to_the_count_asked_and_the_town_drives_them(tmp_path):
    from game_server.town import TownWorld

    shipped = load_town("harbour").npcs
    town = load_town(bench_town(tmp_path, 300, 20))
    assert len(town.npcs) == 20 and list(town.npcs)[: len(shipped)] == list(shipped)
    copy = town.npcs["courier_2"]
    assert copy.kind == shipped["courier"].kind and copy.routine == shipped["courier"].routine
    assert copy.spawn == "square" and copy.name == f"{shipped['courier'].name} 2"
    assert len(TownWorld(town, 0).agents) == 20
    assert len(load_town(bench_town(tmp_path, 300)).npcs) == len(shipped)  # none asked: the file's
