"""A policy NPC's first belief when its encounter starts from a situation, not the scenario's start.

In a town an occurrence starts where people stand and with objects as they are (the
lift's door open for some time already, the robot already in the doorway). An NPC
that took its model's initial belief would plan for the scenario's fixed start. Here
the first belief comes from what the NPC sees at that moment: the world read through
the scenario's abstraction (:class:`game_server.world.abstraction.Abstractor`, the
same map ``comity fit`` and the modelled return use), keeping only the model's
*observable* variables (its own position, the door, where the other person stands);
hidden variables (the person's intention) keep their prior.

:func:`observed_belief` restricts the model's initial belief to the states that agree
with what is seen. When none does (the situation is outside the model's start, say
the robot is already in the doorway), it takes every state that agrees, weights the
hidden variables by their prior marginals and puts the clocks at their earliest
phases among those states (an event the NPC has not seen begin is taken as just begun).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from game_server.world.abstraction import AbstractionMissing, Abstractor

if TYPE_CHECKING:
    from game_server.world import World
    from planner.pogsmdp.compile import Compiled

__all__ = ["observed_belief"]


def observed_belief(compiled: Compiled, world: World, seat: str) -> tuple[np.ndarray, dict[str, Any]]:
    """The belief ``seat`` starts with in ``world`` as it is now.

    Args:
        compiled: the model the belief is over.
        world: the encounter's world (read only).
        seat: the NPC's seat (the scenario's grounding observer; for any other seat
            the abstraction is not what it sees, and the model's initial belief is kept).

    Returns:
        ``(belief, how)``: ``how`` is ``{"from": "model" | "situation" | "situation-outside-start",
        "seen": {variable: value}}`` for the decision record.
    """
    initial = compiled.pomdp.initial
    if world.spec.grounding.observer != seat:
        return initial.copy(), {"from": "model", "seen": {}, "why": f"{seat!r} is not the grounding observer"}
    try:
        truth = Abstractor(world).state()
    except AbstractionMissing:
        return initial.copy(), {"from": "model", "seen": {}, "why": "no grounding.abstraction"}
    st = compiled.states
    mask = np.ones(st.n_states, dtype=bool)
    seen: dict[str, str] = {}
    for v, name in enumerate(st.variables):
        value = truth.get(name)
        if name in st.hidden or value is None or value not in st.values[v]:
            continue
        mask &= st.state_values[:, v] == st.values[v].index(value)
        seen[name] = value
    b = np.where(mask, initial, 0.0)
    if b.sum() > 0:
        return b / b.sum(), {"from": "situation", "seen": seen}
    if not mask.any():
        return initial.copy(), {"from": "model", "seen": seen, "why": "no model state agrees with what is seen"}
    w = mask.astype(np.float64)
    for name in st.hidden:
        v = st.variable_index(name)
        col = st.state_values[:, v]
        marginal = np.bincount(col, weights=initial, minlength=len(st.values[v]))
        w *= marginal[col]
    if st.state_clocks.size:
        phase = np.where(st.state_clocks < 0, 0, st.state_clocks).sum(axis=1)
        w *= phase == phase[mask].min()
    if w.sum() <= 0:  # every agreeing state has a hidden value of prior zero
        w = mask.astype(np.float64)
    return w / w.sum(), {"from": "situation-outside-start", "seen": seen}
