"""The fast paths of the point-based solvers: start-up bounds that stop at a deadline and
stay bounds, the sparse helpers, the sawtooth's candidate search, and lower bounds that a
simulation of the policy does not contradict."""

from __future__ import annotations

import time

import numpy as np
import pytest
import scipy.sparse as sp

from planner.core.simulate import evaluate
from planner.generators.rocksample import rocksample
from planner.solvers import get_solver
from planner.solvers.bounds import Sawtooth, fib_q
from planner.solvers.mdp import blind_lower_bound
from planner.solvers.model import prepare
from planner.solvers.pbvi import _dedupe


@pytest.fixture(scope="module")
def rs33():
    return rocksample(3, 3, rng=np.random.default_rng(1))


def _exact_blind(m) -> np.ndarray:
    S = m.n_states
    out = []
    for a in range(m.n_actions):
        A = sp.identity(S, format="csc") - m.discount * sp.csc_matrix(m.T[a])
        out.append(sp.linalg.spsolve(A, m.R[a]))
    return np.vstack(out)


def test_blind_lower_bound_stopped_at_once_is_still_below_the_exact_vectors(rs33):
    exact = _exact_blind(rs33)
    early = blind_lower_bound(rs33, deadline=0.0)  # the past: stops after a few sweeps
    full = blind_lower_bound(rs33)
    assert np.all(early <= exact + 1e-9)
    assert np.all(full <= exact + 1e-9)
    assert np.max(exact - full) < 1e-6
    assert np.max(exact - early) > np.max(exact - full)


def test_fib_stopped_at_once_is_above_the_converged_bound_which_is_above_qmdp_free_of_error(rs33):
    prep = prepare(rs33)
    full = fib_q(prep, epsilon=1e-9)
    early = fib_q(prep, deadline=0.0)
    assert np.all(early >= full - 1e-9)
    # the converged FIB is the operator's fixed point
    one_more = fib_q(prep, epsilon=1e-9, max_iter=20_000)
    assert np.max(np.abs(one_more - full)) < 1e-6
    # and lies above the optimal value at b0 (the RockSample optimum is at least the blind one)
    assert full.max(axis=0) @ prep.initial >= blind_lower_bound(rs33).max(axis=0) @ prep.initial


def test_children_many_matches_the_children_of_each_belief(rs33):
    prep = prepare(rs33)
    rng = np.random.default_rng(0)
    B = rng.random((5, prep.S)) * (rng.random((5, prep.S)) < 0.3)
    B /= B.sum(axis=1, keepdims=True)
    for a in range(prep.A):
        many = prep.children_many(sp.csr_array(B), a).toarray()
        for n in range(5):
            one = prep.children(B[n]).toarray()[a * prep.Z : (a + 1) * prep.Z]
            np.testing.assert_allclose(many[n * prep.Z : (n + 1) * prep.Z], one, atol=1e-12)


def test_dedupe_keeps_the_first_of_equal_rows_in_order():
    a = np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0 + 1e-12], [5.0, 6.0], [3.0, 4.0]])
    acts = np.array([0, 1, 2, 3, 4])
    kids = np.arange(10).reshape(5, 2)
    rows, kept, kept_kids = _dedupe(a, acts, kids)
    assert kept.tolist() == [0, 1, 3]
    np.testing.assert_array_equal(rows, a[[0, 1, 3]])
    np.testing.assert_array_equal(kept_kids, kids[[0, 1, 3]])


def _sawtooth_brute(Vc, pts, vals, q):
    base = Vc @ q
    best = 0.0
    for b, v in zip(pts, vals, strict=True):
        supp = b > 0
        if supp.sum() == 1:
            continue  # a deterministic belief lowered its corner instead
        phi = np.min(q[supp] / b[supp])
        best = min(best, phi * min(0.0, v - Vc @ b))
    return base + best


@pytest.mark.parametrize(
    ("S", "dense_ratios"),
    [(12, True), (12, False), (400, False)],  # dense candidates with dense or gathered ratios; the index
)
def test_sawtooth_matches_the_formula(S, dense_ratios, monkeypatch):
    import planner.solvers.bounds as bounds

    if not dense_ratios:
        monkeypatch.setattr(bounds, "_CHUNK", 0)  # no pair set is small enough for dense ratio rows
    rng = np.random.default_rng(S)
    Vc = rng.random(S) * 10
    saw = Sawtooth(Vc, rebuild_every=8)
    pts, vals = [], []
    for _ in range(30):
        b = rng.random(S) * (rng.random(S) < 0.2)
        b[rng.integers(S)] += 0.5
        b /= b.sum()
        v = float(Vc @ b) - rng.random() * 3
        saw.add(b, v)
        pts.append(b)
        vals.append(v)
    Q = rng.random((6, S)) * (rng.random((6, S)) < 0.7)
    Q[0] = pts[3] * 2.0  # a scaled point: homogeneous
    got = saw.query(sp.csr_array(Q))
    want = [_sawtooth_brute(saw.Vc, pts, vals, q) for q in Q]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("S", [12, 400])
def test_pruned_sawtooth_drops_points_but_bounds_every_added_point_by_its_value(S):
    rng = np.random.default_rng(S + 1)
    Vc = rng.random(S) * 10
    full, pruned = Sawtooth(Vc, rebuild_every=8), Sawtooth(Vc, rebuild_every=8, prune=True)
    pts, vals = [], []
    base = rng.random(S) * (rng.random(S) < 0.3)
    base[0] = 1.0
    for i in range(60):
        b = base + 0.2 * rng.random(S) * (base > 0)  # one support: later points can dominate earlier ones
        b /= b.sum()
        v = float(Vc @ b) - 1.0 - 0.05 * i - rng.random()
        full.add(b, v)
        pruned.add(b, v)
        pts.append(b)
        vals.append(v)
    assert pruned.n_points < full.n_points == 60
    P = sp.csr_array(np.vstack(pts))
    at_points = pruned.query(P)
    assert np.all(at_points <= np.asarray(vals) + 1e-9)  # no added point lost its bound
    Q = sp.csr_array(rng.random((20, S)) * (base > 0))
    assert np.all(pruned.query(Q) >= full.query(Q) - 1e-9)  # a subset of points: never below the full set
    live, live_vals = pruned.points()
    assert live.shape[0] == pruned.n_points == live_vals.size


def test_sarsop_returns_within_its_time_limit_on_a_model_with_slow_start_up_bounds():
    m = rocksample(5, 5, rng=np.random.default_rng(0))
    start = time.perf_counter()
    r = get_solver("sarsop").solve(m, time_limit=0.5)
    took = time.perf_counter() - start
    assert r.seconds < 0.5 * 1.1 + 0.5  # loose: the machine is shared
    assert took < 0.5 * 1.1 + 1.0
    assert r.value_lower <= r.value_upper


@pytest.mark.parametrize("solver", ["sarsop", "perseus"])
def test_claimed_lower_bound_holds_when_the_policy_is_simulated(rs33, solver):
    r = get_solver(solver, seed=0).solve(rs33, time_limit=3.0)
    sim = evaluate(r.policy, rs33, episodes=300, steps=120, seed=1, rewards="expected")
    tail = rs33.discount**120 * np.abs(rs33.R).max() / (1 - rs33.discount)
    assert r.value_lower <= sim.mean + 3 * sim.stderr + tail


def test_backups_without_the_dense_observation_table_are_the_same(monkeypatch):
    from pathlib import Path

    import planner.solvers.model as model_mod
    from planner.io.pomdp_reader import read_pomdp
    from planner.solvers.backup import AlphaSet, backup_points
    from planner.solvers.model import prepare

    m = read_pomdp(Path(__file__).resolve().parents[3] / "models" / "benchmarks" / "Hallway.pomdp")
    dense = prepare(m)
    monkeypatch.setattr(model_mod, "DENSE_O_MAX", 0)
    sparse = prepare(m)
    assert dense.Od is not None and sparse.Od is None
    for a in range(m.n_actions):
        assert (dense.Mh[a] != sparse.Mh[a]).nnz == 0
    rng = np.random.default_rng(0)
    lower = AlphaSet(rng.random((7, m.n_states)), rng.integers(0, m.n_actions, 7))
    B = rng.random((25, m.n_states)) * (rng.random((25, m.n_states)) < 0.3)
    B[:, 0] += 0.1
    B /= B.sum(axis=1, keepdims=True)
    got, want = backup_points(sparse, B, lower), backup_points(dense, B, lower)
    for x, y in zip(got, want, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)


def test_upper_bounds_reused_on_the_way_up_save_queries_and_stay_bounds(rs33, monkeypatch):
    # trials only (no stages) and a trial cap: both runs do the same kind of work, deterministically
    calls = {"n": 0}
    query = Sawtooth.query_raw

    def counted(self, *args):
        calls["n"] += 1
        return query(self, *args)

    monkeypatch.setattr(Sawtooth, "query_raw", counted)
    results, queries = {}, {}
    for reuse in (False, True):
        calls["n"] = 0
        solver = get_solver("sarsop", reuse_upper=reuse, stage_share=0.0, max_iterations=40)
        results[reuse] = solver.solve(rs33, time_limit=120, precision=1e-6)
        queries[reuse] = calls["n"]
    assert queries[True] < 0.9 * queries[False]
    exact = get_solver("sarsop", stage_share=0.0).solve(rs33, time_limit=120, precision=1e-4)
    assert exact.converged
    optimum = exact.value_lower
    for r in results.values():
        assert r.value_lower <= optimum + 1e-4 and r.value_upper >= optimum - 1e-4
