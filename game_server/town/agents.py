"""Town agents: people and NPCs the town drives itself, on a routine of errands.

An agent (:meth:`game_server.town.TownWorld.add_agent`, or an entry of the town
file's ``npcs:``) is a :class:`~game_server.town.world.Person` of the town with

* a *routine*: errands through zones and streets (:class:`~game_server.town.errands.Errand`,
  looped), walked by the path planner (:class:`~game_server.town.paths.Walker`) on
  the streets: to a zone step's trigger cells (via a lift's lobby when the zone is on
  another level; off a zone's cells first when it just took part there),
  or to a walk step's cell, then the step's wait;
* a *kind*: the controller name that plays its seat when an occurrence casts it
  (``pogsmdp``, ``pomdp``, ``mdp``, ``reactive``, ``scripted:...``, any kind of the
  controller registry, :mod:`game_server.controllers`), built through the controller
  contract at the occurrence's start with the zone's scenario in its context and
  ``observed_start`` set; dropped when the occurrence ends, and the routine goes on. A
  policy kind plays only a seat of role ``npc`` (the scenario's model is the NPC's):
  in a person's seat the agent plays the seat's scripted convention
  (:data:`PERSON_SEAT_CONTROLLER`). A *client* kind (``client``, ``person``,
  ``remote``: :data:`scenarios.town_agents.CLIENT_KINDS`) is held by a client of the
  host: a person in the NPC's seat, or a remote NPC process. Its moves come in
  ``TownWorld.step(actions)`` like a person's, in the occurrence's seat and on the
  streets (where its routine walks for it on ticks with no move from the client).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from game_server.town.errands import Errand
from game_server.town.paths import Walker
from scenarios.town_agents import CLIENT_KINDS

__all__ = ["PERSON_SEAT_CONTROLLER", "TownAgent", "seat_controller"]

#: The controller an agent of a policy or reactive kind plays a person's seat with.
PERSON_SEAT_CONTROLLER = "scripted:polite"
_NPC_ONLY = ("pogsmdp", "pomdp", "mdp", "reactive")


@dataclass
class TownAgent:
    """One agent's state beside its :class:`~game_server.town.world.Person`.

    Attributes:
        id: its town id.
        kind: its controller name, or a client kind.
        routine: its errands (looped).
        walker: its walking state (blocked and waiting ticks).
        occurrences: occurrences it took part in.
        goals: of those, the ones whose goal it reached.
        reported: for a client kind, the controller its holder says it runs (the
            ``hello``'s ``controller``: a remote NPC's policy), while a client holds it;
            the occurrences it is cast into record it (``remote:pogsmdp``).
    """

    id: str
    kind: str
    routine: Errand
    walker: Walker = field(default_factory=Walker)
    occurrences: int = 0
    goals: int = 0
    reported: str | None = None

    def client_label(self) -> tuple[str, str]:
        """``(kind, controller)`` an occurrence records for this client-held agent's seat:
        ``("remote:pogsmdp", "client:pogsmdp")`` when its holder reported a controller, else
        ``("remote", "client")``."""
        if self.reported:
            return f"{self.kind}:{self.reported}", f"client:{self.reported}"
        return self.kind, "client"

    @property
    def client(self) -> bool:
        """Whether a client of the host holds it (its moves come in ``step(actions)``)."""
        return self.kind in CLIENT_KINDS

    def state(self) -> tuple[object, ...]:
        """What decides what it does next (for the town's trajectory hash)."""
        return (self.id, self.kind, self.routine.state(), self.walker.state(), self.occurrences, self.goals)


def seat_controller(kind: str, seat_role: str) -> str:
    """The controller name an agent of ``kind`` plays a seat of ``seat_role`` with.

    A policy or reactive kind plays the NPC's seat with its kind and a person's seat
    with :data:`PERSON_SEAT_CONTROLLER`; any other kind (``scripted:...``, a registered
    kind) plays every seat with its own name.
    """
    base = kind.split(":", 1)[0]
    if base in _NPC_ONLY and seat_role != "npc":
        return PERSON_SEAT_CONTROLLER
    return kind
