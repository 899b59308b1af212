"""The PettingZoo env over a town: PettingZoo's own parallel API, seed and AEC tests, and what agents see and get."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from game_server.town_env import town_env, town_parallel_env
from game_server.world.grounding import VIEW_CODES

CYCLES = 80


def test_parallel_api():
    parallel_api_test(town_parallel_env("harbour", people=4, max_cycles=CYCLES), num_cycles=CYCLES)


def test_parallel_seed():
    parallel_seed_test(lambda: town_parallel_env("harbour", people=3, max_cycles=CYCLES), num_cycles=CYCLES)


def test_aec_api():
    api_test(town_env("harbour", people=2, max_cycles=40), num_cycles=40)


def test_agents_see_each_other_walk_into_an_encounter_and_are_rewarded_for_it():
    e = town_parallel_env("harbour", people=2, view_radius=2, max_cycles=2000)
    obs, _ = e.reset(seed=5)
    g = obs["person_0"]["grid"]
    assert g[2, 2] == VIEW_CODES["self"] and g[2, 3] == VIEW_CODES["person"]  # person_1 one cell east
    f = obs["person_0"]["features"]
    assert list(f) == [14, 20, 0, 0, 0, 1]
    w = e.world
    total = 0.0
    seen_zone = False
    for _ in range(1500):
        a0 = int(w.step_toward("person_0", (21, 11))) if w.people["person_0"].zone is None else 0
        obs, rew, term, trunc, infos = e.step({"person_0": a0, "person_1": 0})
        seen_zone = seen_zone or obs["person_0"]["features"][3] == 1.0
        total += rew["person_0"]
        assert rew["person_1"] == 0.0 and not any(term.values())
        if seen_zone and w.people["person_0"].zone is None:
            break
    assert seen_zone and total != 0.0  # the bakery's occurrence paid its seat's reward (goal or not)


def test_the_episode_is_truncated_at_max_cycles_and_bad_options_are_refused():
    e = town_parallel_env(people=1, max_cycles=3)
    e.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, _ = e.step({"person_0": 0})
    assert trunc == {"person_0": True} and term == {"person_0": False} and e.agents == []
    for kw, text in (
        ({"people": 0}, "people must be 1 to"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"render_mode": "x"}, "render_mode"),
    ):
        with pytest.raises(ValueError, match=text):
            town_parallel_env(**kw)
    r = town_parallel_env(people=1, render_mode="ansi")
    r.reset(seed=0)
    assert "P" in r.render() and r.render().startswith("ground (tick 0)")
    assert np.asarray(r.observation_space("person_0")["grid"].shape).tolist() == [7, 7]
