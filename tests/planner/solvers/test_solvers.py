"""The solvers reach the reference values of the shared models, and their bounds bracket them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.errors import ModelError, PlannerError
from planner.core.pomdp import POMDP
from planner.io.pomdp_reader import read_pomdp
from planner.solvers import SOLVERS, get_solver
from planner.solvers.mdp import value_iteration

#: The models shipped in the repository (models/README.md says where they come from).
SHARED = Path(__file__).resolve().parents[3] / "models"

#: Small shared models with their optimal values at the initial belief (discount 0.95),
#: from models/README.md.
REFERENCE = {
    "benchmarks/Tiger.pomdp": 19.37,
    "seed/teleporting-tiger-2.pomdp": 0.376,
    "seed/elevator-noise10.pomdp": 22.778,
    "seed/elevator-noise40.pomdp": 17.11,
}


def _rounding(ref: float) -> float:
    """Half a unit of the last digit a reference value is given to (19.37 -> 0.005)."""
    decimals = len(repr(ref).partition(".")[2])
    return 0.5 * 10.0**-decimals


SMALL = [
    "benchmarks/Tiger.pomdp",
    "seed/teleporting-tiger-2.pomdp",
    "seed/teleporting-tiger-6.pomdp",
    "seed/elevator-noise10.pomdp",
    "seed/elevator-noise20.pomdp",
    "seed/elevator-noise30.pomdp",
    "seed/elevator-noise40.pomdp",
]

#: Time limit for runs expected to converge long before it (they stop when they do);
#: generous so that a loaded machine does not fail them.
LONG = 120.0

_cache: dict[str, POMDP] = {}


def model(rel: str) -> POMDP:
    path = SHARED / rel
    if rel not in _cache:
        _cache[rel] = read_pomdp(path)
    return _cache[rel]


def tiger() -> POMDP:
    reset = np.full((2, 2), 0.5)
    return POMDP.create(
        states=("tiger-left", "tiger-right"),
        actions=("listen", "open-left", "open-right"),
        observations=("hear-left", "hear-right"),
        T=[np.eye(2), reset, reset],
        O=[np.array([[0.85, 0.15], [0.15, 0.85]]), reset, reset],
        R=np.array([[-1.0, -1.0], [-100.0, 10.0], [10.0, -100.0]]),
        discount=0.95,
    )


# ---------------------------------------------------------------- registry
def test_registry_has_every_documented_solver():
    assert set(SOLVERS) == {"vi", "qmdp", "fib", "pbvi", "perseus", "sarsop", "ip"}
    for name in SOLVERS:
        assert get_solver(name).name == name


def test_unknown_solver_error_names_it_and_lists_the_known_ones():
    with pytest.raises(PlannerError, match=r"unknown solver 'hsvi3'.*known: vi, qmdp, fib, pbvi, perseus, sarsop, ip"):
        get_solver("hsvi3")


def test_bad_solver_option_is_a_planner_error():
    with pytest.raises(PlannerError, match="bad option for solver 'sarsop'"):
        get_solver("sarsop", no_such_option=1)


# ---------------------------------------------------------------- reference values
def test_incremental_pruning_solves_tiger_to_19_37():
    # The warm start runs to Perseus' convergence (seeded, capped in stages, not seconds),
    # so the run is the same on a loaded machine: 14 exact backups.
    r = get_solver("ip", warm_iterations=300, max_iterations=40).solve(tiger(), time_limit=LONG, precision=1e-2)
    assert r.converged
    assert r.value_lower == pytest.approx(19.37, abs=0.01)
    assert r.value_lower <= r.value_upper < r.value_lower + 1e-2


def test_sarsop_brackets_tiger_value_within_precision():
    r = get_solver("sarsop").solve(tiger(), time_limit=LONG, precision=1e-2)
    assert r.converged
    assert r.value_lower <= 19.372 <= r.value_upper
    assert r.value_upper - r.value_lower < 1e-2


def test_sarsop_reaches_teleporting_tiger_2_value():
    r = get_solver("sarsop").solve(model("seed/teleporting-tiger-2.pomdp"), time_limit=LONG, precision=2e-3)
    assert r.converged
    assert r.value_lower == pytest.approx(0.376, abs=2e-3)
    assert r.value_lower <= 0.3763 <= r.value_upper


def test_sarsop_converges_on_elevator_noise10():
    r = get_solver("sarsop").solve(model("seed/elevator-noise10.pomdp"), time_limit=LONG, precision=1e-3)
    assert r.converged
    assert r.value_lower == pytest.approx(22.778, abs=1e-3)
    assert r.value_upper == pytest.approx(22.778, abs=2e-3)


def test_sarsop_trials_close_the_gap_on_rocksample_4_3():
    # Trials only (no timed stages), capped in trials: deterministic. With ties of the
    # lazy upper-bound evaluation broken towards an action whose children kept their
    # corner-only values, every trial from trial ~20 on walked to the same closed belief
    # and the gap stayed at 0.36 for 400 trials.
    from planner.generators.rocksample import rocksample

    m = rocksample(4, 3, rng=np.random.default_rng(0))
    r = get_solver("sarsop", stage_share=0, max_iterations=100).solve(m, time_limit=LONG, precision=1e-3)
    assert r.converged
    assert r.value_upper - r.value_lower < 1e-3
    assert r.value_lower == pytest.approx(19.237, abs=2e-3)


def test_perseus_reaches_elevator_noise40_value():
    r = get_solver("perseus").solve(model("seed/elevator-noise40.pomdp"), time_limit=LONG, precision=1e-3)
    assert r.value_lower == pytest.approx(17.11, abs=0.01)


@pytest.mark.parametrize("rel", sorted(REFERENCE))
def test_mdp_and_fib_upper_bounds_lie_above_the_optimum_and_fib_is_tighter(rel):
    m = model(rel)
    ref = REFERENCE[rel]
    qmdp = get_solver("qmdp").solve(m, time_limit=5)
    fib = get_solver("fib").solve(m, time_limit=5)
    assert qmdp.value_upper >= ref - 1e-3
    assert ref - 1e-3 <= fib.value_upper <= qmdp.value_upper + 1e-9
    assert fib.value_lower <= ref + 1e-3  # the blind-policy bound


@pytest.mark.parametrize("rel", sorted(REFERENCE))
def test_sarsop_bounds_bracket_the_optimum_at_any_time(rel):
    r = get_solver("sarsop").solve(model(rel), time_limit=0.5)
    ref = REFERENCE[rel]
    tol = _rounding(ref) + 1e-4  # the references are the READMEs' rounded figures (Tiger's optimum is 19.3713...)
    assert r.value_lower <= ref + tol
    assert r.value_upper >= ref - tol
    lows = [h[1] for h in r.history]
    assert lows == sorted(lows)  # the lower bound never falls


# ---------------------------------------------------------------- every solver, every small model
@pytest.mark.parametrize("name", sorted(SOLVERS))
@pytest.mark.parametrize("rel", SMALL)
def test_every_solver_runs_on_every_small_shared_model(name, rel):
    m = model(rel)
    r = get_solver(name).solve(m, time_limit=0.3, precision=1e-3)
    assert r.solver == name
    assert r.policy.alphas.shape[1] == m.n_states
    assert np.isfinite(r.value_lower)
    if r.value_upper is not None:
        assert r.value_lower <= r.value_upper + 1e-9
    a = r.policy.action(m.initial)
    assert 0 <= a < m.n_actions


def test_point_based_solvers_are_deterministic_for_a_seed():
    m = model("seed/teleporting-tiger-6.pomdp")
    for name in ("pbvi", "perseus", "sarsop"):
        # sarsop shares its time between trial kinds and Perseus stages by the clock;
        # without stages and with one kind of trial its schedule is deterministic.
        opts = {"seed": 3, "max_iterations": 5}
        if name == "sarsop":
            opts.update(stage_share=0.0, gap_fraction=0.5)
        r1 = get_solver(name, **opts).solve(m, time_limit=100, precision=1e-9)
        r2 = get_solver(name, **opts).solve(m, time_limit=100, precision=1e-9)
        assert r1.iterations == r2.iterations == 5
        assert r1.value_lower == r2.value_lower
        assert np.array_equal(r1.policy.alphas, r2.policy.alphas)


def test_progress_messages_report_bounds():
    seen: list[str] = []
    get_solver("sarsop").solve(tiger(), time_limit=5, precision=1e-2, progress=seen.append)
    assert seen and "lower" in seen[-1] and "upper" in seen[-1] and "vectors" in seen[-1]


# ---------------------------------------------------------------- undiscounted models
def chain(discount: float = 1.0) -> POMDP:
    """start -> middle -> done (absorbing, no reward); 'go' costs 1 and moves on with 0.5."""
    T = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]])
    stay = np.eye(3)
    return POMDP.create(
        states=("start", "middle", "done"),
        actions=("go", "wait"),
        observations=("o",),
        T=[T, stay],
        O=[np.ones((3, 1)), np.ones((3, 1))],
        R=np.array([[-1.0, -1.0, 0.0], [-3.0, -3.0, 0.0]]),
        discount=discount,
        initial=[1.0, 0.0, 0.0],
    )


def test_value_iteration_is_exact_on_an_undiscounted_absorbing_chain():
    V, Q = value_iteration(chain(), epsilon=1e-10)
    # two geometric(0.5) stages of cost 1 each: 2 expected steps each
    np.testing.assert_allclose(V, [-4.0, -2.0, 0.0], atol=1e-8)
    assert Q.shape == (2, 3)
    assert Q[1, 0] == pytest.approx(-3.0 + V[0], abs=1e-8)


def test_value_iteration_discount_override():
    V, _ = value_iteration(chain(0.5), discount=1.0, epsilon=1e-10)
    assert V[0] == pytest.approx(-4.0, abs=1e-8)


def test_value_iteration_that_cannot_converge_says_so():
    m = POMDP.create(("s",), ("a",), ("o",), [np.eye(1)], [np.ones((1, 1))], np.array([[1.0]]), 1.0)
    with pytest.raises(PlannerError, match="did not converge"):
        value_iteration(m, max_iter=100)


def test_point_based_solvers_reject_undiscounted_models():
    for name in ("fib", "pbvi", "perseus", "sarsop", "ip"):
        with pytest.raises(ModelError, match=f"solver '{name}' needs a discount below 1"):
            get_solver(name).solve(chain(), time_limit=1)


def test_vi_solves_an_undiscounted_model_with_mdp_value_as_upper_bound():
    r = get_solver("vi").solve(chain(), time_limit=5, precision=1e-9)
    assert r.value_upper == pytest.approx(-4.0, abs=1e-6)
    assert r.value_lower == float("-inf")


def test_exact_solver_refuses_large_models():
    m = model("seed/elevator-noise10.pomdp")
    big = POMDP.create(
        [f"s{i}" for i in range(50)], ("a",), ("o",), [np.eye(50)], [np.ones((50, 1))], np.zeros((1, 50)), 0.9
    )
    assert m.n_states < 50
    with pytest.raises(ModelError, match="tiny models: 50 states"):
        get_solver("ip").solve(big, time_limit=1)


def test_value_iteration_gives_the_elevators_fully_observable_optima():
    m = model("seed/elevator-noise10.pomdp")
    V, _ = value_iteration(m, discount=1.0, epsilon=1e-10)
    # door open, robot out, passenger in: intends to exit / to stay (models/README.md)
    assert V[m.state_index("DoRoPiPGx")] == pytest.approx(61.875, abs=1e-6)
    assert V[m.state_index("DoRoPiPGs")] == pytest.approx(85.0, abs=1e-6)
