"""The state fan-out of one instance: what each connected client is sent after a tick.

Rules of this module:

- The shared part of a ``state`` frame (tick, entities, objects, public events,
  timers, time, notices) is encoded once a tick; each seated client's frame adds its
  ``you`` and its own quest (only when it changed); observers share one frame.
- Nothing private leaves here before the episode ends: events in
  :data:`PRIVATE_EVENTS` (a ``goal_reached`` says which goal a person had, so it
  reveals their intention) are kept out of every frame; they stay in the session log
  and the outcome is sent with ``episode_end``.
- A broadcaster is replaceable (:class:`Broadcaster`): the load benchmark plugs in
  its own naive one (``bench/naive_broadcast.py``) to compare.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Final, Protocol

from game_server import protocol
from game_server.seats import Member, Seat

__all__ = ["PRIVATE_EVENTS", "Broadcaster", "BroadcasterFactory", "SharedBroadcast", "named_snapshot", "public_events"]

#: Event types never sent to any client during an episode.
PRIVATE_EVENTS: Final = frozenset({"goal_reached"})


def public_events(events: Sequence[Any]) -> list[Any]:
    """``events`` without the private ones (:data:`PRIVATE_EVENTS`)."""
    return [e for e in events if not (isinstance(e, dict) and e.get("type") in PRIVATE_EVENTS)]


def named_snapshot(world: Any, seats: Any) -> dict[str, Any]:
    """The world's snapshot with the display names of the connected people on their entities.

    Args:
        world: the World.
        seats: the instance's :class:`~game_server.seating.SeatTable`.

    Returns:
        The snapshot dict (JSON-able by the World's contract).
    """
    snap = world.snapshot()
    for ent in snap.get("entities", []):
        seat = seats.get(ent.get("id"))
        if seat is not None and seat.member is not None and seat.name:
            ent["name"] = seat.name
    return snap


class Broadcaster(Protocol):
    """Sends each tick's state to an instance's clients."""

    def send_state(self, snap: dict[str, Any], events: list[Any], notices: list[str]) -> None:
        """Send the state after a tick (``events`` already public) to every client."""
        ...

    async def flush(self) -> None:
        """Finish sending, if sending is awaited (called after every tick)."""
        ...


#: ``factory(seats, observers, world) -> Broadcaster``; ``observers`` is the instance's live list.
BroadcasterFactory = Callable[[Any, list[Member], Any], Broadcaster]


class SharedBroadcast:
    """The server's broadcaster: shared part encoded once, per-client frames queued (never awaited).

    Args:
        seats: the instance's seat table.
        observers: the instance's observers (the live list).
        world: the World (its quests).
    """

    def __init__(self, seats: Any, observers: list[Member], world: Any) -> None:
        self.seats = seats
        self.observers = observers
        self.world = world

    def send_state(self, snap: dict[str, Any], events: list[Any], notices: list[str]) -> None:
        """Queue the state frame of each seated client and the observers' shared one."""
        shared = protocol.state_shared_part(
            int(snap.get("tick", self.world.tick)),
            snap.get("entities", []),
            snap.get("objects", []),
            events,
            snap.get("timers"),
            snap.get("time"),
        )
        common = protocol.encode_state_common(shared, notices)
        seat: Seat
        for seat in self.seats:
            if seat.member is not None:
                quest = self.world.quest(seat.agent_id)
                if quest == seat.quest_sent:
                    quest = None  # unchanged since the last state this client was sent
                else:
                    seat.quest_sent = quest
                seat.member.push_state(protocol.encode_state_for(common, seat.agent_id, quest))
        if self.observers:
            frame = protocol.encode_state_for(common, None, None)
            kind = type(self.observers[0])
            many = getattr(kind, "push_state_many", None)
            if many is not None and all(type(m) is kind for m in self.observers):
                many(self.observers, frame)  # the server's clients: one broadcast, encoded once
            else:
                for m in self.observers:
                    m.push_state(frame)

    async def flush(self) -> None:
        """Nothing to await: frames are queued on each client's writer."""
