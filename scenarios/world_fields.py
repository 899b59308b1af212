"""Reading the fields of a scenario's world sections: typed getters with located errors.

Shared by the map (:mod:`scenarios.world_map`), the grounding
(:mod:`scenarios.world_grounding`) and the rest of the world section
(:mod:`scenarios.world_spec`), which import it and not each other's helpers.
"""

from __future__ import annotations

import math
from typing import Any

from scenarios.errors import ScenarioError
from scenarios.source import YamlDoc

__all__ = ["FieldReader", "show"]


def show(value: Any) -> str:
    """``repr(value)``, cut to 60 characters for messages."""
    s = repr(value)
    return s if len(s) <= 60 else s[:57] + "..."


class FieldReader:
    """Small typed getters over one YAML document that raise located errors.

    Each getter returns the value when it has the right form and otherwise raises a
    :class:`ScenarioError` naming the file, line, field and the value found.

    Args:
        doc: the document the paths point into.
    """

    def __init__(self, doc: YamlDoc) -> None:
        self.doc = doc

    def err(self, path: tuple, msg: str) -> ScenarioError:
        """The error to raise for the field at ``path`` (file, line and column from ``doc``)."""
        return self.doc.error(path, msg)

    def mapping(self, value: Any, path: tuple, what: str) -> dict:
        """``value`` if it is a mapping. Raises: ScenarioError: if it is not."""
        if not isinstance(value, dict):
            raise self.err(path, f"{what} must be a mapping, got {show(value)}")
        return value

    def keys(self, value: dict, path: tuple, allowed: tuple[str, ...]) -> None:
        """Check the keys of ``value``. Raises: ScenarioError: on a key not in ``allowed``."""
        for k in value:
            if k not in allowed:
                raise self.err(path + (k,), f"unknown field {k!r} (expected one of: {', '.join(allowed)})")

    def name(self, value: Any, path: tuple, what: str) -> str:
        """``value`` if it is a non-empty string. Raises: ScenarioError: if it is not."""
        if not isinstance(value, str) or not value:
            raise self.err(path, f"{what} must be a name, got {show(value)}")
        return value

    def number(
        self, value: Any, path: tuple, what: str, *, positive: bool = False, minimum: float | None = None
    ) -> float:
        """``value`` as a float. Raises: ScenarioError: if it is not a finite number or out of bounds."""
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.err(path, f"{what} must be a number, got {show(value)}")
        if positive and value <= 0:
            raise self.err(path, f"{what} must be positive, got {value}")
        if minimum is not None and value < minimum:
            raise self.err(path, f"{what} must be at least {minimum}, got {value}")
        return float(value)

    def names(self, value: Any, path: tuple, what: str) -> tuple[str, ...]:
        """A name or a non-empty list of names, as a tuple. Raises: ScenarioError: otherwise."""
        if isinstance(value, str):
            return (value,)
        if not isinstance(value, list) or not value:
            raise self.err(path, f"{what} must be a name or a list of names, got {show(value)}")
        return tuple(self.name(v, path + (i,), what) for i, v in enumerate(value))
