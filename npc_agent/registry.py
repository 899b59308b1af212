"""The NPC controllers by name, for :mod:`game_server.controllers`' registry.

``pyproject.toml`` declares ``pogsmdp``, ``pomdp``, ``mdp`` and ``reactive`` in the
``comity.controllers`` entry point group with :func:`make_named_controller` as their
factory (beside ``scripted``), so the PettingZoo env, the arena and the server build
every controller kind from its name through one registry::

    parallel_env("elevator", scripted={"npc_0": "pogsmdp"})

A name is ``KIND`` or ``KIND:KEY=VALUE,...``:

* a policy kind (``pogsmdp``, ``pomdp``, ``mdp``) takes :class:`PlanOptions` fields
  (``pogsmdp:solver=perseus,time_limit=3``; ``solver``, ``time_limit``,
  ``precision``, ``dt``, ``max_phases``, ``courtesy``). Its policy is found when the
  controller first sees a world: the plan registered for that world's scenario
  (:func:`register_plans`, which the arena does for the plans it prepared; a bare
  kind takes the one registered last, whatever its options), else the scenario is
  compiled and solved then (:func:`npc_agent.controller.prepare`, cached on disk:
  the first tick may take the solver's time budget).
* ``reactive`` (or ``reactive:PRESET``, a scripted preset) is the hand-written
  convention (:class:`npc_agent.controller.ReactiveController`).

A world's scenario is the one registered for its world spec (:func:`register_scenario`,
by identity or equality), else the scenario file the spec names, loaded with the
spec's scalar parameters that differ from the file's defaults as overrides (enough
for ``--set noise=0.4``; a world whose spec still differs from that raises, naming
what to register).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

import numpy as np

from game_server.world import Action, World
from npc_agent.cache import PolicyCache
from npc_agent.controller import KINDS, POLICY_KINDS, Plan, PlanOptions, PolicyController, ReactiveController, prepare
from npc_agent.scripted import make_controller as make_scripted

__all__ = [
    "NamedController",
    "make_named_controller",
    "parse_name",
    "plan_for",
    "register_plans",
    "register_scenario",
    "scenario_for",
]

_SCENARIOS: list[Any] = []  # loaded scenarios, most recent last
_PLANS: dict[tuple[str, str, PlanOptions | None], Plan] = {}  # (content hash, kind, options | None: any)

_OPTION_TYPES = {f.name: f.type for f in fields(PlanOptions)}


def _convert(name: str, key: str, text: str) -> Any:
    kind = str(_OPTION_TYPES[key])
    try:
        if key == "courtesy":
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
        ``(kind, options, preset)``: ``options`` is ``None`` for a bare policy kind (any
        registered plan will do) and for ``reactive``; ``preset`` is the scripted preset
        of a ``reactive`` name (``scripted:polite`` by default), else ``None``.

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
    values: dict[str, Any] = {}
    for part in rest.split(","):
        key, eq, text = part.partition("=")
        key = key.strip()
        if not eq or key not in _OPTION_TYPES:
            known = ", ".join(_OPTION_TYPES)
            raise ValueError(f"controller {name!r}: {part!r} is not KEY=VALUE with KEY one of: {known}")
        values[key] = _convert(name, key, text.strip())
    return kind, replace(PlanOptions(), **values), None


def register_scenario(scenario: Any) -> None:
    """Make worlds of ``scenario``'s world spec find it (a loaded :class:`scenarios.loader.Scenario`)."""
    if not any(s is scenario for s in _SCENARIOS):
        _SCENARIOS.append(scenario)
        del _SCENARIOS[:-16]


def register_plans(scenario: Any, plans: Mapping[str, Plan]) -> None:
    """Register prepared plans (from :func:`npc_agent.controller.prepare`) for the worlds of ``scenario``.

    The plans are used in ``scenario``'s worlds whatever scenario they were solved
    from (a model with other timing than the world is how a mismatch is measured).
    A bare kind (``pogsmdp``) then resolves to the plan registered last for the
    scenario; a name with options, to the plan prepared with exactly those options.
    """
    register_scenario(scenario)
    for kind, plan in plans.items():  # keyed by the worlds' scenario: a plan may come from another model
        _PLANS[(scenario.content_hash, kind, None)] = plan
        _PLANS[(scenario.content_hash, kind, plan.options)] = plan


def scenario_for(spec: Any) -> Any:
    """The scenario whose world spec is ``spec`` (see the module docstring).

    Raises:
        ValueError: if no registered scenario has this spec and the spec's file, loaded
            with its scalar parameters, gives another world.
        scenarios.errors.ScenarioError: if the spec's file does not load.
    """
    for s in reversed(_SCENARIOS):
        if s.world is spec:
            return s
    for s in reversed(_SCENARIOS):
        if s.world == spec:
            return s
    from scenarios.loader import load_scenario

    base = load_scenario(spec.file)
    defaults = base.world.parameters if base.world is not None else {}
    overrides = {k: repr(v) for k, v in spec.parameters.items() if defaults.get(k) != v}
    sc = load_scenario(spec.file, overrides) if overrides else base
    if sc.world != spec:
        raise ValueError(
            f"scenario {spec.name!r} ({spec.file}): this world is not the file's with overrides {overrides}; "
            "register the loaded scenario with npc_agent.registry.register_scenario"
        )
    register_scenario(sc)
    return sc


def plan_for(kind: str, scenario: Any, options: PlanOptions | None = None, *, quiet: bool = False) -> Plan:
    """The plan of ``kind`` for ``scenario``: a registered one, else prepared now (and registered).

    Args:
        kind: a policy kind.
        scenario: the loaded scenario.
        options: the exact options wanted; ``None``: any registered plan, else the defaults.
        quiet: no solver progress on stderr.

    Raises:
        ValueError: if ``kind`` is not a policy kind.
        planner.core.errors.ModelError: if compiling or solving fails.
    """
    plan = _PLANS.get((scenario.content_hash, kind, options))
    if plan is None:
        plan = prepare(kind, scenario, options or PlanOptions(), cache=PolicyCache(), quiet=quiet)
        register_plans(scenario, {kind: plan})
    return plan


class NamedController:
    """A controller built from its name, resolved against the first world it sees.

    Args:
        name: the controller's name (see :func:`parse_name`).
        agent_id: the seat.

    Raises:
        ValueError: if the name does not parse (:func:`parse_name`).
    """

    def __init__(self, name: str, agent_id: str) -> None:
        self.name = name
        self.agent_id = agent_id
        self.kind, self.options, self.preset = parse_name(name)
        self.inner: PolicyController | ReactiveController | None = None
        self._spec: Any = None

    def _resolve(self, world: World) -> PolicyController | ReactiveController:
        if self.inner is None or world.spec is not self._spec:
            self._spec = world.spec
            if self.kind in POLICY_KINDS:
                plan = plan_for(self.kind, scenario_for(world.spec), self.options)
                self.inner = PolicyController(plan, self.agent_id)
            else:
                self.inner = ReactiveController(self.agent_id, self.preset or "scripted:polite")
        return self.inner

    def act(self, world: World, rng: np.random.Generator) -> Action:
        """The move for this tick (the first call of a new scenario finds, or solves, its policy).

        Raises:
            ValueError: if the world's scenario cannot be found (:func:`scenario_for`).
            planner.core.errors.ModelError: if compiling or solving fails.
        """
        return self._resolve(world).act(world, rng)

    @property
    def last_decision(self) -> dict[str, Any] | None:
        """The inner controller's last decision (``None`` before the first tick)."""
        return None if self.inner is None else self.inner.last_decision

    def belief(self) -> dict[str, Any] | None:
        """The last decision, for the session log's per-tick ``beliefs``."""
        return self.last_decision


def make_named_controller(name: str, agent_id: str) -> NamedController:
    """The ``comity.controllers`` entry point factory of the NPC kinds.

    Args:
        name: ``pogsmdp[:OPTIONS]``, ``pomdp[...]``, ``mdp[...]`` or ``reactive[:PRESET]``.
        agent_id: the seat.

    Returns:
        The controller (it finds its policy at the first world it sees).

    Raises:
        ValueError: if the name does not parse.
    """
    return NamedController(name, agent_id)
