"""The PettingZoo env passes PettingZoo's own conformance checks on every shipped world."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test

from game_server.env import env, parallel_env
from game_server.world.testing import SHIPPED_WORLDS, shipped_world_spec

CYCLES = 120


@pytest.fixture(scope="module", params=SHIPPED_WORLDS)
def spec(request):
    return shipped_world_spec(request.param)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def test_parallel_api(spec):
    parallel_api_test(parallel_env(spec), num_cycles=CYCLES)


def test_parallel_seed(spec):
    parallel_seed_test(lambda: parallel_env(spec), num_cycles=CYCLES)


def test_aec_api(spec):
    api_test(env(spec), num_cycles=CYCLES)


def test_aec_seed(spec):
    seed_test(lambda: env(spec), num_cycles=CYCLES)


def test_aec_render(spec, capsys):
    render_test(lambda render_mode=None: env(spec, render_mode=render_mode))


def test_scripted_seats_leave_only_the_agents_under_study(spec):
    people = [s for s in spec.seats if s.startswith("player_")]
    e = parallel_env(spec, scripted=dict.fromkeys(people, "scripted:polite"))
    assert e.possible_agents == ["npc_0"]
    assert e.metadata["name"] == f"comity_{spec.name}_v0"
    parallel_api_test(e, num_cycles=CYCLES)


def test_observations_hold_the_local_view_and_the_features(spec):
    e = parallel_env(spec, view_radius=2)
    obs, _ = e.reset(seed=3)
    o = obs["npc_0"]
    assert o["grid"].shape == (5, 5) and o["grid"][2, 2] == 30  # self in the middle
    assert o["features"].shape == (len(spec.grounding.features),)
    assert e.observation_space("npc_0").contains(o)


def test_episode_rewards_are_the_scenarios(spec):
    people = [s for s in spec.seats if s.startswith("player_")]
    e = parallel_env(spec, scripted=dict.fromkeys(people, "scripted:polite"))
    e.reset(seed=1)
    total = 0.0
    while e.agents:
        _, rew, term, trunc, _ = e.step({"npc_0": 0})
        total += rew["npc_0"]
    seat = spec.seats["npc_0"].reward
    assert total in (seat.reached, seat.failed)


def test_ansi_render_is_the_world_picture():
    e = parallel_env("elevator", render_mode="ansi")
    e.reset(seed=0)
    text = e.render()
    assert "R" in text and "P" in text and "lift_door=open" in text


def test_unknown_seat_is_rejected():
    with pytest.raises(ValueError, match="unknown seat"):
        parallel_env("elevator", scripted={"player_9": "scripted:polite"})


def test_reset_without_seed_still_varies():
    e = parallel_env("elevator")
    seeds = set()
    for _ in range(5):
        e.reset()
        seeds.add(e.world.seed)
    assert len(seeds) > 1
    assert isinstance(e.world.seed, int) and np.isfinite(e.world.seed)


def test_background_seats_are_filled_by_the_population_not_exposed():
    from planner.timing.delays import Deterministic
    from scenarios.source import parse_yaml
    from scenarios.world_spec import parse_world

    text = """
map:
  rows: |
    #######
    #N.b.P#
    #.....#
    #######
  legend:
    "#": wall
    ".": floor
    N: {tile: floor, spawn: n}
    P: {tile: floor, spawn: p, region: right}
    b: {tile: floor, spawn: b, region: middle}
world:
  max_ticks: 20
  seats:
    npc_0: {role: npc, spawn: n, goal: {region: right}}
    player_0: {role: person, spawn: p, goal: {region: right}}
    bg_0: {role: background, spawn: b, goal: {region: middle}}
"""
    spec = parse_world(parse_yaml(text, "bg.yaml"), {"t": Deterministic(1.0)})
    e = parallel_env(spec)
    assert e.possible_agents == ["npc_0", "player_0"]
    obs, _ = e.reset(seed=0)
    assert set(obs) == {"npc_0", "player_0"}
    while e.agents:
        e.step({a: 0 for a in e.agents})
    assert e.world.outcome()["agents"]["bg_0"]["goal_reached"]


NO_NPC_AGENT = """
import sys, warnings
from importlib.abc import MetaPathFinder

class Forbid(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "npc_agent" or name.startswith("npc_agent."):
            raise ImportError(f"game_server imported {name}")
        return None

sys.meta_path.insert(0, Forbid())
warnings.simplefilter("ignore")
import game_server.world, game_server.env
from game_server.controllers import register_controller
from game_server.env import parallel_env
from game_server.world import Action
from game_server.world.testing import SHIPPED_WORLDS, shipped_world_spec
from pettingzoo.test import parallel_api_test

class Still:
    def act(self, world, rng):
        return Action.STAY

    def belief(self):
        return None

register_controller("still", lambda name, context: Still())
for name in SHIPPED_WORLDS:
    spec = shipped_world_spec(name)
    people = [s for s in spec.seats if s != "npc_0"]
    parallel_api_test(parallel_env(spec), num_cycles=40)                       # every seat exposed
    parallel_api_test(parallel_env(spec, scripted=dict.fromkeys(people, Still())), num_cycles=40)
    parallel_api_test(parallel_env(spec, scripted=dict.fromkeys(people, "still")), num_cycles=40)
try:
    parallel_env("elevator", scripted={"player_0": "scripted:polite"})
except ImportError as e:
    print("refused:", e)
print("modules:", sorted(m for m in sys.modules if m.startswith("npc_agent")))
"""


def test_game_server_runs_its_envs_without_importing_npc_agent():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", NO_NPC_AGENT], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    # only a scripted name reaches for npc_agent, through the comity.controllers entry point
    assert "refused: game_server imported npc_agent" in done.stdout
    assert "modules: []" in done.stdout


def test_scripted_names_come_from_the_controllers_entry_point():
    from importlib.metadata import entry_points

    from game_server.controllers import ControllerContext, build_controller, controller_kinds
    from npc_agent.scripted import ScriptedPlayer, controller_factory

    (ep,) = [ep for ep in entry_points(group="comity.controllers") if ep.name == "scripted"]
    assert ep.load() is controller_factory
    assert "scripted" in controller_kinds()
    c = build_controller("scripted:hesitant", ControllerContext("player_0"))
    assert isinstance(c, ScriptedPlayer) and c.params.hesitation == 2.0


def test_an_unknown_controller_kind_lists_the_kinds():
    with pytest.raises(ValueError, match=r"no controller kind 'bogus' for 'bogus:x' \(kinds: .*scripted"):
        parallel_env("elevator", scripted={"player_0": "bogus:x"})
    with pytest.raises(ValueError, match="unknown population 'scripted:grumpy'"):
        parallel_env("elevator", scripted={"player_0": "scripted:grumpy"})


def test_controllers_are_built_from_objects_and_registered_names_with_their_context():
    from game_server.controllers import ControllerContext, build_controller, register_controller
    from game_server.world import Action

    class Still:
        def __init__(self, name: str = "", context: ControllerContext | None = None) -> None:
            self.name, self.context = name, context

        def act(self, world, rng):
            return Action.STAY

        def belief(self):
            return None

    class NoBelief:
        def act(self, world, rng):
            return Action.STAY

    here = ControllerContext("player_0", scenario=None)
    still = Still()
    assert build_controller(still, here) is still
    register_controller("test-still", Still)
    made = build_controller("test-still:x", here)
    assert made.name == "test-still:x" and made.context is here  # the factory gets the name and the context
    register_controller("test-broken", lambda name, context: NoBelief())
    with pytest.raises(ValueError, match=r"seat 'player_0'.*has no act\(\)/belief\(\)"):
        build_controller("test-broken", here)
    with pytest.raises(ValueError, match="a controller is a name or an object"):
        build_controller(NoBelief(), here)
    with pytest.raises(ValueError, match="a controller is a name or an object"):
        build_controller(Still, here)  # a class is not a controller
    with pytest.raises(ValueError, match="without ':'"):
        register_controller("a:b", Still)


def test_pettingzoos_max_cycles_test_passes() -> None:
    import game_server.env as module

    max_cycles_test(module)


def test_max_cycles_truncates_every_agent_at_that_step() -> None:
    e = parallel_env("elevator", max_cycles=3)
    e.reset(seed=0)
    for _ in range(2):
        _, _, term, trunc, _ = e.step({})
        assert not any(trunc.values()) and not any(term.values())
    _, _, term, trunc, _ = e.step({})
    assert all(trunc.values()) and not any(term.values()) and e.agents == []
    with pytest.raises(ValueError, match="max_cycles"):
        parallel_env("elevator", max_cycles=0)
