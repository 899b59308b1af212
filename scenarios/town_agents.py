"""The town file's ``quests:`` and ``npcs:`` sections: errands through zones, and who runs them.

::

    quests:                          # what a person who joins is sent to do
      parcel:
        text: Take the parcel to the office on the second floor
        steps:
          - {zone: lift_ground, text: "Take the lift up"}
          - {zone: post_office, text: "Hand the parcel in at the counter", intention: queuing}
      bread:
        text: Buy bread before the shop closes, then cross the bridge
        steps:
          - {zone: bakery, text: "Buy bread before the shop closes"}      # intention drawn from the prior
          - {zone: bridge_north, text: "Cross the river", intention: cross}
    npcs:                            # agents the town drives itself
      baker:
        name: Bo
        kind: reactive               # a controller name (pogsmdp, pomdp, mdp, reactive, scripted:...) or client
        spawn: square                # a spawn point of any level
        routine:                     # errands, looped for ever
          - {zone: bakery, wait: 4 s}
          - {to: [70, 20], level: ground, wait: 10 s}

A *step* (of a quest or a routine) is ``{zone: ZONE}`` (take part in an occurrence of
that zone; done when it ends with the step's goal reached, else tried again) or
``{to: [x, y], level: LEVEL}`` (done on standing there), with an optional ``text``,
``wait`` (a duration to stand before the next step) and, for a zone step,
``intention``: a value of the intention of a seat the zone gives (who takes part
there plays it with that intention; a quest step without one whose seat has an
intention gets a value drawn from the scenario's prior when the quest is given, so
the intention is the quest's and known to the logs). ``goal: any`` makes a zone
step done whether or not the goal was reached (the lift you rode, or not).

Every problem is a :class:`~scenarios.errors.ScenarioError` naming the town file,
line, column and field, as the rest of :mod:`scenarios.town`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

from scenarios.durations import DURATION_HINT, DurationError, TimeBase, parse_duration
from scenarios.world_fields import FieldReader, show
from scenarios.world_map import TILES, MapSpec

if TYPE_CHECKING:
    from scenarios.town import ZoneSpec

__all__ = [
    "CLIENT_KINDS",
    "MAX_STEPS",
    "NpcSpec",
    "QuestSpec",
    "StepSpec",
    "duration_ticks",
    "parse_npcs",
    "parse_quests",
]

#: Most steps in one quest or routine.
MAX_STEPS: Final = 64
#: The kinds whose moves come from a client of the host (a person in the NPC seat, a remote NPC).
CLIENT_KINDS: Final = ("client", "person", "remote")

Cell = tuple[int, int]


@dataclass(frozen=True, slots=True)
class StepSpec:
    """One step of a quest or a routine.

    Attributes:
        text: what it says (one line).
        zone: the zone to take part in, or ``None`` for a walk.
        level: the level of ``cell`` (a walk), else the zone's level.
        cell: the cell to reach (a walk), or ``None``.
        intention: the intention value the taker plays the zone with, ``None``: not set.
        wait_ticks: town ticks to stand after the step is done.
        need_goal: a zone step is done only when its goal was reached (else it is tried again).
    """

    text: str
    zone: str | None
    level: str
    cell: Cell | None = None
    intention: str | None = None
    wait_ticks: int = 0
    need_goal: bool = True


@dataclass(frozen=True, slots=True)
class QuestSpec:
    """A quest: its one-line text and its steps, in order."""

    id: str
    text: str
    steps: tuple[StepSpec, ...]


@dataclass(frozen=True, slots=True)
class NpcSpec:
    """An NPC of the town file: who, which controller kind, where it starts, its routine (looped).

    Attributes:
        id: its town id.
        name: display name.
        kind: a controller name, or one of :data:`CLIENT_KINDS` (its moves come from a client).
        spawn: the spawn point it joins at.
        routine: its errands, looped.
        role: ``npc`` (a person-role agent is a scripted town person).
    """

    id: str
    name: str
    kind: str
    spawn: str
    routine: tuple[StepSpec, ...]
    role: str = "npc"


def duration_ticks(p: FieldReader, path: tuple[str | int, ...], raw: Any, tick_hz: float) -> int:
    """A town file's duration field (``2 s``, ``500 ms``, zero allowed) in whole town ticks.

    Raises:
        ScenarioError: (through ``p``) naming the field if ``raw`` is not a duration.
    """
    try:
        seconds = parse_duration(raw, TimeBase(tick_hz=tick_hz), allow_zero=True)
    except DurationError:
        raise p.err(path, f"expected {DURATION_HINT}, got {show(raw)}") from None
    return round(seconds * tick_hz)


def _intention_values(zone: ZoneSpec, role: str) -> dict[str, tuple[str, ...]]:
    """Seat -> its intention's values, for the seats of ``zone``'s triggers that admit ``role``."""
    world = zone.scenario.world
    assert world is not None  # a zone's scenario has a world (scenarios.town checks it)
    out: dict[str, tuple[str, ...]] = {}
    for t in zone.triggers:
        if t.who not in ("any", role):
            continue
        for seat in t.seats:
            s = world.seats[seat]
            if s.intention is not None:
                out.setdefault(seat, tuple(s.goals))
    return out


def parse_steps(
    p: FieldReader,
    path: tuple[str | int, ...],
    raw: Any,
    *,
    zones: Mapping[str, ZoneSpec],
    levels: Mapping[str, MapSpec],
    tick_hz: float,
    role: str,
) -> tuple[StepSpec, ...]:
    """The steps of a quest or a routine (see the module docstring).

    Raises:
        ScenarioError: naming the step's field when a zone, level, cell, intention or
            wait is wrong, or the list is empty or too long.
    """
    if not isinstance(raw, list) or not raw:
        raise p.err(path, f"steps must be a non-empty list, got {show(raw)}")
    if len(raw) > MAX_STEPS:
        raise p.err(path, f"{len(raw)} steps; at most {MAX_STEPS}")
    out = []
    for i, s in enumerate(raw):
        sp = path + (i,)
        s = p.mapping(s, sp, "a step")
        p.keys(s, sp, ("zone", "to", "level", "text", "wait", "intention", "goal"))
        if ("zone" in s) == ("to" in s):
            raise p.err(sp, "a step is {zone: ZONE} or {to: [x, y], level: LEVEL}")
        wait = duration_ticks(p, sp + ("wait",), s["wait"], tick_hz) if "wait" in s else 0
        text = s.get("text", "")
        if not isinstance(text, str):
            raise p.err(sp + ("text",), f"text must be a string, got {show(text)}")
        if "zone" in s:
            zid = p.name(s["zone"], sp + ("zone",), "zone")
            if zid not in zones:
                raise p.err(sp + ("zone",), f"no zone {zid!r} (zones: {', '.join(zones)})")
            z = zones[zid]
            intention = None
            if "intention" in s:
                intention = p.name(s["intention"], sp + ("intention",), "intention")
                values = _intention_values(z, role)
                if not any(intention in v for v in values.values()):
                    have = sorted({x for v in values.values() for x in v})
                    raise p.err(
                        sp + ("intention",),
                        f"zone {zid!r} gives a {role} no seat with intention value {intention!r} "
                        f"(values: {', '.join(have) or 'none: its seats have fixed goals'})",
                    )
            goal = s.get("goal", "reached")
            if goal not in ("reached", "any"):
                raise p.err(sp + ("goal",), f"goal is 'reached' or 'any', got {show(goal)}")
            text = text or f"{z.scenario.name} at {zid}"
            out.append(StepSpec(text, zid, z.level, None, intention, wait, goal == "reached"))
            continue
        if "intention" in s or "goal" in s:
            bad = "intention" if "intention" in s else "goal"
            raise p.err(sp + (bad,), "only a zone step has an intention or a goal")
        if "level" not in s:
            raise p.err(sp, "a walk step {to: [x, y]} needs its level")
        level = p.name(s["level"], sp + ("level",), "level")
        if level not in levels:
            raise p.err(sp + ("level",), f"no level {level!r} (levels: {', '.join(levels)})")
        to = s["to"]
        if not (isinstance(to, list) and len(to) == 2 and all(type(v) is int for v in to)):
            raise p.err(sp + ("to",), f"to is [x, y], got {show(to)}")
        mp = levels[level]
        x, y = to
        if not (0 <= x < mp.width and 0 <= y < mp.height) or not TILES[mp.tiles[y][x]][0]:
            raise p.err(sp + ("to",), f"[{x}, {y}] is not a walkable cell of level {level!r}")
        out.append(StepSpec(text or f"walk to [{x}, {y}] on {level}", None, level, (x, y), None, wait))
    return tuple(out)


def parse_quests(
    p: FieldReader, raw: Any, *, zones: Mapping[str, ZoneSpec], levels: Mapping[str, MapSpec], tick_hz: float
) -> dict[str, QuestSpec]:
    """The ``quests:`` section.

    Raises:
        ScenarioError: on a bad quest (named by its field).
    """
    qraw = p.mapping(raw, ("quests",), "quests")
    out = {}
    for qid, q in qraw.items():
        qp = ("quests", qid)
        q = p.mapping(q, qp, f"quest {qid!r}")
        p.keys(q, qp, ("text", "steps"))
        if "text" not in q or "steps" not in q:
            raise p.err(qp, f"quest {qid!r} needs 'text' and 'steps'")
        if not isinstance(q["text"], str) or not q["text"].strip() or "\n" in q["text"].strip():
            raise p.err(qp + ("text",), f"a quest's text is one line, got {show(q['text'])}")
        steps = parse_steps(p, qp + ("steps",), q["steps"], zones=zones, levels=levels, tick_hz=tick_hz, role="person")
        out[qid] = QuestSpec(qid, q["text"].strip(), steps)
    return out


def parse_npcs(
    p: FieldReader,
    raw: Any,
    *,
    zones: Mapping[str, ZoneSpec],
    levels: Mapping[str, MapSpec],
    tick_hz: float,
) -> dict[str, NpcSpec]:
    """The ``npcs:`` section.

    Raises:
        ScenarioError: on a bad NPC (named by its field): an unknown spawn, a kind that
            is not a name, a bad routine.
    """
    nraw = p.mapping(raw, ("npcs",), "npcs")
    spawns = {s for mp in levels.values() for s in mp.spawns}
    out = {}
    for nid, n in nraw.items():
        np_ = ("npcs", nid)
        n = p.mapping(n, np_, f"npc {nid!r}")
        p.keys(n, np_, ("name", "kind", "spawn", "routine", "role"))
        for req in ("kind", "spawn", "routine"):
            if req not in n:
                raise p.err(np_, f"npc {nid!r} needs {req!r}")
        kind = p.name(n["kind"], np_ + ("kind",), "kind")
        spawn = p.name(n["spawn"], np_ + ("spawn",), "spawn")
        if spawn not in spawns:
            raise p.err(np_ + ("spawn",), f"no spawn {spawn!r} (spawns: {', '.join(sorted(spawns)) or 'none'})")
        role = n.get("role", "npc")
        if role not in ("npc", "person"):
            raise p.err(np_ + ("role",), f"role is 'npc' or 'person', got {show(role)}")
        name = n.get("name", nid)
        if not isinstance(name, str) or not name:
            raise p.err(np_ + ("name",), f"name must be a name, got {show(name)}")
        routine = parse_steps(
            p, np_ + ("routine",), n["routine"], zones=zones, levels=levels, tick_hz=tick_hz, role=role
        )
        out[nid] = NpcSpec(nid, name, kind, spawn, routine, role)
    return out
