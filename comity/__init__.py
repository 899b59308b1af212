"""Comity: NPCs that share an online world with people and keep its social peace."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("comity")  # the one place it is written is pyproject.toml
except PackageNotFoundError:  # pragma: no cover - running from a tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
