"""Comity: NPCs that share an online world with people and keep its social peace."""

from __future__ import annotations

__all__ = ["__version__"]


def __getattr__(name: str) -> str:
    """``comity.__version__``, read from the installed metadata on first use.

    ``importlib.metadata`` costs about 35 ms to import (it loads ``email``), so it is
    imported only when the version is asked for, not on every ``comity`` start.

    Raises:
        AttributeError: for any other name.
    """
    if name != "__version__":
        raise AttributeError(f"module 'comity' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("comity")  # the one place it is written is pyproject.toml
    except PackageNotFoundError:  # pragma: no cover - running from a tree that was never installed
        value = "0+unknown"
    globals()["__version__"] = value
    return value
