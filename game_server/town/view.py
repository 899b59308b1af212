"""What one person in the town sees: a viewport, who is near, their zone and quest, and ``look``.

Pure reading of a :class:`~game_server.town.world.TownWorld`'s public state (its
people, zones, occurrences, maps and tick); no sockets, no clock. The server calls
:meth:`TownView.refresh` once a tick (it indexes everyone by level, as arrays of
positions, and encodes each entity once a tick), then :meth:`TownView.state_json`
(or :meth:`TownView.state`) for each connected person, :meth:`TownView.hearers` for
local chat and :meth:`TownView.describe` for a ``look``.

Distances are Chebyshev (``max(|dx|, |dy|)``): a radius *r* is the square of side
``2r + 1`` around you, on your level. Everyone in the town is an *entity*: town
people and NPCs (``role`` ``person``/``npc``) and the extras of running occurrences
(``role`` ``extra``, id ``zone/seat``), who belong to their occurrence.

``look`` follows Evennia's conventions for a room: the place's name (the zone you
stand in, else a named region of the level, else the street), a line of exits
(``Exits: north, east``; a step into a zone whose encounter is on says so), who is
here (within the near radius, nearest first, with where), the objects around and
their states (``the lift_door (door) is open, closes in 3 s``), and the zones near.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from game_server.world import Action

__all__ = ["MAX_NEARBY", "TownView", "direction", "glyph_of"]

#: A state's ``nearby`` lists at most this many, nearest first (``look`` says how many more).
MAX_NEARBY: Final = 12

Cell = tuple[int, int]
_DIRS: Final = ((Action.NORTH, "north"), (Action.SOUTH, "south"), (Action.EAST, "east"), (Action.WEST, "west"))


def _dump(value: Any) -> str:
    """Compact JSON, as the protocol writes it."""
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False)


def glyph_of(role: str) -> str:
    """The glyph an entity of ``role`` is drawn with: ``P`` person, ``N`` NPC, ``x`` an occurrence's extra."""
    return {"person": "P", "npc": "N"}.get(role, "x")


@functools.lru_cache(maxsize=4096)
def direction(dx: int, dy: int) -> str:
    """Where ``(dx, dy)`` lies, in words: ``here``, ``3 north``, ``2 south, 5 east``."""
    parts = []
    if dy:
        parts.append(f"{abs(dy)} {'south' if dy > 0 else 'north'}")
    if dx:
        parts.append(f"{abs(dx)} {'east' if dx > 0 else 'west'}")
    return ", ".join(parts) or "here"


@dataclass(frozen=True, slots=True)
class _Ent:
    id: str
    name: str
    role: str
    level: str
    cell: Cell
    zone: str | None

    def to_dict(self) -> dict[str, Any]:
        """The entity as a state lists it: ``{id, role, pos}``, ``zone`` in an occurrence, ``glyph`` for an extra."""
        d: dict[str, Any] = {"id": self.id, "role": self.role, "pos": [self.cell[0], self.cell[1]]}
        if self.zone is not None:
            d["zone"] = self.zone
        if self.role == "extra":
            d["glyph"] = glyph_of(self.role)
        return d


class _LevelIndex:
    """Everyone on one level after a tick, as arrays (positions, the order of their ids) for fast queries."""

    def __init__(self, ents: list[_Ent]) -> None:
        self.ents = ents
        self.xs = np.fromiter((e.cell[0] for e in ents), dtype=np.int32, count=len(ents))
        self.ys = np.fromiter((e.cell[1] for e in ents), dtype=np.int32, count=len(ents))
        self.xs_list = [e.cell[0] for e in ents]
        self.ys_list = [e.cell[1] for e in ents]
        order = sorted(range(len(ents)), key=lambda j: ents[j].id)
        self.rank = np.empty(len(ents), dtype=np.int32)
        self.rank[order] = np.arange(len(ents), dtype=np.int32)
        self.pos_of = {e.id: j for j, e in enumerate(ents)}
        self._encoded: list[str] | None = None
        self._heads: list[str | None] = [None] * len(ents)

    def inside(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """Indices of the entities inside the rectangle ``[x0, x1] x [y0, y1]``."""
        xs, ys = self.xs, self.ys
        return np.flatnonzero((xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1))

    def near_head(self, j: int) -> str:
        """The fixed part of entity ``j``'s ``nearby`` entry (its id, name, role and glyph), encoded once a tick."""
        head = self._heads[j]
        if head is None:
            e = self.ents[j]
            head = self._heads[j] = _dump({"id": e.id, "name": e.name, "role": e.role, "glyph": glyph_of(e.role)})[1:-1]
        return head

    def encoded(self) -> list[str]:
        """Each entity's JSON (:meth:`_Ent.to_dict`), encoded once."""
        if self._encoded is None:
            self._encoded = [_dump(e.to_dict()) for e in self.ents]
        return self._encoded


class TownView:
    """Per-person views of one town (see the module docstring).

    Args:
        town: the running town.
        width: viewport width in cells (odd numbers centre you exactly).
        height: viewport height in cells.
        near_radius: who counts as near (``nearby``, ``look``'s "here").
        chat_radius: who hears a ``say`` or an ``emote``.

    Raises:
        ValueError: if a size or radius is not positive (zero radii are allowed).
    """

    def __init__(
        self, town: Any, *, width: int = 61, height: int = 21, near_radius: int = 8, chat_radius: int = 8
    ) -> None:
        if width < 1 or height < 1 or near_radius < 0 or chat_radius < 0:
            raise ValueError(
                f"viewport {width}x{height} must be at least 1x1 and the radii ({near_radius}, {chat_radius}) >= 0"
            )
        self.town = town
        self.width = width
        self.height = height
        self.near_radius = near_radius
        self.chat_radius = chat_radius
        self._levels: dict[str, _LevelIndex] = {}
        self._by_id: dict[str, _Ent] = {}
        #: (level, x, y) -> zone id, for every cell of every zone's area
        self._zone_at: dict[tuple[str, int, int], str] = {}
        #: zone id -> object id -> (kind, level cells)
        self._object_cells: dict[str, dict[str, tuple[str, list[list[int]]]]] = {}
        #: level -> ((cell, name) for every cell of a named level region)
        self._region_at: dict[tuple[str, int, int], str] = {}
        for zid, zs in town.zones.items():
            z = zs.spec
            for x, y in z.area:
                self._zone_at[(z.level, x, y)] = zid
            objs = {}
            if z.scenario.world is not None:
                for oid, o in z.scenario.world.objects.items():
                    cells = sorted(z.to_level(c) for c in o.cells)
                    objs[oid] = (o.kind, [[x, y] for x, y in cells])
            self._object_cells[zid] = objs
        #: level -> (zone, object, kind, cells, bounding box) of every zone object on it
        self._level_objects: dict[str, list[tuple[str, str, str, list[list[int]], tuple[int, int, int, int]]]] = {}
        for zid, objs in self._object_cells.items():
            for oid, (kind, cells) in objs.items():
                box = (
                    min(c[0] for c in cells),
                    min(c[1] for c in cells),
                    max(c[0] for c in cells),
                    max(c[1] for c in cells),
                )
                self._level_objects.setdefault(town.zones[zid].spec.level, []).append((zid, oid, kind, cells, box))
        for level, mp in town.town.levels.items():
            for name, cells in mp.regions.items():
                for x, y in cells:
                    self._region_at.setdefault((level, x, y), name)
        self._objects: dict[str, dict[str, Any]] = {}
        self._extras_goal: dict[str, str] = {}
        self._objs_json: dict[tuple[tuple[str, str], ...], str] = {}
        self._quests_json: dict[tuple[str, str, bool], str] = {}
        self._strs_json: dict[str, str] = {}
        #: whether everyone within the near radius is always inside one's viewport (see :meth:`viewport`)
        self._near_in_view = near_radius <= (width - 1) // 2 and near_radius <= (height - 1) // 2

    # ------------------------------------------------------------ the tick's index

    def refresh(self) -> None:
        """Index everyone's place after a tick (call before the tick's :meth:`state` calls)."""
        town = self.town
        by_id: dict[str, _Ent] = {}
        ents: list[_Ent] = [_Ent(p.id, p.name, p.role, p.level, p.cell, p.zone) for p in town.people.values()]
        self._objects = {}
        for zid, zs in town.zones.items():
            occ = zs.occurrence
            if occ is None:
                states = dict(zs.objects)
                seconds: dict[str, float] = {}
            else:
                snap_objs = occ.world.snapshot()["objects"]
                states = {o["id"]: o["state"] for o in snap_objs}
                seconds = {o["id"]: o["seconds_left"] for o in snap_objs if "seconds_left" in o}
                z = zs.spec
                for a in occ.world.agents:
                    if a.id in occ.controllers:
                        cell = z.to_level(occ.world.position(a.id))
                        ents.append(_Ent(f"{zid}/{a.id}", a.name, "extra", z.level, cell, zid))
            self._objects[zid] = {"states": states, "seconds": seconds}
        by_level: dict[str, list[_Ent]] = {}
        for e in ents:
            by_id[e.id] = e
            by_level.setdefault(e.level, []).append(e)
        self._by_id = by_id
        self._levels = {level: _LevelIndex(es) for level, es in by_level.items()}
        self._objs_json = {}

    def _within(self, level: str, x0: int, y0: int, x1: int, y1: int) -> list[_Ent]:
        """Every indexed entity on ``level`` inside the rectangle ``[x0, x1] x [y0, y1]``, in index order."""
        idx = self._levels.get(level)
        return [] if idx is None else [idx.ents[j] for j in idx.inside(x0, y0, x1, y1)]

    def near(self, pid: str, radius: int) -> list[tuple[int, str, Any]]:
        """``(distance, id, entity)`` of everyone else within ``radius`` of ``pid``, nearest first (ties by id)."""
        me = self._by_id.get(pid)
        if me is None:
            return []
        idx = self._levels[me.level]
        d = np.maximum(np.abs(idx.xs - me.cell[0]), np.abs(idx.ys - me.cell[1]))
        cand = np.flatnonzero(d <= radius)
        cand = cand[cand != idx.pos_of[pid]]
        order = cand[np.lexsort((idx.rank[cand], d[cand]))]
        return [(int(d[j]), idx.ents[j].id, idx.ents[j]) for j in order]

    def nearest(self, pid: str, radius: int, k: int) -> list[tuple[int, str, Any]]:
        """The ``k`` first of :meth:`near` (``pid``, ``radius``)."""
        return self.near(pid, radius)[:k]

    def hearers(self, pid: str) -> list[str]:
        """The town ids within :attr:`chat_radius` of ``pid`` on their level, ``pid`` included (extras excluded)."""
        if pid not in self._by_id:
            return []
        return [pid] + [i for _d, i, e in self.near(pid, self.chat_radius) if e.role != "extra"]

    def viewport(self, pid: str) -> tuple[str, int, int, int, int]:
        """``(level, x0, y0, width, height)`` of ``pid``'s viewport: centred on them, kept on the level."""
        p = self.town.people[pid]
        gm = self.town.maps[p.level]
        w, h = min(self.width, gm.width), min(self.height, gm.height)
        x0 = min(max(0, p.cell[0] - w // 2), gm.width - w)
        y0 = min(max(0, p.cell[1] - h // 2), gm.height - h)
        return p.level, x0, y0, w, h

    # ------------------------------------------------------------ what one person sees

    def zone_info(self, pid: str) -> dict[str, Any] | None:
        """The zone ``pid`` is in: ``{id, scenario, status, occurrence, seat, goal}``, or ``None`` on the streets."""
        p = self.town.people[pid]
        zid = p.zone or self._zone_at.get((p.level, p.cell[0], p.cell[1]))
        if zid is None:
            return None
        zs = self.town.zones[zid]
        occ = zs.occurrence
        info: dict[str, Any] = {
            "id": zid,
            "scenario": zs.spec.scenario.name,
            "status": zs.status(self.town.tick),
            "occurrence": occ.number if occ is not None else None,
            "seat": None,
            "goal": None,
        }
        if occ is not None and p.zone == zid and pid in occ.seat_of:
            seat = occ.seat_of[pid]
            info["seat"] = seat
            quest = occ.world.quest(seat)
            if isinstance(quest, dict):
                info["goal"] = quest.get("text")
        return info

    def quest(self, pid: str) -> dict[str, Any] | None:
        """``pid``'s town quest ``{text, step, done}`` (from ``TownWorld.quest_of`` if the town has it), or ``None``."""
        quest_of = getattr(self.town, "quest_of", None)
        if quest_of is None:
            return None
        q = quest_of(pid)
        if q is None:
            return None
        return {
            "text": str(getattr(q, "text", "")),
            "step": str(getattr(q, "step", "") or ""),
            "done": bool(getattr(q, "done", False)),
        }

    def objects_in(self, level: str, x0: int, y0: int, x1: int, y1: int) -> list[dict[str, Any]]:
        """Zone objects with a cell inside the rectangle: ``{zone, id, kind, state, cells, seconds_left?}``."""
        out = []
        for zid, oid, kind, cells, (bx0, by0, bx1, by1) in self._level_objects.get(level, ()):
            if bx1 < x0 or bx0 > x1 or by1 < y0 or by0 > y1:
                continue
            if not any(x0 <= c[0] <= x1 and y0 <= c[1] <= y1 for c in cells):
                continue
            now = self._objects.get(zid, {"states": {}, "seconds": {}})
            d: dict[str, Any] = {"zone": zid, "id": oid, "kind": kind, "state": now["states"].get(oid), "cells": cells}
            if oid in now["seconds"]:
                d["seconds_left"] = now["seconds"][oid]
            out.append(d)
        return out

    def _rest(self, pid: str, level: str, x0: int, y0: int, w: int, h: int) -> dict[str, Any]:
        """Everything of ``pid``'s state but the entities."""
        p = self.town.people[pid]
        nearby = [
            {
                "id": i,
                "name": e.name,
                "role": e.role,
                "glyph": glyph_of(e.role),
                "dist": d,
                "where": direction(e.cell[0] - p.cell[0], e.cell[1] - p.cell[1]),
            }
            for d, i, e in self.nearest(pid, self.near_radius, MAX_NEARBY)
        ]
        return {
            "tick": self.town.tick,
            "you": pid,
            "level": level,
            "pos": [p.cell[0], p.cell[1]],
            "view": [x0, y0, w, h],
            "objects": self.objects_in(level, x0, y0, x0 + w - 1, y0 + h - 1),
            "nearby": nearby,
            "zone": self.zone_info(pid),
            "quest": self.quest(pid),
        }

    def state(self, pid: str) -> dict[str, Any]:
        """The body of ``pid``'s ``town_state`` (without ``type``, ``time``, ``events`` and ``messages``).

        ``nearby`` lists the :data:`MAX_NEARBY` nearest at most; ``entities`` everyone in the viewport.

        Raises:
            KeyError: if ``pid`` is not in the town.
        """
        level, x0, y0, w, h = self.viewport(pid)
        ents = [e.to_dict() for e in self._within(level, x0, y0, x0 + w - 1, y0 + h - 1)]
        return {**self._rest(pid, level, x0, y0, w, h), "entities": ents}

    def state_json(self, pid: str) -> str:
        """:meth:`state` as JSON text (an object, the same as ``json.dumps(state(pid))`` decodes to), built fast.

        A crowd's states are the server's main cost, so each entity (and each
        ``nearby`` entry's fixed part, each quest, each set of objects in a view) is
        encoded once a tick and a state is put together from those pieces; when the
        near square fits in the viewport, the near are found among the viewport's
        entities.

        Raises:
            KeyError: if ``pid`` is not in the town.
        """
        p = self.town.people[pid]
        level, x0, y0, w, h = self.viewport(pid)
        x1, y1 = x0 + w - 1, y0 + h - 1
        idx = self._levels[level]
        enc = idx.encoded()
        inside = idx.inside(x0, y0, x1, y1)
        ents = ",".join([enc[j] for j in inside.tolist()])
        px, py = p.cell
        r = self.near_radius
        if self._near_in_view:
            cand = inside
        else:
            cand = idx.inside(px - r, py - r, px + r, py + r)
        d = np.maximum(np.abs(idx.xs[cand] - px), np.abs(idx.ys[cand] - py))
        keep = (d <= r) & (cand != idx.pos_of[pid])
        cand, d = cand[keep], d[keep]
        order = np.lexsort((idx.rank[cand], d))[:MAX_NEARBY]
        near = []
        xs, ys, head = idx.xs_list, idx.ys_list, idx.near_head
        for j, dj in zip(cand[order].tolist(), d[order].tolist(), strict=True):
            near.append(f'{{{head(j)},"dist":{dj},"where":"{direction(xs[j] - px, ys[j] - py)}"}}')
        objs = self._objects_json(level, x0, y0, x1, y1)
        zone = self.zone_info(pid) if p.zone is not None or (level, px, py) in self._zone_at else None
        quest = self._quest_json(pid)
        return (
            f'{{"tick":{self.town.tick},"you":{self._str_json(pid)},"level":{self._str_json(level)},"pos":[{px},{py}],'
            f'"view":[{x0},{y0},{w},{h}],"objects":{objs},"nearby":[{",".join(near)}],'
            f'"zone":{"null" if zone is None else _dump(zone)},"quest":{quest},'
            f'"entities":[{ents}]}}'
        )

    def _str_json(self, text: str) -> str:
        """A string as JSON, each one encoded once."""
        out = self._strs_json.get(text)
        if out is None:
            if len(self._strs_json) > 65536:
                self._strs_json.clear()
            out = self._strs_json[text] = _dump(text)
        return out

    def _objects_json(self, level: str, x0: int, y0: int, x1: int, y1: int) -> str:
        """:meth:`objects_in` as JSON, encoded once a tick for each set of objects."""
        objs = self.objects_in(level, x0, y0, x1, y1)
        if not objs:
            return "[]"
        key = tuple((o["zone"], o["id"]) for o in objs)
        text = self._objs_json.get(key)
        if text is None:
            text = self._objs_json[key] = _dump(objs)
        return text

    def _quest_json(self, pid: str) -> str:
        """:meth:`quest` as JSON (``null`` for none), each distinct quest line encoded once."""
        q = self.quest(pid)
        if q is None:
            return "null"
        key = (q["text"], q["step"], q["done"])
        text = self._quests_json.get(key)
        if text is None:
            if len(self._quests_json) > 4096:
                self._quests_json.clear()
            text = self._quests_json[key] = _dump(q)
        return text

    # ------------------------------------------------------------ look

    def place_name(self, pid: str) -> str:
        """Where ``pid`` is, as ``look`` titles it: ``harbour, ground: bakery (queue)`` (or a region, the streets)."""
        p = self.town.people[pid]
        zid = p.zone or self._zone_at.get((p.level, p.cell[0], p.cell[1]))
        if zid is not None:
            where = f"{zid} ({self.town.zones[zid].spec.scenario.name})"
        else:
            where = self._region_at.get((p.level, p.cell[0], p.cell[1]), "the streets")
        return f"{self.town.town.name}, {p.level}: {where}"

    def describe(self, pid: str) -> dict[str, Any]:
        """The body of the ``description`` answering ``pid``'s ``look`` (see the module docstring).

        Raises:
            KeyError: if ``pid`` is not in the town.
        """
        town = self.town
        p = town.people[pid]
        gm = town.maps[p.level]
        here_i = gm.index(*p.cell)
        exits = []
        if p.zone is None:
            for a, name in _DIRS:
                j = gm.step_to[here_i][a]
                if j < 0:
                    continue
                nx, ny = gm.xy(j)
                zid = self._zone_at.get((p.level, nx, ny))
                if zid is not None and zid != self._zone_at.get((p.level, p.cell[0], p.cell[1])):
                    zs = town.zones[zid]
                    if zs.occurrence is not None:
                        exits.append(f"{name} (into {zid}: an encounter is on)")
                        continue
                    exits.append(f"{name} (into {zid})")
                    continue
                exits.append(name)
        r = self.near_radius
        here = []
        near = self.near(pid, r)
        for _d, _i, e in near[:MAX_NEARBY]:
            what = {"person": "a person", "npc": "an NPC", "extra": f"in {e.zone}'s encounter"}.get(e.role, e.role)
            here.append(f"{e.name} ({what}), {direction(e.cell[0] - p.cell[0], e.cell[1] - p.cell[1])}")
        if len(near) > MAX_NEARBY:
            here.append(f"and {len(near) - MAX_NEARBY} more within {r} cells")
        x, y = p.cell
        objects = []
        for o in self.objects_in(p.level, x - r, y - r, x + r, y + r):
            c = min(o["cells"], key=lambda c: max(abs(c[0] - x), abs(c[1] - y)))
            line = f"the {o['id']} ({o['kind']}) of {o['zone']} is {o['state']}, {direction(c[0] - x, c[1] - y)}"
            if "seconds_left" in o:
                line += f"; it changes in {o['seconds_left']:.0f} s"
            objects.append(line)
        zones = []
        for zid, zs in town.zones.items():
            z = zs.spec
            if z.level != p.level or zid == p.zone:
                continue
            d, c = min(((max(abs(cx - x), abs(cy - y)), (cx, cy)) for cx, cy in z.area), default=(None, None))
            if d is None or d > r or c is None:
                continue
            zones.append(f"{zid} ({z.scenario.name}, {zs.status(town.tick)}), {direction(c[0] - x, c[1] - y)}")
        place = self.place_name(pid)
        lines = [place]
        info = self.zone_info(pid)
        if p.zone is not None and info is not None:
            lines.append(
                f"You are in an encounter of {info['id']} (occurrence {info['occurrence']}) as {info['seat']}"
                + (f": {info['goal']}" if info["goal"] else "")
            )
        lines.append(
            "Exits: " + (", ".join(exits) if exits else "none (you are in an encounter)" if p.zone else "none")
        )
        lines.append("Here: " + ("; ".join(here) if here else "nobody near"))
        lines.append("You see: " + ("; ".join(objects) if objects else "nothing that moves"))
        if zones:
            lines.append("Near: " + "; ".join(zones))
        return {
            "tick": town.tick,
            "place": place,
            "text": "\n".join(lines),
            "exits": exits,
            "here": here,
            "objects": objects,
            "zones": zones,
        }
