"""The ``comity`` console command: one entry point, one module per subcommand.

A subcommand's module is imported only when it runs (or when ``--help`` lists it),
so ``comity solve`` never pays for importing the game server.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from types import ModuleType

from comity import __version__

# None of the imports above loads numpy. BLAS threads cost more than they give on
# the small dense products the solvers and belief filters make (measured ~10x slower
# with two OpenBLAS threads on a 2-core machine); a user who wants them sets the
# variable before running ``comity``.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__all__ = ["main", "SUBCOMMANDS"]

#: Subcommands in the order ``comity --help`` shows them (DESIGN.md's list).
SUBCOMMANDS: tuple[str, ...] = (
    "solve",
    "simulate",
    "compile",
    "verify",
    "serve",
    "client",
    "play",
    "npc",
    "arena",
    "replay",
    "analyze",
    "fit",
)


def _load(name: str) -> ModuleType | None:
    try:
        return importlib.import_module(f"comity.commands.{name}")
    except ModuleNotFoundError as e:
        if e.name == f"comity.commands.{name}":
            return None  # not built yet
        raise


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand that exists in this install."""
    parser = argparse.ArgumentParser(
        prog="comity",
        description="Comity: plan, verify and run socially acceptable NPCs (POGSMDP -> POMDP).",
    )
    parser.add_argument("--version", action="version", version=f"comity {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        mod = _load(name)
        if mod is None:
            continue
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``comity``. Returns the exit code (0 ok, 1 failure, 2 bad usage or input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
