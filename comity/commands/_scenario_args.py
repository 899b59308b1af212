"""What commands that take a scenario share: the argument, ``--set`` overrides, loading, errors.

A command adds the options with :func:`add_scenario_arguments` and, in ``run``, turns
them into a scenario with :func:`load_scenario_args`; a bad ``--set`` item or a bad
scenario raises :class:`ScenarioArgumentError`, whose message the command prints with
:func:`command_error` (``comity X: error: ...`` on stderr, exit status 2)::

    def run(args):
        try:
            scenario = load_scenario_args(args, with_world=True)
        except ScenarioArgumentError as e:
            return command_error("arena", str(e))

Commands that name their ``--set`` destination differently (``args.set``) pass
``attr="set"``, or call :func:`parse_overrides` on the list themselves.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - typing only
    from scenarios.loader import Scenario

__all__ = [
    "ScenarioArgumentError",
    "add_max_phases_argument",
    "add_people_model_argument",
    "apply_people_model_file",
    "add_scenario_arguments",
    "check_max_phases",
    "command_error",
    "load_scenario_args",
    "parse_overrides",
]


class ScenarioArgumentError(ValueError):
    """A command's scenario arguments are bad (a malformed ``--set`` item, a scenario that does not load)."""


def command_error(command: str, message: str) -> int:
    """Print ``comity COMMAND: error: MESSAGE`` on stderr.

    Args:
        command: the subcommand's name (``verify``).
        message: what is wrong and where.

    Returns:
        2, the exit status for bad input.
    """
    print(f"comity {command}: error: {message}", file=sys.stderr)
    return 2


def add_scenario_arguments(parser: argparse.ArgumentParser, *, positional: bool = True) -> None:
    """Add ``SCENARIO`` (unless ``positional`` is false) and repeatable ``--set KEY=VALUE`` (``args.overrides``).

    Args:
        parser: the subcommand's parser.
        positional: also add the positional scenario argument (``args.scenario``).
    """
    if positional:
        parser.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario YAML file")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        dest="overrides",
        help="override a scenario parameter (repeatable), e.g. --set noise=0.4",
    )


def add_max_phases_argument(parser: argparse.ArgumentParser, what: str = "") -> None:
    """Add ``--max-phases K`` (``args.max_phases``; at most K phases per event clock).

    Args:
        parser: the subcommand's parser.
        what: appended to the help (``" in the NPC's model"``).
    """
    parser.add_argument("--max-phases", type=int, metavar="K", help=f"at most K phases per event clock{what}")


def add_people_model_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--people-model FILE`` (``args.people_model``): plan with a fitted people model."""
    parser.add_argument(
        "--people-model",
        metavar="FILE",
        help="plan with this people model (comity fit's output) instead of the scenario's model of people; "
        "the world's people are unchanged",
    )


def apply_people_model_file(scenario: Scenario, path: str | None) -> Scenario:
    """The scenario planning with the people model in ``path`` (``None``: unchanged).

    Raises:
        ScenarioArgumentError: if the file cannot be read or does not fit the scenario
            (the message names file, line and field).
    """
    if not path:
        return scenario
    from scenarios.errors import ScenarioError
    from scenarios.people_model import apply_people_model, load_people_model

    try:
        return apply_people_model(scenario, load_people_model(path))
    except ScenarioError as e:
        raise ScenarioArgumentError(f"--people-model: {e}") from None


def check_max_phases(value: int | None, option: str = "--max-phases") -> None:
    """Check a phases option.

    Raises:
        ScenarioArgumentError: if ``value`` is given and below 1.
    """
    if value is not None and value < 1:
        raise ScenarioArgumentError(f"{option} must be at least 1, got {value}")


def parse_overrides(items: Sequence[str]) -> dict[str, str]:
    """``--set`` items as ``{name: value}`` (names and values stripped; a later item wins).

    Args:
        items: ``KEY=VALUE`` texts.

    Returns:
        The overrides.

    Raises:
        ScenarioArgumentError: if an item has no ``=`` or an empty name (the message quotes it).
    """
    out: dict[str, str] = {}
    for item in items:
        k, sep, v = item.partition("=")
        if not sep:
            raise ScenarioArgumentError(f"--set {item!r}: expected KEY=VALUE")
        if not k.strip():
            raise ScenarioArgumentError(f"--set {item!r}: empty parameter name")
        out[k.strip()] = v.strip()
    return out


def load_scenario_args(args: argparse.Namespace, *, with_world: bool = False, attr: str = "overrides") -> Scenario:
    """Load the scenario ``args.scenario`` with the ``--set`` overrides in ``args.<attr>``
    and, if the command has ``--people-model`` and it is given, that people model applied.

    Args:
        args: parsed arguments (``scenario`` and the overrides list).
        with_world: also parse and validate the world sections (``False``: the model only).
        attr: the attribute holding the ``--set`` items.

    Returns:
        The scenario.

    Raises:
        ScenarioArgumentError: if an override is malformed, or the scenario is missing or
            invalid (the loader's message, which names file, line and field).
    """
    from scenarios.errors import ScenarioError
    from scenarios.loader import load_scenario

    overrides = parse_overrides(getattr(args, attr, None) or [])
    try:
        scenario = load_scenario(args.scenario, overrides, with_world=with_world)
    except ScenarioError as e:
        raise ScenarioArgumentError(str(e)) from None
    return apply_people_model_file(scenario, getattr(args, "people_model", None))
