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
