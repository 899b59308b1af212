"""Quests: each person's goal, drawn from the scenario's intention priors, and when it holds.

A seat either has a fixed goal (the NPC: "board the lift") or an intention variable
whose value is drawn, at reset, from its prior with the world's generator (seats in
file order, one draw each). The NPC is never told another agent's intention; the
world's outcome always records it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from scenarios.world_spec import GoalSpec, SeatSpec, WorldSpec

if TYPE_CHECKING:
    from game_server.world.world import World

__all__ = ["draw_goal", "goal_holds", "quest_dict"]


def draw_goal(spec: WorldSpec, seat: SeatSpec, rng: np.random.Generator) -> tuple[str | None, GoalSpec | None]:
    """The seat's intention value (or ``None``) and its goal (or ``None`` for no goal)."""
    if seat.intention is None:
        return None, seat.goal
    prior = spec.intentions[seat.intention].prior
    values = list(prior)
    u = rng.random() * sum(prior.values())
    acc = 0.0
    for v in values:  # inverse cdf: one uniform draw
        acc += prior[v]
        if u < acc:
            return v, seat.goals[v]
    v = next(v for v in reversed(values) if prior[v] > 0)
    return v, seat.goals[v]


def goal_holds(world: World, index: int) -> bool:
    """Whether agent ``index``'s goal holds in the current state."""
    a = world.agents[index]
    g = a.goal
    if g is None:
        return False
    if g.kind == "served":
        return a.served
    if g.kind == "always":
        return True
    return a.cell in world.map.regions[g.target]


def quest_dict(goal: GoalSpec | None, intention: str | None) -> dict[str, Any] | None:
    """What the quest log shows: ``{"goal", "text", "kind", "target", "check"}``."""
    if goal is None:
        return None
    return {
        "goal": intention if intention is not None else goal.name,
        "text": goal.text,
        "kind": goal.kind,
        "target": goal.target,
        "check": goal.check,
    }
