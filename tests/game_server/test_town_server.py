"""The town server (``comity serve --town``): the real server on loopback, real websocket clients.

People join and leave at any time, see each other, hear local chat only within the
radius, look around, leave mid-occurrence (their seat goes on, the occurrence's
session log is written into the run folder and replays), and bad or abusive input
gets a clear error without hurting anyone else's ticks.
"""

from __future__ import annotations

import asyncio
import contextlib
import json

import pytest
from serverkit import NPC_SECRET, TIMEOUT, run
from townkit import join, recv_until, running_town, send, state_of, url, walk_to
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from game_server.replay import verify_log
from game_server.session_log import read_log
from game_server.town.town_log import read_town_log
from scenarios.town import load_town

pytestmark = pytest.mark.usefixtures("town_plans")  # the NPCs' plans are solved before the servers start

BAKERY_DOOR = (21, 11)


def test_two_clients_see_each_other_and_the_per_encounter_server_still_refuses_look(tmp_path):
    async def main():
        async with running_town(tmp_path) as server:
            a, wa = await join(server, "ann")
            b, wb = await join(server, "bob")
            assert wa["type"] == "town_welcome" and wa["town"] == "harbour"
            assert set(wa["levels"]) == {"ground", "upper"} and len(wa["levels"]["ground"][0]) == 84
            st = await state_of(a, lambda m: any(e["id"] == wb["player_id"] for e in m["entities"]))
            assert st["you"] == wa["player_id"] and st["level"] == "ground"
            x0, y0, w, h = st["view"]
            assert (w, h) == (61, 21) and x0 <= st["pos"][0] < x0 + w and y0 <= st["pos"][1] < y0 + h
            bob = next(n for n in st["nearby"] if n["id"] == wb["player_id"])
            assert bob["name"] == "bob" and bob["dist"] == 1 and bob["where"] == "1 east"
            quest = st["quest"]  # a person joining is given one of the town's quests
            assert st["zone"] is None and quest is not None and not quest["done"]
            assert quest["text"] in {q.text for q in load_town("harbour").quests.values()}
            st_b = await state_of(b, lambda m: any(n["name"] == "ann" for n in m["nearby"]))
            assert st_b["you"] == wb["player_id"]
            await a.close()
            await b.close()

    run(main())


def test_chat_is_heard_within_the_radius_only_and_is_sanitised(tmp_path):
    async def main():
        async with running_town(tmp_path, chat_radius=1) as server:
            a, _ = await join(server, "ann")  # square (14, 20)
            b, _ = await join(server, "bob")  # (15, 20): 1 cell
            c, _ = await join(server, "cat")  # (16, 20): 2 cells from ann
            await state_of(c)
            await send(a, type="say", text="  good   morning  ")
            heard_b = await recv_until(b, lambda m: m["type"] == "chat")
            heard_a = await recv_until(a, lambda m: m["type"] == "chat")
            assert heard_b["text"] == heard_a["text"] == "good morning" and heard_b["name"] == "ann"
            await send(c, type="say", text="anyone?")
            heard_b2 = await recv_until(b, lambda m: m["type"] == "chat")
            assert heard_b2["text"] == "anyone?"  # cat is 1 from bob
            first_a = await recv_until(
                a, lambda m: m["type"] in ("chat", "town_state") and m.get("tick", 0) > heard_b2["tick"] + 2
            )
            assert first_a["type"] == "town_state"  # ann (2 away from cat) heard nothing of it
            for ws in (a, b, c):
                await ws.close()
        log = read_town_log(next((tmp_path / "logs").glob("town-harbour-*/town.jsonl")))
        lines = [(r["name"], r["text"], sorted(r["heard_by"])) for r in log.chat]
        assert lines == [("ann", "good morning", ["p1", "p2"]), ("cat", "anyone?", ["p2", "p3"])]

    run(main())


def test_look_describes_place_exits_people_and_objects(tmp_path):
    async def main():
        async with running_town(tmp_path) as server:
            a, _ = await join(server, "ann")
            b, _ = await join(server, "bob")
            await state_of(a)
            await send(a, type="look")
            d = await recv_until(a, lambda m: m["type"] == "description")
            assert d["place"] == "harbour, ground: square"
            assert d["exits"] == ["north", "south", "east", "west"]
            assert d["here"] == ["bob (a person), 1 east"]
            assert any("shop (counter) of grocer is open" in o for o in d["objects"])
            assert d["text"].splitlines()[0] == d["place"] and "Exits: north, south, east, west" in d["text"]
            await a.close()
            await b.close()

    run(main())


def test_leaving_mid_occurrence_hands_the_seat_on_and_the_occurrence_log_replays(tmp_path):
    async def main():
        async with running_town(tmp_path, tick_hz=100.0) as server:
            a, wa = await join(server, "ann")
            pid = wa["player_id"]
            st = await walk_to(server, a, pid, BAKERY_DOOR, lambda m: m["zone"] is not None and m["zone"]["seat"])
            assert st["zone"]["id"] == "bakery" and st["zone"]["status"] == "active"
            assert st["zone"]["seat"].startswith("player_") and st["zone"]["goal"]
            assert any("an encounter of bakery (queue) starts" in m for m in st["messages"])
            await send(a, type="bye")
            with contextlib.suppress(ConnectionClosed, TimeoutError):
                while True:
                    await asyncio.wait_for(a.recv(), TIMEOUT)

            async def ended():  # the bakery's occurrence (the town's NPCs have theirs elsewhere)
                while "bakery" in server.host.town.occurrences():
                    await asyncio.sleep(0.05)

            await asyncio.wait_for(ended(), 6 * TIMEOUT)
            await asyncio.sleep(0.05)
        run_dir = next((tmp_path / "logs").glob("town-harbour-*"))
        town = read_town_log(run_dir / "town.jsonl")
        assert town.raw.chain.ok and town.raw.footer is not None
        evs = [e["event"] for e in town.events]
        mine = [
            e
            for e in evs
            if e["type"] in ("joined", "left")
            and e["person"] == pid
            or e["type"] in ("occurrence_started", "occurrence_ended")
            and e["zone"] == "bakery"
        ]
        assert [e["type"] for e in mine] == ["joined", "occurrence_started", "left", "occurrence_ended"]
        assert pid in mine[1]["cast"] and mine[2]["zone"] == "bakery"
        bakery = [p for p in town.occurrence_logs if read_log(p).header["conditions"]["zone"] == "bakery"]
        assert len(bakery) == 1 and bakery[0].parent == run_dir and run_dir / mine[3]["log"] == bakery[0]
        occ = read_log(bakery[0])
        assert occ.header["conditions"]["zone"] == "bakery"
        assert [s["participant"] for s in occ.header["seats"].values() if s["participant"]] == [pid]
        assert any(r["kind"] == "seat" and r["event"] == "bye" for r in occ.records)
        assert verify_log(bakery[0]).ok

    run(main())


def test_bad_messages_get_clear_errors_and_the_connection_stays(tmp_path):
    async def main():
        async with running_town(tmp_path, max_people_per_address=3, limits={"hello_rate": 0}) as server:
            ws = await connect(url(server))
            await send(ws, type="look")
            err = await recv_until(ws, lambda m: m["type"] == "error")
            assert err["code"] == "not_joined" and "look" in err["message"]
            await send(ws, type="hello", name="eve", role="observer")
            err = await recv_until(ws, lambda m: m["type"] == "error")
            assert err["code"] == "no_observers" and err["field"] == "role"
            await send(ws, type="hello", name="eve", role="npc")
            err = await recv_until(ws, lambda m: m["type"] == "error")
            assert err["code"] == "npc_not_allowed" and err["field"] == "secret"
            await send(ws, type="hello", name="eve", token="A" * 22)
            err = await recv_until(ws, lambda m: m["type"] == "error")
            assert err["code"] == "bad_token" and err["field"] == "token"
            await send(ws, type="hello", name="eve")
            await recv_until(ws, lambda m: m["type"] == "town_welcome")
            cases = [
                ({"type": "act", "action": "fly"}, "invalid", "action"),
                ({"type": "say", "text": "x" * 201}, "invalid", "text"),
                ({"type": "say", "text": "   "}, "invalid", "text"),
                ({"type": "answer", "item": "polite", "value": 3}, "not_allowed_now", None),
                ({"type": "hello", "name": "again"}, "not_allowed_now", None),
            ]
            for msg, code, field in cases:
                await ws.send(json.dumps(msg))
                err = await recv_until(ws, lambda m: m["type"] == "error")
                assert (err["code"], err.get("field")) == (code, field), (msg, err)
            await ws.send("{not json")
            assert (await recv_until(ws, lambda m: m["type"] == "error"))["code"] == "bad_json"
            await send(ws, type="say", text="a\u202eb")
            assert (await recv_until(ws, lambda m: m["type"] == "error"))["field"] == "text"
            for i in range(6):  # the chat bucket holds 5
                await send(ws, type="say", text=f"spam {i}")
            err = await recv_until(ws, lambda m: m["type"] == "error")
            assert err["code"] == "chat_rate_limited" and "1 lines a second" in err["message"]
            others = [await join(server, f"x{i}") for i in range(3)]
            assert [w["type"] for _ws, w in others] == ["town_welcome", "town_welcome", "error"]
            assert others[2][1]["code"] == "too_many_people"
            await state_of(ws)  # still connected and ticking
            for c, _w in [*others, (ws, None)]:  # bye: out at once (a mere close is held for the grace)
                await send(c, type="bye")
                await c.wait_closed()
            npc, w = await join(server, "robo", role="npc", secret=NPC_SECRET)
            assert w["type"] == "town_welcome"
            assert server.host.town.people[w["player_id"]].role == "npc"
            await npc.close()

    run(main())


def test_a_flooding_client_is_closed_and_the_others_ticks_go_on(tmp_path):
    async def main():
        async with running_town(tmp_path, limits={"hello_rate": 0}) as server:
            good, _ = await join(server, "good")
            bad, _ = await join(server, "bad")
            first = (await state_of(good))["tick"]
            for _ in range(200):
                with contextlib.suppress(ConnectionClosed):
                    await bad.send(json.dumps({"type": "look"}))
            with contextlib.suppress(ConnectionClosed, TimeoutError):
                while True:
                    await asyncio.wait_for(bad.recv(), TIMEOUT)
            assert bad.close_code == 1008
            later = await state_of(good, lambda m: m["tick"] >= first + 10)
            assert later["tick"] >= first + 10
            held = {p.name: p.member is not None for p in server.host.people.values()}
            assert held == {"good": True, "bad": False}  # the flooder is dropped (held for its grace), good is not

    run(main())


def test_a_dropped_client_comes_back_with_its_token_within_the_grace(tmp_path):
    async def main():
        async with running_town(tmp_path, grace=5.0) as server:
            a, wa = await join(server, "ann")
            await state_of(a)
            await a.close()  # no bye: held for the grace
            await asyncio.sleep(0.1)
            assert wa["player_id"] in server.host.town.people
            again, w2 = await join(server, "ann", token=wa["token"])
            assert w2["type"] == "town_welcome" and w2["player_id"] == wa["player_id"]
            await state_of(again)
            await send(again, type="bye")
            with contextlib.suppress(ConnectionClosed, TimeoutError):
                while True:
                    await asyncio.wait_for(again.recv(), TIMEOUT)
            await asyncio.sleep(0.1)
            assert wa["player_id"] not in server.host.town.people

    run(main())


def test_a_person_in_the_npc_seat_plays_it_from_their_client_and_the_log_says_so(tmp_path):
    # `comity client --role npc --secret S` in a town: a person joined as an NPC is cast by the
    # NPC triggers (the bakery door's `who: npc`) into the scenario's NPC seat and plays it move by move
    async def main():
        async with running_town(tmp_path, tick_hz=100.0) as server:
            ws, w = await join(server, "nina", role="npc", secret=NPC_SECRET)
            pid = w["player_id"]
            st = await walk_to(server, ws, pid, BAKERY_DOOR, lambda m: m["zone"] is not None and m["zone"]["seat"])
            assert st["zone"]["id"] == "bakery" and st["zone"]["seat"] == "npc_0"
            start, moved = tuple(st["pos"]), False
            for action in ("north", "north", "east", "west", "south") * 4:
                await send(ws, type="act", action=action)
                st = await state_of(ws)
                if st["zone"] is None or not st["zone"]["seat"]:
                    break
                moved = moved or tuple(st["pos"]) != start
            assert moved  # their moves drive the seat
            await send(ws, type="bye")  # the seat goes on under an extra's controller; the log keeps who began it

            async def logged():
                seen = 0
                while True:
                    logs = server.host.occurrence_logs
                    for log in logs[seen:]:
                        if read_log(log).header["seats"]["npc_0"]["participant"] == pid:
                            return log
                    seen = len(logs)
                    await asyncio.sleep(0.05)

            log = await asyncio.wait_for(logged(), 6 * TIMEOUT)
            occ = read_log(log)
            assert occ.header["seats"]["npc_0"]["role"] == "npc"  # the scenario's NPC seat, begun by nina
            changes = [r for r in occ.records if r["kind"] == "seat"]
            assert [(r["seat"], r["event"]) for r in changes] == [("npc_0", "bye")]  # her client, until she left
            assert verify_log(log).ok

    run(main())


def test_a_connection_holds_a_town_npc_of_a_client_kind_and_hands_it_back(tmp_path):
    # comity serve --town --npc-kinds courier=remote: a remote NPC (any client with the NPC secret
    # and the NPC's id as name) holds the courier; its moves drive it; when it goes the town walks it again
    async def main():
        async with running_town(tmp_path, kinds={"courier": "remote"}) as server:
            town = server.host.town
            ws, w = await join(server, "courier", role="npc", secret=NPC_SECRET)
            assert w["type"] == "town_welcome" and w["player_id"] == "courier"
            assert len(town.people) == len(load_town("harbour").npcs)  # nobody new: it holds the courier
            _other, refused = await join(server, "courier", role="npc", secret=NPC_SECRET)
            assert refused["type"] == "error" and refused["code"] == "npc_taken"
            _bo, baker = await join(server, "baker", role="npc", secret=NPC_SECRET)  # reactive: not to be held
            assert baker["player_id"] not in town.agents
            st = await state_of(ws)
            start, goal = tuple(st["pos"]), (st["pos"][0] + 6, st["pos"][1])  # east: its routine goes north-west
            seen = []
            for _ in range(12):
                action = town.step_toward("courier", goal).name.lower()
                await send(ws, type="act", action=action)
                st = await state_of(ws)
                seen.append(tuple(st["pos"]))
            assert seen[-1][0] > start[0]  # it went east, where its client sent it
            await send(ws, type="bye")
            await ws.wait_closed()
            await asyncio.sleep(0.3)
            assert "courier" in town.people and "courier" not in server.host.people  # back on its routine
        run_dir = next((tmp_path / "logs").glob("town-harbour-*"))
        kinds = [e["event"]["type"] for e in read_town_log(run_dir / "town.jsonl").events]
        assert kinds.index("npc_held") < kinds.index("npc_released")

    run(main())


def test_npc_kinds_take_plan_options_and_a_malformed_entry_is_named():
    from comity.commands._town_serve import parse_npc_kinds

    kinds = parse_npc_kinds("courier=remote,baker=pogsmdp:time_limit=5,precision=0.1,ferryman=mdp")
    assert kinds == {"courier": "remote", "baker": "pogsmdp:time_limit=5,precision=0.1", "ferryman": "mdp"}
    assert parse_npc_kinds(None) == {}
    with pytest.raises(ValueError, match="--npc-kinds 'baker': use ID=KIND"):
        parse_npc_kinds("baker")
    # an option after a kind without options is not an option: it names an NPC (refused by the town)
    assert parse_npc_kinds("baker=mdp,precision=0.1") == {"baker": "mdp", "precision": "0.1"}


def test_a_joining_person_is_told_their_quest_in_words(tmp_path):
    async def main():
        async with running_town(tmp_path) as server:
            a, wa = await join(server, "ann")
            st = await state_of(a, lambda m: any(x.startswith("new quest: ") for x in m["messages"]))
            (told,) = [x for x in st["messages"] if x.startswith("new quest: ")]
            quest = server.host.town.quest_of(wa["player_id"])
            assert told == f"new quest: {quest.text} ({'; then '.join(quest.steps)})"
            await a.close()

    run(main())
