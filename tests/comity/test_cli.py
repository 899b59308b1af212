"""The ``comity`` command line: --version is cheap, and no subcommand is ever skipped silently."""

from __future__ import annotations

import subprocess
import sys

import pytest

from comity import __version__, cli


def test_version_comes_from_the_package_metadata() -> None:
    from importlib.metadata import version

    assert __version__ == version("comity")


def _modules_after(argv: list[str]) -> tuple[str, list[str]]:
    """Run ``comity.cli.main(argv)`` in a fresh interpreter: its output, and the modules it imported."""
    code = (
        "import sys, comity.cli\n"
        f"try:\n    comity.cli.main({argv!r})\nexcept SystemExit:\n    pass\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    lines = out.splitlines()
    return "\n".join(lines[:-1]), lines[-1].split()


def test_version_imports_no_subcommand_and_no_numpy() -> None:
    out, modules = _modules_after(["--version"])
    assert out == f"comity {__version__}"
    assert [m for m in modules if m.startswith(("comity.commands.", "numpy", "scipy", "planner"))] == []


def test_a_subcommand_imports_only_its_own_module() -> None:
    _, modules = _modules_after(["compile", "--help"])
    ours = [m for m in modules if m.startswith("comity.commands.") and not m.startswith("comity.commands._")]
    assert ours == ["comity.commands.compile"]


def test_a_subcommand_that_fails_to_import_is_an_error_naming_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    real = cli.importlib.import_module

    def broken(name: str, *a: object) -> object:
        if name == "comity.commands.replay":
            raise ModuleNotFoundError("No module named 'somelib'", name="somelib")
        return real(name, *a)

    monkeypatch.setattr(cli.importlib, "import_module", broken)
    assert cli.main(["--help"]) == 1
    err = capsys.readouterr().err
    assert "'replay' subcommand cannot be loaded" in err and "somelib" in err
    assert cli.main(["replay", "x.jsonl"]) == 1


def test_help_lists_every_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for name in cli.SUBCOMMANDS:
        assert name in out
