"""Compile a POGSMDP model into a POMDP at a time step ``dt``.

One model, three compilations (DESIGN.md, "Time"):

* ``time_model="phase", intent="hidden"`` — the POGSMDP: every event's delay becomes a
  discrete phase-type chain for the step (:func:`planner.timing.ph_fit.fit_dph`; exact
  for a deterministic timer; a delay that is already phase-type, a mixture of exponentials and Erlangs,
  is its own chain observed every ``dt``, exact at every step), and the chain's phase is
  part of the state;
* ``time_model="memoryless"`` — the plain POMDP of the seed's section 5.4: every event
  fires with a fixed probability per step (a geometric delay with the same mean,
  ``dt / mean``, unless the event declares its own, see
  :class:`planner.pogsmdp.model.Memoryless`); no clock in the state;
* ``intent="observable"`` — the observation also carries the values of the hidden
  variables (the MDP of the seed's comparison; ``intent="full"`` observes the whole
  state, clocks included).

``time_model="cph"`` fits a continuous phase-type distribution by moment matching and
uniformizes it at ``dt`` (:func:`planner.timing.ph_cph.fit_cph`).

The reward is the same in all of them. The state space is what is reachable from
the initial belief (:mod:`planner.pogsmdp.reach`); ``docs/compilation.md`` states
exactly what happens inside one step.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from planner.core.errors import ModelError
from planner.core.pomdp import POMDP
from planner.pogsmdp.expr import evaluate
from planner.pogsmdp.model import Event, POGSMDPModel
from planner.pogsmdp.reach import EPS, Chain, Reachable, prepare, reachable
from planner.timing.delays import Mixture
from planner.timing.ph_cph import fit_cph
from planner.timing.ph_fit import fit_dph, memoryless
from planner.timing.phase_type import DiscretePH

__all__ = [
    "Compiled",
    "INTENTS",
    "Intent",
    "StateSpace",
    "TIME_MODELS",
    "TimeModel",
    "agent_rewards",
    "compile_model",
    "event_chain",
    "observation_model",
]

TimeModel = Literal["phase", "memoryless", "cph"]
Intent = Literal["hidden", "observable", "full"]
TIME_MODELS: tuple[TimeModel, ...] = ("phase", "memoryless", "cph")
INTENTS: tuple[Intent, ...] = ("hidden", "observable", "full")


@dataclass(frozen=True, slots=True, eq=False)
class StateSpace:
    """What each compiled state stands for, and the options the model was compiled with.

    Attributes:
        variables: the model's variable names, in order.
        values: each variable's value names.
        hidden: the names of the hidden variables.
        state_values: ``(S, V)`` int64: each state's value index of each variable.
        clocks: the event names, one clock each.
        state_clocks: ``(S, E)`` int64: each state's clock phase per event (``-1``: not running).
        terminal: ``(S,)`` bool: the terminal states.
        time_model: how delays were compiled.
        intent: what the observations reveal.
        dt: the time step in seconds.
    """

    variables: tuple[str, ...]
    values: tuple[tuple[str, ...], ...]
    hidden: tuple[str, ...]
    state_values: np.ndarray
    clocks: tuple[str, ...]
    state_clocks: np.ndarray
    terminal: np.ndarray
    time_model: TimeModel
    intent: Intent
    dt: float

    @property
    def n_states(self) -> int:
        """The number of states ``S``."""
        return int(self.state_values.shape[0])

    def variable_index(self, name: str) -> int:
        """The column of variable ``name`` in :attr:`state_values`.

        Raises:
            ModelError: if the model has no variable ``name``.
        """
        try:
            return self.variables.index(name)
        except ValueError:
            raise ModelError(
                f"the compiled model has no variable {name!r} (it has {', '.join(self.variables)})"
            ) from None

    def states_where(self, name: str, value: str) -> np.ndarray:
        """``(S,)`` bool: the states in which variable ``name`` has value ``value``.

        Raises:
            ModelError: if the model has no such variable or the variable no such value.
        """
        v = self.variable_index(name)
        if value not in self.values[v]:
            raise ModelError(f"variable {name!r} has no value {value!r} (it has {', '.join(self.values[v])})")
        return np.asarray(self.state_values[:, v] == self.values[v].index(value))


@dataclass(frozen=True, slots=True, eq=False)
class Compiled:
    """A compiled model: what :func:`compile_model` returns.

    Attributes:
        pomdp: the POMDP (its ``meta`` only carries provenance: ``source`` and ``model``).
        states: what each state of ``pomdp`` stands for (:class:`StateSpace`).
        report: JSON-ready: ``states``, ``actions``, ``observations``, ``seconds``, ``dt``,
            ``time_model``, ``intent``, ``transitions`` (non-zeros), and ``events``:
            per event its fit report (method, phases, mean error, KS distance...).
        agent_rewards: per agent, its own ``(A, S)`` expected reward (before weights).
        model: the model compiled.
    """

    pomdp: POMDP
    states: StateSpace
    report: dict[str, Any]
    agent_rewards: Mapping[str, np.ndarray] = field(default_factory=dict)
    model: POGSMDPModel | None = None

    def marginals(self, belief: np.ndarray, *, clocks: bool = False) -> dict[str, dict[str, float]]:
        """A belief over compiled states as marginals over the model's variables.

        Args:
            belief: ``(S,)`` probabilities.
            clocks: also give each event clock's phase (``off`` when not running).

        Returns:
            ``{variable: {value: probability}}``.

        Raises:
            ModelError: if ``belief`` does not have one entry per state.
        """
        b = np.asarray(belief, dtype=np.float64).reshape(-1)
        st = self.states
        sv = st.state_values
        if b.shape[0] != sv.shape[0]:
            raise ModelError(f"belief has {b.shape[0]} entries, the model {sv.shape[0]} states")
        out: dict[str, dict[str, float]] = {}
        for v, (name, values) in enumerate(zip(st.variables, st.values, strict=True)):
            m = np.bincount(sv[:, v], weights=b, minlength=len(values))
            out[name] = {val: float(m[i]) for i, val in enumerate(values)}
        if clocks:
            sc = st.state_clocks
            for e, name in enumerate(st.clocks):
                k = int(sc[:, e].max()) + 1 if sc.shape[0] else 0
                m = np.bincount(sc[:, e] + 1, weights=b, minlength=k + 1)
                d = {"off": float(m[0])}
                d.update({str(i): float(m[i + 1]) for i in range(k)})
                out[f"{name}_clock"] = d
        return out


# ----------------------------------------------------------------------------- event chains
def _stationary(ph: DiscretePH) -> np.ndarray:
    """The phase of a renewal clock observed at a random time: ``pi ∝ alpha (I - T)^-1``."""
    K = ph.n_phases
    occ = np.linalg.solve((np.eye(K) - ph.T).T, ph.alpha)
    occ = np.clip(occ, 0.0, None)
    return occ / occ.sum()


def _is_exact_phase_type(delay: object, max_phases: int | None) -> bool:
    """Whether ``delay`` is a phase-type delay that compiles as its own chain (within ``max_phases``)."""
    if not isinstance(delay, Mixture) or delay.n_phases is None:
        return False
    return max_phases is None or delay.n_phases <= max_phases


def event_chain(
    event: Event, dt: float, time_model: TimeModel = "phase", max_phases: int | None = None
) -> tuple[Chain, dict[str, Any]]:
    """The clock chain of one event at step ``dt`` and its fit report.

    Raises:
        ModelError: if the fit fails (for example ``dt`` too coarse for the delay).
    """
    ph: DiscretePH | None
    if time_model == "memoryless":
        if event.memoryless is not None:
            p = 1.0 - (1.0 - event.memoryless.probability) ** (dt / event.memoryless.per)
            ph = DiscretePH.geometric(min(max(p, 1e-12), 1.0))
            mean = float(event.delay.mean())
            report: dict[str, Any] = {
                "method": "memoryless-declared",
                "n_phases": 1,
                "dt": dt,
                "delay": event.delay.describe() if hasattr(event.delay, "describe") else str(event.delay),
                "target_mean": mean,
                "fit_mean": dt / p,
                "mean_error": (dt / p - mean) / mean,
                "probability_per_step": p,
            }
        else:
            fit = memoryless(event.delay, dt)
            ph, report = fit.ph, fit.report()
    elif time_model == "phase" and _is_exact_phase_type(event.delay, max_phases):
        # already phase-type: its own chain observed every dt is exact at every grid point
        fit = fit_cph(event.delay, max_phases=max(2, event.delay.n_phases)).at(dt)  # type: ignore[attr-defined]
        ph, report = fit.ph, fit.report()
    elif time_model == "phase":
        fit = fit_dph(event.delay, dt, max_phases=max_phases)
        ph, report = fit.ph, fit.report()
    elif time_model == "cph":
        fit = fit_cph(event.delay).at(dt)
        ph, report = fit.ph, fit.report()
    else:
        raise ModelError(f"unknown time model {time_model!r} (one of {', '.join(TIME_MODELS)})")
    if ph is None:
        raise ModelError(f"event {event.name!r}: the phase-type fit gave no discrete chain")
    alpha = np.asarray(ph.alpha, dtype=np.float64)
    T = np.asarray(ph.T, dtype=np.float64)
    start = _stationary(ph) if event.clock_start == "stationary" else alpha
    report = dict(report)
    report["phases"] = ph.n_phases
    report["clock_start"] = event.clock_start
    return Chain(alpha=alpha, T=T, exit=np.asarray(ph.exit, dtype=np.float64), start=start), report


# ----------------------------------------------------------------------------- names
def _state_names(model: POGSMDPModel, rows: np.ndarray, chains: list[Chain]) -> list[str]:
    V = len(model.variables)
    cols: list[np.ndarray] = []
    for v, var in enumerate(model.variables):
        labels = np.array([f"{var.name}={x}" for x in var.values], dtype=object)
        cols.append(labels[rows[:, v]])
    for e, ev in enumerate(model.events):
        if chains[e].n_phases <= 1:
            continue
        labels = np.array([""] + [f"{ev.name}_clock={k}" for k in range(chains[e].n_phases)], dtype=object)
        cols.append(labels[rows[:, V + e]])
    out = []
    for parts in zip(*cols, strict=True):
        out.append(",".join(p for p in parts if p))
    return out


# ----------------------------------------------------------------------------- observations
def _observation_factors(
    model: POGSMDPModel, rows: np.ndarray, intent: Intent
) -> tuple[list[str], list[list[str]], list[list[np.ndarray]]]:
    """Per factor: its name, its symbols, and per action an ``(S, n)`` probability table."""
    V = len(model.variables)
    x = rows[:, :V]
    S = rows.shape[0]
    A = len(model.actions)
    names: list[str] = []
    symbols: list[list[str]] = []
    tables: list[list[np.ndarray]] = []
    for ov in model.observations:
        n = len(ov.symbols)
        per_action = []
        for act in model.actions:
            P = np.full((S, n), 1.0 / n)
            open_ = np.ones(S, dtype=bool)
            for case in ov.cases:
                if case.actions is not None and act.name not in case.actions:
                    continue
                hit = open_ & evaluate(case.when, x)
                if hit.any():
                    P[hit] = np.asarray(case.probabilities)
                    open_ &= ~hit
            per_action.append(P)
        names.append(ov.name)
        symbols.append(list(ov.symbols))
        tables.append(per_action)
    if intent == "observable":
        for v, var in enumerate(model.variables):
            if not var.hidden:
                continue
            P = np.zeros((S, len(var.values)))
            P[np.arange(S), x[:, v]] = 1.0
            names.append(var.name)
            symbols.append(list(var.values))
            tables.append([P] * A)
    if not names:
        names, symbols, tables = ["nothing"], [["none"]], [[np.ones((S, 1))] * A]
    return names, symbols, tables


def _joint_observations(
    names: list[str], symbols: list[list[str]], tables: list[list[np.ndarray]], A: int, S: int
) -> tuple[list[str], list[sp.csr_array]]:
    """Combine independent observation factors into one observation symbol per step."""
    per_action_coo = []
    for a in range(A):
        s_idx = np.arange(S)
        code = np.zeros(S, dtype=np.int64)
        prob = np.ones(S)
        for f in range(len(names)):
            P = tables[f][a]
            n = P.shape[1]
            s_rep = np.repeat(s_idx, n)
            j = np.tile(np.arange(n), s_idx.size)
            p = np.repeat(prob, n) * P[s_rep, j]
            keep = p > EPS
            code = (np.repeat(code, n) * n + j)[keep]
            s_idx, prob = s_rep[keep], p[keep]
        per_action_coo.append((s_idx, code, prob))
    used = np.unique(np.concatenate([c for _, c, _ in per_action_coo]))
    radix = [len(s) for s in symbols]
    labels = []
    for code in used:
        parts = []
        rest = int(code)
        for f in range(len(names) - 1, -1, -1):
            parts.append((names[f], symbols[f][rest % radix[f]]))
            rest //= radix[f]
        parts.reverse()
        labels.append(parts[0][1] if len(parts) == 1 else ",".join(f"{k}={v}" for k, v in parts))
    O = []
    for s_idx, code, prob in per_action_coo:
        col = np.searchsorted(used, code)
        O.append(sp.csr_array(sp.coo_array((prob, (s_idx, col)), shape=(S, used.size))))
    return labels, O


def observation_model(
    model: POGSMDPModel, rows: np.ndarray, intent: Intent = "hidden"
) -> tuple[list[str], list[sp.csr_array]]:
    """The observation symbols and, per action, the observation matrix over some state rows.

    This is step 6 of ``docs/compilation.md``: each observation variable is drawn
    independently from its first matching case, and the symbol is their tuple. Only
    symbols some row can produce are listed, so the labels depend on ``rows``: match
    them by name (not by index) against a compiled POMDP's ``observations``.

    Args:
        model: the model (its observation variables and actions).
        rows: ``(S, D)`` state rows whose first ``V`` columns are variable value indices
            (clock columns after them are ignored).
        intent: ``"hidden"`` (the observations as written) or ``"observable"`` (they also
            carry the hidden variables' values). ``"full"`` is not an observation model of
            rows; :func:`compile_model` uses the identity for it.

    Returns:
        ``(labels, O)``: symbol names (``cue=px,position=outside``; a single observation
        variable gives plain symbols) and, per action of ``model.actions``, an
        ``(S, len(labels))`` CSR matrix of probabilities (each row sums to 1).

    Raises:
        ModelError: if ``intent`` is not ``"hidden"`` or ``"observable"``.
    """
    if intent not in ("hidden", "observable"):
        raise ModelError(f"observation_model: intent must be 'hidden' or 'observable', got {intent!r}")
    rows = np.asarray(rows)
    fnames, fsyms, ftabs = _observation_factors(model, rows, intent)
    return _joint_observations(fnames, fsyms, ftabs, len(model.actions), rows.shape[0])


# ----------------------------------------------------------------------------- rewards
def agent_rewards(
    model: POGSMDPModel, rows: np.ndarray, terminal: np.ndarray, T: list[sp.csr_array]
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Each agent's expected reward ``(A, S)`` and the global one.

    Step terms are paid in non-terminal states before the action; a goal's success or
    failure reward is paid on the step that enters a terminal state (its expectation
    under ``T``). Terminal states earn nothing.

    Returns:
        ``(per_agent, global)``.
    """
    V = len(model.variables)
    x = rows[:, :V]
    S = rows.shape[0]
    A = len(model.actions)
    live = ~terminal
    per: dict[str, np.ndarray] = {}
    fails = np.zeros(S)
    for ag in model.agents:
        R = np.zeros((A, S))
        for term in ag.terms:
            mask = live & evaluate(term.when, x)
            for a, act in enumerate(model.actions):
                if term.actions is None or act.name in term.actions:
                    R[a, mask] += term.reward
        if ag.goal is not None:
            ok = evaluate(ag.goal, x)
            g = np.where(terminal, np.where(ok, ag.success, ag.failure), 0.0)
            fails += terminal & ~ok
            for a in range(A):
                R[a] += np.where(live, T[a] @ g, 0.0)
        per[ag.name] = R
    total = np.zeros((A, S))
    for name, R in per.items():
        total += model.reward_rule.weight(name) * R
    if model.reward_rule.simultaneous_failure:
        both = (terminal & (fails >= 2)).astype(np.float64)
        for a in range(A):
            total[a] += np.where(live, model.reward_rule.simultaneous_failure * (T[a] @ both), 0.0)
    return per, total


# ----------------------------------------------------------------------------- entry point
def compile_model(
    model: POGSMDPModel,
    *,
    dt: float | None = None,
    time_model: TimeModel = "phase",
    intent: Intent = "hidden",
    max_phases: int | None = None,
    max_states: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> Compiled:
    """Compile a POGSMDP into a POMDP over the states reachable from the initial belief.

    Args:
        model: the model.
        dt: the time step in seconds (default: the model's ``step_seconds``).
        time_model: ``"phase"``, ``"memoryless"`` or ``"cph"``.
        intent: ``"hidden"``, ``"observable"`` (hidden variables are observed) or
            ``"full"`` (the whole state is observed: an MDP).
        max_phases: most phases per event chain (``None``: the exact chain).
        max_states: fail beyond this many reachable states.
        progress: called with a line of text now and then.

    Returns:
        The compiled model.

    Raises:
        ModelError: if an option is unknown, ``dt`` is not positive, a phase-type fit
            fails, the state space exceeds ``max_states``, or the result is not a
            valid POMDP (a bug in the model's probabilities).
    """
    t0 = time.perf_counter()
    if time_model not in TIME_MODELS:
        raise ModelError(f"unknown time model {time_model!r} (one of {', '.join(TIME_MODELS)})")
    if intent not in INTENTS:
        raise ModelError(f"unknown intent mode {intent!r} (one of {', '.join(INTENTS)})")
    dt = float(model.step_seconds if dt is None else dt)
    if not dt > 0:
        raise ModelError(f"dt must be positive, got {dt}")
    chains: list[Chain] = []
    fits: dict[str, Any] = {}
    for ev in model.events:
        try:
            ch, rep = event_chain(ev, dt, time_model, max_phases)
        except ModelError as e:
            raise ModelError(f"event {ev.name!r}: {e}") from None
        chains.append(ch)
        fits[ev.name] = rep
    c = prepare(model, chains)
    reach: Reachable = reachable(model, c, max_states=max_states, progress=progress)
    rows = reach.rows
    S = rows.shape[0]
    A = len(model.actions)
    if progress is not None:
        progress(f"{S} reachable states; building T, O, R")
    T = []
    for src, dst, p in reach.transitions:
        T.append(sp.csr_array(sp.coo_array((p, (src, dst)), shape=(S, S))))
    if intent == "full":
        names_s = _state_names(model, rows, chains)
        obs_labels = names_s
        O = [sp.csr_array(sp.identity(S, format="csr"))] * A
    else:
        obs_labels, O = observation_model(model, rows, intent)
    per_agent, R = agent_rewards(model, rows, reach.terminal, T)
    V = len(model.variables)
    states = StateSpace(
        variables=tuple(model.variable_names),
        values=tuple(tuple(v.values) for v in model.variables),
        hidden=tuple(model.hidden_variables),
        state_values=rows[:, :V].astype(np.int64),
        clocks=tuple(e.name for e in model.events),
        state_clocks=rows[:, V:].astype(np.int64) - 1,
        terminal=reach.terminal.copy(),
        time_model=time_model,
        intent=intent,
        dt=dt,
    )
    pomdp = POMDP.create(
        states=_state_names(model, rows, chains),
        actions=[a.name for a in model.actions],
        observations=obs_labels,
        T=T,
        O=O,
        R=R,
        discount=model.discount,
        initial=reach.initial,
        meta={"source": f"compiled from POGSMDP {model.name!r}", "model": model.name},
    )
    seconds = time.perf_counter() - t0
    report = {
        "model": model.name,
        "time_model": time_model,
        "intent": intent,
        "dt": dt,
        "states": S,
        "actions": A,
        "observations": len(obs_labels),
        "terminal_states": int(reach.terminal.sum()),
        "transitions": int(sum(t.nnz for t in T)),
        "seconds": seconds,
        "events": fits,
    }
    return Compiled(pomdp=pomdp, states=states, report=report, agent_rewards=per_agent, model=model)
