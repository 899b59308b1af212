"""The controller contract: what drives a seat that no client holds, and how one is built.

Every local player, scripted or NPC, in every shell (the server's instances, the
PettingZoo env, the arena, ``comity npc``'s remote NPC) is a :class:`Controller`,
built by a :data:`ControllerFactory` from a name and a :class:`ControllerContext`.
This module is the one place for both; ``game_server`` never imports who provides
them.

**The controller** (:class:`Controller`):

* ``act(world, rng) -> Action`` is called once every world tick, before the world
  steps, on the caller's thread (the server's event loop: it must be fast; a slow
  planner runs as its own process, :mod:`npc_agent.remote`). ``world`` is the
  :class:`game_server.world.World` the seat plays in, read only; a controller sees a
  new episode as a new ``World`` object (``world is not self._last_world``) and
  resets itself then. ``rng`` is the generator it draws from: the arena and the env
  share one generator among a world's controllers, the server gives each seat its
  own (``default_rng([seed, 7, seat index])``), so a controller never seeds itself.
* ``belief() -> Mapping | None`` is the JSON-able record of its last decision (the
  NPC's belief marginals, action, value, resync count...), written per tick to the
  session log's ``beliefs``; ``None`` when there is nothing to log (scripted players).

**The factory** (:data:`ControllerFactory`): ``factory(name, context) -> Controller``.
A name is ``KIND`` or ``KIND:ARGS`` (``scripted:hesitant``, ``pogsmdp:time_limit=3``);
the factory registered for ``KIND`` gets the whole name and a
:class:`ControllerContext`: the seat, the loaded scenario it plays (so a policy NPC
compiles and solves that scenario: no look-up from a world back to its scenario),
and the people model the NPC plans with (an overlay of fitted person behaviour;
``None``: the scenario's authored model). A factory does its slow work (compile,
solve, both cached) when it is called, not at the first tick, and raises
``ValueError`` naming the seat and the name when it cannot build the controller.

Factories come from two places:

* :func:`register_controller` (a package or a test registers one in code);
* the entry point group ``comity.controllers``: each entry point's name is a kind,
  its object a factory. ``npc_agent`` declares ``scripted``, ``pogsmdp``, ``pomdp``,
  ``mdp`` and ``reactive`` in ``pyproject.toml``. Only the entry point named by the
  asked-for kind is loaded (``scripted:polite`` imports ``npc_agent.scripted`` and
  nothing another entry point would pull in).

Building on the contract: a people model (an overlay of fitted person behaviour
the NPC plans with) is applied to the scenario before it goes into the context
(:func:`scenarios.people_model.apply_people_model`: the result records it as
``scenario.people_model`` and has its own content hash, so plans are cached apart),
so the NPC factory compiles what it is given; a population of scripted players is a
set of names (or factories registered by kind) per seat; a persistent world that
hands a seat to a scenario's policy when an encounter starts builds the controller
with that scenario in the context and gives it the encounter's ``World``.

**Seat filling** (:class:`SeatControllers`): a server instance (or a study
condition) is given the controller names for its NPC seats and its other seats,
with the scenario and people model to build them with; it builds a controller by
name whenever a seat needs one (at the start, or when a person or remote NPC drops).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from game_server.world.maps import Action

if TYPE_CHECKING:
    from game_server.world import World
    from scenarios.loader import Scenario

__all__ = [
    "ENTRY_POINT_GROUP",
    "Controller",
    "ControllerContext",
    "ControllerFactory",
    "SeatControllers",
    "build_controller",
    "controller_kinds",
    "register_controller",
]

#: The entry point group that names controller factories.
ENTRY_POINT_GROUP = "comity.controllers"


@runtime_checkable
class Controller(Protocol):
    """Anything that picks a move for its seat each tick (see the module docstring)."""

    def act(self, world: World, rng: np.random.Generator) -> Action:
        """The move for this tick.

        Args:
            world: the world the seat plays in (read only; a new object is a new episode).
            rng: the generator to draw from (the caller's; see the module docstring).

        Returns:
            The seat's move.
        """
        ...

    def belief(self) -> Mapping[str, Any] | None:
        """The JSON-able record of the last decision for the session log, or ``None``."""
        ...


@dataclass(frozen=True, slots=True)
class ControllerContext:
    """What a factory builds a controller for.

    Attributes:
        seat: the agent id of the seat it will play (``npc_0``).
        scenario: the loaded :class:`scenarios.loader.Scenario` whose world the seat
            plays and a policy NPC plans with (with a people model already applied, if
            any; ``None`` where the caller has only a world spec: kinds that need a
            model then refuse to build).
        observed_start: the seat's world does not start at the scenario's fixed start
            but from a situation (a town occurrence starts where people stand, with
            objects as they are): a controller that tracks a belief initialises it
            from what it sees at its first tick (the world read through the scenario's
            abstraction, hidden variables from their priors), not from the model's
            initial state. ``False``: the scenario's start.
    """

    seat: str
    scenario: Scenario | None = None
    observed_start: bool = False


#: ``factory(name, context) -> controller``: builds a controller from its full name (``scripted:polite``).
ControllerFactory = Callable[[str, ControllerContext], Controller]

_FACTORIES: dict[str, ControllerFactory] = {}


def register_controller(kind: str, factory: ControllerFactory) -> None:
    """Make names ``KIND`` and ``KIND:...`` build controllers with ``factory``.

    Args:
        kind: the name's part before ``:`` (``scripted``).
        factory: ``factory(name, context) -> controller``.

    Raises:
        ValueError: if ``kind`` is empty or holds a ``:``.
    """
    if not kind or ":" in kind:
        raise ValueError(f"a controller kind is a name without ':', got {kind!r}")
    _FACTORIES[kind] = factory


def _load_entry_point(kind: str) -> None:
    """Register the factory of the entry point named ``kind``, if one is declared (only that one is imported)."""
    for ep in entry_points(group=ENTRY_POINT_GROUP, name=kind):
        _FACTORIES.setdefault(kind, ep.load())
        return


def controller_kinds() -> tuple[str, ...]:
    """The kinds that can be built: those registered and those the entry points declare, sorted."""
    declared = {ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)}
    return tuple(sorted(set(_FACTORIES) | declared))


def build_controller(spec: str | Controller, context: ControllerContext) -> Controller:
    """A controller for ``context.seat`` from a name or a controller.

    Args:
        spec: a controller (has ``act`` and ``belief``), returned as it is; or a name
            ``KIND[:ARGS]`` built by the factory registered for ``KIND``.
        context: the seat, scenario and people model it is built for.

    Returns:
        The controller.

    Raises:
        ValueError: if a name's kind has no factory (the message lists the kinds there
            are), the factory rejects the name or the context, a factory returns
            something that is not a :class:`Controller`, or ``spec`` is neither.
    """
    seat = context.seat
    if isinstance(spec, str):
        kind = spec.split(":", 1)[0]
        if kind not in _FACTORIES:
            _load_entry_point(kind)
        if kind not in _FACTORIES:
            known = ", ".join(controller_kinds()) or "none registered"
            raise ValueError(f"seat {seat!r}: no controller kind {kind!r} for {spec!r} (kinds: {known})")
        made = _FACTORIES[kind](spec, context)
        if not isinstance(made, Controller):
            raise ValueError(f"seat {seat!r}: the factory for {spec!r} returned {made!r}, which has no act()/belief()")
        return made
    if isinstance(spec, Controller) and not isinstance(spec, type):
        return spec
    raise ValueError(f"seat {seat!r}: a controller is a name or an object with act() and belief(), got {spec!r}")


@dataclass(frozen=True, slots=True)
class SeatControllers:
    """Who drives the seats of a server instance that no client holds.

    Attributes:
        npc: the controller name for NPC seats (``pogsmdp``, ``scripted:polite``);
            ``None``: no local NPC (a remote NPC or a person connects with role npc; an
            NPC seat set to be played locally then gets ``scripted``).
        scripted: the controller name for every other seat no person takes.
        scenario: the loaded scenario the instances play (for :class:`ControllerContext`;
            with the people model the NPC plans with applied, if any).
    """

    npc: str | None = "scripted:polite"
    scripted: str = "scripted:polite"
    scenario: Scenario | None = None

    def context(self, seat: str) -> ControllerContext:
        """The context a controller for ``seat`` is built with."""
        return ControllerContext(seat, self.scenario)

    def build(self, seat: str, role: str, *, npc_only: bool = False) -> Controller | None:
        """A fresh controller for ``seat`` (of ``role``), by name.

        Args:
            seat: the agent id.
            role: its role (``npc`` seats get :attr:`npc`, the others :attr:`scripted`).
            npc_only: for an NPC seat, ``None`` rather than a scripted stand-in when
                there is no local NPC (a remote NPC's seat after it dropped).

        Returns:
            The controller, or ``None``.

        Raises:
            ValueError: if a factory refuses (see :func:`build_controller`).
        """
        name: str | None = self.scripted
        if role == "npc":
            name = self.npc if self.npc is not None or npc_only else self.scripted
        return None if name is None else build_controller(name, self.context(seat))
