"""The help screen: the keys, and a legend of the glyphs the map really draws.

The legend is built from what is on the screen (the map's tiles, the objects drawn
over them, the entities), so it never names a glyph the map does not show, and
never leaves one out. Tile glyphs come from the scenario language's tile table
(:data:`scenarios.world_map.TILES`), object glyphs from :func:`human_client.render.object_glyph`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

from human_client.render import ClientModel, entity_glyph, object_glyph, render_map

__all__ = ["KEY_LINES", "PLAIN_KEY_LINES", "help_lines", "legend_lines"]

#: The curses client's keys.
KEY_LINES: Final = (
    "Keys",
    "  arrows / WASD / hjkl   move",
    "  .                      wait a tick",
    "  e                      interact (press a button, use a door)",
    "  t                      talk (type a line, Enter to send, Esc to cancel)",
    "  ?                      this help (any key closes it)",
    "  q                      quit",
)
#: The line-mode client's commands.
PLAIN_KEY_LINES: Final = (
    "Commands (one a line, then Enter)",
    "  north south east west   move (short: n s w, or up down left right; e is interact, not east)",
    "  wait or .               wait a tick",
    "  interact or e           interact (press a button, use a door)",
    "  say TEXT / emote TEXT   talk",
    "  look                    print where everyone is now",
    "  help                    this help",
    "  quit or q               quit",
)

#: What each tile kind is called on the legend.
_TILE_WORDS: Final[dict[str, str]] = {
    "wall": "wall",
    "floor": "floor",
    "door": "door (closed)",
    "gate": "gate (closed)",
    "lift": "lift floor (inside the lift)",
    "bridge": "bridge (one person wide)",
    "counter": "shop counter",
    "water": "water",
    "void": "nothing (outside the map)",
}


def _tile_glyphs() -> dict[str, str]:
    from scenarios.world_map import TILES

    return {glyph: _TILE_WORDS.get(kind, kind) for kind, (_, glyph) in TILES.items()}


def legend_lines(model: ClientModel) -> list[str]:
    """One line per glyph on the current screen, saying what it stands for.

    Args:
        model: the client's view (its map, and the latest state's objects and entities).

    Returns:
        ``["On the map", "  @  you", "  R  Robot (the NPC)", ...]``; only glyphs that are drawn.
    """
    state = model.state
    entities: list[Mapping[str, Any]] = list(state.entities) if state is not None else []
    objects: list[Mapping[str, Any]] = list(state.objects) if state is not None else []
    drawn = {ch for row in render_map(model.map_rows, entities, objects, model.you) for ch in row}
    rows: list[tuple[str, str]] = []
    seen: set[str] = set()

    def add(glyph: str, text: str) -> None:
        if glyph and glyph in drawn and glyph not in seen:
            seen.add(glyph)
            rows.append((glyph, text))

    if model.you is not None and any(e.get("id") == model.you for e in entities):
        add("@", "you")
    for e in entities:
        if e.get("id") == model.you:
            continue
        glyph = entity_glyph(e)
        who = "the NPC" if e.get("role") == "npc" else "a person"
        add(glyph, f"{e.get('name') or e.get('id')} ({who})")
    for o in objects:
        glyph = object_glyph(o)
        if glyph:
            add(glyph, f"{o.get('id') or o.get('kind')}: {o.get('kind')} {o.get('state')}")
    for glyph, text in _tile_glyphs().items():
        if glyph != " ":
            add(glyph, text)
    return ["On the map"] + [f"  {g}  {t}" for g, t in rows]


def help_lines(model: ClientModel, *, plain: bool = False) -> list[str]:
    """The help screen: the keys (or the line-mode commands), then the legend of the current map."""
    return [*(PLAIN_KEY_LINES if plain else KEY_LINES), "", *legend_lines(model)]
