"""The world-to-model abstraction: a world's true state as the scenario model's variables.

The scenario declares it in ``grounding.abstraction`` (:mod:`scenarios.world_abstraction`):
per model variable, value rules over the grounding's features (computed for the
grounding's observer, noise-free), the value a person's drawn intention has, or
``undetermined``. This module is the one place that applies it; everything that reads
an episode as a model trajectory (``comity fit``, the modelled return, the support
check) goes through :class:`Abstractor`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from game_server.world.world import World
    from scenarios.world_abstraction import AbstractionSpec

__all__ = ["AbstractionMissing", "Abstractor"]


class AbstractionMissing(ValueError):
    """The scenario declares no ``grounding.abstraction`` (so episodes cannot be read as model trajectories)."""


class Abstractor:
    """Reads the model variables' true values from a :class:`World`.

    Args:
        world: the world (read, never changed).

    Raises:
        AbstractionMissing: if the world's scenario has no ``grounding.abstraction``.
    """

    def __init__(self, world: World) -> None:
        spec: AbstractionSpec | None = world.spec.grounding.abstraction
        if spec is None:
            raise AbstractionMissing(
                f"scenario {world.spec.name!r} declares no grounding.abstraction "
                "(how each model variable is read from the world)"
            )
        self.world = world
        self.spec = spec
        self.variables = tuple(r.variable for r in spec.readings)
        self._observer = world._index[world.spec.grounding.observer]
        self._intention_seat: dict[str, int] = {}
        for a in world.agents:
            if a.seat.intention is not None:
                self._intention_seat.setdefault(a.seat.intention, a.index)

    def state(self) -> dict[str, str | None]:
        """Every model variable's true value now (``None`` for an undetermined one)."""
        feats = self.world.grounder.features(self._observer)
        out: dict[str, str | None] = {}
        for r in self.spec.readings:
            if r.undetermined is not None:
                out[r.variable] = None
            elif r.intention is not None:
                i = self._intention_seat.get(r.intention)
                out[r.variable] = None if i is None else self.world.agents[i].intention
            else:
                value = r.rules[-1].value
                for rule in r.rules:
                    if all(feats[k] == v for k, v in rule.when.items()):
                        value = rule.value
                        break
                out[r.variable] = value
        return out
