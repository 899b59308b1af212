"""Seats and what fills them: seat kinds, the instance settings, the member shape,
and the small helpers the tick uses to log what controllers did.

The controller contract itself (:class:`~game_server.controllers.Controller`, its
factory and :class:`~game_server.controllers.SeatControllers`) lives in
:mod:`game_server.controllers`.

Split from :mod:`game_server.instance` (which re-exports every name here).
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Final, Protocol

import numpy as np

from game_server.controllers import Controller

__all__ = [
    "DEFAULT_QUESTIONNAIRE",
    "InstanceConfig",
    "JoinError",
    "Member",
    "Seat",
    "SeatKind",
    "TickStats",
]


class SeatKind(enum.StrEnum):
    """Who fills a seat."""

    HUMAN = "human"  #: a person over the network; the episode waits for them
    NPC = "npc"  #: the local NPC controller; a client with role npc may take it over
    REMOTE = "remote"  #: an NPC (or person) connecting with role npc; the episode waits for it
    SCRIPTED = "scripted"  #: a scripted player


class JoinError(ValueError):
    """A hello cannot be honoured (the client's fault or a full server).

    Attributes:
        code: ``bad_token``, ``no_seat``, ``no_instance`` or ``episode_over``.
        message: what was wrong.
        field: the hello field at fault, if any.
    """

    def __init__(self, code: str, message: str, field: str | None = None) -> None:
        self.code = code
        self.message = message
        self.field = field
        super().__init__(message)


class Member(Protocol):
    """What an instance needs from a connected client."""

    name: str

    def push_state(self, text: str) -> None:
        """Queue a state frame (replacing an unsent older one)."""
        ...

    def push(self, text: str) -> None:
        """Queue a frame that must not be dropped (welcome, chat, episode_end, error)."""
        ...

    def close_soon(self, code: int, reason: str) -> None:
        """Close the connection after the queued frames are sent."""
        ...


#: Asked after every episode unless the scenario brings its own (``questionnaire`` attribute).
DEFAULT_QUESTIONNAIRE: Final[tuple[dict[str, Any], ...]] = tuple(
    {"item": item, "text": text, "min": 1, "max": 5, "labels": ["strongly disagree", "strongly agree"]}
    for item, text in (
        ("polite", "The other character behaved politely."),
        ("natural", "The other character behaved like a person would."),
        ("predictable", "I could tell what the other character was going to do."),
        ("blocked", "The other character got in my way."),
        ("again", "I would like to share the world with this character again."),
    )
)


@dataclass(frozen=True, slots=True)
class InstanceConfig:
    """Settings shared by every instance of a server.

    Attributes:
        scenario: scenario name.
        content_hash: the scenario's content hash (logged).
        tick_hz: ticks a second (wall clock).
        seats: agent id -> seat kind; agents not named are decided by role.
        log_dir: where session logs go (``None``: no logs).
        grace_s: how long a dropped person's seat is held for their token.
        max_ticks: hard cap on an episode's length.
        questionnaire: the Likert items asked at the end.
        questionnaire_timeout_s: how long answers are awaited before the footer.
        conditions: extra study conditions for the log header (NPC kind, ...).
        fsync_every: ``os.fsync`` the log every N lines (0: never).
        broadcaster: builds each instance's state fan-out,
            ``factory(seats, observers, world)`` (``None``: the server's
            :class:`~game_server.broadcast.SharedBroadcast`; the load benchmark plugs in
            its naive one from ``bench/naive_broadcast.py``).
        study: a study's consent and instructions for the welcome (``game_server.study``).
        start_on_action: the episode starts only once every person seated has sent an
            action (a study's client sends ``stay`` when the participant agrees to the
            consent), so nothing happens while the consent is on screen.
    """

    scenario: str
    content_hash: str = ""
    tick_hz: float = 10.0
    seats: Mapping[str, SeatKind] = field(default_factory=dict)
    log_dir: str | None = "sessions"
    grace_s: float = 30.0
    max_ticks: int = 100_000
    questionnaire: tuple[dict[str, Any], ...] = DEFAULT_QUESTIONNAIRE
    questionnaire_timeout_s: float = 300.0
    conditions: Mapping[str, Any] = field(default_factory=dict)
    fsync_every: int = 0
    broadcaster: Callable[[Any, Any, Any], Any] | None = None
    study: Mapping[str, str] | None = None
    start_on_action: bool = False


@dataclass(slots=True)
class Seat:
    """One avatar of the world and who drives it."""

    agent_id: str
    role: str
    kind: SeatKind
    controller: Controller | None = None
    rng: np.random.Generator | None = None  #: the controller's generator (``[seed, 7, seat index]``)
    member: Member | None = None
    token: str | None = None
    participant: str | None = None
    name: str = ""
    held_until: float | None = None
    action: str = "stay"
    answers: dict[str, int] = field(default_factory=dict)
    quest_sent: Any = None
    acted: bool = False

    @property
    def needs_connection(self) -> bool:
        """The episode cannot start until someone connects to this seat."""
        return self.kind in (SeatKind.HUMAN, SeatKind.REMOTE)

    @property
    def open(self) -> bool:
        """Nobody holds this seat's connection (and no token holds it in grace)."""
        return self.member is None and self.held_until is None and self.token is None


@dataclass(slots=True)
class TickStats:
    """Timing of one instance's tick task."""

    ticks: int = 0
    late: int = 0
    skipped: int = 0
    max_late_s: float = 0.0
    busy_s: float = 0.0


def add_stats(a: TickStats, b: TickStats) -> TickStats:
    """The statistics of two tick tasks together: counts and busy time add, ``max_late_s`` is the larger."""
    return TickStats(
        ticks=a.ticks + b.ticks,
        late=a.late + b.late,
        skipped=a.skipped + b.skipped,
        max_late_s=max(a.max_late_s, b.max_late_s),
        busy_s=a.busy_s + b.busy_s,
    )


def _action_name(action: Any) -> str:
    if isinstance(action, str):
        return action
    name = getattr(action, "name", None) or getattr(action, "value", None) or str(action)
    return str(name).lower()
