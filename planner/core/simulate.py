"""Policy evaluation: vectorised Monte Carlo simulation and exact values.

:func:`evaluate` runs ``N`` episodes at once. Each step, every live episode's
policy picks an action from its belief, the *world* samples the next state and the
observation (inverse-CDF sampling over the rows of the sparse ``T`` and ``O``), the
reward is accrued, and the beliefs are filtered in one batched update.

The world may be a different model from the one the policy plans in, as long as
both name the same actions and observations (their order may differ; states may
differ altogether). The policy then tracks its belief in its own model while the
world runs the other: this is how a time-blind policy is tested against the timed
dynamics it ignores.

:func:`exact_value` computes the value of a belief-based policy exactly when the
beliefs it reaches from the start are finitely many: it enumerates them and solves
the linear system of the Markov chain the policy induces on them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from planner.core.belief import BeliefUpdater, OnZero
from planner.core.errors import ModelError, PlannerError
from planner.core.interfaces import Policy, Progress
from planner.core.pomdp import POMDP

__all__ = ["EvaluationResult", "absorbing_states", "evaluate", "exact_value", "name_maps"]

#: A self-loop probability at least this close to 1 counts as a self-loop.
_ABSORB_TOL = 1e-12


@dataclass(frozen=True, slots=True)
class EvaluationResult:
    """What a Monte Carlo evaluation measured.

    Attributes:
        mean: the average return per episode.
        std: the sample standard deviation of the returns (``ddof=1``).
        ci95: ``(low, high)``, the normal-approximation 95% confidence interval of the mean.
        n: the number of episodes.
        returns: ``(n,)`` the return of each episode.
        mean_steps: the average number of decisions per episode.
        steps: the step limit per episode.
        seed: the seed of the random generator.
        discounted: whether returns were discounted (by the world's discount).
        absorbed: how many episodes ended in an absorbing state before the step limit.
        zero_probability_events: how many belief updates saw an observation the
            policy's model deems impossible (only with ``on_zero`` other than ``"raise"``).
    """

    mean: float
    std: float
    ci95: tuple[float, float]
    n: int
    returns: np.ndarray
    mean_steps: float
    steps: int
    seed: int
    discounted: bool
    absorbed: int = 0
    zero_probability_events: int = 0

    @property
    def stderr(self) -> float:
        """The standard error of the mean."""
        return self.std / np.sqrt(self.n) if self.n else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (without the per-episode returns)."""
        return {
            "episodes": self.n,
            "steps": self.steps,
            "seed": self.seed,
            "discounted": self.discounted,
            "mean": self.mean,
            "std": self.std,
            "ci95": [self.ci95[0], self.ci95[1]],
            "mean_steps": self.mean_steps,
            "absorbed": self.absorbed,
            "zero_probability_events": self.zero_probability_events,
        }


class _RowSampler:
    """Inverse-CDF sampling of a column from chosen rows of a CSR stochastic matrix.

    Row ``r``'s normalised cumulative sums are stored offset by ``r``, so one global
    ``searchsorted`` serves every row at once.
    """

    def __init__(self, m: sp.csr_array) -> None:
        m = sp.csr_array(m)
        m.sort_indices()
        n_rows = m.shape[0]
        counts = np.diff(m.indptr)
        row_of = np.repeat(np.arange(n_rows), counts)
        cs = np.cumsum(m.data)
        start = np.concatenate(([0.0], cs))[m.indptr[:-1]]
        local = cs - start[row_of]
        totals = np.zeros(n_rows)
        nonempty = counts > 0
        totals[nonempty] = local[m.indptr[1:][nonempty] - 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            norm = local / totals[row_of]
        self._keys = row_of + norm
        self._lo = m.indptr[:-1]
        self._hi = m.indptr[1:] - 1
        self._cols = m.indices
        self._empty = ~nonempty

    def sample(self, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
        if self._empty[rows].any():
            raise PlannerError(f"cannot sample from an empty row {int(rows[self._empty[rows]][0])}")
        k = np.searchsorted(self._keys, rows + u, side="right")
        k = np.clip(k, self._lo[rows], self._hi[rows])
        return self._cols[k]


#: Beliefs handed to ``policy.actions`` at once (bounds the (rows, vectors) temporary).
_ACTION_CHUNK = 2048


def _policy_actions(policy: Policy, beliefs: np.ndarray) -> np.ndarray:
    n = beliefs.shape[0]
    if n <= _ACTION_CHUNK:
        return np.asarray(policy.actions(beliefs), dtype=np.int64)
    out = np.empty(n, dtype=np.int64)
    for lo in range(0, n, _ACTION_CHUNK):
        out[lo : lo + _ACTION_CHUNK] = policy.actions(beliefs[lo : lo + _ACTION_CHUNK])
    return out


def absorbing_states(model: POMDP) -> np.ndarray:
    """Mask of absorbing states: a probability-1 self-loop and zero reward under every action.

    Args:
        model: the model.

    Returns:
        Boolean array ``(S,)``.
    """
    mask = np.ones(model.n_states, dtype=bool)
    for a in range(model.n_actions):
        mask &= np.abs(model.T[a].diagonal() - 1.0) <= _ABSORB_TOL
        mask &= model.R[a] == 0.0
    return mask


def name_maps(model: POMDP, world: POMDP) -> tuple[np.ndarray, np.ndarray]:
    """Index maps between a policy's model and the world it is run in.

    Args:
        model: the model the policy plans in.
        world: the model that generates states, observations and rewards.

    Returns:
        ``(action_to_world, observation_to_model)``: ``action_to_world[a]`` is the world's
        index of the model's action ``a``; ``observation_to_model[o]`` is the model's index
        of the world's observation ``o``.

    Raises:
        ModelError: if the two models do not name the same actions, or the same
            observations; the message lists the names found in only one of them.
    """
    problems = []
    for kind, mine, theirs in (
        ("actions", model.actions, world.actions),
        ("observations", model.observations, world.observations),
    ):
        if set(mine) != set(theirs):
            only_m = sorted(set(mine) - set(theirs))
            only_w = sorted(set(theirs) - set(mine))
            problems.append(f"{kind} differ: only in the policy's model {only_m}, only in the world {only_w}")
    if problems:
        raise ModelError("the world and the policy's model must use the same names; " + "; ".join(problems))
    a2w = np.array([world.actions.index(n) for n in model.actions], dtype=np.int64)
    o2m = np.array([model.observations.index(n) for n in world.observations], dtype=np.int64)
    return a2w, o2m


def evaluate(
    policy: Policy,
    model: POMDP,
    *,
    world: POMDP | None = None,
    episodes: int,
    steps: int,
    seed: int,
    discounted: bool = True,
    stop_at_absorbing: bool = True,
    rewards: Literal["sampled", "expected"] = "sampled",
    on_zero: OnZero = "raise",
    progress: Progress | None = None,
) -> EvaluationResult:
    """Monte Carlo evaluation of a policy, all episodes stepping together.

    Args:
        policy: picks actions from beliefs over ``model``'s states (``policy.actions``).
        model: the model the policy tracks its belief in (its ``initial`` is the start).
        world: the model that generates states, observations and rewards; ``None``
            means ``model``. It must name the same actions and observations.
        episodes: the number of episodes ``N`` (at least 1).
        steps: the step limit per episode (at least 1).
        seed: seeds the ``numpy.random.Generator``; the same seed gives the same result.
        discounted: discount rewards by the world's discount (``gamma**t`` at step ``t``);
            otherwise sum them.
        stop_at_absorbing: end an episode when the world enters an absorbing state
            (see :func:`absorbing_states`); later steps would add nothing.
        rewards: ``"sampled"`` uses ``r(s, a, s', o)`` of the world's ``R_detail`` when it
            has one (the realised reward); ``"expected"`` always uses ``R[a, s]``. The mean
            is the same; the spread differs.
        on_zero: what the policy's belief does when the world produces an observation
            its model deems impossible (see :mod:`planner.core.belief`).
        progress: called with a message about every tenth of the steps.

    Returns:
        An :class:`EvaluationResult`.

    Raises:
        ModelError: if ``episodes`` or ``steps`` is not positive, the world and model
            disagree on action or observation names, the policy's vectors do not fit
            the model's states, or ``rewards``/``on_zero`` is unknown.
        ZeroProbabilityObservation: if ``on_zero="raise"`` and the world produced an
            observation the policy's model deems impossible.
    """
    if episodes < 1 or steps < 1:
        raise ModelError(f"episodes and steps must be positive, got episodes={episodes}, steps={steps}")
    if rewards not in ("sampled", "expected"):
        raise ModelError(f"rewards must be 'sampled' or 'expected', got {rewards!r}")
    world = model if world is None else world
    a2w, o2m = name_maps(model, world)
    updater = BeliefUpdater(model, on_zero=on_zero)
    rng = np.random.default_rng(seed)
    n = int(episodes)
    Zw = world.n_observations
    t_samplers = [_RowSampler(t) for t in world.T]
    o_samplers = [_RowSampler(o) for o in world.O]
    r_detail = world.R_detail if rewards == "sampled" else None
    absorbing = absorbing_states(world) if stop_at_absorbing else np.zeros(world.n_states, dtype=bool)
    gamma = world.discount if discounted else 1.0

    start = _RowSampler(sp.csr_array(world.initial.reshape(1, -1)))
    state = start.sample(np.zeros(n, dtype=np.int64), rng.random(n))
    beliefs = np.tile(model.initial, (n, 1))
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    active = np.ones(n, dtype=bool)
    absorbed = np.zeros(n, dtype=bool)
    zero_events = 0
    factor = 1.0
    report_every = max(1, steps // 10)
    for t in range(steps):
        if stop_at_absorbing:
            done = active & absorbing[state]
            absorbed |= done
            active &= ~done
        live = np.flatnonzero(active)
        if live.size == 0:
            break
        everyone = live.size == n
        live_beliefs = beliefs if everyone else beliefs[live]
        a_model = _policy_actions(policy, live_beliefs)
        a_world = a2w[a_model]
        s = state[live]
        u_s = rng.random(live.size)
        u_o = rng.random(live.size)
        s2 = np.empty_like(s)
        obs = np.empty_like(s)
        r = np.empty(live.size)
        for a in np.unique(a_world):
            g = np.flatnonzero(a_world == a)
            s2[g] = t_samplers[a].sample(s[g], u_s[g])
            obs[g] = o_samplers[a].sample(s2[g], u_o[g])
            if r_detail is not None:
                r[g] = r_detail[a][s[g], s2[g] * Zw + obs[g]]
            else:
                r[g] = world.R[a, s[g]]
        returns[live] += factor * r
        lengths[live] += 1
        upd = updater.update_batch_flagged(live_beliefs, a_model, o2m[obs])
        if everyone:
            beliefs = upd.beliefs
        else:
            beliefs[live] = upd.beliefs
        zero_events += int(upd.zero_rows.sum())
        state[live] = s2
        factor *= gamma
        if progress is not None and (t + 1) % report_every == 0:
            progress(f"simulate: step {t + 1}/{steps}, {live.size} of {n} episodes running")
    if stop_at_absorbing:
        absorbed |= active & absorbing[state]

    mean = float(returns.mean())
    std = float(returns.std(ddof=1)) if n > 1 else 0.0
    half = 1.96 * std / np.sqrt(n)
    return EvaluationResult(
        mean=mean,
        std=std,
        ci95=(mean - half, mean + half),
        n=n,
        returns=returns,
        mean_steps=float(lengths.mean()),
        steps=int(steps),
        seed=int(seed),
        discounted=bool(discounted),
        absorbed=int(absorbed.sum()),
        zero_probability_events=zero_events,
    )


def exact_value(
    policy: Policy,
    model: POMDP,
    *,
    world: POMDP | None = None,
    belief: np.ndarray | None = None,
    discount: float | None = None,
    max_beliefs: int = 100_000,
    decimals: int = 10,
    terminal_mass: float = 1e-7,
) -> float:
    """The exact expected return of a belief-based policy from a belief.

    Enumerates the beliefs the policy reaches (merging beliefs equal to ``decimals``
    places), builds the Markov chain it induces on them, and solves
    ``(I - gamma P) V = r``. With ``gamma = 1`` a belief whose mass outside absorbing
    states is at most ``terminal_mass`` is terminal (value 0), which cuts off the
    tail of a chain that is absorbed only in the limit.

    With a ``world`` that differs from ``model`` the chain runs on pairs (world state,
    policy belief) instead, matching names as :func:`evaluate` does; ``belief`` and
    ``terminal_mass`` then do not apply (a pair is terminal, undiscounted, when its world
    state is absorbing) and ``max_beliefs`` bounds the number of pairs.

    Args:
        policy: the policy (``policy.action(belief)``).
        model: the model the policy tracks its belief in.
        world: the model that generates states, observations and rewards (default ``model``).
        belief: the start, default ``model.initial``.
        discount: default the model's discount.
        max_beliefs: give up beyond this many reachable beliefs.
        decimals: rounding used to recognise a belief seen before.
        terminal_mass: undiscounted only: the non-absorbing mass below which a belief
            counts as absorbed.

    Returns:
        The value at the start belief.

    Raises:
        PlannerError: if more than ``max_beliefs`` beliefs are reachable, or (undiscounted)
            the chain does not end in absorbing states so the value is not finite.
    """
    if world is not None and world is not model:
        g = world.discount if discount is None else float(discount)
        return _exact_value_in_world(policy, model, world, g, max_beliefs, decimals)
    gamma = model.discount if discount is None else float(discount)
    upd = BeliefUpdater(model)
    absorbing = absorbing_states(model)
    b0 = model.initial if belief is None else np.asarray(belief, dtype=np.float64)
    index: dict[bytes, int] = {}
    beliefs: list[np.ndarray] = []

    def intern(b: np.ndarray) -> int:
        key = np.round(b, decimals).tobytes()
        j = index.get(key)
        if j is None:
            if len(beliefs) >= max_beliefs:
                raise PlannerError(f"the policy reaches more than {max_beliefs} beliefs; no exact value")
            j = len(beliefs)
            index[key] = j
            beliefs.append(b)
        return j

    intern(b0)
    rows: list[int] = []
    cols: list[int] = []
    probs: list[float] = []
    reward: list[float] = []
    i = 0
    while i < len(beliefs):
        b = beliefs[i]
        if gamma >= 1.0 and b[~absorbing].sum() <= terminal_mass:
            reward.append(0.0)
            i += 1
            continue
        a = policy.action(b)
        reward.append(float(b @ model.R[a]))
        p = upd.observation_probabilities(b, a)
        for o in np.flatnonzero(p > 1e-14):
            j = intern(upd.update(b, a, int(o)))
            rows.append(i)
            cols.append(j)
            probs.append(float(p[o]))
        i += 1
    n = len(beliefs)
    P = sp.csr_array((probs, (rows, cols)), shape=(n, n))
    A = sp.identity(n, format="csc") - gamma * sp.csc_array(P)
    with np.errstate(all="ignore"):
        V = spla.spsolve(A, np.asarray(reward))
    V = np.atleast_1d(V)
    if not np.all(np.isfinite(V)):
        raise PlannerError("the policy's value is not finite (undiscounted and never absorbed?)")
    return float(V[0])


def _exact_value_in_world(
    policy: Policy, model: POMDP, world: POMDP, gamma: float, max_nodes: int, decimals: int
) -> float:
    a2w, o2m = name_maps(model, world)
    upd = BeliefUpdater(model)
    absorbing = absorbing_states(world)
    T = [t.tocsr() for t in world.T]
    O = [o.tocsr() for o in world.O]
    bkeys: dict[bytes, int] = {}
    beliefs: list[np.ndarray] = []
    acts: list[int] = []
    nodes: dict[tuple[int, int], int] = {}
    order: list[tuple[int, int]] = []
    succ: dict[tuple[int, int, int], int] = {}  # (belief, model action, model obs) -> belief

    def belief_id(b: np.ndarray) -> int:
        key = np.round(b, decimals).tobytes()
        j = bkeys.get(key)
        if j is None:
            j = len(beliefs)
            bkeys[key] = j
            beliefs.append(b)
            acts.append(int(policy.action(b)))
        return j

    def node(s: int, j: int) -> int:
        k = nodes.get((s, j))
        if k is None:
            if len(order) >= max_nodes:
                raise PlannerError(f"the policy reaches more than {max_nodes} (state, belief) pairs; no exact value")
            k = len(order)
            nodes[(s, j)] = k
            order.append((s, j))
        return k

    j0 = belief_id(model.initial)
    starts = {node(int(s), j0): float(p) for s, p in enumerate(world.initial) if p > 0}
    rows: list[int] = []
    cols: list[int] = []
    probs: list[float] = []
    reward: list[float] = []
    i = 0
    while i < len(order):
        s, j = order[i]
        if gamma >= 1.0 and absorbing[s]:
            reward.append(0.0)
            i += 1
            continue
        am = acts[j]
        aw = int(a2w[am])
        reward.append(float(world.R[aw, s]))
        t = T[aw]
        for s2, pt in zip(t.indices[t.indptr[s] : t.indptr[s + 1]], t.data[t.indptr[s] : t.indptr[s + 1]], strict=True):
            o_row = O[aw]
            lo, hi = o_row.indptr[s2], o_row.indptr[s2 + 1]
            for o, po in zip(o_row.indices[lo:hi], o_row.data[lo:hi], strict=True):
                om = int(o2m[o])
                key = (j, am, om)
                j2 = succ.get(key)
                if j2 is None:
                    j2 = belief_id(upd.update(beliefs[j], am, om))
                    succ[key] = j2
                rows.append(i)
                cols.append(node(int(s2), j2))
                probs.append(float(pt * po))
        i += 1
    n = len(order)
    P = sp.csr_array((probs, (rows, cols)), shape=(n, n))
    A = sp.identity(n, format="csc") - gamma * sp.csc_array(P)
    with np.errstate(all="ignore"):
        V = np.atleast_1d(spla.spsolve(A, np.asarray(reward)))
    if not np.all(np.isfinite(V)):
        raise PlannerError("the policy's value is not finite (undiscounted and never absorbed?)")
    return float(sum(p * V[k] for k, p in starts.items()))
