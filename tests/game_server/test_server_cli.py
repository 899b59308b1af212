"""``comity serve`` / ``client`` / ``play``: bad input is one clear line on stderr and exit code 2."""

from __future__ import annotations

import pytest

from comity.cli import main


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["serve", "--scenario", "no_such_scenario"], "no_such_scenario"),
        (["serve", "--scenario", "teleporting_tiger"], "has no map/world section"),
        (["serve", "--seats", "player_0"], "--seats: 'player_0' is not SEAT=KIND"),
        (["serve", "--seats", "ghost=human"], "unknown seat 'ghost'"),
        (["serve", "--seats", "player_0=robot"], "unknown kind 'robot'"),
        (["serve", "--npc", "telepath"], "unknown NPC controller 'telepath'"),
        (["serve", "--questionnaire", "no_such_instrument"], "cannot read instrument"),
        (["serve", "--set", "door_time"], "--set 'door_time': expected KEY=VALUE"),
        (["client", "http://example.org"], "is not a ws:// or wss:// URL"),
        (["client", "ws://127.0.0.1:99999"], "port 99999 is out of range"),
        (["client", "ws://127.0.0.1:http"], "bad port"),
        (["npc", "ws://127.0.0.1:99999"], "port 99999 is out of range"),
        (["serve", "--port", "99999"], "--port 99999: out of range"),
        (["serve", "--port", "-1"], "--port -1: out of range"),
        (["serve", "--tick-hz", "-1"], "--tick-hz -1: must be a positive"),
        (["serve", "--tick-hz", "0"], "--tick-hz 0: must be a positive"),
        (["serve", "--tick-hz", "nan"], "--tick-hz nan: must be a positive"),
        (["serve", "--max-ticks", "0"], "--max-ticks 0: must be at least 1"),
        (["play", "--tick-hz", "-1"], "--tick-hz -1: must be a positive"),
        (["client", "ws://127.0.0.1:9", "--name", ""], "--name must be"),
        (["play", "--scenario", "no_such_scenario"], "no_such_scenario"),
    ],
)
def test_bad_input_is_one_error_line_and_exit_code_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"comity {argv[0]}: error: ")
    assert message in err[-1]
    assert "Traceback" not in "\n".join(err)


def test_the_three_commands_have_help(capsys: pytest.CaptureFixture[str]) -> None:
    for command in ("serve", "client", "play"):
        with pytest.raises(SystemExit) as info:
            main([command, "--help"])
        assert info.value.code == 0
        assert "usage: comity " + command in capsys.readouterr().out
