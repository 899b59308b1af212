"""World.place: a world that starts from a situation (cells, intentions) rather than its spawns and draws."""

from __future__ import annotations

import pytest

from game_server.world import World, WorldError
from game_server.world.testing import shipped_world_spec


def test_placed_seats_start_where_placed_and_goals_are_judged_there() -> None:
    spec = shipped_world_spec("elevator")
    w = World(spec, 3)
    w.place({"npc_0": (3, 1), "player_0": (4, 5)})  # robot already in the cabin, passenger in the lobby
    assert w.position("npc_0") == (3, 1) and w.position("player_0") == (4, 5)
    assert w.agent("npc_0").prev_cell == w.agent("npc_0").cell
    # the robot's end-checked goal holds at tick 0; a move into the passenger's cell is blocked
    assert w.agent("npc_0").reached
    w.step({"player_0": "north"})
    assert w.position("player_0") == (4, 4)


def test_an_intention_set_by_placement_replaces_the_drawn_one_without_a_new_draw() -> None:
    spec = shipped_world_spec("elevator")
    a, b = World(spec, 5), World(spec, 5)
    drawn = a.agent("player_0").intention
    other = "stay" if drawn == "exit" else "exit"
    state = repr(b.rng.bit_generator.state)
    b.place(intentions={"player_0": other})
    assert b.agent("player_0").intention == other and b.quest("player_0")["goal"] == other
    assert repr(b.rng.bit_generator.state) == state  # the generator is not drawn again
    a.place(intentions={"player_0": drawn})
    assert a.trajectory_hash() == World(spec, 5).trajectory_hash()
    assert a.trajectory_hash() != b.trajectory_hash()


@pytest.mark.parametrize(
    ("cells", "intentions", "message"),
    [
        ({"nobody": (1, 1)}, None, "unknown seat 'nobody'"),
        ({"npc_0": (0, 0)}, None, "not walkable"),
        ({"npc_0": (40, 1)}, None, "not walkable"),
        ({"npc_0": (2, 1)}, None, "share a cell"),  # the passenger's spawn
        (None, {"npc_0": "exit"}, "fixed goal"),
        (None, {"player_0": "dance"}, "not a value of intention 'intent'"),
    ],
)
def test_bad_placements_are_refused_and_change_nothing(cells, intentions, message) -> None:
    w = World(shipped_world_spec("elevator"), 1)
    before = w.trajectory_hash()
    with pytest.raises(WorldError, match=message):
        w.place(cells, intentions=intentions)
    assert w.trajectory_hash() == before


def test_placing_after_the_first_step_is_refused() -> None:
    w = World(shipped_world_spec("elevator"), 1)
    w.step({})
    with pytest.raises(WorldError, match="before the first step"):
        w.place({"npc_0": (3, 5)})
