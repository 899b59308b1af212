"""What a world tick reports: frozen, slotted event records.

Every event has a ``type`` (its wire name), the ``tick`` it happened on, and
``to_dict()`` giving a JSON-able dict (cells as ``[x, y]`` lists).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

__all__ = [
    "Blocked",
    "Bumped",
    "Chat",
    "Emote",
    "EpisodeEnded",
    "Event",
    "GoalReached",
    "Interacted",
    "Moved",
    "ObjectChanged",
    "Served",
]


@dataclass(frozen=True, slots=True)
class Event:
    """Base of world events."""

    type: ClassVar[str] = "event"
    tick: int

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict with ``type`` first; tuples become lists."""
        out: dict[str, Any] = {"type": self.type}
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            out[name] = list(v) if isinstance(v, tuple) else v
        return out


@dataclass(frozen=True, slots=True)
class Moved(Event):
    """``agent`` moved from cell ``frm`` to ``to`` (``(x, y)``)."""

    type: ClassVar[str] = "moved"
    agent: str
    frm: tuple[int, int]
    to: tuple[int, int]


@dataclass(frozen=True, slots=True)
class Blocked(Event):
    """``agent`` tried to move into ``cell`` and could not because of agent ``by``.

    ``reason`` is ``"occupied"`` (``by`` stays there), ``"swap"`` (the two tried to pass
    through each other) or ``"contested"`` (both wanted the cell; ``by`` won the draw).
    """

    type: ClassVar[str] = "blocked"
    agent: str
    by: str
    cell: tuple[int, int]
    reason: str


@dataclass(frozen=True, slots=True)
class Bumped(Event):
    """``agent`` tried to move into a wall, the map edge or a closed door/gate (``obstacle``)."""

    type: ClassVar[str] = "bumped"
    agent: str
    cell: tuple[int, int]
    obstacle: str


@dataclass(frozen=True, slots=True)
class ObjectChanged(Event):
    """Object ``object`` went from state ``frm`` to ``to``; ``cause`` is the model event or ``"interact"``."""

    type: ClassVar[str] = "object_changed"
    object: str
    frm: str
    to: str
    cause: str
    delay_s: float | None = None


@dataclass(frozen=True, slots=True)
class Interacted(Event):
    """``agent`` interacted with object ``object`` (``None`` if nothing was in reach)."""

    type: ClassVar[str] = "interacted"
    agent: str
    object: str | None


@dataclass(frozen=True, slots=True)
class Served(Event):
    """Counter ``object`` finished serving ``agent`` after ``delay_s`` seconds."""

    type: ClassVar[str] = "served"
    agent: str
    object: str
    delay_s: float


@dataclass(frozen=True, slots=True)
class GoalReached(Event):
    """``agent`` reached its goal ``goal`` (the intention value, or ``"goal"``)."""

    type: ClassVar[str] = "goal_reached"
    agent: str
    goal: str


@dataclass(frozen=True, slots=True)
class _Utterance(Event):
    """Something ``agent`` expressed as ``text`` (the fields chat and emote share)."""

    agent: str
    text: str


@dataclass(frozen=True, slots=True)
class Chat(_Utterance):
    """``agent`` said ``text``."""

    type: ClassVar[str] = "chat"


@dataclass(frozen=True, slots=True)
class Emote(_Utterance):
    """``agent`` emoted ``text`` (``waves``, ``nods``...)."""

    type: ClassVar[str] = "emote"


@dataclass(frozen=True, slots=True)
class EpisodeEnded(Event):
    """The episode ended: ``reason`` is ``"end_condition"``, ``"goals"``, ``"deadlock"`` or ``"max_ticks"``."""

    type: ClassVar[str] = "episode_ended"
    reason: str
    detail: str = ""
