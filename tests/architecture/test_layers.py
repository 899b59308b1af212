"""The layers stay cut: no import cycle between the project's modules, no import up the layers.

The layers, lowest first (``docs/architecture.md``): ``planner`` -> ``scenarios`` ->
``game_server`` -> ``npc_agent`` and ``human_client`` (side by side, neither imports the
other) -> ``comity``. A module may import its own package and the layers below it.
Inside the planner the subpackages are layered the same way, and the world core
(``game_server.world``) is sans-I/O: no asyncio, websockets, wall clock or global
``random``, and nothing of the server around it.

Imports inside functions count (a lazy import still ties the modules); imports under
``if TYPE_CHECKING:`` count for the layers but not for cycles (they never run).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from import_graph import Import, cycles, module_files, read_imports

ROOT = Path(__file__).resolve().parents[2]

#: Top-level packages and their layer.
LAYERS = {"planner": 0, "scenarios": 1, "game_server": 2, "npc_agent": 3, "human_client": 3, "comity": 4}
#: Planner subpackages and their layer inside the planner (planner/__init__.py lists them).
PLANNER_LAYERS = {"core": 0, "timing": 1, "io": 1, "solvers": 1, "pogsmdp": 2, "generators": 2, "verify": 3}
#: What the world core must not import (DESIGN.md: the world is a pure rules object).
WORLD_FORBIDDEN = ("asyncio", "websockets", "time", "random")

#: Cycles known when this test was written, each to be cut by the work named beside it.
#: The test fails when one of them is gone too, so the list only ever shrinks.
KNOWN_CYCLES: dict[tuple[str, ...], str] = {}


def _layer_errors(imports: list[Import]) -> list[str]:
    errors = []
    for i in imports:
        src, dst = i.source.split("."), i.target.split(".")
        if src[0] != dst[0]:
            if LAYERS[dst[0]] >= LAYERS[src[0]]:
                errors.append(f"{i.source} (line {i.line}) imports {i.target}: {dst[0]} is not below {src[0]}")
        elif src[0] == "planner" and len(src) > 1 and len(dst) > 1 and src[1] != dst[1]:
            if PLANNER_LAYERS[dst[1]] >= PLANNER_LAYERS[src[1]]:
                errors.append(
                    f"{i.source} (line {i.line}) imports {i.target}: planner.{dst[1]} is not below planner.{src[1]}"
                )
        elif i.source.startswith("game_server.world") and not i.target.startswith("game_server.world"):
            errors.append(
                f"{i.source} (line {i.line}) imports {i.target}: the world core imports nothing of the server"
            )
    return errors


def _cycle_errors(imports: list[Import], known: dict[tuple[str, ...], str]) -> list[str]:
    found = cycles(i for i in imports if not i.type_only)
    errors = [f"import cycle: {' <-> '.join(c)}" for c in found if c not in known]
    errors += [
        f"the known cycle {' <-> '.join(c)} is gone ({why}): remove it from KNOWN_CYCLES"
        for c, why in known.items()
        if c not in found
    ]
    return errors


@pytest.fixture(scope="module")
def project_imports() -> list[Import]:
    return read_imports(module_files(ROOT, LAYERS))


def test_no_import_runs_up_the_layers(project_imports):
    assert len(project_imports) > 300  # the graph was read
    errors = _layer_errors(project_imports)
    assert not errors, "\n".join(errors)


def test_no_import_cycle_between_the_project_modules(project_imports):
    errors = _cycle_errors(project_imports, KNOWN_CYCLES)
    assert not errors, "\n".join(errors)


def test_the_world_core_imports_no_io_nor_clock(project_imports):
    import ast

    bad = []
    for mod, path in module_files(ROOT, ["game_server"]).items():
        if not mod.startswith("game_server.world"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and not node.level and node.module:
                names = [node.module]
            bad += [f"{mod} (line {node.lineno}) imports {n}" for n in names if n.split(".")[0] in WORLD_FORBIDDEN]
    assert not bad, "\n".join(bad)


# ---------------------------------------------------------------- the checks themselves can fail


TYPE_ONLY = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"


def _tree(tmp_path: Path, files: dict[str, str]) -> list[Import]:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return read_imports(module_files(tmp_path, LAYERS))


def test_a_lazy_import_cycle_is_found_and_a_type_only_one_is_not(tmp_path):
    imports = _tree(
        tmp_path,
        {
            "game_server/__init__.py": "",
            "game_server/a.py": "from game_server.b import f\n",
            "game_server/b.py": "def f():\n    from game_server import a\n",
            "game_server/c.py": TYPE_ONLY + "    from game_server.d import D\n",
            "game_server/d.py": "from game_server.c import C\n",
        },
    )
    assert _cycle_errors(imports, {}) == ["import cycle: game_server.a <-> game_server.b"]
    assert "is gone" in _cycle_errors(imports, {("x.y", "x.z"): "why"})[-1]


def test_an_import_up_the_layers_is_found_even_when_type_only(tmp_path):
    imports = _tree(
        tmp_path,
        {
            "planner/__init__.py": "",
            "planner/core/__init__.py": "",
            "planner/core/pomdp.py": "from planner.verify.check import verify\n",
            "planner/verify/__init__.py": "",
            "planner/verify/check.py": "from planner.core import pomdp\nimport scenarios.loader\n",
            "scenarios/__init__.py": "",
            "scenarios/loader.py": "",
            "game_server/__init__.py": "",
            "game_server/replay.py": TYPE_ONLY + "    from human_client.render import X\n",
            "game_server/world/__init__.py": "from game_server import replay\n",
            "human_client/__init__.py": "",
            "human_client/render.py": "from npc_agent import arena\n",
            "npc_agent/__init__.py": "",
            "npc_agent/arena.py": "from ..game_server.world import World\n",
        },
    )
    errors = _layer_errors(imports)
    assert len(errors) == 5, errors
    assert any("planner.core.pomdp" in e and "planner.verify is not below planner.core" in e for e in errors)
    assert any("planner.verify.check" in e and "scenarios is not below planner" in e for e in errors)
    assert any("game_server.replay" in e and "human_client" in e for e in errors)
    assert any("game_server.world (line 1) imports game_server.replay" in e for e in errors)
    assert any("human_client.render" in e and "npc_agent is not below human_client" in e for e in errors)
