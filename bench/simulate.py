"""Benchmark: belief updates and Monte Carlo evaluation.

    .venv/bin/python bench/simulate.py [--quick]

Prints two tables:

1. belief update time per decision versus model size (random sparse models,
   8 successors per state, 2 possible observations per state, 5 actions, 20
   observations): one update at a time and per belief in a batch of 1000
   (best of 5 repeats);
2. the evaluation of a QMDP policy on Tag (``TagAvoid.pomdp``, 870 states),
   1000 episodes x 500 steps (goal: under 30 s).
"""

from __future__ import annotations

import os

# One BLAS thread: the (episodes x states) @ (states x vectors) products are small and
# OpenBLAS threads thrash on a shared 2-core machine (10x slower under load).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from planner.core.belief import BeliefUpdater
from planner.core.pomdp import POMDP
from planner.core.simulate import evaluate

__all__ = ["random_sparse_model", "main"]

TAG = str(Path(__file__).resolve().parents[1] / "models" / "benchmarks" / "TagAvoid.pomdp")
#: Timings are the best of this many repeats.
REPEATS = 5


def random_sparse_model(S: int, A: int = 5, Z: int = 20, k: int = 8, seed: int = 0) -> POMDP:
    """A random model with ``k`` successors per state and 2 observations per state."""
    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(S), k)
    T, O = [], []
    for _ in range(A):
        t = sp.csr_array((rng.random(S * k), (rows, rng.integers(0, S, S * k))), shape=(S, S))
        T.append(sp.csr_array(t.multiply(1.0 / t.sum(axis=1)[:, None])))
        r2 = np.repeat(np.arange(S), 2)
        o = sp.csr_array((rng.random(S * 2), (r2, rng.integers(0, Z, S * 2))), shape=(S, Z))
        O.append(sp.csr_array(o.multiply(1.0 / o.sum(axis=1)[:, None])))
    return POMDP.create(
        [f"s{i}" for i in range(S)],
        [f"a{i}" for i in range(A)],
        [f"o{i}" for i in range(Z)],
        T,
        O,
        np.zeros((A, S)),
        0.95,
    )


def bench_updates(sizes: list[int], reps: int) -> None:
    print("belief update time per decision")
    print(f"{'states':>8} {'nnz(T[a])':>10} {'single (us)':>12} {'batch 1000 (us/belief)':>24}")
    for S in sizes:
        m = random_sparse_model(S)
        upd = BeliefUpdater(m)
        rng = np.random.default_rng(1)
        b = rng.dirichlet(np.ones(S))
        pairs = []
        for _ in range(reps):
            a = int(rng.integers(m.n_actions))
            p = upd.observation_probabilities(b, a)
            pairs.append((a, int(rng.choice(m.n_observations, p=p / p.sum()))))
        for a, o in pairs:  # warm the per-(a, o) cache
            upd.update(b, a, o)
        single = float("inf")
        for _ in range(REPEATS):  # best of REPEATS: the machine is shared
            t0 = time.perf_counter()
            for a, o in pairs:
                upd.update(b, a, o)
            single = min(single, (time.perf_counter() - t0) / reps * 1e6)
        N = 1000
        B = np.tile(b, (N, 1))
        acts = rng.integers(0, m.n_actions, N)
        P = upd.observation_probabilities(B, acts)
        obs = np.array([rng.choice(m.n_observations, p=P[i] / P[i].sum()) for i in range(N)])
        batch = float("inf")
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            upd.update_batch(B, acts, obs)
            batch = min(batch, (time.perf_counter() - t0) / N * 1e6)
        print(f"{S:>8} {m.T[0].nnz:>10} {single:>12.1f} {batch:>24.2f}")


def bench_tag(episodes: int, steps: int) -> None:
    from planner.io.pomdp_reader import read_pomdp
    from planner.solvers import get_solver

    m = read_pomdp(TAG)
    t0 = time.perf_counter()
    pol = get_solver("qmdp").solve(m, time_limit=60).policy
    t_solve = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = evaluate(pol, m, episodes=episodes, steps=steps, seed=0)
    t_sim = time.perf_counter() - t0
    print()
    print(f"Tag ({m.n_states} states), QMDP policy ({len(pol)} vectors, solved in {t_solve:.1f} s)")
    print(f"{'episodes':>8} {'steps':>6} {'seconds':>8} {'mean':>8} {'std':>7} {'ci95':>18} {'mean steps':>10}")
    ci = f"[{res.ci95[0]:.2f}, {res.ci95[1]:.2f}]"
    print(f"{episodes:>8} {steps:>6} {t_sim:>8.1f} {res.mean:>8.3f} {res.std:>7.3f} {ci:>18} {res.mean_steps:>10.1f}")
    print(f"goal: under 30 s -> {'met' if t_sim < 30 else 'MISSED'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes and fewer episodes")
    args = ap.parse_args()
    sizes = [100, 1000, 10_000] if args.quick else [100, 1000, 10_000, 30_000, 100_000]
    bench_updates(sizes, reps=200 if args.quick else 1000)
    bench_tag(100 if args.quick else 1000, 500)


if __name__ == "__main__":
    main()
