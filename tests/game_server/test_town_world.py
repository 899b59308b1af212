"""The running town: occurrences start on triggers, run by their scenario's rules, several at once,
while people join, leave and walk; the same seed gives the same trajectory; records replay."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from game_server.town import TownError, TownWorld, replay_record
from game_server.world import Action
from scenarios.town import load_town

TOWN = load_town("harbour")
BAKERY_DOOR = (21, 11)
LIFT_LOBBY = (8, 8)  # the ground lift's lobby cell inside its entrance (local (4, 6))
BRIDGE_WEST = (39, 8)  # bridge_north's west end


def _town(seed: int = 1) -> TownWorld:
    return TownWorld(TOWN, seed, npcs=False)


def _walk_until(
    town: TownWorld, goals: dict[str, tuple[int, int]], until: Callable[[], bool], limit: int = 400
) -> list:
    """Step everyone toward their cell (people in an occurrence stand still) until ``until()`` holds."""
    events = []
    for _ in range(limit):
        if until():
            return events
        acts = {pid: town.step_toward(pid, cell) for pid, cell in goals.items() if town.people[pid].zone is None}
        events += town.step(acts)
    raise AssertionError(f"not reached in {limit} ticks: {town.snapshot()['people']}")


def _types(events: list) -> list[str]:
    return [e.type for e in events]


def test_two_occurrences_run_at_once_in_different_zones() -> None:
    town = _town(1)
    town.join("alice")
    town.join("bob")
    _walk_until(
        town,
        {"alice": BAKERY_DOOR, "bob": BRIDGE_WEST},
        lambda: town.people["alice"].zone is not None and town.people["bob"].zone is not None,
    )
    running = town.occurrences()
    assert set(running) == {"bakery", "bridge_north"}
    assert running["bakery"].seat_of == {"alice": "player_0"}
    assert running["bridge_north"].seat_of == {"bob": "npc_0"}
    # both worlds step in the same town ticks (2 Hz zones in a 4 Hz town: every other tick)
    before = {z: o.world.tick for z, o in running.items()}
    for _ in range(4):
        town.step({})
    assert {z: o.world.tick - before[z] for z, o in running.items()} == {"bakery": 2, "bridge_north": 2}
    # extras are the scenario's other seats, driven by controllers; they show in the snapshot
    extras = {(e["zone"], e["seat"]) for e in town.snapshot()["extras"]}
    assert {("bakery", "npc_0"), ("bakery", "player_1"), ("bridge_north", "player_0")} <= extras
    # run on until both end by their scenarios' rules
    for _ in range(400):
        if not town.occurrences():
            break
        town.step({})
    assert not town.occurrences()
    recs = {r.zone: r for r in town.records}
    assert set(recs) == {"bakery", "bridge_north"}
    assert recs["bakery"].participants == {"alice": "player_0"}
    assert recs["bridge_north"].participants == {"bob": "npc_0"}
    for r in recs.values():
        assert r.reason in ("end_condition", "goals", "deadlock", "max_ticks")
        assert r.outcome["agents"].keys() == r.seats.keys() and r.metrics["episode"]["ticks"] == len(r.ticks)


def test_occurrence_ends_by_its_scenario_rules_and_the_town_goes_on() -> None:
    town = _town(2)
    town.join("alice")
    town.join("carol", spawn="square")
    _walk_until(town, {"alice": LIFT_LOBBY}, lambda: town.people["alice"].zone == "lift_ground")
    occ = town.occurrences()["lift_ground"]
    assert occ.seat_of == {"alice": "npc_0"} and town.snapshot()["zones"][0]["objects"] == {"lift_door": "open"}
    start = town.tick
    carol_moves = 0
    ended = []
    while not ended:
        # alice stays in the lobby; carol walks up and down the street meanwhile
        target = (70, 20) if town.tick % 60 < 30 else (60, 20)
        events = town.step({"carol": town.step_toward("carol", target)})
        carol_moves += sum(
            1 for e in events if e.type == "street" and e.event["agent"] == "carol" and e.event["type"] == "moved"
        )
        ended = [e for e in events if e.type == "occurrence_ended"]
    # the elevator ends when its door closes on door_closes (8 s at 4 Hz), as the scenario says
    (end,) = ended
    assert (end.zone, end.reason, end.goals) == ("lift_ground", "end_condition", {"alice": False})
    assert town.tick - start == 32 and town.records[-1].end_tick == town.tick
    assert carol_moves == 32
    assert town.people["alice"].zone is None and town.people["alice"].level == "ground"
    zone = town.zones["lift_ground"]
    assert zone.status(town.tick) == "cooldown" and zone.objects == {"lift_door": "closed"}
    # spent: standing in the lobby, alice does not call the lift again; after the cooldown the zone is idle
    for _ in range(30):
        assert "occurrence_started" not in _types(town.step({}))
    assert zone.status(town.tick) == "idle"
    # leaving the lobby and coming back calls it again
    _walk_until(town, {"alice": (8, 12)}, lambda: town.people["alice"].cell == (8, 12))
    _walk_until(town, {"alice": LIFT_LOBBY}, lambda: town.people["alice"].zone == "lift_ground")
    assert town.occurrences()["lift_ground"].number == 1


def test_the_lift_carries_its_rider_to_the_upper_floor() -> None:
    town = _town(3)
    town.join("alice")
    _walk_until(town, {"alice": LIFT_LOBBY}, lambda: town.people["alice"].zone == "lift_ground")
    occ = town.occurrences()["lift_ground"]
    events: list = []
    while town.people["alice"].zone == "lift_ground":
        w = occ.world
        passenger = w.agent("player_0")
        wait = passenger.intention == "exit" and not passenger.reached
        act = Action.STAY if wait else w.step_toward("npc_0", "cabin")
        events += town.step({"alice": act})
    assert town.records[-1].outcome["agents"]["npc_0"]["goal_reached"]
    for _ in range(10):
        events += town.step({})
    rides = [e for e in events if e.type == "rode"]
    assert [(e.person, e.frm, e.to, e.level) for e in rides] == [("alice", "lift_ground", "lift_upper", "upper")]
    # arriving in the upper cabin she takes the passenger's seat of the upper lift's occurrence
    up = town.occurrences()["lift_upper"]
    assert up.seat_of == {"alice": "player_0"} and town.people["alice"].level == "upper"
    while town.people["alice"].zone == "lift_upper":
        town.step({"alice": up.world.step_toward("player_0", "lobby")})
    rec = town.records[-1]
    assert rec.zone == "lift_upper" and rec.participants == {"alice": "player_0"}
    assert town.people["alice"].level == "upper" and town.people["alice"].cell in TOWN.zones["lift_upper"].region_cells(
        "lobby"
    )


def test_joining_and_leaving_mid_run() -> None:
    town = _town(4)
    town.join("alice")
    town.join("bob")
    _walk_until(town, {"alice": LIFT_LOBBY}, lambda: town.people["alice"].zone == "lift_ground")
    for _ in range(5):
        town.step({})
    town.leave("alice")  # mid-occurrence: her seat goes on under an extra's controller
    dave_at = town.join("dave", name="Dave")
    events = town.step({"bob": "e"})
    assert [e.to_dict() for e in events if e.type in ("left", "joined")] == [
        {"type": "left", "tick": town.tick - 1, "person": "alice", "zone": "lift_ground"},
        {
            "type": "joined",
            "tick": town.tick - 1,
            "person": "dave",
            "role": "person",
            "level": "ground",
            "cell": list(dave_at),
        },
    ]
    assert "alice" not in town.people and town.occurrences()["lift_ground"].seat_of == {}
    while town.occurrences():
        town.step({"dave": "s"})
    rec = town.records[-1]
    assert rec.reason == rec.outcome["reason"] and rec.reason in ("end_condition", "deadlock")
    assert rec.seats["npc_0"]["controller"] == "local"
    assert rec.seat_changes == [
        {"tick": 5, "town_tick": rec.start_tick + 5, "seat": "npc_0", "event": "bye", "participant": "alice"}
    ]
    assert rec.participants == {"alice": "npc_0"}  # she took part; seat_changes says when she left
    with pytest.raises(TownError, match="taken"):
        town.join("dave")
    with pytest.raises(TownError, match="nobody called 'alice'"):
        town.leave("alice")


def test_bad_actions_change_nothing() -> None:
    town = _town(5)
    town.join("alice")
    h = town.trajectory_hash()
    with pytest.raises(TownError, match="unknown action 'jump'"):
        town.step({"alice": "jump"})
    with pytest.raises(TownError, match="nobody called 'zed'"):
        town.step({"zed": "n"})
    assert town.tick == 0 and town.trajectory_hash() == h
    with pytest.raises(TownError, match="no spawn 'moon'"):
        town.join("bob", spawn="moon")


def _script(seed: int) -> tuple[list[str], list[dict]]:
    """Four people head for four zones; one leaves, one joins; 300 ticks. Hashes every tick and the records."""
    town = TownWorld(TOWN, seed, npcs=False)
    goals = {"a": BAKERY_DOOR, "b": BRIDGE_WEST, "c": LIFT_LOBBY, "d": (5, 35)}
    for pid in goals:
        town.join(pid)
    hashes = []
    for t in range(300):
        if t == 120:
            town.leave("b")
            del goals["b"]
        if t == 150:
            town.join("e")
            goals["e"] = (39, 32)
        acts = {pid: town.step_toward(pid, cell) for pid, cell in goals.items() if town.people[pid].zone is None}
        town.step(acts)
        hashes.append(town.trajectory_hash())
    return hashes, [r.to_dict() for r in town.records]


def test_same_seed_same_trajectory_and_records_replay() -> None:
    h1, r1 = _script(11)
    h2, r2 = _script(11)
    assert h1 == h2 and r1 == r2
    assert len(r1) >= 3 and len({r["zone"] for r in r1}) >= 3
    h3, _ = _script(12)
    assert h3 != h1
    # every record re-simulates from its scenario, placement and actions, hash for hash
    for r in r1:
        assert replay_record(r) == len(r["ticks"]) > 0
    # a record in which someone moved: take that move back and replay names the tick
    for rec in r1:
        moves = [
            i
            for i, t in enumerate(rec["ticks"])
            if t["positions"] != (rec["ticks"][i - 1]["positions"] if i else rec["placements"])
        ]
        if moves:
            break
    bad = dict(rec, ticks=[dict(t) for t in rec["ticks"]])
    t = bad["ticks"][moves[0]]
    t["actions"] = {s: "stay" for s in t["actions"]}
    with pytest.raises(ValueError, match=f"tick {t['tick']} differs"):
        replay_record(bad)


def test_a_busy_town_keeps_its_invariants() -> None:
    """Twelve people wander between zones, join and leave at random for 1500 ticks (seeded): nobody shares
    a cell, nobody off an occurrence stands on a running zone, every occurrence's record replays."""
    import numpy as np

    town = TownWorld(TOWN, 21, npcs=False)
    rng = np.random.default_rng(21)
    spots = [BAKERY_DOOR, BRIDGE_WEST, LIFT_LOBBY, (5, 35), (39, 32), (53, 8), (53, 32), (70, 20), (14, 14)]
    goals: dict[str, tuple[int, int]] = {}
    serial = 0
    for t in range(1500):
        if len(goals) < 12 and rng.random() < 0.05:
            pid = f"p{serial}"
            serial += 1
            town.join(pid, role="npc" if rng.random() < 0.25 else "person")
            goals[pid] = spots[int(rng.integers(len(spots)))]
        if goals and rng.random() < 0.01:
            pid = sorted(goals)[int(rng.integers(len(goals)))]
            town.leave(pid)
            del goals[pid]
        acts = {}
        for pid, cell in goals.items():
            p = town.people[pid]
            if p.zone is not None:
                acts[pid] = Action(int(rng.integers(5)))
            elif p.level != "ground" or p.cell == cell or rng.random() < 0.1:
                goals[pid] = cell = spots[int(rng.integers(len(spots)))] if p.level == "ground" else (8, 12)
                acts[pid] = town.step_toward(pid, cell) if p.level == "ground" or cell == (8, 12) else Action.STAY
            else:
                acts[pid] = town.step_toward(pid, cell)
        town.step(acts)
        for level in TOWN.levels:
            here = [p for p in town.people.values() if p.level == level]
            cells = [p.cell for p in here]
            extras = [tuple(e["pos"]) for e in town.snapshot()["extras"] if e["level"] == level]
            assert len(set(cells + extras)) == len(cells) + len(extras), (t, level)
            for zid in town.occurrences():
                z = TOWN.zones[zid]
                if z.level == level:
                    assert all(p.cell not in z.area for p in here if p.zone != zid), (t, zid)
    assert len(town.records) >= 8
    assert {r.zone for r in town.records} >= {"bakery", "bridge_north", "lift_ground"}
    for r in town.records:
        assert replay_record(r) == len(r.ticks)


def test_occurrence_logs_verify_with_todays_replay(tmp_path) -> None:
    """Each finished occurrence written as a session log passes replay's verify, seats and participants included."""
    from game_server.replay import verify_log
    from game_server.session_log import read_log
    from game_server.town.logs import write_occurrence_log

    town = TownWorld(TOWN, 8, npcs=False)
    town.join("alice")
    town.join("bob")
    _walk_until(town, {"alice": BAKERY_DOOR, "bob": LIFT_LOBBY}, lambda: len(town.occurrences()) == 2)
    for _ in range(8):
        town.step({})
    town.leave("bob")
    while town.occurrences():
        town.step({})
    paths = [
        write_occurrence_log(r, tmp_path, town="harbour", town_hz=town.tick_hz, extras=town.extras)
        for r in town.records
    ]
    assert len(paths) == 2
    for path, rec in zip(paths, town.records, strict=True):
        report = verify_log(path)
        assert report.ok, report
        contents = read_log(path)
        assert contents.header["placements"] == rec.placements
        assert {s: v["participant"] for s, v in contents.header["seats"].items()} == {
            s: v["participant"] for s, v in rec.seats.items()
        }
        assert contents.footer["reason"] == rec.reason
    bob_log = read_log(paths[[r.zone for r in town.records].index("lift_ground")])
    assert [(r["seat"], r["event"], r["participant"]) for r in bob_log.records if r.get("kind") == "seat"] == [
        ("npc_0", "bye", "bob")
    ]
    # a log whose placement was tampered with does not verify
    text = paths[0].read_text().splitlines()
    bad = tmp_path / "bad.jsonl"
    import json

    head = json.loads(text[0])
    seat = next(iter(head["placements"]))
    head["placements"][seat] = [head["placements"][seat][0], head["placements"][seat][1] - 1]
    bad.write_text("\n".join([json.dumps(head), *text[1:]]) + "\n")
    assert not verify_log(bad).ok
