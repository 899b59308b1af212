"""Errands: a person's quest and an agent's routine, as steps through zones, and their progress.

A quest (given to a person) and a routine (an NPC's, looped) are both lists of
:class:`~scenarios.town_agents.StepSpec`; :class:`Errand` follows one through the
town: the current step, the wait after a step, how many were done. A zone step is
done when an occurrence of that zone ends with its taker in it and, unless the step
says ``goal: any``, with their goal reached; a walk step when they stand on its
cell. A failed zone step is tried again.

A quest's intentions are fixed when it is given: a zone step that sets none, in a
zone whose seat for the taker's role has an intention, gets a value drawn from that
intention's prior in the scenario (:func:`game_server.world.quests.draw_goal`) with
the quest's own generator, so a person's intention in an encounter comes from their
quest and is in the ``quest_given`` event, the occurrence's start and its record.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from game_server.world.quests import draw_goal
from scenarios.town import TownSpec
from scenarios.town_agents import QuestSpec, StepSpec

__all__ = ["Errand", "Quest", "draw_intentions"]


@dataclass(frozen=True, slots=True)
class Quest:
    """What a person's quest log shows (:meth:`game_server.town.TownWorld.quest_of`).

    Attributes:
        id: the quest's id in the town file.
        text: the quest in one line.
        step: the current step's text (the last step's once done).
        index: the current step's index (``len(steps)`` once done).
        steps: every step's text.
        intentions: step index -> the intention that step is played with.
        done: whether every step is done.
    """

    id: str
    text: str
    step: str
    index: int
    steps: tuple[str, ...]
    intentions: dict[int, str]
    done: bool


def draw_intentions(
    town: TownSpec, steps: tuple[StepSpec, ...], role: str, rng: np.random.Generator
) -> tuple[StepSpec, ...]:
    """The steps with an intention drawn from the scenario's prior wherever a zone step sets none.

    Args:
        town: the town (its zones' scenarios).
        steps: the quest's steps.
        role: the taker's role (which triggers' seats apply).
        rng: the generator to draw from (one draw a step that needs one, in order).

    Returns:
        The steps, each zone step whose zone gives ``role`` a seat with an intention
        holding a value.
    """
    out = []
    for s in steps:
        if s.zone is not None and s.intention is None:
            z = town.zones[s.zone]
            world = z.scenario.world
            assert world is not None
            seat = next(
                (
                    world.seats[sid]
                    for t in z.triggers
                    if t.who in ("any", role)
                    for sid in t.seats
                    if world.seats[sid].intention is not None
                ),
                None,
            )
            if seat is not None:
                value, _goal = draw_goal(world, seat, rng)
                s = replace(s, intention=value)
        out.append(s)
    return tuple(out)


class Errand:
    """Progress through a quest or a routine.

    Args:
        id: the quest's or routine's id.
        text: its one-line text.
        steps: its steps (intentions drawn already, for a quest).
        loop: start again after the last step (a routine).

    Attributes:
        index: the current step.
        wait_until: the town tick before which the taker stands after the last step done.
        completed: steps done so far (counting loops).
        rounds: times the whole list was done.
    """

    def __init__(self, id: str, text: str, steps: tuple[StepSpec, ...], *, loop: bool = False) -> None:
        if not steps:
            raise ValueError(f"errand {id!r} has no steps")
        self.id = id
        self.text = text
        self.steps = steps
        self.loop = loop
        self.index = 0
        self.wait_until = 0
        self.completed = 0
        self.rounds = 0

    @classmethod
    def quest(cls, spec: QuestSpec, town: TownSpec, role: str, rng: np.random.Generator) -> Errand:
        """A quest given now: its intentions drawn (:func:`draw_intentions`)."""
        return cls(spec.id, spec.text, draw_intentions(town, spec.steps, role, rng))

    @property
    def done(self) -> bool:
        """Whether every step is done (never for a routine)."""
        return self.index >= len(self.steps)

    @property
    def current(self) -> StepSpec | None:
        """The current step, or ``None`` when done."""
        return None if self.done else self.steps[self.index]

    def intention_for(self, zone: str) -> str | None:
        """The intention the current step sets for an occurrence of ``zone`` (``None``: not this step, or none)."""
        s = self.current
        return s.intention if s is not None and s.zone == zone else None

    def finish_step(self, tick: int) -> StepSpec:
        """Mark the current step done at town tick ``tick``; returns it (the next one starts after its wait)."""
        s = self.steps[self.index]
        self.completed += 1
        self.wait_until = tick + s.wait_ticks
        self.index += 1
        if self.index >= len(self.steps):
            self.rounds += 1
            if self.loop:
                self.index = 0
        return s

    def view(self) -> Quest:
        """The quest log's view."""
        texts = tuple(s.text for s in self.steps)
        step = texts[min(self.index, len(texts) - 1)]
        intentions = {i: s.intention for i, s in enumerate(self.steps) if s.intention is not None}
        return Quest(self.id, self.text, step, self.index, texts, intentions, self.done)

    def state(self) -> tuple[str, int, int, int, int]:
        """What decides what it does next (for the town's trajectory hash)."""
        return (self.id, self.index, self.wait_until, self.completed, self.rounds)
