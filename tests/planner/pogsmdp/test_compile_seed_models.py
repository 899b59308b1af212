"""The shipped scenarios compile to the seed's models (teleporting tiger, elevator)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from planner.io.pomdp_reader import read_pomdp
from planner.pogsmdp.compile import compile_model
from scenarios.loader import load_scenario

# the seed's models, shipped in the repository (models/README.md)
MODELS = Path(__file__).resolve().parents[3] / "models" / "seed"


def _dense(p):
    return (
        np.stack([t.toarray() for t in p.T]),
        np.stack([o.toarray() for o in p.O]),
        p.R,
        p.initial,
    )


def _permuted(p, perm: list[int]):
    """The arrays of ``p`` with state ``i`` moved to position ``perm[i]``."""
    T, O, R, b0 = _dense(p)
    inv = np.argsort(perm)
    return T[:, inv][:, :, inv], O[:, inv], R[:, inv], b0[inv]


def _same(a, b) -> bool:
    return all(np.allclose(x, y, atol=1e-12) for x, y in zip(a, b, strict=True))


def test_memoryless_teleporting_tiger_is_the_seeds_two_state_model():
    c = compile_model(load_scenario("teleporting_tiger").model, time_model="memoryless")
    seed = read_pomdp(MODELS / "teleporting-tiger-2.pomdp")
    p = c.pomdp
    assert p.actions == seed.actions
    assert p.observations == seed.observations
    assert p.states == ("tiger=left", "tiger=right")
    assert _same(_dense(p), _dense(seed))
    assert p.discount == seed.discount


def test_phase_teleporting_tiger_is_the_seeds_six_state_model():
    c = compile_model(load_scenario("teleporting_tiger").model, time_model="phase")
    seed = read_pomdp(MODELS / "teleporting-tiger-6.pomdp")
    p = c.pomdp
    assert p.n_states == 6
    target = _dense(seed)
    rooms = {"left": 0, "right": 1}
    sv = c.states.state_values[:, 0]
    phase = c.states.state_clocks[:, 0]
    matches = []
    # the seed numbers the phases its own way: try every renaming of the 3 phases
    for names in itertools.permutations(range(3)):
        perm = [2 * names[phase[i]] + rooms[c.states.values[0][sv[i]]] for i in range(6)]
        if _same(_permuted(p, perm), target):
            matches.append(names)
    assert matches, "no renaming of the clock phases gives the seed's 6-state model"


def test_memoryless_tiger_switches_rooms_with_the_declared_probability():
    c = compile_model(load_scenario("teleporting_tiger", {"memoryless_flip": "0.5"}).model, time_model="memoryless")
    T = c.pomdp.T[c.pomdp.action_index("listen")].toarray()
    assert T[0, 1] == pytest.approx(0.25)


def test_tiger_without_the_declared_mapping_uses_the_same_mean():
    model = load_scenario("teleporting_tiger").model
    ev = model.event("coin_flip")
    import dataclasses

    plain = model.with_events([dataclasses.replace(ev, memoryless=None)])
    c = compile_model(plain, time_model="memoryless")
    T = c.pomdp.T[c.pomdp.action_index("listen")].toarray()
    assert T[0, 1] == pytest.approx(1 / 6)


@pytest.mark.parametrize("noise", ["0.1", "0.4"])
def test_memoryless_elevator_has_the_seeds_observation_noise(noise):
    c = compile_model(load_scenario("elevator", {"noise": noise}).model, time_model="memoryless")
    p = c.pomdp
    n = float(noise)
    i = p.states.index("door=open,robot=outside,passenger=inside,intent=exit")
    px = p.observations.index("cue=px,position=outside")
    ps = p.observations.index("cue=ps,position=outside")
    O = p.O[p.action_index("wait")].toarray()
    assert O[i, px] == pytest.approx(1 - n)
    assert O[i, ps] == pytest.approx(n)


def test_memoryless_elevator_door_closes_about_as_often_as_the_seeds():
    c = compile_model(load_scenario("elevator").model, time_model="memoryless")
    p = c.pomdp
    i = p.states.index("door=open,robot=outside,passenger=inside,intent=stay")
    j = p.states.index("door=closed,robot=outside,passenger=inside,intent=stay")
    # the seed's file: 0.12 a step; the same mean as an 8 s timer at 1 s steps: 1/8
    assert p.T[p.action_index("wait")][[i], [j]][0] == pytest.approx(0.125)


def test_phase_elevator_door_closes_exactly_after_its_timer():
    c = compile_model(load_scenario("elevator").model, time_model="phase")
    p = c.pomdp
    b = p.initial
    closed = []
    for _ in range(9):
        b = p.T[p.action_index("wait")].T @ b
        closed.append(c.marginals(b)["door"]["closed"])
    assert closed == pytest.approx([0] * 7 + [1, 1])


def test_the_three_compilations_share_the_reward():
    """Same agents, same goals: every terminal state pays the same, and R is its expectation."""
    model = load_scenario("elevator").model
    tables = []
    for kw in ({"time_model": "phase"}, {"time_model": "memoryless"}, {"intent": "observable"}):
        c = compile_model(model, **kw)
        p = c.pomdp
        sv = c.states.state_values
        term = c.states.terminal
        goals = {}
        g = np.zeros(p.n_states)
        for s in np.flatnonzero(term):
            x = sv[s : s + 1]
            g[s] = sum((ag.success if _holds(ag.goal, x) else ag.failure) for ag in model.agents)
            goals[tuple(sv[s])] = g[s]
        for a in range(p.n_actions):
            assert np.allclose(p.R[a], np.where(~term, p.T[a] @ g, 0.0))
        tables.append(goals)
    assert set(tables[0]) == set(tables[1]) == set(tables[2])
    for key in tables[0]:
        assert tables[0][key] == tables[1][key] == tables[2][key]


def _holds(expr, x) -> bool:
    from planner.pogsmdp.expr import evaluate

    return bool(evaluate(expr, x)[0])


def test_observable_intent_reveals_the_hidden_variable():
    c = compile_model(load_scenario("elevator").model, intent="observable")
    p = c.pomdp
    sv = c.states.state_values
    iv = c.states.variable_index("intent")
    for a in range(p.n_actions):
        O = p.O[a].toarray()
        for o, name in enumerate(p.observations):
            seen = {c.states.values[iv][v] for v in sv[O[:, o] > 0, iv]}
            assert len(seen) <= 1
            if seen:
                assert f"intent={seen.pop()}" in name


def test_full_observability_is_an_mdp():
    c = compile_model(load_scenario("elevator").model, intent="full")
    p = c.pomdp
    assert p.observations == p.states
    assert (p.O[0] != 0).sum() == p.n_states


def test_marginals_read_a_belief_as_variable_distributions():
    c = compile_model(load_scenario("elevator", {"p_exit": "0.3"}).model)
    m = c.marginals(c.pomdp.initial)
    assert m["intent"] == pytest.approx({"exit": 0.3, "stay": 0.7})
    assert m["door"] == pytest.approx({"open": 1.0, "closed": 0.0})
    assert sum(m["robot"].values()) == pytest.approx(1.0)


def test_agent_rewards_compose_into_the_global_reward():
    c = compile_model(load_scenario("elevator").model)
    total = c.agent_rewards["robot"] + c.agent_rewards["passenger"]
    assert np.allclose(total, c.pomdp.R)


def test_simultaneous_failure_penalty_is_added_when_two_agents_fail():
    model = load_scenario("narrow_bridge").model
    c = compile_model(model, time_model="memoryless")
    parts = c.agent_rewards["npc"] + c.agent_rewards["player"]
    extra = c.pomdp.R - parts
    assert extra.min() < 0  # some step risks both failing at once
    assert extra.max() <= 1e-12


def test_npc_waits_while_the_passenger_exits_and_boards_when_they_stay():
    """The seed's fully observable optimum (section 5.4.3): wait for a leaving passenger, else move."""
    from planner.solvers import get_solver

    p = compile_model(load_scenario("elevator").model, intent="full").pomdp
    policy = get_solver("vi").solve(p, time_limit=30).policy
    chosen = {}
    for s in np.flatnonzero(p.initial):
        b = np.zeros(p.n_states)
        b[s] = 1.0
        intent = "exit" if "intent=exit" in p.states[s] else "stay"
        chosen[intent] = p.actions[policy.action(b)]
    assert chosen == {"exit": "wait", "stay": "move"}
