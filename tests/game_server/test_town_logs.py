"""A town run's logs, from the real town server: the town log (chain, records) and one session log per
occurrence in the run folder, which ``comity replay --verify`` and ``comity analyze`` read unchanged;
``comity replay town.jsonl`` plays the whole town back; tampering and a cut last line are caught."""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import re
from pathlib import Path

import pytest
from serverkit import TIMEOUT, run
from townkit import join, running_town, send, walk_to
from websockets.exceptions import ConnectionClosed

from comity.cli import main as comity
from game_server.replay import verify_town_log
from game_server.session_log import read_log
from game_server.town.town_log import read_town_log
from scenarios.town import load_town

BAKERY_DOOR = (21, 11)


@pytest.fixture(scope="module")
def town_run(tmp_path_factory, town_plans) -> Path:
    """A town run: ann walks into the bakery and plays its occurrence out, bob stays, the town's NPCs go about
    their routines (their occurrences are logged too); then the server stops."""
    tmp = tmp_path_factory.mktemp("town")

    async def main():
        async with running_town(tmp, tick_hz=200.0) as server:
            a, wa = await join(server, "ann")
            b, _wb = await join(server, "bob")
            await send(b, type="say", text="see you")
            pid = wa["player_id"]
            await walk_to(server, a, pid, BAKERY_DOOR, lambda m: m["zone"] is not None and m["zone"]["seat"])

            async def played_out():  # until the log of ann's occurrence is written
                seen = 0
                while True:
                    logs = server.host.occurrence_logs
                    for log in logs[seen:]:
                        h = read_log(log).header
                        seated = [s["participant"] for s in h["seats"].values()]
                        if h["conditions"]["zone"] == "bakery" and pid in seated:
                            return
                    seen = len(logs)
                    await asyncio.sleep(0.05)

            await asyncio.wait_for(played_out(), 6 * TIMEOUT)
            for ws in (a, b):
                await send(ws, type="bye")
                with contextlib.suppress(ConnectionClosed, TimeoutError):
                    while True:
                        await asyncio.wait_for(ws.recv(), TIMEOUT)

    run(main())
    return next((tmp / "logs").glob("town-harbour-*"))


def test_the_town_log_is_chained_and_records_joins_occurrences_chat_positions_and_leaves(town_run):
    town = read_town_log(town_run / "town.jsonl")
    footer = town.raw.footer
    assert town.raw.chain.ok and footer["reason"] == "shutdown"
    assert footer["occurrences"] == len(town.occurrence_logs) >= 1
    h = town.header
    assert h["town"] == "harbour" and h["tick_hz"] == 4 and h["positions_every"] == 4 and len(h["content_hash"]) == 64
    kinds = [e["event"]["type"] for e in town.events]
    npcs = load_town("harbour").npcs
    assert kinds.count("joined") == 2 + len(npcs) and kinds.count("agent_added") == len(npcs)
    assert kinds.count("left") == 2
    assert kinds.index("occurrence_started") < kinds.index("occurrence_ended")
    assert [c["text"] for c in town.chat] == ["see you"]
    assert all(p["tick"] % 4 == 0 for p in town.positions[:-1]) and len(town.positions) >= 3
    assert town.positions[-1]["tick"] == town.raw.footer["ticks"]
    ended = [e["event"] for e in town.events if e["event"]["type"] == "occurrence_ended"]
    assert town.occurrence_logs == tuple(town_run / e["log"] for e in ended)


def test_each_occurrence_log_is_todays_format_and_verifies_and_analyzes(town_run, capsys):
    logs = read_town_log(town_run / "town.jsonl").occurrence_logs
    ann = [
        occ
        for occ in logs
        if read_log(occ).header["conditions"]["zone"] == "bakery"
        and "p1" in [s["participant"] for s in read_log(occ).header["seats"].values()]
    ]
    assert len(ann) == 1 and read_log(ann[0]).header["scenario"] == "queue"
    for occ in logs:  # ann's, and those of the NPCs' routines
        assert comity(["replay", "--verify", str(occ)]) == 0
    capsys.readouterr()
    assert comity(["analyze", str(town_run), "--json"]) == 0
    folder = json.loads(capsys.readouterr().out)
    # every occurrence is an episode; the town log itself is not one (no group without a scenario)
    assert sorted(e["log"] for e in folder["episodes"]) == sorted(str(o) for o in logs)
    assert {g.split("/")[0] for g in folder["groups"]} == {read_log(o).header["scenario"] for o in logs}
    assert comity(["analyze", str(town_run / "town.jsonl"), "--json"]) == 0  # the town log: its occurrences
    alone = json.loads(capsys.readouterr().out)["episodes"]
    assert sorted(alone, key=lambda e: e["log"]) == sorted(folder["episodes"], key=lambda e: e["log"])


def test_replay_verifies_the_town_log_and_plays_the_whole_town_back(town_run, capsys):
    path = town_run / "town.jsonl"
    rep = verify_town_log(path)
    n = read_town_log(path).raw.footer["occurrences"]
    assert rep.ok and rep.chain == "verified" and len(rep.occurrences) == n and all(o.ok for o in rep.occurrences)
    assert comity(["replay", "--verify", str(path)]) == 0
    assert "ok, town log hash chain intact" in capsys.readouterr().out
    assert comity(["replay", "--plain", "--speed", "0", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("start: town harbour") and out[-1] == 'end: "shutdown"'
    frames = [x for x in out if x.startswith("tick ")]
    assert len(frames) == len(read_town_log(path).positions)
    text = "\n".join(out)
    assert "p1 joined (person)" in text and "bob: see you" in text
    assert re.search(r"bakery #\d+ \(queue\) started: [^|\n]*\bp1 as", text)  # the town's NPCs may be in it, or first
    assert re.search(r"active [a-z_#0-9, ]*bakery#", text)  # after other zones active then (a comma list)


def test_the_playback_screen_draws_every_level_with_everyone(town_run):
    from human_client.town_playback import TownPlayback

    pb = TownPlayback(read_town_log(town_run / "town.jsonl"))
    pb.step(1)
    lines = pb.screen(100, 70)
    assert len(lines) == 70 and all(len(x) == 100 for x in lines)
    assert lines[0].startswith("town harbour | t=")
    assert any(x.startswith("ground: lift_ground") for x in lines) and any(
        x.startswith("upper: lift_upper") for x in lines
    )
    people = [p for p in pb.current()["people"] if p["level"] == "ground" and p["role"] == "person"]
    assert sum(x.count("P") for x in lines[1:43]) == len(people) >= 2  # ann, bob (and a town person)


def test_a_tampered_or_cut_town_log_is_caught(town_run, tmp_path, capsys):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(town_run, copy)
    path = copy / "town.jsonl"
    good = path.read_text().splitlines(keepends=True)
    i = next(i for i, x in enumerate(good) if '"kind":"chat"' in x)
    bad = list(good)
    bad[i] = bad[i].replace("see you", "see yuo")
    path.write_text("".join(bad))
    assert comity(["replay", "--verify", str(path)]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "hash chain is broken" in out, out
    path.write_text("".join(good[:-1]) + good[-1][:20])  # a crash in the middle of the footer
    rep = verify_town_log(path)
    assert rep.truncated and not rep.complete and rep.chain == "verified" and not rep.ok
    assert any("no footer" in p for p in rep.problems) and rep.occurrences[0].ok
    header = json.loads(good[0])
    del header["chain"], header["levels"]
    path.write_text(json.dumps(header) + "\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert comity(["replay", "--verify", str(path)]) == 2
        assert comity(["replay", "--plain", str(path)]) == 2
    assert "the header misses field 'levels'" in err.getvalue()
