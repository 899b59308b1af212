"""The town view's fast state encoding is exactly the plain one, over a busy town."""

from __future__ import annotations

import json

from game_server.town import TownWorld
from game_server.town.view import TownView
from scenarios.town import load_town

TOWN = load_town("harbour")
REACTIVE = {n: "reactive" for n in TOWN.npcs if TOWN.npcs[n].role == "npc"}


def _dump(value: object) -> str:
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False)


def test_state_json_is_the_plain_state_encoded_for_everyone_in_a_busy_town() -> None:
    """Scripted walkers do the town's quests (occurrences with extras, objects on timers, people in
    zones), clients join and stand still: every person's ``state_json`` is, text for text,
    ``json.dumps(state(pid))`` with the protocol's separators, in the server's view and in a small one
    (viewports cut at the map's edges, few near)."""
    town = TownWorld(TOWN, 4, kinds=REACTIVE)
    zones = list(TOWN.zones)
    views = [TownView(town), TownView(town, width=9, height=5, near_radius=3)]
    seen = {"zone": 0, "seat": 0, "extras": 0, "seconds_left": 0, "nearby": 0, "quest": 0}
    for t in range(600):
        if t < 160 and t % 8 == 0:  # they join over time (a spawn holds a few at once)
            i = t // 8
            routine = [zones[i % len(zones)], zones[(i + 3) % len(zones)]]
            town.add_agent(f"w{i}", kind="reactive", role="person", routine=routine, spawn=("square", "homes")[i % 2])
        if t in (200, 210, 220):  # clients (who stand still) with a name JSON must not escape
            town.join(f"c{t}", name=f"Zoë {t}")
        town.step({})
        if t % 10:
            continue
        for view in views:
            view.refresh()
        for view, pid in ((v, pid) for v in views for pid in town.people):
            fast = view.state_json(pid)
            plain = view.state(pid)
            assert fast == _dump(plain), (t, pid, view.width)
            seen["zone"] += plain["zone"] is not None
            seen["seat"] += plain["zone"] is not None and plain["zone"]["seat"] is not None
            seen["extras"] += any(e["role"] == "extra" for e in plain["entities"])
            seen["seconds_left"] += any("seconds_left" in o for o in plain["objects"])
            seen["nearby"] += len(plain["nearby"]) >= 2
            seen["quest"] += plain["quest"] is not None
    assert all(n > 0 for n in seen.values()), seen  # the comparison covered every kind of content
