"""A session log read as a model trajectory, through the scenario's abstraction.

:func:`read_abstract_trajectory` re-simulates a logged episode (the world rebuilt from
the header's scenario and seed, stepped with the logged actions, every logged hash
compared) and records, after every tick, the model variables' true values as
:class:`game_server.world.abstraction.Abstractor` reads them. For the observer (the
NPC seat) it also records, per tick, its logged grid move, the model actions whose
grounding gives that move in the state before the tick, and the abstract action a
policy NPC logged when it decided at that tick. That is what ``comity fit``, the
modelled return and the support check read; none of them re-reads the grid.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from game_server.replay import ReplayError, load_world_for
from game_server.session_log import LogError, SessionLogContents, read_log
from game_server.world.abstraction import AbstractionMissing, Abstractor

__all__ = ["AbstractTrajectory", "TrajectoryError", "TrajectoryRecorder", "read_abstract_trajectory"]


class TrajectoryError(ValueError):
    """A log cannot be read as a model trajectory.

    Raised for an unreadable log, a scenario that cannot be rebuilt or differs from the
    logged one, a scenario without an abstraction, or a re-simulation that departs from
    the log. The message starts with the file (and line, where there is one).
    """


@dataclass(frozen=True, slots=True)
class AbstractTrajectory:
    """One episode as the model sees it.

    Attributes:
        path: the log.
        header: the log's header.
        scenario: the scenario the world was rebuilt from.
        tick_hz: world ticks a second.
        variables: the model variables, in order.
        states: ``states[t]`` the variables' true values after tick ``t`` (``0``: the start);
            ``None`` for an undetermined variable.
        symbols: ``symbols[t]`` each observation channel's symbol by the grounding's rules
            after tick ``t``, before the declared sensor noise.
        moves: ``moves[t - 1]`` the observer's logged grid move at tick ``t``.
        grounded: ``grounded[t - 1]`` the model actions whose grounding gives that move at tick ``t``.
        decided: ``decided[t - 1]`` the abstract action the NPC logged deciding before tick ``t``
            (``None`` where it did not decide or logs no abstract action).
        ended: the world ended by its rules (not cut short by a crash or a disconnect).
        intentions: the true intention value per seat (from the world).
    """

    path: str
    header: Mapping[str, Any]
    scenario: Any
    tick_hz: float
    variables: tuple[str, ...]
    states: tuple[Mapping[str, str | None], ...]
    symbols: tuple[Mapping[str | None, str], ...]
    moves: tuple[str | None, ...]
    grounded: tuple[frozenset[str], ...]
    decided: tuple[str | None, ...]
    ended: bool
    intentions: Mapping[str, str | None]

    @property
    def ticks(self) -> int:
        """Ticks the episode lasted."""
        return len(self.states) - 1


def _grounded(world: Any, observer: str, move: str | None) -> frozenset[str]:
    if move is None:
        return frozenset()
    out = set()
    for name in world.spec.grounding.actions:
        with contextlib.suppress(Exception):  # a grounding that cannot apply here grounds to nothing
            if world.ground_action(observer, name).name.lower() == str(move).lower():
                out.add(name)
    return frozenset(out)


class TrajectoryRecorder:
    """Records a world's episode as the model sees it, tick by tick (live or re-simulated).

    Call :meth:`before` with the tick's actions just before ``world.step`` and
    :meth:`after` just after it; :meth:`trajectory` gives the result.

    Args:
        world: the world at the episode's start.

    Raises:
        AbstractionMissing: if the scenario declares no ``grounding.abstraction``.
    """

    def __init__(self, world: Any) -> None:
        self.world = world
        self.abstractor = Abstractor(world)
        self.observer = world.spec.grounding.observer
        self._me = world._index[self.observer]
        self.states: list[Mapping[str, str | None]] = [self.abstractor.state()]
        self.symbols: list[Mapping[str | None, str]] = [world.grounder.true_symbols(self._me)]
        self.moves: list[str | None] = []
        self.grounded: list[frozenset[str]] = []
        self.decided: list[str | None] = []

    def before(self, actions: Mapping[str, Any], decision: Mapping[str, Any] | None) -> None:
        """Note the observer's move and its logged decision (the NPC's ``last_decision``) before a tick."""
        move = actions.get(self.observer)
        if move is not None and not isinstance(move, str):
            move = move.name.lower()
        self.moves.append(move)
        self.grounded.append(_grounded(self.world, self.observer, move))
        d = decision or {}
        act = d.get("action")
        self.decided.append(act if d.get("tick") == self.world.tick and isinstance(act, str) else None)

    def after(self) -> None:
        """Read the state the tick left."""
        self.states.append(self.abstractor.state())
        self.symbols.append(self.world.grounder.true_symbols(self._me))

    def trajectory(self, path: str, header: Mapping[str, Any], scenario: Any) -> AbstractTrajectory:
        """The episode so far."""
        w = self.world
        return AbstractTrajectory(
            path=str(path),
            header=dict(header),
            scenario=scenario,
            tick_hz=float(w.tick_hz),
            variables=self.abstractor.variables,
            states=tuple(self.states),
            symbols=tuple(self.symbols),
            moves=tuple(self.moves),
            grounded=tuple(self.grounded),
            decided=tuple(self.decided),
            ended=bool(w.done),
            intentions={a.id: a.intention for a in w.agents},
        )


def read_abstract_trajectory(
    path: str | Path, *, scenario_path: str | None = None, contents: SessionLogContents | None = None
) -> AbstractTrajectory:
    """Re-simulate a log and read every tick through the scenario's abstraction.

    Args:
        path: a session log (``.jsonl``) of any source: arena, ``serve``, ``play``.
        scenario_path: a scenario file to rebuild the world from instead of the header's name.
        contents: the log already read (``path`` is then only named in messages).

    Returns:
        The trajectory.

    Raises:
        TrajectoryError: if the log cannot be read, has no header, its scenario cannot
            be loaded or now has another content hash, the scenario declares no
            abstraction, or the re-simulation's state hash departs from a logged one
            (the message names the file and the tick's line).
    """
    from game_server.world import WorldError

    try:
        if contents is None:
            contents = read_log(path)
        scenario, world = load_world_for(contents, scenario_path)
    except (ReplayError, LogError) as e:
        raise TrajectoryError(str(e)) from None
    except OSError as e:
        raise TrajectoryError(f"{path}: cannot read: {e}") from None
    try:
        recorder = TrajectoryRecorder(world)
    except AbstractionMissing as e:
        raise TrajectoryError(f"{path}: {e}") from None
    lineno = 1
    for line in contents.records:
        lineno += 1
        if line.get("kind") != "tick":
            continue
        if world.done:
            break
        actions = line.get("actions")
        if not isinstance(actions, Mapping):
            raise TrajectoryError(f"{path}:{lineno}: tick line has no 'actions' object")
        recorder.before(actions, (line.get("beliefs") or {}).get(recorder.observer))
        for c in line.get("chat") or ():
            if c.get("from"):
                with contextlib.suppress(WorldError, ValueError):
                    (world.emote if c.get("kind") == "emote" else world.say)(c["from"], str(c.get("text", "")))
        try:
            world.step(dict(actions))
        except (WorldError, ValueError) as e:
            raise TrajectoryError(f"{path}:{lineno}: the logged actions are not valid: {e}") from None
        want = line.get("hash")
        if want is not None and world.trajectory_hash() != want:
            raise TrajectoryError(
                f"{path}:{lineno}: the re-simulated state after tick {world.tick} differs from the logged one"
            )
        recorder.after()
    return recorder.trajectory(str(path), contents.header or {}, scenario)
