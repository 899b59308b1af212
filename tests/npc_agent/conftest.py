"""Shared fixtures: elevator plans solved once per session into a temporary cache."""

from __future__ import annotations

import pytest

from npc_agent.cache import PolicyCache
from npc_agent.controller import PlanOptions, prepare
from scenarios.loader import load_scenario

#: The tests' elevator solves: a stage cap and a time limit never reached, so the plan
#: is the same at any machine load (the elevator converges within about 12 stages).
TEST_OPTIONS = PlanOptions(solver="perseus", time_limit=600.0, precision=1e-2, max_iterations=40)

#: A small solve for the larger scenarios (narrow_bridge, queue): 12 Perseus stages,
#: enough for the NPC to complete its episodes, not the tables' converged policies.
QUICK_OPTIONS = PlanOptions(solver="perseus", time_limit=600.0, precision=1e-2, max_iterations=12)


@pytest.fixture(scope="session")
def plan_options() -> PlanOptions:
    return TEST_OPTIONS


@pytest.fixture(scope="session")
def quick_options() -> PlanOptions:
    return QUICK_OPTIONS


@pytest.fixture(scope="session")
def npc_cache(tmp_path_factory: pytest.TempPathFactory) -> PolicyCache:
    return PolicyCache(tmp_path_factory.mktemp("comity-cache"))


@pytest.fixture(scope="session")
def elevator_04():
    return load_scenario("elevator", {"noise": "0.4"})


@pytest.fixture(scope="session")
def elevator_plans(elevator_04, npc_cache):
    return {k: prepare(k, elevator_04, TEST_OPTIONS, cache=npc_cache, quiet=True) for k in ("pogsmdp", "pomdp", "mdp")}
