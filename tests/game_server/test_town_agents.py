"""Town agents: they walk their routines around people without pushing, play their seats through the
controller contract when an occurrence casts them and go back to their routine after; quests progress."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from game_server.controllers import ControllerContext, register_controller
from game_server.town import TownError, TownWorld
from game_server.world import Action
from scenarios.town import load_town
from scenarios.town_agents import QuestSpec, StepSpec

TOWN = load_town("harbour")
REACTIVE = {n: "reactive" for n in TOWN.npcs if TOWN.npcs[n].role == "npc"}


def _walk(level: str, x: int, y: int) -> StepSpec:
    return StepSpec(f"walk to {x},{y}", None, level, (x, y))


def _moves_of(events: list, pid: str) -> list:
    return [e.event for e in events if e.type == "street" and e.event.get("agent") == pid]


def test_an_npc_walks_around_a_person_standing_in_its_way_without_pushing() -> None:
    town = TownWorld(TOWN, 1, npcs=False)
    town.join("alice", spawn="square", quest=None)
    alice = town.people["alice"].cell  # (14, 20): the square's first cell
    town.add_agent("bo", kind="reactive", routine=[_walk("ground", 24, 20), _walk("ground", 6, 20)], spawn="square")
    start = town.people["bo"].cell
    assert start[1] == alice[1] and start[0] > alice[0]  # alice stands on the row bo walks along
    events: list = []
    for _ in range(120):
        events += town.step({})
    done = [e for e in events if e.type == "errand_done" and e.person == "bo"]
    assert [e.index for e in done[:2]] == [0, 1]  # both walks done: past alice and back
    assert town.people["alice"].cell == alice  # never pushed
    mine = _moves_of(events, "bo")
    assert mine and all(m["type"] == "moved" for m in mine)  # no bump, no blocked move
    assert all(tuple(m["to"]) != alice for m in mine)


def test_two_walkers_meeting_head_on_never_collide_and_both_arrive() -> None:
    town = TownWorld(TOWN, 2, npcs=False)
    town.add_agent("ann", kind="reactive", routine=[_walk("ground", 30, 16), _walk("ground", 10, 16)], spawn="square")
    town.join("carl", spawn="square", quest=None)
    for _ in range(4):  # ann reaches the row first; carl (a client) then walks into her, along the row
        town.step({})
    events: list = []
    for _ in range(200):
        cell = (10, 16) if town.tick < 120 else (30, 16)
        events += town.step({"carl": town.step_toward("carl", cell)})
        assert town.people["ann"].cell != town.people["carl"].cell
    assert len([e for e in events if e.type == "errand_done" and e.person == "ann"]) >= 2
    assert not [m for m in _moves_of(events, "ann") if m["type"] != "moved"]


class _Probe:
    """A controller kind registered for the test: records each context and every world it acts in."""

    built: list[ControllerContext] = []
    worlds: list[object] = []

    def __init__(self, ctx: ControllerContext) -> None:
        self.ctx = ctx

    def act(self, world, rng: np.random.Generator) -> Action:
        _Probe.worlds.append(world)
        if self.ctx.seat != "npc_0":  # the passenger: get off
            return world.step_toward(self.ctx.seat, "lobby")
        passenger = world.agent("player_0")  # a test's oracle: let a passenger who gets off out first
        wait = passenger.intention == "exit" and not passenger.reached
        return Action.STAY if wait else world.step_toward(self.ctx.seat, "cabin")

    def belief(self):
        return {"probe": self.ctx.seat}


def test_an_npc_switches_to_its_kind_when_cast_and_back_to_its_routine_after() -> None:
    register_controller("probe", lambda name, ctx: (_Probe.built.append(ctx), _Probe(ctx))[1])
    _Probe.built.clear()
    _Probe.worlds.clear()
    town = TownWorld(TOWN, 3, npcs=False)
    town.add_agent("bo", kind="probe", routine=["lift_ground", _walk("upper", 30, 13)], spawn="square")
    events: list = []
    while not town.occurrences():
        events += town.step({})
    occ = town.occurrences()["lift_ground"]
    assert occ.seat_of == {"bo": "npc_0"} and _Probe.built[-1].seat == "npc_0"
    ctx = _Probe.built[-1]
    assert ctx.scenario is TOWN.zones["lift_ground"].scenario and ctx.observed_start
    assert occ.record.seats["npc_0"] == {"role": "npc", "participant": "bo", "controller": "local", "kind": "probe"}
    start = next(e for e in events if e.type == "occurrence_started")
    assert start.kinds == {"bo": "probe"}
    while town.people["bo"].zone == "lift_ground":
        events += town.step({})
    assert {id(w) for w in _Probe.worlds} == {id(occ.world)}  # it played the occurrence's world only
    rec = town.records[-1]
    assert rec.outcome["agents"]["npc_0"]["goal_reached"] and rec.ticks[0]["beliefs"] == {"npc_0": {"probe": "npc_0"}}
    n = len(_Probe.worlds)
    after: list = []
    for _ in range(80):
        after += town.step({})
    assert [e.person for e in events + after if e.type == "rode"][:1] == ["bo"]
    up = [e for e in events + after if e.type == "occurrence_started" and e.zone == "lift_upper"]
    # arriving upstairs it is the passenger: a probe plays every seat with its own name
    assert up and up[0].cast == {"bo": "player_0"}
    while town.people["bo"].zone is not None:
        after += town.step({})
    for _ in range(60):
        after += town.step({})
    assert len(_Probe.worlds) > n and town.people["bo"].zone is None
    walked = [m for m in _moves_of(after, "bo") if m["type"] == "moved"]
    assert walked  # back on its routine: walking the upper floor's street
    assert any(e.type == "errand_done" and e.person == "bo" and e.zone == "lift_ground" for e in events + after)


def test_a_policy_kind_plays_a_persons_seat_with_the_seats_convention() -> None:
    from game_server.town.agents import PERSON_SEAT_CONTROLLER, seat_controller

    assert seat_controller("pogsmdp", "npc") == "pogsmdp"
    assert seat_controller("pogsmdp:time_limit=3", "person") == PERSON_SEAT_CONTROLLER
    assert seat_controller("scripted:hesitant", "person") == "scripted:hesitant"


def test_a_client_kind_takes_its_moves_from_step_and_others_refuse_them() -> None:
    town = TownWorld(TOWN, 4, npcs=False)
    town.add_agent("pat", kind="client", routine=[_walk("ground", 30, 20)], spawn="square")
    town.add_agent("bo", kind="reactive", routine=[_walk("ground", 30, 22)], spawn="square")
    x, y = town.people["pat"].cell
    town.step({"pat": "north"})  # the client's move, not its routine's (east)
    assert town.people["pat"].cell == (x, y - 1)
    town.step({})  # no move from the client: its routine walks on toward (30, 20)
    px, py = town.people["pat"].cell
    assert abs(30 - px) + abs(20 - py) == abs(30 - x) + abs(20 - (y - 1)) - 1
    with pytest.raises(TownError, match="agent the town drives"):
        town.step({"bo": "north"})
    with pytest.raises(TownError, match="no controller kind 'nosuch'"):
        town.add_agent("zed", kind="nosuch", routine=["bakery"])
    with pytest.raises(TownError, match="no zone 'moon'"):
        town.add_agent("zed", kind="reactive", routine=["moon"])


def _quest_town() -> object:
    browse = StepSpec("Look in at the bakery", "bakery", "ground", None, "browsing")
    home = StepSpec("Go home", None, "ground", (30, 16))
    quests = {"look": QuestSpec("look", "Look in at the bakery, then go home", (browse, home))}
    return dataclasses.replace(TOWN, quests=quests)


def test_a_quest_sets_the_intention_of_its_encounter_and_progresses_to_completion() -> None:
    town = TownWorld(_quest_town(), 5, npcs=False)
    town.join("alice", spawn="square")  # auto: the town's only quest
    q = town.quest_of("alice")
    assert (q.id, q.text, q.step, q.index, q.done) == (
        "look",
        "Look in at the bakery, then go home",
        "Look in at the bakery",
        0,
        False,
    )
    events = town.step({})
    given = [e for e in events if e.type == "quest_given"]
    assert given[0].to_dict()["intentions"] == {0: "browsing"}
    while town.people["alice"].zone is None:
        events += town.step({"alice": town.step_toward("alice", (21, 11))})
    occ = town.occurrences()["bakery"]
    seat = occ.seat_of["alice"]
    assert occ.world.agent(seat).intention == "browsing" and occ.record.intentions == {seat: "browsing"}
    start = [e for e in events if e.type == "occurrence_started"][-1]
    assert start.intentions == {"alice": "browsing"}
    while town.people["alice"].zone is not None:
        events += town.step({})
    step = [e for e in events if e.type == "quest_step"]
    assert [(e.person, e.quest, e.index, e.zone) for e in step] == [("alice", "look", 0, "bakery")]
    assert town.quest_of("alice").step == "Go home"
    while not town.quest_of("alice").done:
        events += town.step({"alice": town.step_toward("alice", (30, 16))})
    assert [e.type for e in events if e.type.startswith("quest_")][-2:] == ["quest_step", "quest_completed"]
    with pytest.raises(TownError, match="no quest 'dragons'"):
        town.give_quest("alice", "dragons")


def test_quests_draw_intentions_from_the_priors_and_the_logs_know_them() -> None:
    seen = set()
    for seed in range(12):
        town = TownWorld(TOWN, seed, npcs=False)
        town.join("p", quest="bread")
        (given,) = [e for e in town.step({}) if e.type == "quest_given"]
        seen.add(given.intentions[0])  # the bakery step: queuing or browsing, by the queue's p_queue
        assert given.intentions[1] in ("cross", "wait")
    assert seen == {"queuing", "browsing"}


def test_same_seed_same_town_trajectory_with_npcs_and_a_different_seed_differs() -> None:
    def run(seed: int) -> list[str]:
        town = TownWorld(TOWN, seed, kinds=REACTIVE)
        town.join("alice", spawn="square")
        out = []
        for t in range(240):
            town.step({"alice": town.step_toward("alice", (60, 20) if t < 120 else (10, 20))})
            out.append(town.trajectory_hash())
        return out

    a, b = run(7), run(7)
    assert a == b
    assert run(8) != a


def test_occurrences_with_npcs_and_quest_intentions_verify_with_todays_replay(tmp_path) -> None:
    from game_server.replay import verify_log
    from game_server.town import replay_record
    from game_server.town.logs import write_occurrence_log

    town = TownWorld(_quest_town(), 6, kinds=REACTIVE)
    town.join("alice", spawn="square")
    for _ in range(400):
        cell = (21, 11) if not town.quest_of("alice").index else (30, 16)
        town.step({"alice": town.step_toward("alice", cell)} if town.people["alice"].zone is None else {})
    assert any(r.intentions for r in town.records) and any(
        s["kind"] == "reactive" for r in town.records for s in r.seats.values()
    )
    for r in town.records:
        assert replay_record(r) == len(r.ticks)
        path = write_occurrence_log(r, tmp_path, town="harbour", town_hz=town.tick_hz, extras=town.extras)
        assert verify_log(path).ok, (r.zone, r.intentions)


def test_warm_up_builds_each_kind_once_per_scenario_before_the_first_tick() -> None:
    built: list[tuple[str, str]] = []

    class _Still:
        def act(self, world, rng):
            return Action.STAY

        def belief(self):
            return None

    register_controller("still", lambda name, ctx: (built.append((name, ctx.scenario.content_hash)), _Still())[1])
    town = TownWorld(TOWN, 1, npcs=False)
    town.add_agent("a", kind="still", routine=["bakery"], spawn="square")
    town.add_agent("b", kind="still", routine=["grocer"], spawn="square")
    n = town.warm_up()
    hashes = {z.scenario.content_hash for z in TOWN.zones.values()}
    assert n == len(hashes) == len(built) and {h for _n, h in built} == hashes
    assert town.tick == 0


def test_agents_wait_outside_a_zone_whose_seats_are_taken_instead_of_crowding_it_shut() -> None:
    # the bridge casts everyone on its cells or nobody, and has two seats: four walkers for it
    # must take turns (without waiting outside, four on its west bank would never start it)
    town = TownWorld(TOWN, 9, npcs=False)
    for i in range(4):
        town.add_agent(f"w{i}", kind="reactive", routine=["bridge_north", _walk("ground", 62, 8)], spawn="square")
    crossed: set[str] = set()
    for _ in range(1600):
        for e in town.step({}):
            if e.type == "errand_done" and e.zone == "bridge_north":
                crossed.add(e.person)
        if len(crossed) == 4:
            break
    assert crossed == {"w0", "w1", "w2", "w3"}


def test_an_agent_waits_two_cells_outside_a_full_zone_leaving_its_entrance_free() -> None:
    # two people stand in the bridge zone's west end, off its trigger cells: it does not start, and its
    # two seats are theirs. An agent coming for it waits two cells out, never next to the zone (where
    # those coming out step), and goes in once they have walked off
    town = TownWorld(TOWN, 3, npcs=False)
    zone = TOWN.zones["bridge_north"]
    spots = {"ann": (36, 7), "bea": (36, 9)}  # in the zone, west of its west_end trigger
    for pid in spots:
        town.join(pid, spawn="square", quest=None)
    for _ in range(200):
        town.step({pid: town.step_toward(pid, c) for pid, c in spots.items()})
    assert {pid: town.people[pid].cell for pid in spots} == spots and not town.occurrences()
    town.add_agent("wes", kind="reactive", routine=["bridge_north", _walk("ground", 62, 8)], spawn="square")

    def steps_out(cell: tuple[int, int]) -> int:
        return min(abs(cell[0] - x) + abs(cell[1] - y) for x, y in zone.area)

    waited = []
    for _ in range(150):
        town.step({})
        waited.append(town.people["wes"].cell)
    assert all(steps_out(c) >= 2 for c in waited)  # it never stood next to the zone
    assert steps_out(waited[-1]) == 2 and waited[-10:] == [waited[-1]] * 10  # it waits two cells out
    events: list = []
    for _ in range(400):  # they walk off, west; wes crosses
        events += town.step({pid: town.step_toward(pid, (30, 8 + 6 * (pid == "bea"))) for pid in spots})
        if any(e.type == "errand_done" and e.person == "wes" and e.zone == "bridge_north" for e in events):
            break
    started = [e for e in events if e.type == "occurrence_started" and e.zone == "bridge_north"]
    assert started and "wes" in started[0].cast


def test_every_policy_kind_plays_the_npc_seats_of_its_errands_in_one_town() -> None:
    # a study assigns kinds per NPC: the four policy kinds in one town, each cast into the NPC seat of
    # the encounters its routine walks into, with its own kind, and back to its routine after
    from tests.conftest import QUICK_SOLVE

    small = f":{QUICK_SOLVE}"  # small solves (cached): the assertions do not depend on their quality
    kinds = {
        "courier": "mdp" + small,
        "ferryman": "pomdp" + small,
        "baker": "pogsmdp" + small,
        "grocer_boy": "reactive",
    }
    town = TownWorld(TOWN, 5, kinds=kinds)
    town.warm_up()
    played: dict[str, set[str]] = {n: set() for n in kinds}
    done: set[str] = set()
    for _ in range(1500):
        done |= {e.person for e in town.step({}) if e.type == "errand_done" and e.zone is not None}
        for r in town.records:
            for seat in r.seats.values():
                if seat["participant"] in kinds and seat["role"] == "npc":
                    played[seat["participant"]].add(seat["kind"])
        if all(played.values()):
            break
    assert played == {n: {k} for n, k in kinds.items()}
    assert done >= set(kinds)  # each did a zone errand of its routine and walked on
