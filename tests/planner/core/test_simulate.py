"""Monte Carlo evaluation agrees with exact policy values, is reproducible, and
runs a policy against a world model that differs from its own."""

import numpy as np
import pytest

from planner.core.errors import ModelError, ZeroProbabilityObservation
from planner.core.policy import AlphaVectorPolicy
from planner.core.pomdp import POMDP
from planner.core.simulate import absorbing_states, evaluate, exact_value, name_maps
from planner.solvers.mdp import value_iteration


def tiger(p: float = 0.85, order=(0, 1, 2)) -> POMDP:
    reset = np.full((2, 2), 0.5)
    actions = ("listen", "open-left", "open-right")
    T = [np.eye(2), reset, reset]
    O = [np.array([[p, 1 - p], [1 - p, p]]), np.full((2, 2), 0.5), np.full((2, 2), 0.5)]
    R = np.array([[-1.0, -1.0], [-100.0, 10.0], [10.0, -100.0]])
    idx = list(order)
    return POMDP.create(
        states=("tiger-left", "tiger-right"),
        actions=tuple(actions[i] for i in idx),
        observations=("tiger-left", "tiger-right"),
        T=[T[i] for i in idx],
        O=[O[i] for i in idx],
        R=R[idx],
        discount=0.95,
    )


def qmdp_policy(m: POMDP) -> AlphaVectorPolicy:
    _, Q = value_iteration(m)
    return AlphaVectorPolicy(Q, np.arange(m.n_actions), m.actions)


def constant_policy(m: POMDP, a: int) -> AlphaVectorPolicy:
    return AlphaVectorPolicy(np.zeros((1, m.n_states)), np.array([a]), m.actions)


def test_always_listening_in_tiger_is_worth_minus_twenty():
    m = tiger()
    assert exact_value(constant_policy(m, 0), m) == pytest.approx(-20.0)
    res = evaluate(constant_policy(m, 0), m, episodes=20, steps=400, seed=1)
    assert res.mean == pytest.approx(-20.0, abs=1e-6)


def test_simulated_qmdp_tiger_mean_lies_in_ci_of_its_exact_value():
    m = tiger()
    pol = qmdp_policy(m)
    exact = exact_value(pol, m)
    res = evaluate(pol, m, episodes=4000, steps=300, seed=7)
    assert res.ci95[0] <= exact <= res.ci95[1]
    assert res.n == 4000 and res.returns.shape == (4000,)


def test_exact_value_of_a_converged_policy_equals_its_alpha_value_at_the_start():
    # The blind policy "always listen" is represented exactly by one alpha vector.
    m = tiger()
    alpha = np.full((1, 2), -1.0 / (1 - 0.95))
    pol = AlphaVectorPolicy(alpha, np.array([0]), m.actions)
    assert exact_value(pol, m) == pytest.approx(pol.value(m.initial))


def test_same_seed_gives_identical_results_and_another_seed_differs():
    m = tiger()
    pol = qmdp_policy(m)
    a = evaluate(pol, m, episodes=200, steps=50, seed=3)
    b = evaluate(pol, m, episodes=200, steps=50, seed=3)
    c = evaluate(pol, m, episodes=200, steps=50, seed=4)
    assert np.array_equal(a.returns, b.returns) and a.mean == b.mean
    assert not np.array_equal(a.returns, c.returns)


def test_undiscounted_returns_sum_rewards():
    m = tiger()
    res = evaluate(constant_policy(m, 0), m, episodes=5, steps=30, seed=0, discounted=False)
    assert np.allclose(res.returns, -30.0)
    assert res.mean_steps == 30


def test_world_with_reordered_names_is_matched_by_name():
    m = tiger()
    world = tiger(order=(2, 0, 1))
    pol = qmdp_policy(m)
    exact = exact_value(pol, m)
    res = evaluate(pol, m, world=world, episodes=4000, steps=300, seed=11)
    assert res.ci95[0] <= exact <= res.ci95[1]


def test_world_with_other_action_names_is_rejected_naming_them():
    m = tiger()
    other = POMDP.create(m.states, ("listen", "open-left", "jump"), m.observations, m.T, m.O, m.R, 0.95)
    with pytest.raises(ModelError, match=r"only in the policy's model \['open-right'\], only in the world \['jump'\]"):
        evaluate(qmdp_policy(m), m, world=other, episodes=2, steps=2, seed=0)


def test_name_maps_reject_different_observation_names():
    m = tiger()
    other = POMDP.create(m.states, m.actions, ("growl-left", "tiger-right"), m.T, m.O, m.R, 0.95)
    with pytest.raises(ModelError, match="observations differ"):
        name_maps(m, other)


def lift() -> POMDP:
    """wait: door open -> closed w.p. .5 (reward 0); board: open -> inside (+10). closed/inside absorb."""
    T_wait = np.array([[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    T_board = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    O = np.ones((3, 1))
    R = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    return POMDP.create(
        ("open", "closed", "inside"),
        ("wait", "board"),
        ("o",),
        [T_wait, T_board],
        [O, O],
        R,
        1.0,
        initial=[1.0, 0.0, 0.0],
    )


def test_absorbing_states_are_zero_reward_self_loops_under_every_action():
    assert absorbing_states(lift()).tolist() == [False, True, True]


def test_episodes_stop_in_absorbing_states():
    m = lift()
    res = evaluate(constant_policy(m, 1), m, episodes=50, steps=500, seed=0, discounted=False)
    assert res.mean == 10.0 and res.mean_steps == 1.0 and res.absorbed == 50
    full = evaluate(constant_policy(m, 1), m, episodes=50, steps=500, seed=0, discounted=False, stop_at_absorbing=False)
    assert full.mean == 10.0 and full.mean_steps == 500


def test_undiscounted_exact_value_treats_absorbed_beliefs_as_terminal():
    m = lift()
    assert exact_value(constant_policy(m, 1), m) == pytest.approx(10.0)
    assert exact_value(constant_policy(m, 0), m) == pytest.approx(0.0)


def test_zero_probability_observation_from_the_world_raises_or_is_counted():
    # The policy's model says its sensor never reads "right"; the world's does.
    model = POMDP.create(
        ("x",), ("look",), ("left", "right"), [np.eye(1)], [np.array([[1.0, 0.0]])], np.zeros((1, 1)), 0.9
    )
    world = POMDP.create(
        ("y",), ("look",), ("left", "right"), [np.eye(1)], [np.array([[0.0, 1.0]])], np.ones((1, 1)), 0.9
    )
    pol = constant_policy(model, 0)
    with pytest.raises(ZeroProbabilityObservation):
        evaluate(pol, model, world=world, episodes=3, steps=2, seed=0)
    res = evaluate(pol, model, world=world, episodes=3, steps=2, seed=0, on_zero="keep")
    assert res.zero_probability_events == 6


def test_sampled_and_expected_rewards_agree_in_mean():
    m = tiger()
    pol = qmdp_policy(m)
    a = evaluate(pol, m, episodes=300, steps=20, seed=5, rewards="expected")
    b = evaluate(pol, m, episodes=300, steps=20, seed=5, rewards="sampled")
    assert np.array_equal(a.returns, b.returns)  # Tiger's rewards depend on (s, a) only


def test_non_positive_episode_count_is_rejected():
    m = tiger()
    with pytest.raises(ModelError, match="episodes"):
        evaluate(qmdp_policy(m), m, episodes=0, steps=10, seed=0)


def test_exact_value_in_a_world_equal_to_the_model_matches_the_belief_chain():
    m = tiger()
    pol = qmdp_policy(m)
    assert exact_value(pol, m, world=tiger(order=(1, 2, 0))) == pytest.approx(exact_value(pol, m), abs=1e-9)


def test_simulation_in_a_different_world_lies_in_ci_of_the_exact_value_there():
    # The policy believes its sensor is 85% right; the world's sensor is 70% right.
    m, w = tiger(0.85), tiger(0.70)
    pol = qmdp_policy(m)
    exact = exact_value(pol, m, world=w)
    assert exact < exact_value(pol, m)
    res = evaluate(pol, m, world=w, episodes=4000, steps=300, seed=13)
    assert res.ci95[0] <= exact <= res.ci95[1]


# ---------------------------------------------------------------------- comity simulate
def _cli_files(tmp_path):
    pytest.importorskip("planner.io.pomdp_reader")
    policy_file = pytest.importorskip("planner.io.policy_file")
    model = tmp_path / "tiger.pomdp"
    model.write_text(
        "discount: 0.95\nvalues: reward\nstates: tiger-left tiger-right\n"
        "actions: listen open-left open-right\nobservations: tiger-left tiger-right\n"
        "T: listen\nidentity\nT: open-left\nuniform\nT: open-right\nuniform\n"
        "O: listen\n0.85 0.15\n0.15 0.85\nO: open-left\nuniform\nO: open-right\nuniform\n"
        "R: listen : * : * : * -1\nR: open-left : tiger-left : * : * -100\n"
        "R: open-left : tiger-right : * : * 10\nR: open-right : tiger-left : * : * 10\n"
        "R: open-right : tiger-right : * : * -100\n"
    )
    alpha = tmp_path / "tiger.alpha"
    policy_file.write_alpha(qmdp_policy(tiger()), alpha)
    return model, alpha


def test_simulate_command_prints_json_with_mean_std_and_ci(tmp_path, capsys):
    import json

    from comity.cli import main

    model, alpha = _cli_files(tmp_path)
    argv = ["simulate", str(model), "--policy", str(alpha), "--episodes", "300", "--steps", "100"]
    assert main([*argv, "--seed", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 300 and out["steps"] == 100 and out["seed"] == 3 and out["discounted"] is True
    assert out["ci95"][0] <= out["mean"] <= out["ci95"][1] and out["std"] > 0
    direct = evaluate(qmdp_policy(tiger()), tiger(), episodes=300, steps=100, seed=3)
    assert out["mean"] == pytest.approx(direct.mean)


def test_simulate_command_rejects_a_missing_file_with_exit_2(tmp_path, capsys):
    from comity.cli import main

    model, alpha = _cli_files(tmp_path)
    assert main(["simulate", str(tmp_path / "nope.pomdp"), "--policy", str(alpha)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comity simulate: error:") and "nope.pomdp" in err


def test_simulate_command_rejects_a_policy_of_the_wrong_size(tmp_path, capsys):
    from comity.cli import main

    model, _ = _cli_files(tmp_path)
    from planner.io.policy_file import write_alpha

    wrong = tmp_path / "wrong.alpha"
    write_alpha(AlphaVectorPolicy(np.zeros((1, 3)), np.array([0])), wrong)
    assert main(["simulate", str(model), "--policy", str(wrong), "--episodes", "5"]) == 2
    assert "3 entries" in capsys.readouterr().err


def test_simulate_command_rejects_a_world_with_other_names(tmp_path, capsys):
    from comity.cli import main

    model, alpha = _cli_files(tmp_path)
    other = tmp_path / "other.pomdp"
    other.write_text(model.read_text().replace("open-right", "jump"))
    assert main(["simulate", str(model), "--policy", str(alpha), "--world", str(other), "--episodes", "5"]) == 2
    assert "jump" in capsys.readouterr().err


def test_converged_tiger_policy_is_worth_its_alpha_value_at_the_start():
    from planner.solvers import get_solver

    m = tiger()
    res = get_solver("sarsop").solve(m, time_limit=20, precision=1e-2)
    assert res.converged
    exact = exact_value(res.policy, m)
    assert exact == pytest.approx(res.policy.value(m.initial), abs=1e-2)
    assert exact == pytest.approx(19.37, abs=0.01)  # the benchmarks README's figure
    sim = evaluate(res.policy, m, episodes=2000, steps=200, seed=21)
    assert sim.ci95[0] <= exact <= sim.ci95[1]


def test_row_sampler_draws_columns_with_the_row_probabilities():
    import scipy.sparse as sp

    from planner.core.simulate import _RowSampler

    m = sp.csr_array(np.array([[0.1, 0.0, 0.6, 0.3], [0.0, 1.0, 0.0, 0.0], [0.25, 0.25, 0.25, 0.25]]))
    rng = np.random.default_rng(0)
    n = 200_000
    for row in range(3):
        draws = _RowSampler(m).sample(np.full(n, row), rng.random(n))
        freq = np.bincount(draws, minlength=4) / n
        assert np.allclose(freq, m.toarray()[row], atol=0.005)
        assert not np.any(freq[m.toarray()[row] == 0])


def test_simulate_command_runs_a_sarsop_policy_file(tmp_path, capsys):
    """A SARSOP .policy file (a fixture) runs as the same vectors written as .alpha do."""
    import json
    from pathlib import Path

    from comity.cli import main
    from planner.io.policy_file import read_sarsop_policy, write_alpha

    root = Path(__file__).resolve().parents[3]
    model = root / "models" / "benchmarks" / "Tiger.pomdp"
    xml = root / "tests" / "planner" / "io" / "fixtures" / "tiger.policy"
    alpha = tmp_path / "tiger.alpha"
    write_alpha(read_sarsop_policy(xml), alpha)
    runs = []
    for policy in (xml, alpha):
        argv = ["simulate", str(model), "--policy", str(policy), "--episodes", "200", "--steps", "50"]
        assert main([*argv, "--seed", "1", "--json", "--quiet"]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert runs[0]["mean"] == runs[1]["mean"]
    assert runs[0]["policy"].endswith("tiger.policy")
