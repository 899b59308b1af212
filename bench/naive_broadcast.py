"""The naive state fan-out, for comparison in ``bench/load.py`` (not part of the server).

Each client's whole ``state`` frame is encoded separately and every send is awaited
in turn inside the tick, as a first server would do it. Run as a script it is
``comity serve`` with this broadcaster plugged in::

    .venv/bin/python bench/naive_broadcast.py --port 0 --tick-hz 10 --log-dir out/load-logs

(every ``comity serve`` option works; the server's limits are lifted unless given,
because the benchmark's clients all come from one address).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from game_server import protocol  # noqa: E402
from game_server.jsonable import json_safe  # noqa: E402
from game_server.seats import Member  # noqa: E402

__all__ = ["NaiveBroadcast", "main"]


class NaiveBroadcast:
    """Per-client encoding, awaited sends (a :class:`game_server.broadcast.Broadcaster`).

    Args:
        seats: the instance's seat table.
        observers: the instance's observers (the live list).
        world: the World.
    """

    def __init__(self, seats: Any, observers: list[Member], world: Any) -> None:
        self.seats = seats
        self.observers = observers
        self.world = world
        self._out: list[tuple[Any, str]] = []

    def send_state(self, snap: dict[str, Any], events: list[Any], notices: list[str]) -> None:
        """Encode every client's whole frame now; :meth:`flush` sends them."""
        members = [(s.member, s.agent_id) for s in self.seats if s.member is not None]
        members += [(m, None) for m in self.observers]
        self._out = [
            (
                member,
                protocol.encode(
                    protocol.State(
                        int(snap.get("tick", 0)),
                        you,
                        tuple(snap.get("entities", [])),
                        tuple(snap.get("objects", [])),
                        tuple(events),
                        tuple(notices),
                        json_safe(self.world.quest(you)) if you else None,
                        (),
                        snap.get("time"),
                    )
                ),
            )
            for member, you in members
        ]

    async def flush(self) -> None:
        """Await each send in turn (bypassing the client's queue)."""
        from websockets.exceptions import ConnectionClosed

        out, self._out = self._out, []
        for member, text in out:
            with contextlib.suppress(ConnectionClosed):
                await member.ws.send(text)


def main(argv: list[str] | None = None) -> int:
    """``comity serve`` with :class:`NaiveBroadcast`; returns its exit code."""
    from comity.commands import serve

    parser = argparse.ArgumentParser(prog="naive_broadcast.py", description=__doc__)
    serve.add_arguments(parser)
    parser.set_defaults(max_instances_per_address=0, hello_rate=0.0)
    return serve.run(parser.parse_args(argv), broadcaster=NaiveBroadcast)


if __name__ == "__main__":
    raise SystemExit(main())
