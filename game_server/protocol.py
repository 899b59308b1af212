"""The wire protocol: message records, parsing and validation, encoding.

Rules of this module (the sans-I/O core of the server and the client):

- A frame is one JSON object with a ``"type"``. Each type has a JSON Schema in
  ``game_server/schemas/<type>.json``; every incoming message is validated
  against its schema before anything else looks at it.
- Parsing never lets a foreign exception escape: any bad input becomes a
  :class:`ProtocolError` with a ``code`` (``bad_json``, ``not_object``,
  ``unknown_type``, ``invalid``) and the ``field`` at fault, which the server
  sends back as an ``error`` message.
- Every text field a client sends (``name``, ``text``, ``item``) must be valid,
  printable Unicode (:func:`text_problem`): no lone surrogates (they cannot be
  encoded as UTF-8, so they would fail in every other client's frame and in the
  log), no C0 or C1 control characters, no bidirectional overrides or isolates.
- Messages are frozen, slotted dataclasses. :func:`parse_client` /
  :func:`parse_server` turn text into them; :func:`encode` turns them into text.
- No sockets, no clocks, no asyncio here.

See ``docs/protocol.md`` for the conversation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Final, Literal, TypeAlias

import fastjsonschema

__all__ = [
    "ACTIONS",
    "CLIENT_TYPES",
    "MAX_FRAME_BYTES",
    "PROTOCOL_VERSION",
    "ROLES",
    "SERVER_TYPES",
    "Act",
    "Answer",
    "Bye",
    "Chat",
    "ClientMessage",
    "Description",
    "Emote",
    "EpisodeEnd",
    "Error",
    "Hello",
    "Look",
    "OccurrenceEnd",
    "OccurrenceStart",
    "ProtocolError",
    "Say",
    "ServerMessage",
    "State",
    "TownState",
    "TownWelcome",
    "Welcome",
    "encode",
    "encode_state",
    "encode_state_common",
    "encode_state_for",
    "load_schema",
    "parse_client",
    "parse_server",
    "state_shared_part",
    "text_problem",
    "validate",
]

#: 2 added the town's remote NPC messages (``hello.occurrences``, ``act``'s ``zone``/``number``/``seat``,
#: ``occurrence_start``, ``occurrence_end``); a version 1 client never sees them.
PROTOCOL_VERSION: Final = 2
#: Largest incoming frame in bytes; bigger frames close the connection with 1009.
MAX_FRAME_BYTES: Final = 4096
#: The actions a client may send in ``act``.
ACTIONS: Final = ("stay", "north", "south", "east", "west", "interact")
#: The roles a client may ask for in ``hello``.
ROLES: Final = ("player", "npc", "observer")
CLIENT_TYPES: Final = ("hello", "act", "say", "emote", "answer", "bye", "look")
SERVER_TYPES: Final = (
    "welcome",
    "state",
    "chat",
    "episode_end",
    "error",
    "town_welcome",
    "town_state",
    "description",
    "occurrence_start",
    "occurrence_end",
)

Role: TypeAlias = Literal["player", "npc", "observer"]
JsonDict: TypeAlias = dict[str, Any]


class ProtocolError(ValueError):
    """A message is not valid protocol: bad JSON, not an object, unknown type or a schema violation.

    Attributes:
        code: ``bad_json``, ``not_object``, ``unknown_type`` or ``invalid``.
        field: dotted name of the field at fault (``"type"``, ``"action"``), or ``None``.
        message: what was wrong, naming the field.
    """

    def __init__(self, code: str, message: str, field: str | None = None) -> None:
        self.code = code
        self.field = field
        self.message = message
        super().__init__(message)


# ---------------------------------------------------------------- client -> server


@dataclass(frozen=True, slots=True)
class Hello:
    """Join (or, with a token, rejoin) an instance."""

    name: str
    token: str | None = None
    role: Role = "player"
    instance: str | None = None
    #: the server's NPC secret (needed for role ``npc`` without a token)
    secret: str | None = None
    #: what drives the client (``comity npc`` sends its controller kind); the session log records it
    controller: str | None = None
    #: town only, role ``npc``: hold a town NPC of a client kind and be sent the occurrences it plays
    occurrences: bool | None = None


@dataclass(frozen=True, slots=True)
class Act:
    """The action for the next tick.

    In a town, a held NPC playing an occurrence may name it (``zone``, ``number`` and
    ``seat``, all three or none): the host refuses the action unless the NPC plays that
    seat of that occurrence now, so a late action never moves it on the streets."""

    action: str
    zone: str | None = None
    number: int | None = None
    seat: str | None = None


@dataclass(frozen=True, slots=True)
class Say:
    """Say something to the instance."""

    text: str


@dataclass(frozen=True, slots=True)
class Emote:
    """A short gesture."""

    text: str


@dataclass(frozen=True, slots=True)
class Answer:
    """One questionnaire answer."""

    item: str
    value: int


@dataclass(frozen=True, slots=True)
class Bye:
    """Leave for good."""


@dataclass(frozen=True, slots=True)
class Look:
    """Town only: ask what is around (answered by a :class:`Description`)."""


ClientMessage: TypeAlias = Hello | Act | Say | Emote | Answer | Bye | Look

# ---------------------------------------------------------------- server -> client


@dataclass(frozen=True, slots=True)
class Welcome:
    """A hello was accepted."""

    player_id: str | None
    token: str
    instance: str
    scenario: str
    map: tuple[str, ...]
    tick_hz: float
    quest: Any = None
    role: Role = "player"
    seats: dict[str, str] = field(default_factory=dict)
    phase: Literal["waiting", "running", "ended"] = "waiting"
    study: JsonDict | None = None  #: a study's ``consent`` and ``instructions`` text, shown by the client
    #: the episode waits until every person seated has sent a first action (``phase`` ``waiting``)
    start_on_action: bool = False


@dataclass(frozen=True, slots=True)
class State:
    """The world after a tick, as one client sees it."""

    tick: int
    you: str | None
    entities: tuple[JsonDict, ...]
    objects: tuple[JsonDict, ...]
    events: tuple[JsonDict, ...] = ()
    messages: tuple[str, ...] = ()
    quest: Any = None
    timers: tuple[JsonDict, ...] = ()
    time: float | None = None


@dataclass(frozen=True, slots=True)
class Chat:
    """A line of chat, an emote or a system notice."""

    sender: str | None
    name: str
    kind: Literal["say", "emote", "system"]
    text: str
    tick: int


@dataclass(frozen=True, slots=True)
class EpisodeEnd:
    """The episode is over."""

    outcome: Any
    metrics: JsonDict
    questionnaire: tuple[JsonDict, ...] = ()


@dataclass(frozen=True, slots=True)
class Error:
    """A refused message."""

    code: str
    message: str
    field: str | None = None


@dataclass(frozen=True, slots=True)
class TownWelcome:
    """Town only: a hello was accepted; the static map of every level and the town's radii."""

    player_id: str
    token: str
    town: str
    tick_hz: float
    levels: dict[str, tuple[str, ...]]
    view: tuple[int, int]
    near_radius: int
    chat_radius: int
    zones: tuple[JsonDict, ...] = ()
    doc: str = ""


@dataclass(frozen=True, slots=True)
class TownState:
    """Town only: what one person sees after a tick (``game_server.town.view``)."""

    tick: int
    time: float
    you: str
    level: str
    pos: tuple[int, int]
    view: tuple[int, int, int, int]
    entities: tuple[JsonDict, ...]
    objects: tuple[JsonDict, ...]
    nearby: tuple[JsonDict, ...]
    zone: JsonDict | None
    quest: JsonDict | None
    events: tuple[JsonDict, ...] = ()
    messages: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Description:
    """Town only: the answer to a ``look``."""

    tick: int
    place: str
    text: str
    exits: tuple[str, ...]
    here: tuple[str, ...]
    objects: tuple[str, ...]
    zones: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class OccurrenceStart:
    """Town only, to the holder of a town NPC that asked for its occurrences: it was cast into ``seat``.

    ``state`` frames of the occurrence's own world (scenario coordinates, the world's
    tick, ``you`` the seat) follow, one per world tick, until :class:`OccurrenceEnd`."""

    zone: str
    number: int
    scenario: str
    content_hash: str
    overrides: dict[str, str]
    seat: str
    role: str
    intention: str | None
    seats: dict[str, str]
    tick_hz: float
    map: tuple[str, ...]
    at: tuple[int, int]
    level: str
    tick: int


@dataclass(frozen=True, slots=True)
class OccurrenceEnd:
    """Town only: the occurrence the held NPC played is over (the world's outcome and metrics)."""

    zone: str
    number: int
    seat: str
    reason: str
    goal_reached: bool
    outcome: JsonDict
    metrics: JsonDict
    ticks: int
    tick: int


ServerMessage: TypeAlias = (
    Welcome
    | State
    | Chat
    | EpisodeEnd
    | Error
    | TownWelcome
    | TownState
    | Description
    | OccurrenceStart
    | OccurrenceEnd
)

_SERVER_CLASSES: Final[dict[str, type]] = {
    "welcome": Welcome,
    "state": State,
    "chat": Chat,
    "episode_end": EpisodeEnd,
    "error": Error,
    "town_welcome": TownWelcome,
    "town_state": TownState,
    "description": Description,
    "occurrence_start": OccurrenceStart,
    "occurrence_end": OccurrenceEnd,
}
_TYPE_OF: Final[dict[type, str]] = {v: k for k, v in _SERVER_CLASSES.items()} | {
    Hello: "hello",
    Act: "act",
    Say: "say",
    Emote: "emote",
    Answer: "answer",
    Bye: "bye",
    Look: "look",
}

# ---------------------------------------------------------------- schemas


def load_schema(type_name: str) -> JsonDict:
    """The JSON Schema of one message type, as shipped in ``game_server/schemas``.

    Args:
        type_name: a message type, e.g. ``"hello"``.

    Returns:
        The schema as a dict.

    Raises:
        FileNotFoundError: if there is no schema for ``type_name``.
    """
    text = resources.files("game_server.schemas").joinpath(f"{type_name}.json").read_text("utf-8")
    return json.loads(text)


_VALIDATORS: Final[dict[str, Any]] = {
    name: fastjsonschema.compile(load_schema(name)) for name in CLIENT_TYPES + SERVER_TYPES
}


def _field_error(exc: fastjsonschema.JsonSchemaValueException, obj: JsonDict) -> ProtocolError:
    path = [str(p) for p in (exc.path or ["data"])[1:]]
    where = ".".join(path)
    if exc.rule == "required" and not path:
        schema_required = exc.rule_definition or []
        missing = [k for k in schema_required if k not in obj]
        name = missing[0] if missing else None
        return ProtocolError("invalid", f"missing required field {name!r}", name)
    if exc.rule == "additionalProperties" and not path:
        props = load_schema(obj["type"])["properties"]
        extra = sorted(k for k in obj if k not in props)
        name = str(extra[0]) if extra else None
        return ProtocolError("invalid", f"unknown field {name!r} in {obj['type']}", name)
    if exc.rule == "dependencies" and not path and isinstance(exc.rule_definition, dict):
        for key, need in exc.rule_definition.items():
            missing = [n for n in need if key in obj and n not in obj]
            if missing:
                together = ", ".join([key, *need])
                return ProtocolError("invalid", f"missing field {missing[0]!r}: {together} go together", missing[0])
    text = exc.message
    text = text.replace("data." + where, where, 1) if where else text.replace("data", "message", 1)
    return ProtocolError("invalid", f"field {where!r}: {text}" if where else text, where or None)


def validate(obj: Any, *, direction: Literal["client", "server", "any"] = "any") -> JsonDict:
    """Check one decoded message against the schema of its type.

    Args:
        obj: the decoded JSON value.
        direction: ``"client"`` accepts only client-to-server types, ``"server"`` only
            server-to-client types, ``"any"`` both.

    Returns:
        ``obj`` itself (a dict), once valid.

    Raises:
        ProtocolError: ``not_object`` if ``obj`` is not a JSON object; ``unknown_type`` if
            its ``"type"`` is missing or not a type of that direction; ``invalid`` if it
            breaks its schema (``field`` names the field at fault).
    """
    if not isinstance(obj, dict):
        raise ProtocolError("not_object", f"a message must be a JSON object, got {type(obj).__name__}", None)
    kind = obj.get("type")
    allowed = {"client": CLIENT_TYPES, "server": SERVER_TYPES, "any": CLIENT_TYPES + SERVER_TYPES}[direction]
    if not isinstance(kind, str) or kind not in allowed:
        shown = repr(kind)[:40]
        raise ProtocolError(
            "unknown_type", f"field 'type': unknown message type {shown}; expected one of {', '.join(allowed)}", "type"
        )
    try:
        _VALIDATORS[kind](obj)
    except fastjsonschema.JsonSchemaValueException as exc:
        raise _field_error(exc, obj) from None
    return obj


#: Bidirectional formatting characters (embeddings, overrides, isolates): they reorder what
#: others see, so a name or a line can pass for someone else's.
_BIDI: Final = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069\u200e\u200f\u061c")

#: The text fields of each client message type.
_TEXT_FIELDS: Final[dict[str, tuple[str, ...]]] = {
    "hello": ("name",),
    "say": ("text",),
    "emote": ("text",),
    "answer": ("item",),
}


def text_problem(text: str) -> str | None:
    """Why ``text`` may not be sent to others, or ``None`` if it may.

    Args:
        text: a decoded string.

    Returns:
        A phrase naming the first bad character and its position (``a lone surrogate
        U+D800 at character 3``), or ``None``.
    """
    for i, ch in enumerate(text, start=1):
        code = ord(ch)
        if 0xD800 <= code <= 0xDFFF:
            return f"a lone surrogate U+{code:04X} at character {i}"
        if code < 0x20 or 0x7F <= code <= 0x9F:
            return f"a control character U+{code:04X} at character {i}"
        if ch in _BIDI:
            return f"a bidirectional control U+{code:04X} at character {i}"
        if (code & 0xFFFF) >= 0xFFFE or 0xFDD0 <= code <= 0xFDEF:
            return f"a noncharacter U+{code:04X} at character {i}"
    return None


def _check_text(obj: JsonDict) -> None:
    for name in _TEXT_FIELDS.get(obj["type"], ()):
        value = obj.get(name)
        if isinstance(value, str) and (why := text_problem(value)) is not None:
            raise ProtocolError("invalid", f"field {name!r}: {why}; send printable Unicode text", name)


def _decode(text: str | bytes) -> Any:
    if isinstance(text, bytes):
        raise ProtocolError("bad_json", "binary frames are not accepted; send JSON text frames", None)
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError("bad_json", f"not valid JSON: {str(exc)[:80]}", None) from None


def parse_client(text: str | bytes) -> ClientMessage:
    """Parse and validate one client-to-server frame.

    Args:
        text: the frame as received.

    Returns:
        The message record.

    Raises:
        ProtocolError: ``bad_json`` if ``text`` is binary or not JSON; ``invalid`` for a
            text field that is not printable Unicode (:func:`text_problem`); otherwise
            as :func:`validate` with ``direction="client"``.
    """
    obj = validate(_decode(text), direction="client")
    _check_text(obj)
    kind = obj["type"]
    if kind == "hello":
        return Hello(
            obj["name"],
            obj.get("token"),
            obj.get("role", "player"),
            obj.get("instance"),
            obj.get("secret"),
            obj.get("controller"),
            obj.get("occurrences"),
        )
    if kind == "act":
        return Act(obj["action"], obj.get("zone"), obj.get("number"), obj.get("seat"))
    if kind == "say":
        return Say(obj["text"])
    if kind == "emote":
        return Emote(obj["text"])
    if kind == "answer":
        return Answer(obj["item"], obj["value"])
    if kind == "look":
        return Look()
    return Bye()


def parse_server(text: str | bytes) -> ServerMessage:
    """Parse and validate one server-to-client frame (the client's side).

    Args:
        text: the frame as received.

    Returns:
        The message record.

    Raises:
        ProtocolError: as :func:`parse_client`, for server-to-client types.
    """
    obj = validate(_decode(text), direction="server")
    kind = obj["type"]
    if kind == "welcome":
        return Welcome(
            obj["player_id"],
            obj["token"],
            obj["instance"],
            obj["scenario"],
            tuple(obj["map"]),
            obj["tick_hz"],
            obj.get("quest"),
            obj.get("role", "player"),
            dict(obj.get("seats", {})),
            obj.get("phase", "waiting"),
            obj.get("study"),
            bool(obj.get("start_on_action", False)),
        )
    if kind == "state":
        return State(
            obj["tick"],
            obj["you"],
            tuple(obj["entities"]),
            tuple(obj["objects"]),
            tuple(obj["events"]),
            tuple(obj["messages"]),
            obj.get("quest"),
            tuple(obj.get("timers", ())),
            obj.get("time"),
        )
    if kind == "chat":
        return Chat(obj["from"], obj["name"], obj["kind"], obj["text"], obj["tick"])
    if kind == "episode_end":
        return EpisodeEnd(obj["outcome"], obj["metrics"], tuple(obj["questionnaire"]))
    if kind == "town_welcome":
        return TownWelcome(
            obj["player_id"],
            obj["token"],
            obj["town"],
            obj["tick_hz"],
            {k: tuple(v) for k, v in obj["levels"].items()},
            (obj["view"][0], obj["view"][1]),
            obj["near_radius"],
            obj["chat_radius"],
            tuple(obj.get("zones", ())),
            obj.get("doc", ""),
        )
    if kind == "town_state":
        return TownState(
            obj["tick"],
            obj.get("time", 0.0),
            obj["you"],
            obj["level"],
            (obj["pos"][0], obj["pos"][1]),
            tuple(obj["view"]),  # type: ignore[arg-type]
            tuple(obj["entities"]),
            tuple(obj["objects"]),
            tuple(obj["nearby"]),
            obj["zone"],
            obj["quest"],
            tuple(obj["events"]),
            tuple(obj["messages"]),
        )
    if kind == "description":
        return Description(
            obj["tick"],
            obj["place"],
            obj["text"],
            tuple(obj["exits"]),
            tuple(obj["here"]),
            tuple(obj["objects"]),
            tuple(obj["zones"]),
        )
    if kind == "occurrence_start":
        return OccurrenceStart(
            obj["zone"],
            obj["number"],
            obj["scenario"],
            obj["content_hash"],
            dict(obj["overrides"]),
            obj["seat"],
            obj["role"],
            obj["intention"],
            dict(obj["seats"]),
            obj["tick_hz"],
            tuple(obj["map"]),
            (obj["at"][0], obj["at"][1]),
            obj["level"],
            obj["tick"],
        )
    if kind == "occurrence_end":
        return OccurrenceEnd(
            obj["zone"],
            obj["number"],
            obj["seat"],
            obj["reason"],
            obj["goal_reached"],
            obj["outcome"],
            obj["metrics"],
            obj["ticks"],
            obj["tick"],
        )
    return Error(obj["code"], obj["message"], obj.get("field"))


def to_dict(msg: ClientMessage | ServerMessage) -> JsonDict:
    """The JSON object of a message record (with its ``"type"``; ``None`` optionals left out)."""
    kind = _TYPE_OF[type(msg)]
    out: JsonDict = {"type": kind}
    for name in msg.__slots__:  # type: ignore[union-attr]
        value = getattr(msg, name)
        if value is None and kind in CLIENT_TYPES:
            continue
        if isinstance(value, tuple):
            value = list(value)
        out["from" if name == "sender" else name] = value
    return out


def encode(msg: ClientMessage | ServerMessage) -> str:
    """The text frame of a message record.

    Args:
        msg: any message record.

    Returns:
        Compact JSON text.
    """
    return json.dumps(to_dict(msg), separators=(",", ":"), ensure_ascii=False)


def state_shared_part(
    tick: int,
    entities: list[JsonDict],
    objects: list[JsonDict],
    events: list[JsonDict],
    timers: list[JsonDict] | None = None,
    time: float | None = None,
) -> str:
    """The part of a ``state`` frame every client of an instance shares, encoded once a tick.

    Args:
        tick: the world tick.
        entities: entity dicts (id, name, role, pos, glyph).
        objects: object dicts.
        events: event dicts.
        timers: visible timers, if any.
        time: the server's wall-clock time of the tick, if sent.

    Returns:
        A JSON fragment to pass to :func:`encode_state`.
    """
    body: JsonDict = {"tick": tick, "entities": entities, "objects": objects, "events": events, "timers": timers or []}
    if time is not None:
        body["time"] = time
    return json.dumps(body, separators=(",", ":"), ensure_ascii=False)[1:-1]


def encode_state_common(shared: str, messages: list[str] | None = None) -> str:
    """The shared part of a tick plus the notices every client of the instance gets."""
    return '{"type":"state",' + shared + ',"messages":' + json.dumps(messages or [], ensure_ascii=False)


def encode_state_for(common: str, you: str | None, quest: Any = None) -> str:
    """A ``state`` frame for one client from :func:`encode_state_common` (``quest`` ``None``: unchanged)."""
    q = "null" if quest is None else json.dumps(quest, separators=(",", ":"), ensure_ascii=False)
    return common + ',"you":' + (json.dumps(you) if you is not None else "null") + ',"quest":' + q + "}"


def encode_state(shared: str, you: str | None, messages: list[str] | None = None, quest: Any = None) -> str:
    """A ``state`` frame for one client, from the shared part of the tick.

    Args:
        shared: the result of :func:`state_shared_part`.
        you: the client's avatar id (``None`` for an observer).
        messages: notices for this client.
        quest: this client's quest, if it changed or is shown every tick.

    Returns:
        The complete frame text.
    """
    own = json.dumps(
        {"you": you, "messages": messages or [], "quest": quest}, separators=(",", ":"), ensure_ascii=False
    )
    return '{"type":"state",' + shared + "," + own[1:]
