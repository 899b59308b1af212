"""The town: one persistent shared world of streets with encounter zones (issue 14).

``scenarios.town`` loads the town file; :class:`TownWorld` runs it (sans-I/O:
``step(actions) -> events``); :mod:`game_server.town.occurrence` runs one zone's
encounter with the scenario's own world and records it.
"""

from game_server.town.occurrence import Occurrence, OccurrenceRecord, replay_record
from game_server.town.world import Person, TownError, TownWorld, ZoneState

__all__ = [
    "Occurrence",
    "OccurrenceRecord",
    "Person",
    "TownError",
    "TownWorld",
    "ZoneState",
    "replay_record",
]
