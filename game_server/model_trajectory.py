"""What the scenario's model says about a logged episode read through the abstraction.

An :class:`~game_server.abstract_log.AbstractTrajectory` holds the model variables'
true values after every world tick. The model thinks in steps of ``dt`` seconds, so
:func:`model_steps` samples it every ``k = max(1, round(dt * tick_hz))`` ticks (the
NPC's decision cadence) and gives each step the NPC's abstract action: the one a
policy NPC logged deciding, else the one inferred from its grid move
(:func:`infer_action`). On those steps:

* :func:`modelled_return` — the scenario's own return along the episode: every
  declared reward (per-step terms, action costs, goals on reaching a terminal state,
  the simultaneous-failure penalty), per agent and combined with the model's weights,
  discounted as the model discounts;
* :func:`support_check` — whether each step is possible under the compiled model's
  transition support: the set of compiled states (clock phases included) consistent
  with the steps so far is propagated by the support of ``T``; a step after which no
  compiled state matches the observed abstract state is *impossible* (the set is then
  restarted from every state that matches).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.pogsmdp.expr import evaluate
from planner.pogsmdp.model import POGSMDPModel

__all__ = [
    "ModelStep",
    "SupportReport",
    "infer_action",
    "logged_modelled_return",
    "model_steps",
    "modelled_return",
    "state_row",
    "support_check",
]


@dataclass(frozen=True, slots=True)
class ModelStep:
    """One model step: the state at its start, the NPC's action, whether it was logged or inferred."""

    tick: int
    state: Mapping[str, str | None]
    action: str
    logged: bool
    candidates: frozenset[str]


def state_row(model: POGSMDPModel, state: Mapping[str, str | None]) -> tuple[np.ndarray, np.ndarray]:
    """A state as value indices ``(V,)`` and a mask of the determined variables ``(V,)``.

    Raises:
        ValueError: if a value is not one of its variable's values.
    """
    row = np.zeros(len(model.variables), dtype=np.int64)
    known = np.zeros(len(model.variables), dtype=bool)
    for i, v in enumerate(model.variables):
        val = state.get(v.name)
        if val is None:
            continue
        if val not in v.values:
            raise ValueError(f"{val!r} is not a value of {v.name!r} ({', '.join(v.values)})")
        row[i] = v.values.index(val)
        known[i] = True
    return row, known


def _holds(expr: Any, row: np.ndarray) -> bool:
    return bool(evaluate(expr, row[None, :])[0])


def _explains(model: POGSMDPModel, name: str, row: np.ndarray, nxt: np.ndarray) -> bool:
    """Whether action ``name`` in ``row`` can leave the variables it sets as they are in ``nxt``."""
    act = next(a for a in model.actions if a.name == name)
    if not _holds(act.precondition, row):
        return True
    for eff in act.effects:
        if not _holds(eff.when, row):
            continue
        total = 0.0
        for out in eff.outcomes:
            total += out.probability
            if out.probability > 0 and all(isinstance(v, int) and nxt[i] == v for i, v in out.assign):
                return True
        if total < 1.0 - 1e-12:
            assigned = {i for out in eff.outcomes for i, _ in out.assign}
            return all(nxt[i] == row[i] for i in assigned)
        return False
    return True


def infer_action(model: POGSMDPModel, candidates: frozenset[str], row: np.ndarray, nxt: np.ndarray) -> str:
    """The NPC's abstract action over a step, from the actions its grid move grounds to.

    Among the candidates (model order), the first whose effects explain the step's
    change; else the first candidate; else the first model action that explains it;
    else the model's first action.
    """
    names = [a.name for a in model.actions]
    cands = [n for n in names if n in candidates]
    for n in cands:
        if _explains(model, n, row, nxt):
            return n
    if cands:
        return cands[0]
    return next((n for n in names if _explains(model, n, row, nxt)), names[0])


def model_steps(traj: Any, model: POGSMDPModel, dt: float | None = None) -> tuple[list[ModelStep], Mapping]:
    """Sample a trajectory at the model's step and give each step the NPC's action.

    Args:
        traj: an :class:`~game_server.abstract_log.AbstractTrajectory`.
        model: the scenario's model.
        dt: the step in seconds (default the model's).

    Returns:
        ``(steps, last_state)``: the steps, and the state after the last one.
    """
    dt = float(model.step_seconds if dt is None else dt)
    k = max(1, round(dt * traj.tick_hz))
    ticks = list(range(0, traj.ticks, k))
    steps: list[ModelStep] = []
    for j, t in enumerate(ticks):
        t_next = ticks[j + 1] if j + 1 < len(ticks) else traj.ticks
        row, _ = state_row(model, traj.states[t])
        nxt, _ = state_row(model, traj.states[t_next])
        decided = traj.decided[t] if t < len(traj.decided) else None
        cands = traj.grounded[t] if t < len(traj.grounded) else frozenset()
        if decided is not None and decided in {a.name for a in model.actions}:
            steps.append(ModelStep(t, traj.states[t], decided, True, cands))
        else:
            steps.append(ModelStep(t, traj.states[t], infer_action(model, cands, row, nxt), False, cands))
    return steps, traj.states[traj.ticks]


def modelled_return(traj: Any, model: POGSMDPModel, dt: float | None = None) -> dict[str, Any]:
    """The scenario's own return along a logged episode.

    Per step (until the first terminal state): each agent's reward terms whose condition
    holds before the action and whose action matches; on the step that enters a
    terminal state (or, if the world ended first, on the last step) each goal's success
    or failure reward and the simultaneous-failure penalty. Discounted by the model's
    discount per step.

    Args:
        traj: an :class:`~game_server.abstract_log.AbstractTrajectory`.
        model: the model whose rewards are counted (a people model does not change them).
        dt: the step (default the model's).

    Returns:
        ``{"agents": {name: return}, "kinds": {name: "npc" | "person"}, "total": weighted
        sum, "steps": n, "terminal": bool, "actions": {name: count}, "inferred_actions": n}``
        (``inferred_actions``: steps whose action was inferred from the grid move, not logged).
    """
    steps, last = model_steps(traj, model, dt)
    per = dict.fromkeys((a.name for a in model.agents), 0.0)
    total = 0.0
    disc = 1.0
    terminal = False
    counts: dict[str, int] = {}
    rows = [state_row(model, s.state)[0] for s in steps] + [state_row(model, last)[0]]
    n = 0
    for j, s in enumerate(steps):
        row, nxt = rows[j], rows[j + 1]
        if _holds(model.terminal, row):
            terminal = True
            break
        n += 1
        counts[s.action] = counts.get(s.action, 0) + 1
        end = _holds(model.terminal, nxt) or j == len(steps) - 1
        fails = 0
        for ag in model.agents:
            r = sum(t.reward for t in ag.terms if (t.actions is None or s.action in t.actions) and _holds(t.when, row))
            if end and ag.goal is not None:
                ok = _holds(ag.goal, nxt)
                r += ag.success if ok else ag.failure
                fails += not ok
            per[ag.name] += disc * r
            total += disc * model.reward_rule.weight(ag.name) * r
        if end and fails >= 2:
            total += disc * model.reward_rule.simultaneous_failure
        disc *= model.discount
        if end:
            terminal = _holds(model.terminal, nxt)
            break
    return {
        "agents": per,
        "kinds": {a.name: a.kind for a in model.agents},
        "total": total,
        "steps": n,
        "terminal": terminal,
        "actions": counts,
        "inferred_actions": sum(1 for s in steps[:n] if not s.logged),
    }


@dataclass(frozen=True, slots=True)
class SupportReport:
    """The support check of one episode.

    Attributes:
        steps: model steps checked.
        impossible: steps after which no compiled state matched the observed one.
        first: ``(tick, before, after)`` of the first impossible step, or ``None``.
        transitions: per impossible step, ``(before, action, after)`` as compact texts.
    """

    steps: int
    impossible: int
    first: tuple[int, str, str] | None
    transitions: tuple[tuple[str, str, str], ...]


def _text(model: POGSMDPModel, state: Mapping[str, str | None]) -> str:
    return ",".join(f"{v.name}={state.get(v.name)}" for v in model.variables)


def support_check(traj: Any, compiled: Any, model: POGSMDPModel, dt: float | None = None) -> SupportReport:
    """Check every model step of an episode against the compiled model's transition support.

    Args:
        traj: an :class:`~game_server.abstract_log.AbstractTrajectory`.
        compiled: :func:`planner.compile.compile_model`'s result for ``model`` at ``dt``.
        model: the model.
        dt: the step (default the model's).

    Returns:
        The report. A step's actions are the logged one, else every action the NPC's grid
        move grounds to (every action if none does).
    """
    pomdp = compiled.pomdp
    sv = compiled.states.state_values
    steps, last = model_steps(traj, model, dt)
    names = list(pomdp.actions)
    states = [s.state for s in steps] + [last]

    def match(state: Mapping[str, str | None]) -> np.ndarray:
        row, known = state_row(model, state)
        return np.all(sv[:, known] == row[known], axis=1)

    x = (pomdp.initial > 0) & match(states[0])
    bad: list[tuple[str, str, str]] = []
    first = None
    for j, s in enumerate(steps):
        if _holds(model.terminal, state_row(model, s.state)[0]):
            break
        acts = [s.action] if s.logged else [a for a in names if a in s.candidates] or names
        reach = np.zeros(sv.shape[0], dtype=bool)
        xs = x.astype(np.float64)
        for a in acts:
            reach |= (pomdp.T[names.index(a)].T @ xs) > 0
        want = match(states[j + 1])
        x = reach & want
        if not x.any():
            bad.append((_text(model, s.state), "|".join(acts), _text(model, states[j + 1])))
            if first is None:
                first = (s.tick, bad[-1][0], bad[-1][2])
            x = want
    n = sum(1 for s in steps if not _holds(model.terminal, state_row(model, s.state)[0]))
    return SupportReport(n, len(bad), first, tuple(bad))


def logged_modelled_return(contents: Any) -> dict[str, Any] | None:
    """The modelled return of a session log (:func:`modelled_return` of its re-simulated trajectory).

    Args:
        contents: a :class:`~game_server.session_log.SessionLogContents`.

    Returns:
        The return, or ``None`` if the log cannot be read as a model trajectory (no
        abstraction, a scenario that changed, a log that does not re-simulate).
    """
    from game_server.abstract_log import TrajectoryError, read_abstract_trajectory

    try:
        traj = read_abstract_trajectory(contents.path, contents=contents)
        return modelled_return(traj, traj.scenario.model)
    except (TrajectoryError, ValueError):
        return None
