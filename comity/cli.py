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

import comity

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


class SubcommandImportError(RuntimeError):
    """A subcommand's module is listed in :data:`SUBCOMMANDS` but failed to import."""


def _load(name: str) -> ModuleType:
    """Import ``comity.commands.NAME``.

    Raises:
        SubcommandImportError: naming the subcommand and the import that failed (a
            listed subcommand is never skipped silently).
    """
    try:
        return importlib.import_module(f"comity.commands.{name}")
    except ImportError as e:
        raise SubcommandImportError(
            f"the {name!r} subcommand cannot be loaded ({type(e).__name__}: {e}); "
            "reinstall comity (pip install -e .) or install what it names"
        ) from e


def _chosen(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is not an option), if it is one of ours."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in SUBCOMMANDS else None
        if word in ("-h", "--help", "--version"):
            return None
    return None


class _VersionAction(argparse.Action):
    """``--version``: print ``comity VERSION`` and exit (the version is read only then)."""

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: object, values: object, option: object = None
    ) -> None:
        parser.exit(message=f"comity {comity.__version__}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``comity``.

    Args:
        only: build just this subcommand (its module is the only one imported);
            ``None`` builds every one (for ``comity --help`` and unknown commands).

    Raises:
        SubcommandImportError: if a subcommand's module fails to import.
    """
    parser = argparse.ArgumentParser(
        prog="comity",
        description="Comity: plan, verify and run socially acceptable NPCs (POGSMDP -> POMDP).",
    )
    parser.add_argument("--version", action=_VersionAction, nargs=0, help="show the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS if only is None else (only,):
        mod = _load(name)
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``comity``. Returns the exit code (0 ok, 1 failure, 2 bad usage or input).

    ``comity --version`` imports no subcommand, ``comity NAME ...`` only NAME's module.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--version"]:
        print(f"comity {comity.__version__}")
        return 0
    try:
        parser = build_parser(_chosen(argv))
    except SubcommandImportError as exc:
        print(f"comity: error: {exc}", file=sys.stderr)
        return 1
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
