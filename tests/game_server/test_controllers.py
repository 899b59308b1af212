"""game_server.controllers: a name loads only the entry point of its own kind."""

from __future__ import annotations

import subprocess
import sys

LOAD_SCRIPTED = """
import sys
from game_server.controllers import ControllerContext, build_controller
controller = build_controller("scripted:polite", ControllerContext("player_0"))
heavy = sorted(m for m in sys.modules if m.startswith(("planner.solvers", "npc_agent.factory")))
print(type(controller).__name__, heavy)
"""


def test_a_scripted_name_does_not_import_the_planner_solvers():
    done = subprocess.run([sys.executable, "-c", LOAD_SCRIPTED], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split(None, 1) == ["ScriptedPlayer", "[]\n"]


def test_an_unknown_kind_still_lists_every_declared_kind():
    import pytest

    from game_server.controllers import ControllerContext, build_controller

    with pytest.raises(ValueError, match=r"no controller kind 'nosuch'.*pogsmdp.*scripted"):
        build_controller("nosuch:x", ControllerContext("npc_0"))
