"""What a town tick reports besides the street's moves: joins, leaves, occurrences, rides.

Town events are frozen records like the world's (:mod:`game_server.world.events`):
a ``type``, the town ``tick`` and ``to_dict()``. Moves on the streets are the
world's own :class:`~game_server.world.events.Moved`, :class:`Blocked` and
:class:`Bumped` (with a ``level`` added by :class:`OnLevel`); what happens inside an
occurrence comes as :class:`ZoneEvent`, the scenario world's event in the scenario
map's coordinates (as the per-encounter log keeps it) with the zone's offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from game_server.world.events import Event

__all__ = [
    "AgentAdded",
    "ErrandDone",
    "Joined",
    "Left",
    "OccurrenceEnded",
    "OccurrenceStarted",
    "OnLevel",
    "QuestCompleted",
    "QuestGiven",
    "QuestStepDone",
    "Rode",
    "ZoneEvent",
]


@dataclass(frozen=True, slots=True)
class Joined(Event):
    """``person`` (role ``role``) joined the town at ``cell`` of ``level``."""

    type: ClassVar[str] = "joined"
    person: str
    role: str
    level: str
    cell: tuple[int, int]


@dataclass(frozen=True, slots=True)
class Left(Event):
    """``person`` left the town (``zone``: the occurrence's zone they left their seat in, or ``None``)."""

    type: ClassVar[str] = "left"
    person: str
    zone: str | None


@dataclass(frozen=True, slots=True)
class OccurrenceStarted(Event):
    """Occurrence ``number`` of ``zone``'s ``scenario`` started; ``cast`` maps town ids to seats.

    ``intentions``: town id -> the intention their quest or routine set for their seat
    (the others' the world drew); ``kinds``: town id -> the controller name that plays
    a town agent's seat (for a client-held one, its kind and the controller its holder
    reported: ``remote:pogsmdp``).
    """

    type: ClassVar[str] = "occurrence_started"
    zone: str
    number: int
    scenario: str
    cast: dict[str, str]
    extras: tuple[str, ...]
    intentions: dict[str, str] = field(default_factory=dict)
    kinds: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class OccurrenceEnded(Event):
    """Occurrence ``number`` of ``zone`` ended by its scenario's rules (``reason``); ``goals``: town id -> reached."""

    type: ClassVar[str] = "occurrence_ended"
    zone: str
    number: int
    reason: str
    goals: dict[str, bool]


@dataclass(frozen=True, slots=True)
class Rode(Event):
    """``person`` rode from zone ``frm`` to zone ``to`` (a link: the lift), arriving at ``cell`` of ``level``."""

    type: ClassVar[str] = "rode"
    person: str
    frm: str
    to: str
    level: str
    cell: tuple[int, int]


@dataclass(frozen=True, slots=True)
class ZoneEvent(Event):
    """An event of occurrence ``number`` in ``zone``: ``event`` is the world's dict (scenario coordinates)."""

    type: ClassVar[str] = "zone_event"
    zone: str
    number: int
    at: tuple[int, int]
    event: dict[str, Any]


@dataclass(frozen=True, slots=True)
class OnLevel(Event):
    """A street event (moved, blocked, bumped) on ``level``: ``event`` is its dict (level coordinates)."""

    type: ClassVar[str] = "street"
    level: str
    event: dict[str, Any]


@dataclass(frozen=True, slots=True)
class AgentAdded(Event):
    """``person`` is an agent the town drives itself (after its ``joined``): ``kind`` plays its seats."""

    type: ClassVar[str] = "agent_added"
    person: str
    kind: str
    routine: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class QuestGiven(Event):
    """``person`` was given quest ``quest``: its text, steps and the intentions its steps are played with."""

    type: ClassVar[str] = "quest_given"
    person: str
    quest: str
    text: str
    steps: tuple[str, ...]
    intentions: dict[int, str]


@dataclass(frozen=True, slots=True)
class QuestStepDone(Event):
    """``person`` did step ``index`` (``text``) of quest ``quest`` (in ``zone``, or on a walk: ``None``)."""

    type: ClassVar[str] = "quest_step"
    person: str
    quest: str
    index: int
    text: str
    zone: str | None


@dataclass(frozen=True, slots=True)
class QuestCompleted(Event):
    """``person`` did every step of quest ``quest``."""

    type: ClassVar[str] = "quest_completed"
    person: str
    quest: str


@dataclass(frozen=True, slots=True)
class ErrandDone(Event):
    """Agent ``person`` did step ``index`` (``text``) of its routine (in ``zone``, or a walk: ``None``)."""

    type: ClassVar[str] = "errand_done"
    person: str
    index: int
    text: str
    zone: str | None
