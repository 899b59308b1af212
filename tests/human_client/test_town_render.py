"""The town screen's layout at any terminal size, and what typed talk lines send."""

from __future__ import annotations

import pytest

from game_server import protocol
from human_client.app import typed_message
from human_client.town_render import TownModel, describe_town_state, render_town_screen

ROWS = tuple("#" + "." * 98 + "#" for _ in range(50))


def _model() -> TownModel:
    m = TownModel(name="ann")
    m.apply(protocol.TownWelcome("p1", "t" * 22, "harbour", 4.0, {"ground": ROWS}, (61, 21), 8, 8))
    m.apply(
        protocol.TownState(
            7,
            0.0,
            "p1",
            "ground",
            (50, 25),
            (20, 15, 61, 21),
            (
                {"id": "p1", "pos": [50, 25], "role": "person"},
                {"id": "p2", "name": "bob", "pos": [51, 25], "role": "person"},
            ),
            ({"zone": "bakery", "id": "door", "kind": "door", "state": "closed", "cells": [[49, 25]]},),
            ({"id": "p2", "name": "bob", "role": "person", "glyph": "P", "dist": 1, "where": "1 east"},),
            {
                "id": "bakery",
                "scenario": "queue",
                "status": "active",
                "occurrence": 3,
                "seat": "player_0",
                "goal": "Get bread",
            },
            {"text": "Buy bread, then cross the bridge", "step": "the bakery", "done": False},
            (),
            ("an encounter of bakery (queue) starts: you are player_0",),
        )
    )
    m.apply(protocol.Chat("p2", "bob", "say", "after you", 7))
    return m


@pytest.mark.parametrize("cols,rows", [(80, 24), (120, 40), (100, 30), (200, 60), (30, 8)])
def test_the_screen_fills_the_terminal_exactly_and_keeps_you_drawn(cols, rows):
    lines = render_town_screen(_model(), cols, rows)
    assert len(lines) == rows and all(len(x) == cols for x in lines)
    body = "\n".join(lines)
    assert "@P" in body and "+@" in body  # you, bob east of you, the closed door west
    assert "bob: after you" in body
    if cols >= 80:
        for text in ("Zone: bakery", "you are player_0", "Quest: Buy bread", "P bob - 1 east"):
            assert text in body, (text, body)


def test_the_plain_line_says_where_you_are_your_encounter_and_who_is_near():
    line = describe_town_state(_model().state)
    assert line == (
        "tick 7 | ground (50,25) | zone bakery (queue, active) as player_0: Get bread"
        " | quest Buy bread, then cross the bridge | near bob 1 east"
    )


def test_typed_lines_say_emote_or_look():
    assert typed_message("hello") == protocol.Say("hello")
    assert typed_message("/me waves") == protocol.Emote("waves")
    assert typed_message(" /look ") == protocol.Look()


def test_a_long_look_on_a_small_terminal_shows_its_title_and_newer_lines_scroll_it_away():
    m = _model()
    here = "\n".join(f"Here: person {i}, 1 east" for i in range(9))
    text = "harbour, ground: the square\nExits: north, south\n" + here
    m.apply(protocol.Description(8, "harbour, ground: the square", text, (), (), (), ()))
    lines = render_town_screen(m, 80, 24)
    start = next(i for i, x in enumerate(lines) if x.startswith("[look] harbour, ground: the square"))
    assert lines[start + 1].strip() == "Exits: north, south"  # its head, in order, cut at the bottom
    assert "person 8" not in "\n".join(lines)
    m.apply(protocol.Chat("p2", "bob", "say", "hello again", 9))
    lines = render_town_screen(m, 80, 24)
    assert "bob: hello again" in lines[-2] and "person 8" in "\n".join(lines)  # the newest, at the bottom
