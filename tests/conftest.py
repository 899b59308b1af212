"""Suite-wide settings.

BLAS threads are pinned to one before numpy loads (the ``comity`` command does the
same): on this project's small dense products two threads are slower than one, and
the suite must run in well under ten minutes on two shared cores.
"""

import os

import pytest

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


# Every policy the suite solves goes to a fresh cache of its own, never to the
# working tree's ./.comity-cache: a warm cache there would hide what a clean
# checkout (CI) has to solve.
# (Set once: ``tests.conftest`` imported again by a test must not move it.)
if "COMITY_TEST_KEEP_CACHE" not in os.environ and "COMITY_TEST_CACHE" not in os.environ:
    import atexit
    import shutil
    import tempfile

    os.environ["COMITY_CACHE"] = os.environ["COMITY_TEST_CACHE"] = _cache = tempfile.mkdtemp(prefix="comity-test-")
    atexit.register(shutil.rmtree, _cache, True)


#: Plan options of a small solve, as a controller name's options (``pogsmdp:`` + this).
QUICK_SOLVE = "solver=perseus,time_limit=600,precision=0.01,max_iterations=8"


def quick_town_kinds(town: str = "harbour") -> dict[str, str]:
    """The kinds of a shipped town's planning NPCs with a small solve (8 Perseus stages, a
    time limit never reached): the town tests' NPCs behave alike at any machine load and
    a cold cache costs seconds, not the default solves' minutes."""
    from npc_agent.controller import POLICY_KINDS
    from scenarios.town import load_town

    return {n.id: f"{n.kind}:{QUICK_SOLVE}" for n in load_town(town).npcs.values() if n.kind in POLICY_KINDS}


@pytest.fixture(scope="session")
def town_plans() -> None:
    """Every plan the harbour's NPCs (with :func:`quick_town_kinds`) can play solved, once a
    session, before any town server starts: a test's time-outs then cover what the test
    does, not a cold cache's solves."""
    from game_server.town.world import TownWorld
    from scenarios.town import load_town

    TownWorld(load_town("harbour"), 0, kinds=quick_town_kinds()).warm_up()
