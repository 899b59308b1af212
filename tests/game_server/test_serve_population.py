"""comity serve --players: the scripted seats are the population's people, and the log says which population."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from comity.cli import main
from tests.game_server.serverkit import join, recv_until, run

RUDE_SECOND = """\
population: 1
name: rude_second
types: {polite: {preset: polite}}
seats:
  player_1: {preset: rude}
"""


def test_a_served_instance_plays_the_population_and_logs_it(tmp_path: Path) -> None:
    from comity.commands.serve import build_server

    pop = tmp_path / "pop.yaml"
    pop.write_text(RUDE_SECOND)

    async def go() -> None:
        server = build_server(
            "queue", port=0, log_dir=str(tmp_path / "logs"), tick_hz=20, seats="player_0=human", players=str(pop)
        )
        await server.start()
        try:
            ws, welcome = await join(server)
            assert welcome["type"] == "welcome" and welcome["player_id"] == "player_0"
            await recv_until(ws, lambda m: m["type"] == "state" and m.get("tick", 0) >= 3)
            inst = next(iter(server.lobby.instances.values()))
            scripted = inst.seats["player_1"].controller  # the seat's ScriptedPlayer
            assert scripted.population.name == "rude_second" and scripted.person_type == "player_1"
            assert scripted.params.rude == 0.9
            await ws.close()
        finally:
            await server.stop()

    run(go())
    header = json.loads(next((tmp_path / "logs").rglob("*.jsonl")).read_text().splitlines()[0])
    assert header["conditions"]["population"]["name"] == "rude_second"
    assert header["conditions"]["players"] == str(pop)


@pytest.mark.parametrize(
    "players, message", [("grumpy", "unknown population 'grumpy'"), ("nope/pop.yaml", "does not exist")]
)
def test_serve_refuses_an_unknown_population(capsys, players, message):
    assert main(["serve", "--port", "0", "--no-logs", "--players", players]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comity serve: error:") and message in err


MIXED = """\
population: 1
name: mixed
types:
  brisk: {weight: 0.5, preset: polite}
  slowpoke: {weight: 0.5, preset: slow}
"""


def test_a_served_seat_logs_the_person_type_it_drew(tmp_path: Path) -> None:
    """Each local scripted seat's drawn type is in the log (a ``person_type`` seat record), once; a person has none."""
    from comity.commands.serve import build_server
    from game_server.session_log import read_log

    pop = tmp_path / "pop.yaml"
    pop.write_text(MIXED)
    drawn: dict[str, str] = {}

    async def go() -> None:
        server = build_server(
            "queue", port=0, log_dir=str(tmp_path / "logs"), tick_hz=20, seats="player_0=human", players=str(pop)
        )
        await server.start()
        try:
            ws, _ = await join(server)
            await recv_until(ws, lambda m: m["type"] == "state" and m.get("tick", 0) >= 5)
            inst = next(iter(server.lobby.instances.values()))
            for sid, seat in inst.seats.items():
                if seat.controller is not None and getattr(seat.controller, "person_type", None) is not None:
                    drawn[sid] = seat.controller.person_type
            await ws.close()
        finally:
            await server.stop()

    run(go())
    data = read_log(next((tmp_path / "logs").rglob("*.jsonl")))
    typed = [r for r in data.records if r.get("kind") == "seat" and r["event"] == "person_type"]
    people = {sid: t for sid, t in drawn.items() if sid.startswith("player_")}
    assert people and set(people.values()) <= {"brisk", "slowpoke"}  # the NPC seat's stand-in is scripted:polite
    assert {r["seat"]: r["person_type"] for r in typed} == drawn
    assert len(typed) == len(drawn)  # once per draw, not every tick
    assert all(r["controller"] == "local" and r["tick"] == 0 for r in typed)
    assert "player_0" not in drawn
