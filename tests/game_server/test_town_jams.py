"""Jams in the town (issue 14): the bakery's one-cell door, two meeting on a one-lane way, a lift lobby
holding more people than its seats. Each test sets up the jam in harbour and checks everyone gets on."""

from __future__ import annotations

import pytest

from bench import town_bakery_door
from game_server.town import TownWorld
from game_server.town.paths import Walker
from game_server.world.maps import Action, GameMap
from scenarios.loader import load_scenario
from scenarios.town import load_town
from scenarios.town_agents import StepSpec

TOWN = load_town("harbour")


def _walk(x: int, y: int, wait: int = 0, level: str = "ground") -> StepSpec:
    return StepSpec(f"walk to {x},{y}", None, level, (x, y), wait_ticks=wait)


def test_five_agents_queueing_for_the_bakery_door_go_in_two_at_a_time() -> None:
    """The bakery's door is one cell, its trigger the cell inside it, and it seats two people. While it
    cooled down the first in stood in the door (its goal) with the others behind it, so each
    occurrence cast one person: five took five occurrences. Now the first steps in off the door
    when someone waits behind it, and the occurrence after the cooldown casts both."""
    r = town_bakery_door.run(0, ticks=700)  # the bench's five agents: a-d scripted people, e a reactive NPC
    done, casts = r["done"], r["casts"]
    assert set(done) == set("abcde")  # everyone bought their bread
    people = [[p for p in c if p != "e"] for c in casts]
    assert [len(p) for p in people] == [0, 2, 2]  # the NPC first (it came first), then two people each time
    assert max(done.values()) < 400  # three occurrences and two cooldowns (five took ~560-670 ticks)
    assert r["blocked"] < 100  # (~170-200 ticks when each stood in the door behind the next)


def test_two_agents_crossing_a_bridge_as_it_cools_down_do_not_meet_on_it() -> None:
    """A zone cooling down between occurrences is no wall, but walking onto it on the way
    elsewhere put two walkers face to face on the north bridge, one lane, no occurrence to sort
    them out: each gave way, came back and gave way again for the rest of the run. Now a cooling
    zone's cells are walls to those passing by (open to whoever goes to that zone or stands on it)."""
    town = TownWorld(TOWN, 3, npcs=False)
    zs = town.zones["bridge_north"]
    town.add_agent("west", kind="reactive", routine=[_walk(62, 10, 10_000)], spawn="square")
    town.add_agent("east", kind="reactive", routine=[_walk(20, 16, 10_000)], spawn="homes")
    town.people["west"].cell = (33, 8)  # by the bridge's west end
    town.people["east"].cell = (61, 8)  # by its east end
    zs.ready_at = 12  # it just ended an occurrence: cooling down for 3 s
    on_bridge: set[str] = set()
    for _ in range(400):
        town.step({})
        if town.tick < 12:
            on_bridge |= {p for p in ("west", "east") if town.people[p].cell in zs.spec.area}
    assert town.people["west"].cell == (62, 10) and town.people["east"].cell == (20, 16)  # both got across
    assert not on_bridge  # nobody walked onto the bridge while it cooled down


def test_two_walkers_facing_on_a_one_lane_way_pass_when_one_has_the_right_of_way() -> None:
    """Two walkers meet head on on a one-lane bridge. Both giving way (each steps back, waits,
    comes back) livelocked a lift's exit for the rest of a town run; with a right of way only the
    one without it gives way and both get through."""
    bridge = load_scenario("narrow_bridge").world
    assert bridge is not None
    gm = GameMap.for_spec(bridge.map)  # a one-lane bridge from x 6 to 16 on row 2
    for rule, passes in ((None, False), ("first", True)):
        walkers = {"first": Walker(), "second": Walker()}
        cells = {"first": gm.index(9, 2), "second": gm.index(12, 2)}
        goals = {"first": frozenset({gm.index(24, 2)}), "second": frozenset({gm.index(2, 2)})}
        for tick in range(200):
            claimed: set[int] = set()
            for pid in ("first", "second"):
                other = next(q for q in cells if q != pid)
                held = {cells[other]}

                def before_me(j: int, other: str = other, rule: str | None = rule, at: int = cells[other]) -> bool:
                    return rule == other and j == at

                a = walkers[pid].move(
                    gm, cells[pid], goals[pid], frozenset(), held, claimed, tick, None if rule is None else before_me
                )
                if a is not Action.STAY:
                    j = gm.step_to[cells[pid]][a]
                    assert j not in held and j not in claimed  # never into someone
                    cells[pid] = j
                    claimed.add(j)
        arrived = cells["first"] in goals["first"] and cells["second"] in goals["second"]
        assert arrived is passes, rule


def test_one_waiting_for_the_lift_in_its_only_way_out_makes_room_for_those_leaving() -> None:
    """Two who just rode the lift down stand in its lobby (spent: they leave before they could start
    another occurrence); a third, come for the lift, stands on the lobby's cell by its one-cell way
    out. Three on a zone of two seats: it could not start, the third stood on its goal and the two
    could not get out, for good. Now the third steps out of their way and comes back after."""
    town = TownWorld(TOWN, 4, npcs=False)
    zs = town.zones["lift_ground"]
    lift = StepSpec("lift", "lift_ground", "ground")
    town.add_agent("cal", kind="reactive", routine=[lift, _walk(12, 16, 10_000)], spawn="square")
    town.add_agent("ada", kind="reactive", routine=[_walk(10, 16, 10_000)], spawn="square")
    town.add_agent("bob", kind="reactive", routine=[_walk(14, 16, 10_000)], spawn="square")
    town.people["cal"].cell = (8, 8)  # the lobby's cell by its way out, (8, 9)
    town.people["ada"].cell = (8, 7)
    town.people["bob"].cell = (9, 7)
    zs.spent |= {"ada", "bob"}
    for _ in range(300):
        town.step({})
    assert town.people["ada"].cell == (10, 16) and town.people["bob"].cell == (14, 16)  # both got out
    assert town.agents["cal"].routine.completed >= 1  # and cal took the lift after


def test_two_riders_on_the_same_cell_of_the_two_cabins_pass_each_other() -> None:
    """A rider arrives on the linked cabin's same cell once the zone there is free; neither lift zone
    starts while a rider is in it. Two riders going opposite ways on the same cell waited for each
    other for the rest of the run; they now pass each other."""
    town = TownWorld(TOWN, 5, npcs=False)
    town.add_agent("up", kind="reactive", routine=[_walk(18, 12, 10_000, "upper")], spawn="square")
    town.add_agent("down", kind="reactive", routine=[_walk(20, 16, 10_000)], spawn="square")
    town.people["up"].cell, town.people["up"].riding = (8, 4), "lift_upper"  # in the ground floor's cabin
    down = town.people["down"]
    down.level, down.cell, down.riding = "upper", (8, 4), "lift_ground"  # in the upper floor's cabin
    events = town.step({})
    assert [e.person for e in events if e.type == "rode"] == ["up", "down"]
    assert (town.people["up"].level, town.people["down"].level) == ("upper", "ground")
    for _ in range(300):
        town.step({})
    assert town.people["up"].cell == (18, 12) and town.people["down"].cell == (20, 16)


def test_one_who_took_part_walks_off_the_zones_cells_before_waiting_for_its_next_way() -> None:
    """The courier, served at the post office's counter, waited on the counter's cell for the busy lift;
    the next occurrence there cast it again and it stood between the next in line and the counter
    (both failed). Whoever took part now walks off the zone's cells first, whatever comes next."""
    town = TownWorld(TOWN, 6, npcs=False)
    zs = town.zones["bakery"]
    town.add_agent("gus", kind="reactive", routine=[_walk(70, 8, 10_000)], spawn="square")  # in the closed house
    town.people["gus"].cell = (26, 4)  # the bakery's service cell
    zs.spent.add("gus")
    for _ in range(40):
        town.step({})
    assert town.people["gus"].cell not in zs.spec.area and "gus" not in zs.spent
    assert town.agents["gus"].walker.waiting_ticks > 0  # and then it waits for its way, outside


def test_two_who_took_part_shut_in_a_cabin_start_the_lift_again_and_get_out() -> None:
    """Spent (just took part) and standing in the upper cabin with its door closed: no way off the
    zone's cells, and nobody else could start it (they fill its seats). They may start it now."""
    town = TownWorld(TOWN, 7, npcs=False)
    zs = town.zones["lift_upper"]
    for pid, x in (("pia", 8), ("quin", 9)):
        town.add_agent(pid, kind="reactive", routine=[_walk(24 + x, 13, 10_000, "upper")], spawn="square")
        p = town.people[pid]
        p.level, p.cell = "upper", (x, 3)
        zs.spent.add(pid)
    assert zs.objects["lift_door"] == "closed"
    started = []
    for _ in range(400):
        started += [e for e in town.step({}) if e.type == "occurrence_started" and e.zone == "lift_upper"]
    assert started and set(started[0].cast) == {"pia", "quin"}
    assert town.people["pia"].cell == (32, 13) and town.people["quin"].cell == (33, 13)  # out, where they went


@pytest.mark.parametrize("seed", [9, 10, 11, 12, 16, 17])  # seeds whose draw said ride on
def test_an_agent_in_a_cabin_gets_off_at_the_floor_its_errand_is_on(seed: int) -> None:
    """An agent cast as a lift's passenger whose errand sets no intention for it played one drawn from
    the prior: 'ride on' took it to the other floor and back, for good (its step was upstairs all along).
    It now gets off where its step is, and rides on only toward the linked floor."""
    town = TownWorld(TOWN, seed, npcs=False)
    town.add_agent("rio", kind="reactive", routine=[_walk(32, 13, 10_000, "upper")], spawn="square")
    p = town.people["rio"]
    p.level, p.cell = "upper", (8, 3)
    rides = []
    for _ in range(200):
        rides += [e for e in town.step({}) if e.type == "rode"]
    assert not rides and town.people["rio"].cell == (32, 13)


def test_one_come_for_the_lift_lets_those_leaving_its_lobby_out_first() -> None:
    """A lift lobby's one way out: one who came for the lift stood on the cell by it (its goal) while
    one who had just ridden up waited behind to get out, through the cooldown and the occurrences
    after (each cast both, and the one leaving was spent again). It now waits outside until the one
    leaving is out, then goes in."""
    town = TownWorld(TOWN, 8, npcs=False)
    zs = town.zones["lift_upper"]
    town.add_agent("pia", kind="reactive", routine=[_walk(18, 12, 10_000, "upper")], spawn="square")
    town.add_agent("ole", kind="reactive", routine=[StepSpec("down", "lift_ground", "ground")], spawn="square")
    pia, ole = town.people["pia"], town.people["ole"]
    pia.level, pia.cell = "upper", (8, 7)
    ole.level, ole.cell = "upper", (8, 9)  # the lobby's way out
    zs.spent.add("pia")
    zs.ready_at = 200  # cooling down
    for _ in range(40):
        town.step({})
    assert pia.cell not in zs.spec.area  # out, while the lift still cooled down
    assert ole.cell in zs.spec.area  # and ole went in after
