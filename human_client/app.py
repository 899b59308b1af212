"""The full-screen curses client.

The screen is drawn by :func:`human_client.render.render_screen` (pure); this module
only reads keys, keeps the mode (play, talk, help, the final frame, the episode's
account, questionnaire) and moves messages between the keyboard, the
:class:`~human_client.connection.Connection` and the model. At the end of an episode
the last frame stays on screen (Enter goes on), then the account of the episode
(:func:`human_client.account.episode_account`), then the questionnaire.
Keys are read through ``loop.add_reader`` on stdin, so the event loop never blocks
on the terminal.
"""

from __future__ import annotations

import asyncio
import contextlib
import curses
import os
import sys
from typing import Any, Final

from game_server import protocol
from human_client.account import end_reason_text, episode_account
from human_client.connection import Connection, Status
from human_client.keys import command_for_key
from human_client.legend import help_lines
from human_client.questionnaire import Questionnaire, render_item
from human_client.render import ClientModel, outcome_line, render_screen, study_lines
from human_client.town_render import TownModel, render_town_screen

__all__ = ["TOWN_HELP", "CursesApp", "run_curses", "typed_message"]

#: The help screen in a town.
TOWN_HELP: Final = [
    "In the town",
    "  arrows, WASD or hjkl  move one cell",
    "  .                     wait a tick",
    "  e                     interact (a door, a counter)",
    "  x                     look: where you are, the exits, who and what is around",
    "  t                     talk: people within the chat radius hear you",
    "                        (type /me TEXT to emote, /look to look)",
    "  q                     leave the town",
    "On the map: @ you, P people, N NPCs, x someone in an encounter who is not from the town,",
    "# walls, . floor, ~ water, = bridge, _ lift, C counter, + a closed door, ' an open one.",
    "Walking into a zone's door or end (the bakery, a bridge, the lift) starts its encounter:",
    "the panel then shows your seat and its goal.",
]


def typed_message(text: str) -> protocol.ClientMessage:
    """What a typed talk line sends: ``/me TEXT`` an emote, ``/look`` a look, anything else a say."""
    line = text.strip()
    if line == "/look":
        return protocol.Look()
    if line.startswith("/me ") and line[4:].strip():
        return protocol.Emote(line[4:].strip()[:64])
    return protocol.Say(line[:280])


class CursesApp:
    """The curses UI over one connection.

    Args:
        screen: the curses window (from ``curses.wrapper``).
        conn: the connection (not yet running).
        offer_again: after the episode (and its questionnaire), offer another one
            (``n``; sets ``conn.again``) besides quitting (``q``).
    """

    def __init__(self, screen: Any, conn: Connection, *, offer_again: bool = False) -> None:
        self.screen = screen
        self.conn = conn
        self.offer_again = offer_again
        self.model = ClientModel(name=conn.name)
        #: set once a ``town_welcome`` comes: the server hosts a town (``comity serve --town``)
        self.town: TownModel | None = None
        self.mode = "play"
        self.typed = ""
        self.quiz: Questionnaire | None = None
        self.finished = asyncio.Event()
        self.exit_code = 0
        self._dirty = True
        self._closed = False
        self._study_shown = False

    # ------------------------------------------------------------- keys
    def _keys(self) -> None:
        while True:
            try:
                key = self.screen.get_wch()
            except curses.error:
                return
            self._on_key(key)
            self._dirty = True

    def _send(self, msg: protocol.ClientMessage) -> None:
        asyncio.get_running_loop().create_task(self.conn.send(msg))

    def _quit(self) -> None:
        if self._closed:
            self.finished.set()
        else:
            asyncio.get_running_loop().create_task(self.conn.bye())

    def _on_key(self, key: int | str) -> None:
        if key == curses.KEY_RESIZE:
            with contextlib.suppress(AttributeError, curses.error):
                curses.update_lines_cols()
            return
        if self.mode in ("final", "account"):
            if key in ("q", "Q"):
                self._quit()
            elif key in ("\n", "\r", " ", curses.KEY_ENTER):
                self._advance_end()
            return
        if self.mode == "study":
            if key in ("y", "Y", "\n", "\r", curses.KEY_ENTER):
                self.mode, self.model.acted = "play", True
                self._send(protocol.Act("stay"))  # agreeing starts the study's episode
            elif key in ("q", "Q", "n", "N"):
                self._quit()
            return
        if self.mode == "help":
            self.mode = "play"
            return
        if self.mode == "over" or (self.mode == "quiz" and self.quiz is not None and self.quiz.done):
            if key in ("n", "N") and self.offer_again:
                self.conn.again = True
                self._quit()
            elif key in ("q", "Q", "\n", "\r"):
                self._quit()
            return
        if self.mode == "talk":
            if key in ("\n", "\r", curses.KEY_ENTER):
                if self.typed.strip():
                    self._send(typed_message(self.typed))
                self.typed, self.mode = "", "play"
            elif key in ("\x1b",):
                self.typed, self.mode = "", "play"
            elif key in (curses.KEY_BACKSPACE, "\x7f", "\b"):
                self.typed = self.typed[:-1]
            elif isinstance(key, str) and key.isprintable() and len(self.typed) < 280:
                self.typed += key
            return
        if self.mode == "quiz" and self.quiz is not None:
            self._quiz_key(key)
            return
        cmd = command_for_key(key)
        if self.town is not None and key in ("x", "X"):
            self._send(protocol.Look())
            return
        if cmd == "quit":
            self._quit()
        elif cmd == "help":
            self.mode = "help"
        elif cmd == "talk":
            self.mode, self.typed = "talk", ""
        elif cmd is not None and self.model.ended is None:
            self.model.acted = True
            asyncio.get_running_loop().create_task(self.conn.act(cmd))

    def _advance_end(self) -> None:
        """Final frame -> account -> questionnaire (or the end screen, or quitting)."""
        if self.mode == "final":
            # the account, then the questions; without questions the end screen is the account itself
            self.mode = "account" if self.quiz is not None or not (self.offer_again or self._closed) else "over"
            return
        if self.quiz is not None:
            self.mode = "quiz"
        elif self.offer_again or self._closed:
            self.mode = "over"
        else:
            self._quit()

    def _quiz_key(self, key: int | str) -> None:
        quiz = self.quiz
        assert quiz is not None
        if isinstance(key, str) and key.isdigit():
            quiz.type_digit(key)
        elif key in (curses.KEY_LEFT, "h", "a"):
            quiz.move(-1)
        elif key in (curses.KEY_RIGHT, "l", "d"):
            quiz.move(+1)
        elif key in ("\n", "\r", curses.KEY_ENTER, " "):
            answer = quiz.confirm()
            if answer is not None:
                self._send(protocol.Answer(*answer))

    # ------------------------------------------------------------- drawing
    def draw(self) -> None:
        """Redraw the screen from the model."""
        height, width = self.screen.getmaxyx()
        if self.town is not None and self.mode in ("play", "talk"):
            lines = render_town_screen(self.town, width, height, prompt=self.typed if self.mode == "talk" else None)
        elif self.town is not None and self.mode == "help":
            lines = TOWN_HELP + ["", "(any key closes this help)"]
        elif self.mode == "study":
            lines = study_lines(self.model.study, width)
        elif self.mode == "help":
            lines = help_lines(self.model) + ["", "(any key closes this help)"]
        elif self.mode == "final":
            ended = self.model.ended
            why = (
                end_reason_text(ended.outcome.get("reason"), self.model.end_detail)
                if ended and isinstance(ended.outcome, dict)
                else "the episode is over"
            )
            banner = f"Episode over: {why}. Press Enter for what happened."
            lines = render_screen(self.model, width, height, banner=banner)
        elif self.mode == "account":
            more = "Press Enter to answer a few questions." if self.quiz is not None else "Press Enter to leave."
            lines = episode_account(self.model, width) + ["", more]
        elif self.mode == "quiz" and self.quiz is not None:
            head = outcome_line(self.model.ended.outcome if self.model.ended else None, self.model.you)
            lines = [head, "A few questions about the other character:", ""] + render_item(self.quiz, width)
            if self.quiz.done:
                lines[-1:] = [self._next_line()]
        elif self.mode == "over":
            lines = episode_account(self.model, width) + ["", self._next_line()]
        else:
            lines = render_screen(self.model, width, height, prompt=self.typed if self.mode == "talk" else None)
        self.screen.erase()
        for i, line in enumerate(lines[:height]):
            with contextlib.suppress(curses.error):
                self.screen.addnstr(i, 0, line, max(0, width - 1))
        self.screen.refresh()
        self._dirty = False

    def _next_line(self) -> str:
        return "Press n for another episode, q to quit." if self.offer_again else "Press q to quit."

    # ------------------------------------------------------------- main loop
    async def run(self) -> int:
        """Run until the user quits or the connection ends; returns the exit code."""
        loop = asyncio.get_running_loop()
        self.screen.nodelay(True)
        self.screen.keypad(True)
        with contextlib.suppress(curses.error):
            curses.curs_set(0)
        fd = sys.stdin.fileno()
        loop.add_reader(fd, self._keys)
        runner = loop.create_task(self.conn.run())
        try:
            while not self.finished.is_set():
                try:
                    msg = await asyncio.wait_for(self.conn.incoming.get(), 0.05)
                except TimeoutError:
                    msg = None
                if isinstance(msg, Status):
                    self.model.status = msg.kind + (
                        f" ({msg.detail})" if msg.detail and msg.kind != "connected" else ""
                    )
                    if self.town is not None:
                        self.town.status = self.model.status
                    if msg.kind == "closed":
                        self.exit_code = 0 if (self.conn.ended or self.conn._quit) else 1
                        self._closed = True
                        ending = self.mode in ("over", "final", "account") or (self.quiz is not None and self.quiz.done)
                        if self.conn._quit or not ending:
                            break  # else the last screens stay until q (or n)
                elif msg is not None and (self.town is not None or isinstance(msg, protocol.TownWelcome)):
                    if self.town is None:
                        self.town = TownModel(name=self.conn.name)
                    self.town.apply(msg)
                elif msg is not None:
                    self.model.apply(msg)
                    if isinstance(msg, protocol.Welcome) and msg.study and not self._study_shown:
                        self._study_shown, self.mode = True, "study"
                    if isinstance(msg, protocol.EpisodeEnd):
                        if msg.questionnaire:
                            self.quiz = Questionnaire(list(msg.questionnaire))
                        self.mode, self.typed = "final", ""  # the last frame first, then the account
                self._dirty = self._dirty or msg is not None
                if self._dirty:
                    self.draw()
        finally:
            loop.remove_reader(fd)
            runner.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await runner
        return self.exit_code


def run_curses(conn: Connection, *, offer_again: bool = False) -> int:
    """Run the full-screen client in the current terminal (blocking).

    Args:
        conn: the connection to drive.
        offer_again: offer another episode at the end (``conn.again`` tells whether it was asked for).

    Returns:
        The exit code: 0 after a normal end, 1 if the connection was lost.
    """

    def main(screen: Any) -> int:
        return asyncio.run(CursesApp(screen, conn, offer_again=offer_again).run())

    # The size comes from the terminal itself: stale LINES/COLUMNS variables (a shell that
    # never updated them) would pin it, and use_env(False) would take terminfo's 80x24.
    for var in ("LINES", "COLUMNS"):
        os.environ.pop(var, None)
    return int(curses.wrapper(main))
