"""``--plain`` line mode, for screen readers and scripts.

Commands are read from stdin, one a line::

    north | south | east | west   (or n s e w, up down left right)
    wait | .                      stay a tick
    interact | e                  interact
    say TEXT | emote TEXT         talk
    look                          print the current state now
    help | quit

A state line is printed whenever something other than the tick changed (see
:func:`human_client.render.describe_state`); chat and notices as they come. At the
end each questionnaire item is printed and a number is read for it.
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
import threading
from typing import Any, Final, TextIO

from game_server import protocol
from human_client.account import episode_account
from human_client.connection import Connection, Status
from human_client.legend import help_lines
from human_client.questionnaire import Questionnaire, render_item
from human_client.render import ClientModel, describe_state, quest_text, study_lines
from human_client.town_render import TownModel, describe_town_state

__all__ = ["PLAIN_AGAIN_LINE", "PLAIN_START_LINE", "parse_command", "run_plain"]

_WORDS: Final[dict[str, str]] = {
    "n": "north",
    "north": "north",
    "up": "north",
    "s": "south",
    "south": "south",
    "down": "south",
    "e": "interact",
    "east": "east",
    "right": "east",
    "w": "west",
    "west": "west",
    "left": "west",
    "wait": "stay",
    "stay": "stay",
    ".": "stay",
    "interact": "interact",
    "use": "interact",
}
#: Said after the welcome while the episode waits for the first command.
PLAIN_START_LINE: Final = "the episode starts with your first command: a move (north south east west), or '.' to wait"
#: Said at the end when another episode is offered.
PLAIN_AGAIN_LINE: Final = "type n for another episode, q to quit"
_HELP: Final = (
    "commands: north south east west (short: n s w, or up down left right; e is interact, not east), "
    "wait (.), interact (e), say TEXT, emote TEXT, look, help, quit (q)"
)


def parse_command(line: str) -> protocol.ClientMessage | str | None:
    """A typed line -> a message to send, ``"look"``/``"help"``/``"quit"``, or ``None`` if unknown."""
    text = line.strip()
    if not text:
        return None
    word, _, rest = text.partition(" ")
    word = word.lower()
    if word in ("say", "emote") and rest.strip():
        return protocol.Say(rest.strip()[:280]) if word == "say" else protocol.Emote(rest.strip()[:64])
    if word in ("look", "help", "quit", "q"):
        return "quit" if word == "q" else word
    action = _WORDS.get(word)
    return protocol.Act(action) if action else None


def _plain_town(msg: protocol.ServerMessage, town: TownModel, say: Any, last_shown: str) -> str:
    """Print one town message as ``--plain`` lines; returns the last state line shown (without its tick)."""
    before = len(town.log)
    town.apply(msg)
    if isinstance(msg, protocol.TownWelcome):
        w, h = msg.view
        say(f"joined town {msg.town} as {msg.player_id} (view {w}x{h}, chat radius {msg.chat_radius})")
        say("commands: north south east west, wait, interact, say TEXT, emote TEXT, look, quit")
        return last_shown
    if isinstance(msg, protocol.TownState):
        line = describe_town_state(msg)
        shown = line.split(" | ", 1)[-1]
        if shown != last_shown:
            say(line)
            last_shown = shown
    for m in list(town.log)[before:]:
        say(m)
    return last_shown


class _LinePump:
    """One reader thread per input stream, handing its lines to whichever episode's loop is attached.

    Episodes run one after another (``comity play``'s "another episode"), each in its own
    event loop; lines typed between them wait in a buffer instead of being lost to a
    thread of a finished loop. ``None`` marks the end of the stream.
    """

    _pumps: dict[int, _LinePump] = {}

    def __init__(self, stream: TextIO) -> None:
        self._lock = threading.Lock()
        self._target: tuple[asyncio.AbstractEventLoop, asyncio.Queue[str | None]] | None = None
        self._buffer: list[str | None] = []
        threading.Thread(target=self._pump, args=(stream,), name="stdin", daemon=True).start()

    @classmethod
    def of(cls, stream: TextIO) -> _LinePump:
        if id(stream) not in cls._pumps:
            cls._pumps[id(stream)] = cls(stream)
        return cls._pumps[id(stream)]

    def _put(self, line: str | None) -> None:
        with self._lock:
            if self._target is None:
                self._buffer.append(line)
                return
            loop, queue = self._target
        with contextlib.suppress(RuntimeError):  # that loop just closed
            loop.call_soon_threadsafe(queue.put_nowait, line)

    def _pump(self, stream: TextIO) -> None:
        for line in stream:
            self._put(line)
        self._put(None)

    def attach(self, loop: asyncio.AbstractEventLoop, queue: asyncio.Queue[str | None]) -> None:
        with self._lock:
            self._target = (loop, queue)
            pending, self._buffer = self._buffer, []
        for line in pending:
            queue.put_nowait(line)
        if None in pending:
            self._buffer.append(None)  # the end of the stream stays the end for the next episode

    def detach(self, unread: list[str | None]) -> None:
        """Stop handing lines to the attached loop; ``unread`` lines go back first, for the next episode."""
        with self._lock:
            self._target = None
            self._buffer[:0] = unread


async def run_plain(
    conn: Connection, *, stdin: TextIO | None = None, out: TextIO | None = None, offer_again: bool = False
) -> int:
    """Run the line-mode client until the episode ends and is answered, or the user quits.

    Args:
        conn: the (not yet running) connection.
        stdin: where commands come from (default ``sys.stdin``).
        out: where lines go (default ``sys.stdout``).
        offer_again: at the end, ask whether to play another episode (``n``: sets
            ``conn.again``; ``q`` quits).

    Returns:
        0 after a normal end, 1 if the connection was lost for good.
    """
    out = out or sys.stdout
    loop = asyncio.get_running_loop()
    lines: asyncio.Queue[str | None] = asyncio.Queue()
    pump = _LinePump.of(stdin or sys.stdin)
    pump.attach(loop, lines)
    model = ClientModel(name=conn.name)
    town: TownModel | None = None  # set once a town_welcome comes (comity serve --town)
    look_pending = False
    runner = asyncio.create_task(conn.run())
    quiz: Questionnaire | None = None
    last_shown = ""
    eof = False
    code = 0
    deciding = False  # the episode is over: waiting for n (another) or q
    closed = False

    def say(text: str) -> None:
        print(text, file=out, flush=True)

    async def next_line() -> str | None:
        nonlocal eof
        if eof:
            await asyncio.Event().wait()  # the input ended: nothing more will come (never spin on it)
        line = await lines.get()
        eof = line is None
        return line

    get_line = asyncio.create_task(next_line())
    get_msg = asyncio.create_task(conn.incoming.get())
    try:
        while True:
            done, _ = await asyncio.wait({get_line, get_msg}, return_when=asyncio.FIRST_COMPLETED)
            if get_msg in done:
                msg = get_msg.result()
                get_msg = asyncio.create_task(conn.incoming.get())
                if isinstance(msg, Status):
                    say(f"[{msg.kind}{': ' + msg.detail if msg.detail else ''}]")
                    if msg.kind == "closed":
                        code = 0 if (conn.ended or conn._quit) else 1
                        closed = True
                        if not deciding:
                            break
                    continue
                if town is not None or isinstance(msg, protocol.TownWelcome):
                    town = town or TownModel(name=conn.name)
                    last_shown = _plain_town(msg, town, say, last_shown)
                    if look_pending:
                        look_pending = False
                        await conn.send(protocol.Look())
                    continue
                look_pending = look_pending and not isinstance(msg, protocol.Welcome)
                before = len(model.log)
                model.apply(msg)
                if isinstance(msg, protocol.Welcome):
                    for line in study_lines(msg.study)[:-1]:
                        say(line)
                    if msg.study:
                        say("(to agree and start, type a command: '.' waits, 'q' leaves)")
                    say(f"joined instance {msg.instance} of {msg.scenario} as {msg.player_id} ({msg.phase})")
                    say(f"quest: {quest_text(msg.quest)}")
                    say("map:")
                    for row in msg.map:
                        say("  " + row)
                    if msg.start_on_action and msg.phase == "waiting" and not msg.study:
                        say(f"({PLAIN_START_LINE})")
                elif isinstance(msg, protocol.State):
                    line = describe_state(msg, model.you)
                    shown = line.split(" | ", 1)[-1]
                    if shown != last_shown:
                        say(line)
                        last_shown = shown
                    for m in list(model.log)[before:]:
                        say(m)
                elif isinstance(msg, protocol.EpisodeEnd):
                    say(list(model.log)[-1])
                    for text in episode_account(model, 100)[1:]:
                        say(text)
                    if msg.questionnaire and not eof:
                        quiz = Questionnaire(list(msg.questionnaire))
                        say("\n".join(render_item(quiz, plain=True)))
                    elif offer_again and not eof:
                        deciding = True
                        say(PLAIN_AGAIN_LINE)
                    else:
                        await conn.bye()
                else:
                    for m in list(model.log)[before:]:
                        say(m)
            if get_line in done:
                line = get_line.result()
                get_line = asyncio.create_task(next_line())
                if line is None:
                    if quiz is not None or model.ended is not None:
                        await conn.bye()
                    if closed:
                        break
                    continue
                if deciding:
                    word = line.strip().lower()
                    if word in ("n", "again", "new"):
                        conn.again = True
                    elif word not in ("q", "quit"):
                        say(PLAIN_AGAIN_LINE)
                        continue
                    deciding = False
                    await conn.bye()
                    if closed:
                        break
                    continue
                if quiz is not None:
                    try:
                        ok = quiz.choose(int(line.strip()))
                    except ValueError:
                        ok = False
                    if not ok:
                        say("please type a number on the scale")
                        continue
                    item, value = quiz.confirm() or ("", 0)
                    await conn.send(protocol.Answer(item, value))
                    if quiz.done and offer_again:
                        deciding = True
                        say("\n".join(render_item(quiz, plain=True) + [PLAIN_AGAIN_LINE]))
                        continue
                    say("\n".join(render_item(quiz, plain=True)))
                    if quiz.done:
                        await asyncio.sleep(0.1)
                        await conn.bye()
                    continue
                cmd = parse_command(line)
                if cmd is None:
                    say(f"unknown command {line.strip()!r}; {_HELP}")
                elif cmd == "help":
                    say("\n".join(help_lines(model, plain=True)))
                elif cmd == "look" and town is not None:
                    await conn.send(protocol.Look())
                elif cmd == "look" and model.state is None and model.you is None:
                    look_pending = True  # nothing came yet: answer it once the welcome says what this is
                elif cmd == "look":
                    if model.state is not None:
                        say(describe_state(model.state, model.you))
                elif cmd == "quit":
                    await conn.bye()
                elif isinstance(cmd, protocol.Act):
                    await conn.act(cmd.action)
                else:
                    await conn.send(cmd)  # type: ignore[arg-type]
    finally:
        for t in (get_line, get_msg):
            t.cancel()
        unread = [get_line.result()] if get_line.done() and not get_line.cancelled() else []
        while not lines.empty():
            unread.append(lines.get_nowait())
        pump.detach([None] if eof else unread)
        runner.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await runner
    return code
