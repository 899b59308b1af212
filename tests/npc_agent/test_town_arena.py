"""The town arena: NPC kinds in one town with scripted people doing quests; paired runs; the command."""

from __future__ import annotations

import json

from comity.cli import main
from npc_agent.town_arena import (
    TIME_PARTS,
    TOWN_METRICS,
    TownArenaConfig,
    format_town_table,
    run_town_arena,
    summarize_town,
)

CFG = TownArenaConfig(kinds=("reactive", "scripted:rude"), minutes=2.0, people=6, runs=2, seed=3)


def test_town_runs_are_paired_and_deterministic_and_measure_occurrences_and_the_town() -> None:
    runs = run_town_arena(CFG, progress=False)
    assert [(r["kind"], r["index"]) for r in runs] == [
        ("reactive", 0),
        ("reactive", 1),
        ("scripted:rude", 0),
        ("scripted:rude", 1),
    ]
    assert runs[0]["seed"] == runs[2]["seed"] != runs[1]["seed"]  # paired: run i has the same seed for every kind
    assert runs[0]["hours"] == 2.0 / 60
    for r in runs:
        assert r["occurrences"] and all(o["kind"] == r["kind"] for o in r["occurrences"])
        assert r["npc_errands_per_hour"] > 0 and r["people_errands_per_hour"] > 0
        assert all(m in r for m in TOWN_METRICS)
    again = run_town_arena(CFG, progress=False)
    assert [r["hash"] for r in again] == [r["hash"] for r in runs]
    s = summarize_town(runs)
    assert set(s["kinds"]) == {"reactive", "scripted:rude"}
    assert s["kinds"]["reactive"]["occurrences"]["success"]["n"] == sum(len(r["occurrences"]) for r in runs[:2])
    (t,) = s["tests"]
    assert (t["a"], t["b"], t["n"]) == ("reactive", "scripted:rude", 2) and "npc_errands_per_hour" in t
    table = format_town_table(s)
    assert "errands/h" in table and "reactive vs scripted:rude" in table
    for r in runs:  # where the time goes: every NPC tick in one part, so an NPC's parts add up to its hour
        assert abs(sum(r["time"]["npc"].values()) - 3600) < 1e-6
        assert all(k.split(":", 1)[0] in TIME_PARTS for k in r["time"]["npc"]) and r["time"]["people"]
        assert sum(r["npc_endings"].values()) == len(r["occurrences"])
    occ = sum(r["time"]["npc"].get(k, 0) for r in runs[:2] for k in r["time"]["npc"] if k.startswith("occurrence:"))
    assert occ > 0 and "where the time goes" in table and "NPC occurrences ended" in table


def test_comity_arena_town_prints_a_table_and_json_and_refuses_bad_kinds(capsys) -> None:
    args = ["arena", "--town", "--minutes", "1", "--runs", "1", "--people", "4", "--kinds", "reactive", "--quiet"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert out.startswith("town harbour: reactive for every NPC") and "people errands/h" in out
    assert main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["town"] == "harbour" and doc["records"][0]["kind"] == "reactive"
    assert main(["arena", "--town", "--kinds", "wizard"]) == 2
    assert "unknown NPC kind 'wizard'" in capsys.readouterr().err
