"""Shipped scenarios' worlds for tests, benchmarks and demos."""

from __future__ import annotations

from scenarios.world_spec import WorldSpec

__all__ = ["SHIPPED_WORLDS", "shipped_world_spec"]

#: The shipped scenarios that have a world.
SHIPPED_WORLDS = ("elevator", "narrow_bridge", "queue", "auto_door")


def shipped_world_spec(name: str) -> WorldSpec:
    """The world of shipped scenario ``name``, loaded with ``scenarios.loader.load_scenario``
    (the model's own event delays drive the world's timers).

    Raises:
        scenarios.errors.ScenarioError: if the file is invalid.
        ValueError: if the scenario has no world.
    """
    from scenarios.loader import load_scenario

    world = load_scenario(name).world
    if world is None:
        raise ValueError(f"scenario {name!r} has no map/world sections")
    return world
