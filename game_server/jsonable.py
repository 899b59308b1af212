"""Turning the world's and the controllers' values into plain JSON values.

One function, shared by the session log writers (the instance, the arena) and the
replay check, which must turn a re-simulated world's metrics into exactly what a log
holds.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from typing import Any

__all__ = ["json_safe"]


def json_safe(value: Any) -> Any:
    """A JSON-ready copy of ``value``.

    Objects with a ``to_dict()`` become that dict; other dataclasses a dict with their
    class name under ``kind`` and their fields; mappings get string keys; lists, tuples
    and sets become lists; enums their value; numpy arrays and scalars their
    ``tolist()``; anything else its ``str``. Never raises for an unknown type.

    Args:
        value: any value.

    Returns:
        Nested dicts, lists, strings, numbers, booleans and ``None``.
    """
    if hasattr(value, "to_dict") and not isinstance(value, type):
        return json_safe(value.to_dict())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {"kind": type(value).__name__}
        for f in dataclasses.fields(value):
            out[f.name] = json_safe(getattr(value, f.name))
        return out
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [json_safe(v) for v in value]
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)
