"""The ``map:`` section of a scenario: an ASCII grid, its legend and its regions.

::

    map:
      rows: |                 # a block of text (rows: |) or a list of strings; one width
        #####
        #LPL#
        ##D##
        #.N.#
        #####
      legend:                 # glyph -> tile, or {tile, region, spawn}
        "#": wall
        L: {tile: lift, region: cabin}
        P: {tile: lift, region: cabin, spawn: passenger}
      regions:                # more regions: {glyphs: "LP"}, {cells: [[x, y]]}, {rect: [x0, y0, x1, y1]}
        lobby: {glyphs: ".N"}

Cells are ``(x, y)``: ``x`` the column, ``y`` the row, ``(0, 0)`` top left. Errors in
rows name the row's own line in the file and the file column of the character at fault
(the block's indentation plus the column within the row).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from scenarios.errors import ScenarioError
from scenarios.world_fields import FieldReader, show

__all__ = ["TILES", "LegendEntry", "MapSpec", "parse_map", "reachable", "region_name"]

Cell = tuple[int, int]


#: Tile kinds: name -> (passable, canonical glyph used by ``World.map_rows``).
TILES: dict[str, tuple[bool, str]] = {
    "wall": (False, "#"),
    "floor": (True, "."),
    "door": (True, "+"),
    "gate": (True, "|"),
    "lift": (True, "_"),
    "bridge": (True, "="),
    "counter": (False, "C"),
    "water": (False, "~"),
    "void": (False, " "),
}


@dataclass(frozen=True, slots=True)
class LegendEntry:
    """One legend glyph: its tile kind, optional region and spawn-point name."""

    glyph: str
    tile: str
    region: str | None = None
    spawn: str | None = None


@dataclass(frozen=True, slots=True)
class MapSpec:
    """A parsed ASCII map.

    Attributes:
        rows: the map rows as written (all ``width`` long).
        tiles: per row, the tile kind of each cell.
        legend: glyph -> :class:`LegendEntry`.
        regions: region name -> cells ``(x, y)``, sorted.
        spawns: spawn-point name -> cells, in reading order.
        first_line: file line of the first row (for errors).
    """

    rows: tuple[str, ...]
    tiles: tuple[tuple[str, ...], ...]
    legend: Mapping[str, LegendEntry]
    regions: Mapping[str, tuple[Cell, ...]]
    spawns: Mapping[str, tuple[Cell, ...]]
    first_line: int = 0

    @property
    def width(self) -> int:
        """Number of columns."""
        return len(self.rows[0]) if self.rows else 0

    @property
    def height(self) -> int:
        """Number of rows."""
        return len(self.rows)


def reachable(tiles: tuple[tuple[str, ...], ...], start: Cell) -> set[Cell]:
    """Cells reachable from ``start`` over passable tiles (doors and gates count as passable)."""
    h, w = len(tiles), len(tiles[0])
    seen = {start}
    frontier = [start]
    while frontier:
        nxt = []
        for x, y in frontier:
            for nx, ny in ((x, y - 1), (x, y + 1), (x + 1, y), (x - 1, y)):
                if 0 <= nx < w and 0 <= ny < h and (nx, ny) not in seen and TILES[tiles[ny][nx]][0]:
                    seen.add((nx, ny))
                    nxt.append((nx, ny))
        frontier = nxt
    return seen


def _source_line(file: str, line: int) -> str | None:
    """Line ``line`` (1-based) of ``file`` without its newline, or ``None`` if it cannot be read."""
    try:
        with open(file, encoding="utf-8") as f:
            for n, text in enumerate(f, 1):
                if n == line:
                    return text.rstrip("\r\n")
    except (OSError, UnicodeDecodeError):
        return None
    return None


def _row_start(doc: Any, path: tuple, line: int, row: str) -> int:
    """The file column (1-based) of a map row's first character.

    A row of a block (``rows: |``) starts at the block's indentation; a row of a list at
    its string, after the opening quote. Both are read off the file's line; for text not
    from a file (``load_scenario_text``), a block is taken to be indented two columns
    more than its key and a list item to be quoted.
    """
    block = path[-1] == "rows"
    _, col = doc.where(path)
    src = _source_line(doc.file, line)
    if src is not None:
        at = (len(src) - len(row)) if block and src.endswith(row) else src.find(row, col - 1)
        if at >= 0:
            return at + 1
    return col + 2 if block else col + 1


def parse_map(p: FieldReader, raw: Any) -> MapSpec:
    """Parse the ``map:`` section (see the module docstring).

    Raises:
        ScenarioError: on ragged rows or unknown glyphs (naming the row's line and column),
            a bad legend entry or tile, or a region that is empty, off the map or on walls.
    """
    path: tuple = ("map",)
    m = p.mapping(raw, path, "map")
    p.keys(m, path, ("rows", "legend", "regions"))
    if "rows" not in m:
        raise p.err(path, "map needs 'rows' (the ASCII map)")
    if "legend" not in m:
        raise p.err(path, "map needs a 'legend' (glyph -> tile)")
    rpath = path + ("rows",)
    rows_raw = m["rows"]
    line0, _ = p.doc.where(rpath)
    if isinstance(rows_raw, str):
        text = rows_raw.rstrip("\n")
        rows = text.split("\n")
        # a block scalar starts on the line after the indicator
        lines = [line0 + 1 + i for i in range(len(rows))]
    elif isinstance(rows_raw, list) and rows_raw and all(isinstance(r, str) for r in rows_raw):
        rows = list(rows_raw)
        lines = [p.doc.where(rpath + (i,))[0] for i in range(len(rows))]
    else:
        raise p.err(rpath, "map.rows must be a block of text (rows: |) or a list of strings")
    if not rows or not rows[0]:
        raise p.err(rpath, "map.rows is empty")

    def row_err(i: int, col: int, msg: str) -> ScenarioError:
        """An error at column ``col`` (1-based) of row ``i``, located at that character in the file."""
        start = _row_start(p.doc, rpath if isinstance(rows_raw, str) else rpath + (i,), lines[i], rows[i])
        return ScenarioError(p.doc.file, lines[i], start + col - 1, f"map.rows[{i}]", msg)

    width = len(rows[0])
    for i, r in enumerate(rows):
        if len(r) != width:
            raise row_err(i, 1, f"ragged map: row {i} has {len(r)} columns, row 0 has {width} (row {r!r})")
    # legend
    lpath = path + ("legend",)
    lraw = p.mapping(m["legend"], lpath, "map.legend")
    legend: dict[str, LegendEntry] = {}
    for g, v in lraw.items():
        gp = lpath + (g,)
        if not isinstance(g, str) or len(g) != 1:
            raise p.err(gp, f"legend keys must be single characters, got {g!r}")
        if isinstance(v, str):
            v = {"tile": v}
        v = p.mapping(v, gp, f"legend entry {g!r}")
        p.keys(v, gp, ("tile", "region", "spawn"))
        tile = v.get("tile")
        if tile not in TILES:
            raise p.err(gp + ("tile",), f"unknown tile {tile!r} for glyph {g!r} (expected one of: {', '.join(TILES)})")
        region = p.name(v["region"], gp + ("region",), "region") if "region" in v else None
        spawn = p.name(v["spawn"], gp + ("spawn",), "spawn") if "spawn" in v else None
        legend[g] = LegendEntry(g, tile, region, spawn)
    tiles: list[tuple[str, ...]] = []
    regions: dict[str, set[Cell]] = {}
    spawns: dict[str, list[Cell]] = {}
    for y, r in enumerate(rows):
        trow = []
        for x, g in enumerate(r):
            e = legend.get(g)
            if e is None:
                known = "".join(sorted(legend))
                raise row_err(y, x + 1, f"unknown glyph {g!r} at column {x + 1} of row {y} (legend has {known!r})")
            trow.append(e.tile)
            if e.region:
                regions.setdefault(e.region, set()).add((x, y))
            if e.spawn:
                spawns.setdefault(e.spawn, []).append((x, y))
        tiles.append(tuple(trow))
    # extra regions
    if "regions" in m:
        gpath = path + ("regions",)
        for name, spec in p.mapping(m["regions"], gpath, "map.regions").items():
            sp = gpath + (name,)
            spec = p.mapping(spec, sp, f"region {name!r}")
            p.keys(spec, sp, ("glyphs", "cells", "rect"))
            cells = regions.setdefault(name, set())
            if "glyphs" in spec:
                gl = spec["glyphs"]
                if not isinstance(gl, str) or not gl:
                    raise p.err(sp + ("glyphs",), "glyphs must be a string of legend glyphs")
                for g in gl:
                    if g not in legend:
                        raise p.err(sp + ("glyphs",), f"glyph {g!r} is not in the legend")
                cells |= {(x, y) for y, r in enumerate(rows) for x, g in enumerate(r) if g in gl}
            if "cells" in spec:
                cl = spec["cells"]
                if not isinstance(cl, list):
                    raise p.err(sp + ("cells",), "cells must be a list of [x, y]")
                for j, c in enumerate(cl):
                    if not (isinstance(c, list) and len(c) == 2 and all(isinstance(t, int) for t in c)):
                        raise p.err(sp + ("cells", j), f"a cell is [x, y], got {show(c)}")
                    x, y = c
                    if not (0 <= x < width and 0 <= y < len(rows)):
                        raise p.err(sp + ("cells", j), f"cell {c} outside the {width}x{len(rows)} map")
                    cells.add((x, y))
            if "rect" in spec:
                rc = spec["rect"]
                if not (isinstance(rc, list) and len(rc) == 4 and all(isinstance(t, int) for t in rc)):
                    raise p.err(sp + ("rect",), f"rect is [x0, y0, x1, y1] (inclusive), got {show(rc)}")
                x0, y0, x1, y1 = rc
                if not (0 <= x0 <= x1 < width and 0 <= y0 <= y1 < len(rows)):
                    raise p.err(sp + ("rect",), f"rect {rc} outside the {width}x{len(rows)} map")
                cells |= {(x, y) for x in range(x0, x1 + 1) for y in range(y0, y1 + 1)}
            if not cells:
                raise p.err(sp, f"region {name!r} has no cells")
    for name, cells in regions.items():
        for x, y in cells:
            if not TILES[tiles[y][x]][0] and tiles[y][x] != "counter":
                raise row_err(y, x + 1, f"region {name!r} includes a {tiles[y][x]} cell at column {x + 1} of row {y}")
    return MapSpec(
        rows=tuple(rows),
        tiles=tuple(tiles),
        legend=legend,
        regions={k: tuple(sorted(v, key=lambda c: (c[1], c[0]))) for k, v in regions.items()},
        spawns={k: tuple(v) for k, v in spawns.items()},
        first_line=lines[0],
    )


def region_name(p: FieldReader, mp: MapSpec, value: Any, path: tuple, what: str = "region") -> str:
    """``value`` if it names a region of the map.

    Raises:
        ScenarioError: if ``value`` is not a name or the map has no such region (the
            error lists the map's regions).
    """
    name = p.name(value, path, what)
    if name not in mp.regions:
        raise p.err(path, f"unknown region {name!r} (the map has: {', '.join(sorted(mp.regions)) or 'none'})")
    return name
