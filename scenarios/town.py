"""The town file: a large map of streets and rooms with encounter zones placed on it.

::

    name: harbour
    tick_hz: 4                      # the town's clock; every zone's scenario tick_hz divides it
    max_people: 64                  # joins beyond this are refused
    levels:                         # one or more map levels (floors), each a scenario-style map:
      ground:
        map: {rows: |, legend: ..., regions: ...}
      upper:
        map: {...}
    zones:
      lift_ground:
        scenario: elevator          # a shipped scenario's name, or a path relative to the town file
        set: {door_time: 8 s}       # overrides, as ``--set`` gives them
        level: ground
        at: [10, 2]                 # the scenario map's top-left cell on that level
        triggers:                   # who entering which region starts an occurrence, in which seat
          - {region: lobby, seats: [npc_0], who: any}
        link: {region: cabin, to: lift_upper}   # who is in the cabin when it ends rides to lift_upper
        cooldown: 6 s               # after an occurrence, before the zone can start again
        idle: {lift_door: closed}   # the objects' states between occurrences (default: initial)
    quests: {...}                   # errands given to people (scenarios.town_agents)
    npcs: {...}                     # agents the town drives, with a kind and a routine (scenarios.town_agents)

A zone's scenario map must fit on its level at ``at`` and agree with the level's
tiles there: every cell the scenario can walk on (and every interior wall, water
or counter cell) has the same tile kind in the town. Only the scenario map's
outer border may differ — the town opens a scenario's walls there into the
streets (an entrance), or lets a river run on. Trigger regions are the zone
scenario's regions, else the level's own regions (which must then lie on the
zone's walkable cells). Zones do not overlap.

Every problem is a :class:`~scenarios.errors.ScenarioError` naming the town file,
line, column and field (a zone's scenario errors name the scenario's file). The
text is bounded as a scenario's is (:mod:`scenarios.source`), and a town has at
most :data:`MAX_LEVELS` levels, :data:`MAX_ZONES` zones and :data:`MAX_CELLS`
cells a level.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from scenarios.errors import ScenarioError
from scenarios.loader import Scenario, load_scenario
from scenarios.source import YamlDoc, parse_yaml
from scenarios.town_agents import NpcSpec, QuestSpec, duration_ticks, parse_npcs, parse_quests
from scenarios.world_fields import FieldReader, show
from scenarios.world_map import TILES, MapSpec, parse_map

__all__ = [
    "MAX_CELLS",
    "MAX_LEVELS",
    "MAX_ZONES",
    "TOWNS_DIR",
    "TownSpec",
    "TriggerSpec",
    "ZoneSpec",
    "list_towns",
    "load_town",
    "load_town_text",
]

#: Where the shipped towns live.
TOWNS_DIR = Path(__file__).with_name("data") / "towns"
#: Most levels (floors) in a town.
MAX_LEVELS: Final = 8
#: Most zones in a town.
MAX_ZONES: Final = 64
#: Most cells on one level.
MAX_CELLS: Final = 250_000
#: The smallest ground level the town format accepts (the issue's "at least 80x40").
MIN_WIDTH: Final = 80
MIN_HEIGHT: Final = 40

_WHO = ("any", "person", "npc")

Cell = tuple[int, int]


@dataclass(frozen=True, slots=True)
class TriggerSpec:
    """Who entering which region of a zone starts an occurrence, and which seat they take.

    Attributes:
        region: the region's name (the zone scenario's, else the level's).
        cells: its cells in level coordinates, sorted.
        seats: the scenario seats an entrant takes, the first free one.
        who: ``any``, ``person`` or ``npc``: whom the trigger admits.
    """

    region: str
    cells: frozenset[Cell]
    seats: tuple[str, ...]
    who: str = "any"


@dataclass(frozen=True, slots=True)
class ZoneSpec:
    """An encounter zone: a scenario's map placed on a level of the town.

    Attributes:
        id: the zone's name.
        scenario: the loaded scenario (overrides applied).
        level: the level it sits on.
        at: the level cell of the scenario map's top-left corner.
        triggers: its triggers, in file order.
        area: the level cells the scenario can walk on (an occurrence owns them).
        link_region: the scenario region whose occupants ride to :attr:`link_to` at the end, or ``None``.
        link_to: the zone they arrive at (same relative cell), or ``None``.
        cooldown_ticks: town ticks after an occurrence before the zone can start again.
        idle: object id -> its state between occurrences.
        line: the file line of the zone (for messages).
    """

    id: str
    scenario: Scenario
    level: str
    at: Cell
    triggers: tuple[TriggerSpec, ...]
    area: frozenset[Cell]
    link_region: str | None
    link_to: str | None
    cooldown_ticks: int
    idle: Mapping[str, str]
    line: int = 0

    def to_local(self, cell: Cell) -> Cell:
        """A level cell -> the scenario map's cell."""
        return cell[0] - self.at[0], cell[1] - self.at[1]

    def to_level(self, cell: Cell) -> Cell:
        """A scenario map cell -> the level's cell."""
        return cell[0] + self.at[0], cell[1] + self.at[1]

    def region_cells(self, region: str) -> frozenset[Cell]:
        """The level cells of one of the scenario's regions (empty if it has none of that name)."""
        assert self.scenario.world is not None
        return frozenset(self.to_level(c) for c in self.scenario.world.map.regions.get(region, ()))


@dataclass(frozen=True, slots=True)
class TownSpec:
    """A loaded town.

    Attributes:
        name: the town's name.
        file: the file it came from.
        tick_hz: town ticks a second.
        levels: level name -> its map, in file order.
        zones: zone id -> zone, in file order.
        max_people: most people (persons and NPCs) at once.
        doc: its description.
        quests: quest id -> quest (:mod:`scenarios.town_agents`), in file order.
        npcs: NPC id -> the agent the town drives itself, in file order.
    """

    name: str
    file: str
    tick_hz: float
    levels: Mapping[str, MapSpec]
    zones: Mapping[str, ZoneSpec]
    max_people: int = 64
    doc: str = ""
    quests: Mapping[str, QuestSpec] = field(default_factory=dict)
    npcs: Mapping[str, NpcSpec] = field(default_factory=dict)


def list_towns() -> list[str]:
    """Names of the shipped towns (files in ``scenarios/data/towns/``), sorted."""
    return sorted(p.stem for p in TOWNS_DIR.glob("*.yaml"))


def load_town(name_or_path: str | Path) -> TownSpec:
    """Load and check a town file.

    Args:
        name_or_path: a shipped town's name (``harbour``) or a file path.

    Returns:
        The town.

    Raises:
        ScenarioError: if the file is missing or unreadable, or anything in it is wrong
            (see the module docstring); the message names file, line, column and field.
    """
    p = Path(name_or_path)
    if not p.is_file():
        cand = TOWNS_DIR / f"{name_or_path}.yaml"
        if not cand.is_file():
            shipped = ", ".join(list_towns()) or "none"
            raise ScenarioError(str(name_or_path), 0, 0, "", f"no such town file or shipped town (shipped: {shipped})")
        p = cand
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(p), 0, 0, "", f"cannot read file: {e}") from None
    return load_town_text(text, str(p))


def load_town_text(text: str, file: str = "<string>") -> TownSpec:
    """Like :func:`load_town`, from text (``file`` names it in messages and anchors relative scenario paths)."""
    doc = parse_yaml(text, file)
    p = FieldReader(doc)
    top = p.mapping(doc.data, (), "a town")
    p.keys(top, (), ("name", "doc", "tick_hz", "max_people", "levels", "zones", "quests", "npcs"))
    for req in ("tick_hz", "levels", "zones"):
        if req not in top:
            raise p.err((), f"a town needs {req!r}")
    name = p.name(top.get("name", Path(file).stem), ("name",), "name")
    tick_hz = p.number(top["tick_hz"], ("tick_hz",), "tick_hz", positive=True)
    max_people = int(p.number(top.get("max_people", 64), ("max_people",), "max_people", minimum=1))
    levels = _levels(doc, p, top["levels"])
    zraw = p.mapping(top["zones"], ("zones",), "zones")
    if not zraw:
        raise p.err(("zones",), "a town needs at least one zone")
    if len(zraw) > MAX_ZONES:
        raise p.err(("zones",), f"{len(zraw)} zones; a town may have at most {MAX_ZONES}")
    zones: dict[str, ZoneSpec] = {}
    for zid, raw in zraw.items():
        zones[zid] = _zone(doc, p, zid, raw, levels, tick_hz, zones)
    for zid, z in zones.items():
        if z.link_to is not None:
            target = zones.get(z.link_to)
            lpath = ("zones", zid, "link", "to")
            if target is None:
                raise p.err(lpath, f"no zone {z.link_to!r} (zones: {', '.join(zones)})")
            if target.scenario.path != z.scenario.path or target.id == zid:
                raise p.err(
                    lpath, f"a link joins two zones of one scenario; {z.link_to!r} plays {target.scenario.name!r}"
                )
    kw = {"zones": zones, "levels": levels, "tick_hz": tick_hz}
    quests = parse_quests(p, top["quests"], **kw) if "quests" in top else {}
    npcs = parse_npcs(p, top["npcs"], **kw) if "npcs" in top else {}
    if len(npcs) > max_people:
        raise p.err(("npcs",), f"{len(npcs)} NPCs; the town holds at most max_people={max_people}")
    return TownSpec(name, file, tick_hz, levels, zones, max_people, str(top.get("doc", "")), quests, npcs)


def _levels(doc: YamlDoc, p: FieldReader, raw: Any) -> dict[str, MapSpec]:
    lraw = p.mapping(raw, ("levels",), "levels")
    if not lraw:
        raise p.err(("levels",), "a town needs at least one level")
    if len(lraw) > MAX_LEVELS:
        raise p.err(("levels",), f"{len(lraw)} levels; a town may have at most {MAX_LEVELS}")
    levels: dict[str, MapSpec] = {}
    for i, (lname, lv) in enumerate(lraw.items()):
        base = ("levels", lname)
        lv = p.mapping(lv, base, f"level {lname!r}")
        p.keys(lv, base, ("map",))
        if "map" not in lv:
            raise p.err(base, f"level {lname!r} needs a 'map'")
        mp = _parse_level_map(doc, base, lv["map"])
        if mp.width * mp.height > MAX_CELLS:
            raise p.err(base + ("map",), f"{mp.width}x{mp.height} cells; a level may have at most {MAX_CELLS}")
        if i == 0 and (mp.width < MIN_WIDTH or mp.height < MIN_HEIGHT):
            raise p.err(
                base + ("map", "rows"),
                f"the first level is {mp.width}x{mp.height}; a town's ground is at least {MIN_WIDTH}x{MIN_HEIGHT}",
            )
        levels[lname] = mp
    return levels


def _parse_level_map(doc: YamlDoc, base: tuple[str | int, ...], raw: Any) -> MapSpec:
    """A level's ``map:`` through the scenario map parser, its errors' fields prefixed by the level's path."""
    n = len(base)
    marks = {("map", *k[n + 1 :]): v for k, v in doc.marks.items() if k[: n + 1] == (*base, "map")}
    sub = YamlDoc(file=doc.file, data={"map": raw}, marks=marks)
    try:
        return parse_map(FieldReader(sub), raw)
    except ScenarioError as e:
        prefix = ".".join(str(b) for b in base)
        raise ScenarioError(e.file, e.line, e.column, f"{prefix}.{e.path}" if e.path else prefix, e.message) from None


def _zone(
    doc: YamlDoc,
    p: FieldReader,
    zid: str,
    raw: Any,
    levels: Mapping[str, MapSpec],
    tick_hz: float,
    earlier: Mapping[str, ZoneSpec],
) -> ZoneSpec:
    zp: tuple[str | int, ...] = ("zones", zid)
    z = p.mapping(raw, zp, f"zone {zid!r}")
    p.keys(z, zp, ("scenario", "set", "level", "at", "triggers", "link", "cooldown", "idle"))
    for req in ("scenario", "level", "at", "triggers"):
        if req not in z:
            raise p.err(zp, f"zone {zid!r} needs {req!r}")
    scenario = _zone_scenario(doc, p, zp, z)
    world = scenario.world
    if world is None:
        raise p.err(zp + ("scenario",), f"scenario {scenario.name!r} has no map/world/grounding: a zone needs a world")
    ratio = tick_hz / world.tick_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise p.err(
            zp + ("scenario",),
            f"scenario {scenario.name!r} runs at {world.tick_hz:g} Hz, which does not divide the town's {tick_hz:g} Hz",
        )
    level = p.name(z["level"], zp + ("level",), "level")
    if level not in levels:
        raise p.err(zp + ("level",), f"no level {level!r} (levels: {', '.join(levels)})")
    mp = levels[level]
    at_raw = z["at"]
    if not (isinstance(at_raw, list) and len(at_raw) == 2 and all(type(v) is int for v in at_raw)):
        raise p.err(zp + ("at",), f"at is [x, y] (the scenario map's top-left cell), got {show(at_raw)}")
    ax, ay = at_raw
    sm = world.map
    if ax < 0 or ay < 0 or ax + sm.width > mp.width or ay + sm.height > mp.height:
        raise p.err(
            zp + ("at",),
            f"scenario {scenario.name!r}'s {sm.width}x{sm.height} map at [{ax}, {ay}] does not fit on level "
            f"{level!r} ({mp.width}x{mp.height})",
        )
    area: set[Cell] = set()
    for y in range(sm.height):
        for x in range(sm.width):
            want, have = sm.tiles[y][x], mp.tiles[ay + y][ax + x]
            border = x in (0, sm.width - 1) or y in (0, sm.height - 1)
            if TILES[want][0]:
                area.add((ax + x, ay + y))
            if want != have and not (border and not TILES[want][0]):
                raise p.err(
                    zp + ("at",),
                    f"the town's tile at [{ax + x}, {ay + y}] of level {level!r} is {have}, but scenario "
                    f"{scenario.name!r} has {want} there (its cell [{x}, {y}]): the maps disagree",
                )
    for other in earlier.values():
        if other.level == level and other.area & area:
            c = min(other.area & area)
            raise p.err(zp + ("at",), f"zone {zid!r} overlaps zone {other.id!r} at {list(c)} of level {level!r}")
    place = {"at": (ax, ay)}
    triggers = _triggers(p, zp, z["triggers"], scenario, mp, place["at"], frozenset(area))
    link_region = link_to = None
    if "link" in z:
        lp = zp + ("link",)
        link = p.mapping(z["link"], lp, "link")
        p.keys(link, lp, ("region", "to"))
        if "region" not in link or "to" not in link:
            raise p.err(lp, "a link is {region: REGION, to: ZONE}")
        link_region = p.name(link["region"], lp + ("region",), "region")
        if link_region not in sm.regions:
            raise p.err(
                lp + ("region",), f"unknown region {link_region!r} (the scenario has: {', '.join(sorted(sm.regions))})"
            )
        link_to = p.name(link["to"], lp + ("to",), "zone")
    cooldown_ticks = 0
    if "cooldown" in z:
        cooldown_ticks = duration_ticks(p, zp + ("cooldown",), z["cooldown"], tick_hz)
    idle: dict[str, str] = {oid: o.initial for oid, o in world.objects.items()}
    if "idle" in z:
        ip = zp + ("idle",)
        for oid, state in p.mapping(z["idle"], ip, "idle").items():
            if oid not in world.objects:
                raise p.err(
                    ip + (oid,),
                    f"no object {oid!r} in {scenario.name!r} (objects: {', '.join(world.objects) or 'none'})",
                )
            if state not in world.objects[oid].states:
                raise p.err(
                    ip + (oid,), f"{oid!r} has no state {show(state)} (states: {', '.join(world.objects[oid].states)})"
                )
            idle[oid] = state
    line = doc.where(zp)[0]
    return ZoneSpec(
        zid, scenario, level, (ax, ay), triggers, frozenset(area), link_region, link_to, cooldown_ticks, idle, line
    )


def _zone_scenario(doc: YamlDoc, p: FieldReader, zp: tuple[str | int, ...], z: dict[str, Any]) -> Scenario:
    name = p.name(z["scenario"], zp + ("scenario",), "scenario")
    overrides: dict[str, str] = {}
    if "set" in z:
        for k, v in p.mapping(z["set"], zp + ("set",), "set").items():
            if isinstance(v, bool) or not isinstance(v, int | float | str):
                raise p.err(zp + ("set", k), f"an override is a number or a duration, got {show(v)}")
            overrides[k] = str(v)
    near = Path(doc.file).parent / name
    target: str | Path = near if near.is_file() else name
    try:
        return load_scenario(target, overrides)
    except ScenarioError as e:
        if e.line:  # an error inside the scenario file names that file
            raise
        if e.path.startswith("parameters."):  # a bad override: located at the town's `set:` entry
            key = e.path.split(".", 1)[1]
            at = zp + ("set", key) if key in z.get("set", {}) else zp + ("set",)
            raise ScenarioError(doc.file, *doc.where(at), ".".join(map(str, zp + ("set",))), e.message) from None
        raise p.err(zp + ("scenario",), e.message) from None


def _triggers(
    p: FieldReader,
    zp: tuple[str | int, ...],
    raw: Any,
    scenario: Scenario,
    mp: MapSpec,
    at: Cell,
    area: frozenset[Cell],
) -> tuple[TriggerSpec, ...]:
    tp = zp + ("triggers",)
    if not isinstance(raw, list) or not raw:
        raise p.err(tp, f"triggers must be a non-empty list, got {show(raw)}")
    assert scenario.world is not None
    world = scenario.world
    out = []
    for i, t in enumerate(raw):
        ip = tp + (i,)
        t = p.mapping(t, ip, "a trigger")
        p.keys(t, ip, ("region", "seats", "who"))
        if "region" not in t or "seats" not in t:
            raise p.err(ip, "a trigger is {region: REGION, seats: [SEAT, ...], who: any|person|npc}")
        region = p.name(t["region"], ip + ("region",), "region")
        if region in world.map.regions:
            cells = frozenset((x + at[0], y + at[1]) for x, y in world.map.regions[region])
        elif region in mp.regions:
            cells = frozenset(mp.regions[region])
            if not cells <= area:
                c = min(cells - area)
                raise p.err(ip + ("region",), f"level region {region!r} leaves the zone's walkable cells at {list(c)}")
        else:
            known = ", ".join(sorted(world.map.regions))
            raise p.err(ip + ("region",), f"unknown region {region!r} (the scenario has: {known}; or a level region)")
        seats = p.names(t["seats"], ip + ("seats",), "seats")
        for j, s in enumerate(seats):
            if s not in world.seats:
                at_path = ip + ("seats",) + ((j,) if isinstance(t["seats"], list) else ())
                raise p.err(at_path, f"no seat {s!r} in {scenario.name!r} (seats: {', '.join(world.seats)})")
        who = t.get("who", "any")
        if who not in _WHO:
            raise p.err(ip + ("who",), f"who is one of {', '.join(_WHO)}, got {show(who)}")
        out.append(TriggerSpec(region, cells, seats, who))
    return tuple(out)
