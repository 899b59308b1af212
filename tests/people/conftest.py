"""Arena logs shared by the people-model tests (played once per session, in a temporary directory)."""

from __future__ import annotations

from pathlib import Path

import pytest

from npc_agent.arena import ArenaConfig, run_arena


def play_logs(root: Path, scenario: str, players: str, episodes: int, npcs: tuple[str, ...] = ("reactive",)) -> Path:
    """Log ``episodes`` arena episodes of ``scenario`` under ``root/<scenario>-<preset>`` and return the folder."""
    d = root / f"{scenario}-{players.replace(':', '_')}-{'_'.join(npcs)}-{episodes}"
    if not d.exists():
        run_arena(ArenaConfig(scenario, npcs=npcs, players=players, episodes=episodes, seed=3, log_dir=str(d)),
                  progress=False)  # fmt: skip
    return d


@pytest.fixture(scope="session")
def logs_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("people_logs")
