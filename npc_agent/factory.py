"""The NPC controllers by name: the ``comity.controllers`` factory of the NPC kinds.

``pyproject.toml`` declares ``pogsmdp``, ``pomdp``, ``mdp`` and ``reactive`` in the
``comity.controllers`` entry point group with :func:`make_named_controller` as their
factory (beside ``scripted``, :func:`npc_agent.scripted.controller_factory`), so the
PettingZoo env, the arena, the server and ``comity npc`` build every controller kind
from its name through one registry (:mod:`game_server.controllers`)::

    parallel_env("elevator", scripted={"npc_0": "pogsmdp"})

A name is ``KIND`` or ``KIND:KEY=VALUE,...``:

* a policy kind (``pogsmdp``, ``pomdp``, ``mdp``) takes :class:`PlanOptions` fields
  (``pogsmdp:solver=perseus,time_limit=3``; ``solver``, ``time_limit``,
  ``precision``, ``dt``, ``max_phases``, ``courtesy``, ``shield``, ``unmodelled``, ``keep_trying``,
  ``max_iterations``; a bare kind takes the
  defaults). The factory compiles and solves the context's scenario with those
  options when it is called (:func:`plan_for`: cached on disk by
  :mod:`npc_agent.cache`, and kept in this process by the exact key, so the server's
  instances and an arena's episodes share one plan). The scenario is the one the
  seat plays, handed over in the :class:`~game_server.controllers.ControllerContext`:
  nothing is looked up from the world.
* ``reactive`` (or ``reactive:PRESET``, a scripted preset) is the hand-written
  convention (:class:`npc_agent.controller.ReactiveController`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import TYPE_CHECKING

from game_server.controllers import ControllerContext
from npc_agent.cache import PolicyCache
from npc_agent.controller import KINDS, POLICY_KINDS, Plan, PlanOptions, PolicyController, ReactiveController, prepare
from npc_agent.scripted import make_controller as make_scripted

if TYPE_CHECKING:
    from scenarios.loader import Scenario

__all__ = ["make_named_controller", "npc_controller", "parse_name", "plan_for"]

_OPTION_TYPES = {f.name: str(f.type) for f in fields(PlanOptions)}
_PLANS: dict[tuple[str, str, PlanOptions], Plan] = {}  # (content hash, kind, options): prepare's result


def _convert(name: str, key: str, text: str) -> str | int | float | bool | None:
    kind = _OPTION_TYPES[key]
    try:
        if key in ("courtesy", "shield", "keep_trying"):
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(text)
            return text.lower() in ("true", "1", "yes")
        if "None" in kind and text.lower() == "none":
            return None
        if "int" in kind:
            return int(text)
        if "float" in kind:
            return float(text)
        return text
    except ValueError:
        raise ValueError(f"controller {name!r}: {key}={text!r} is not a valid {kind.replace(' | None', '')}") from None


def parse_name(name: str) -> tuple[str, PlanOptions | None, str | None]:
    """Split a controller name into its kind, plan options and scripted preset.

    Args:
        name: ``pogsmdp``, ``pogsmdp:time_limit=3,solver=perseus``, ``reactive`` or
            ``reactive:hesitant``.

    Returns:
        ``(kind, options, preset)``: ``options`` is ``None`` for a bare policy kind (the
        defaults) and for ``reactive``; ``preset`` is the scripted preset of a
        ``reactive`` name (``scripted:polite`` by default), else ``None``.

    Raises:
        ValueError: if the kind is not one of :data:`npc_agent.controller.KINDS`, an
            option is unknown or malformed, or its value does not convert.
    """
    kind, _, rest = name.partition(":")
    if kind not in KINDS:
        raise ValueError(f"unknown NPC controller {kind!r} in {name!r} (one of: {', '.join(KINDS)})")
    if kind == "reactive":
        preset = rest or "polite"
        preset = preset if preset.startswith("scripted:") else f"scripted:{preset}"
        make_scripted(preset, "probe")  # an unknown preset is refused now, not at the first tick
        return kind, None, preset
    if not rest:
        return kind, None, None
    values: dict[str, str | int | float | bool | None] = {}
    for part in rest.split(","):
        key, eq, text = part.partition("=")
        key = key.strip()
        if not eq or key not in _OPTION_TYPES:
            known = ", ".join(_OPTION_TYPES)
            raise ValueError(f"controller {name!r}: {part!r} is not KEY=VALUE with KEY one of: {known}")
        values[key] = _convert(name, key, text.strip())
    return kind, replace(PlanOptions(), **values), None  # type: ignore[arg-type]


def plan_for(
    kind: str,
    scenario: Scenario,
    options: PlanOptions = PlanOptions(),
    *,
    cache: PolicyCache | None = None,
    quiet: bool = False,
) -> Plan:
    """The plan of ``kind`` for ``scenario`` with ``options``: prepared once per process.

    A cache, not a registry: the key is the scenario's content hash, the kind and the
    exact options, and the value is what :func:`npc_agent.controller.prepare` returns
    for them (itself cached on disk), so a second call costs nothing. A scenario with a
    people model applied has its own content hash, so its plans are kept apart.

    Args:
        kind: a policy kind.
        scenario: the loaded scenario.
        options: compile and solve options.
        cache: the on-disk cache a miss goes to (default: :class:`PolicyCache` at its
            default place).
        quiet: no solver progress on stderr.

    Raises:
        ValueError: if ``kind`` is not a policy kind.
        planner.core.errors.ModelError: if compiling or solving fails.
    """
    key = (scenario.content_hash, kind, options)
    plan = _PLANS.get(key)
    if plan is None:
        plan = prepare(kind, scenario, options, cache=cache or PolicyCache(), quiet=quiet)
        _PLANS[key] = plan
    return plan


def npc_controller(
    name: str, context: ControllerContext, plans: Mapping[str, Plan] | None = None
) -> PolicyController | ReactiveController:
    """The NPC controller ``name`` for ``context.seat``.

    Args:
        name: ``pogsmdp[:OPTIONS]``, ``pomdp[...]``, ``mdp[...]`` or ``reactive[:PRESET]``.
        context: the seat and the scenario it plays (with any people model applied).
        plans: plans already prepared by kind (the arena's); a bare policy kind found
            there uses it, anything else is prepared by :func:`plan_for`.

    Returns:
        The controller.

    Raises:
        ValueError: if the name does not parse, or a policy kind has no scenario in the
            context.
        planner.core.errors.ModelError: if compiling or solving fails.
    """
    kind, options, preset = parse_name(name)
    if kind not in POLICY_KINDS:
        return ReactiveController(context.seat, preset or "scripted:polite")
    if context.scenario is None:
        raise ValueError(
            f"seat {context.seat!r}: controller {name!r} needs the scenario it plays "
            "(build it with a ControllerContext that has one, not from a bare world spec)"
        )
    start = context.observed_start
    if options is None and plans is not None and kind in plans:
        return PolicyController(plans[kind], context.seat, observed_start=start)
    plan = plan_for(kind, context.scenario, options or PlanOptions())
    return PolicyController(plan, context.seat, observed_start=start)


def make_named_controller(name: str, context: ControllerContext) -> PolicyController | ReactiveController:
    """The ``comity.controllers`` entry point factory of the NPC kinds (:func:`npc_controller` without plans).

    Raises:
        ValueError: see :func:`npc_controller`.
        planner.core.errors.ModelError: if compiling or solving fails.
    """
    return npc_controller(name, context)
