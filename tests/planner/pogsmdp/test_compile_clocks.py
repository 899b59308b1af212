"""Clock semantics of the compiled POGSMDP on small hand-checked models.

Each model is written in the scenario language (it is the shortest way to say it)
and compiled at a 1 s step; probabilities are read off the compiled POMDP by pushing
the initial belief through the transition matrices of an action sequence.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.pogsmdp.compile import compile_model
from scenarios.loader import load_scenario_text


def _compile(text: str, **kw):
    return compile_model(load_scenario_text(text).model, **kw)


def _run(c, actions: list[str]) -> list[np.ndarray]:
    """Beliefs after each action of the sequence (the first entry is the initial belief)."""
    p = c.pomdp
    b = p.initial.copy()
    out = [b]
    for a in actions:
        b = p.T[p.action_index(a)].T @ b
        out.append(b)
    return out


def _prob(c, belief: np.ndarray, var: str, value: str) -> float:
    return c.marginals(belief)[var][value]


TIMER = """
model:
  variables:
    fired: {values: ["no", "yes"]}
    gate: {values: ["on", "off"]}
    lamp: {values: [dark, lit]}
  actions:
    wait: {}
    toggle:
      effects:
        - {when: gate == on, set: {gate: "off"}}
        - {when: gate == off, set: {gate: "on"}}
    switch_lamp:
      effects:
        - {when: lamp == dark, set: {lamp: lit}}
        - {when: lamp == lit, set: {lamp: dark}}
  events:
    timer:
      when: gate == on and fired == no
      after: 3 s
      set: {fired: "yes"}
"""


def test_deterministic_three_step_timer_fires_exactly_at_step_three():
    c = _compile(TIMER)
    beliefs = _run(c, ["wait"] * 4)
    assert [_prob(c, b, "fired", "yes") for b in beliefs] == pytest.approx([0, 0, 0, 1, 1])


def test_clock_keeps_running_while_the_event_stays_enabled():
    c = _compile(TIMER)
    beliefs = _run(c, ["wait", "switch_lamp", "wait"])
    assert _prob(c, beliefs[2], "fired", "yes") == 0.0
    assert _prob(c, beliefs[3], "fired", "yes") == pytest.approx(1.0)


def test_disabling_discards_the_clock_and_re_enabling_restarts_it():
    c = _compile(TIMER)
    # two steps elapse, the gate goes off (clock discarded), then on again (fresh clock)
    seq = ["wait", "wait", "toggle", "toggle", "wait", "wait", "wait"]
    fired = [_prob(c, b, "fired", "yes") for b in _run(c, seq)]
    # re-enabled at the end of step 4: fires during step 7, not at step 3 or 5
    assert fired == pytest.approx([0, 0, 0, 0, 0, 0, 0, 1])


def test_an_event_disabled_by_the_action_in_its_last_step_does_not_fire():
    c = _compile(TIMER)
    beliefs = _run(c, ["wait", "wait", "toggle"])
    assert _prob(c, beliefs[3], "fired", "yes") == 0.0
    assert _prob(c, beliefs[3], "gate", "off") == 1.0


def test_a_freshly_started_clock_is_in_its_first_phase():
    c = _compile(TIMER)
    m = c.marginals(c.pomdp.initial, clocks=True)
    assert m["timer_clock"]["0"] == pytest.approx(1.0)


RACE = """
model:
  variables:
    light: {values: [none, a, b]}
    bell: {values: [quiet, rung]}
  actions:
    wait: {}
  events:
    first:
      when: light == none
      after: 2 s
      set: {light: a}
      priority: PA
    second:
      when: light == none
      after: 2 s
      set: {light: b}
      priority: PB
    ring:
      when: bell == quiet
      after: 2 s
      set: {bell: rung}
"""


def test_simultaneous_events_apply_by_priority_and_the_first_disables_the_second():
    c = _compile(RACE.replace("PA", "2").replace("PB", "1"))
    b = _run(c, ["wait", "wait"])[2]
    assert _prob(c, b, "light", "a") == pytest.approx(1.0)
    c = _compile(RACE.replace("PA", "1").replace("PB", "2"))
    b = _run(c, ["wait", "wait"])[2]
    assert _prob(c, b, "light", "b") == pytest.approx(1.0)


def test_simultaneous_events_on_disjoint_variables_both_apply():
    c = _compile(RACE.replace("PA", "2").replace("PB", "1"))
    b = _run(c, ["wait", "wait"])[2]
    assert _prob(c, b, "bell", "rung") == pytest.approx(1.0)
    assert _prob(c, b, "light", "a") == pytest.approx(1.0)


def test_equal_priorities_fire_in_declaration_order():
    c = _compile(RACE.replace("PA", "0").replace("PB", "0"))
    b = _run(c, ["wait", "wait"])[2]
    assert _prob(c, b, "light", "a") == pytest.approx(1.0)


COIN = """
model:
  variables:
    heads: {values: ["no", "yes"]}
  actions:
    wait: {}
  events:
    flip:
      when: heads == no
      after: {dist: exponential, mean: 4 s}
      set: {heads: "yes"}
"""


def test_memoryless_compilation_fires_with_dt_over_mean_per_step():
    c = _compile(COIN, time_model="memoryless")
    b = _run(c, ["wait"])[1]
    assert _prob(c, b, "heads", "yes") == pytest.approx(0.25)
    assert c.pomdp.n_states == 2
    assert c.report["events"]["flip"]["phases"] == 1


def test_memoryless_step_scales_with_dt():
    c = _compile(COIN, time_model="memoryless", dt=2.0)
    b = _run(c, ["wait"])[1]
    assert _prob(c, b, "heads", "yes") == pytest.approx(0.5)


def test_phase_compilation_reports_phases_and_fit_error_per_event():
    c = _compile(TIMER)
    fit = c.report["events"]["timer"]
    assert fit["phases"] == 3
    assert fit["mean_error"] == pytest.approx(0.0)
    assert {"states", "actions", "observations", "seconds"} <= set(c.report)


TERMINAL = """
model:
  variables:
    door: {values: [open, closed]}
    robot: {values: [outside, inside]}
  actions:
    wait: {}
    move: {outcomes: [{p: 0.5, set: {robot: inside}}]}
  events:
    closes: {when: door == open, after: 2 s, set: {door: closed}}
  agents:
    npc: {kind: npc, goal: robot == inside, success: 10, failure: -10, rewards: [{action: move, reward: -1}]}
  terminal: door == closed
"""


def test_terminal_states_are_absorbing_with_zero_reward():
    c = _compile(TERMINAL)
    p = c.pomdp
    term = np.flatnonzero(c.states.terminal)
    assert term.size == 2
    for a in range(p.n_actions):
        T = p.T[a].toarray()
        for s in term:
            assert T[s, s] == 1.0
            assert p.R[a, s] == 0.0


def test_goal_reward_is_paid_on_entering_a_terminal_state():
    c = _compile(TERMINAL)
    p = c.pomdp
    # from the start: step 1 cannot close the door; the value of wait is 0
    s0 = int(np.flatnonzero(p.initial)[0])
    assert p.R[p.action_index("wait"), s0] == 0.0
    # one step before closing, outside: waiting fails for sure (-10); moving costs 1
    # and gets in with probability 1/2 (+10) or not (-10)
    b1 = _run(c, ["wait"])[1]
    s1 = int(np.flatnonzero(b1)[0])
    assert p.R[p.action_index("wait"), s1] == pytest.approx(-10.0)
    assert p.R[p.action_index("move"), s1] == pytest.approx(-1.0 + 0.5 * 10 - 0.5 * 10)


def test_no_clock_runs_in_a_terminal_state():
    c = _compile(TERMINAL)
    sc = c.states.state_clocks[c.states.terminal]
    assert (sc == -1).all()


def test_state_names_say_what_they_are():
    c = _compile(TERMINAL)
    assert "door=open,robot=outside,closes_clock=0" in c.pomdp.states
    assert "door=closed,robot=inside" in c.pomdp.states


def test_stationary_clock_starts_at_an_unknown_phase():
    text = TIMER.replace("      after: 3 s", "      after: 3 s\n      clock: stationary")
    c = _compile(text)
    m = c.marginals(c.pomdp.initial, clocks=True)["timer_clock"]
    assert [m["0"], m["1"], m["2"]] == pytest.approx([1 / 3, 1 / 3, 1 / 3])
