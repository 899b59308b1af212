"""PettingZoo environments over the world: one thin shell, no rules of its own.

``parallel_env(scenario="elevator", **options)`` gives a
:class:`pettingzoo.ParallelEnv`; ``env(...)`` the AEC version (through
``parallel_to_aec`` and the usual wrappers). Named ``comity_<scenario>_v0``.

* Agents: the scenario's seats that no scripted player fills. Background seats are
  scripted by default; ``scripted={"player_0": "scripted:polite"}`` fills more, so
  the env exposes only the agents under study.
* Observations: ``{"grid": Box(uint8, (2r+1, 2r+1)), "features": Box(float32, (F,))}``
  — the local grid view (codes in :data:`game_server.world.grounding.VIEW_CODES`) and
  the scenario's grounded features for that agent, in declaration order.
* Actions: ``Discrete(6)`` — :class:`game_server.world.Action`.
* Rewards: the scenario's (per tick, plus the goal reward when the episode ends).
* Terminations: every agent when the world ends (end condition, goals, deadlock);
  truncations: every agent at the scenario's ``max_ticks``, or after ``max_cycles``
  steps when that option is given (PettingZoo's convention, checked by its
  ``max_cycles_test``).
* Seeding: ``reset(seed=s)`` builds ``World(spec, s)`` and seeds the scripted
  players' generator from ``s``; ``reset()`` without a seed draws the next world
  seed from the env's own generator.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from game_server.controllers import Controller, ControllerContext, build_controller
from game_server.world import Action, World
from scenarios.loader import Scenario
from scenarios.world_spec import WorldSpec

__all__ = ["ComityParallelEnv", "env", "load_world_spec", "parallel_env", "raw_env"]


def load_world_spec(scenario: str | Scenario | WorldSpec, overrides: Mapping[str, str] | None = None) -> WorldSpec:
    """The world spec of a scenario (by name, path or loaded), or ``scenario`` itself if it is one.

    Raises:
        scenarios.errors.ScenarioError: if the scenario cannot be loaded.
        ValueError: if the scenario has no world (no ``map:`` section).
    """
    if isinstance(scenario, WorldSpec):
        return scenario
    sc = _load_scenario(scenario, overrides)
    if sc.world is None:
        raise ValueError(f"scenario {sc.name!r} has no map/world sections, so it cannot be played")
    return sc.world


def _load_scenario(scenario: str | Scenario, overrides: Mapping[str, str] | None) -> Scenario:
    if isinstance(scenario, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario by name or path, not to a loaded Scenario")
        return scenario
    from scenarios.loader import load_scenario

    return load_scenario(scenario, overrides)


class ComityParallelEnv(ParallelEnv):
    """A scenario's world as a PettingZoo parallel environment (see module docstring)."""

    metadata: dict[str, Any] = {"name": "comity_v0", "render_modes": ["ansi", "human"], "is_parallelizable": True}

    def __init__(
        self,
        scenario: str | Scenario | WorldSpec = "elevator",
        *,
        scripted: Mapping[str, str | Controller] | None = None,
        agents: list[str] | None = None,
        view_radius: int = 3,
        render_mode: str | None = None,
        overrides: Mapping[str, str] | None = None,
        max_cycles: int | None = None,
    ) -> None:
        """Args:
        scenario: a shipped scenario's name, a path, a loaded :class:`Scenario`, or a
            :class:`WorldSpec` (then no controller that needs the model can be named).
        scripted: seat -> controller name (``"scripted:polite"``, ``"pogsmdp"``, built
            by the factory registered for its kind with the scenario in its
            :class:`~game_server.controllers.ControllerContext`, see
            :mod:`game_server.controllers`) or a controller; these seats are played
            inside the env.
        agents: the seats to expose (default: every npc/person seat not in ``scripted``;
            other seats get ``scripted:polite``).
        view_radius: radius of the local grid view.
        render_mode: ``None``, ``"ansi"`` or ``"human"``.
        overrides: scenario parameter overrides (``{"noise": "0.4"}``).
        max_cycles: truncate every agent after this many steps (default: only the
            scenario's ``max_ticks`` ends an episode that no goal or rule ends).

        Raises:
            ValueError: on an unknown seat, controller name or render mode, or a
                ``max_cycles`` below 1.
        """
        if max_cycles is not None and int(max_cycles) < 1:
            raise ValueError(f"max_cycles must be at least 1, got {max_cycles}")
        self.max_cycles = None if max_cycles is None else int(max_cycles)
        #: the loaded scenario (``None`` when built from a bare world spec)
        self.scenario: Scenario | None = None
        if not isinstance(scenario, WorldSpec):
            self.scenario = _load_scenario(scenario, overrides)
        self.spec = load_world_spec(scenario if self.scenario is None else self.scenario)
        if render_mode not in (None, "ansi", "human"):
            raise ValueError(f"render_mode must be None, 'ansi' or 'human', got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, name=f"comity_{self.spec.name}_v0", render_fps=self.spec.tick_hz)
        seats = list(self.spec.seats)
        scripted = dict(scripted or {})
        for sid in list(scripted) + list(agents or []):
            if sid not in self.spec.seats:
                raise ValueError(f"unknown seat {sid!r} (the scenario has: {', '.join(seats)})")
        if agents is None:
            agents = [s for s in seats if s not in scripted and self.spec.seats[s].role != "background"]
        overlap = set(agents) & set(scripted)
        if overlap:
            raise ValueError(f"seats {sorted(overlap)} are both exposed and scripted")
        self.possible_agents = [s for s in seats if s in agents]
        self._controllers: dict[str, Controller] = {}
        for sid in seats:
            if sid in agents:
                continue
            context = ControllerContext(sid, self.scenario)
            self._controllers[sid] = build_controller(scripted.get(sid, "scripted:polite"), context)
        self.view_radius = int(view_radius)
        size = 2 * self.view_radius + 1
        n_features = len(self.spec.grounding.features)
        m = self.spec.map
        high = float(max(m.width * m.height, self.spec.max_ticks / self.spec.tick_hz, len(seats)) + 1)
        self._obs_space = gymnasium.spaces.Dict(
            {
                "grid": gymnasium.spaces.Box(0, 255, (size, size), np.uint8),
                "features": gymnasium.spaces.Box(-1.0, high, (n_features,), np.float32),
            }
        )
        self._obs_spaces = {
            a: self._obs_space if i == 0 else _copy_space(self._obs_space) for i, a in enumerate(self.possible_agents)
        }
        self._act_spaces = {a: gymnasium.spaces.Discrete(len(Action)) for a in self.possible_agents}
        self._seed_rng = np.random.default_rng()
        self.world: World | None = None
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        """The observation space of ``agent`` (the same object every call)."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        """``Discrete(6)``: stay, north, south, east, west, interact (the same object every call)."""
        return self._act_spaces[agent]

    def _observe(self, agent: str) -> dict[str, np.ndarray]:
        w = self.world
        i = w._index[agent]  # type: ignore[union-attr]
        g = w.grounder  # type: ignore[union-attr]
        return {"grid": g.local_view(i, self.view_radius), "features": g.feature_vector(i)}

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode.

        Args:
            seed: the world seed (``None``: the next seed from the env's generator).
            options: unused.

        Returns:
            ``(observations, infos)`` for every agent.
        """
        if seed is not None:
            self._seed_rng = np.random.default_rng(seed)
            world_seed = int(seed)
        else:
            world_seed = int(self._seed_rng.integers(2**31 - 1))
        self.world = World(self.spec, world_seed)
        self._ctl_rng = np.random.default_rng([world_seed, 2])
        self.agents = list(self.possible_agents)
        self._alive = frozenset(self.agents)
        self._last_rewards = [0.0] * len(self.spec.seats)
        self.last_events: list = []
        obs = {a: self._observe(a) for a in self.agents}
        infos = {a: {"tick": 0} for a in self.agents}
        return obs, infos

    def step(self, actions: Mapping[str, int | np.integer]) -> tuple[dict, dict, dict, dict, dict]:
        """One world tick: the given agents' actions plus the scripted seats'.

        Args:
            actions: agent -> action (int in ``0..5``); missing agents stay.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)`` for the agents
            alive before the step; agents are removed when the episode ends.

        Raises:
            game_server.world.WorldError: on an unknown agent or action.
            RuntimeError: if called before :meth:`reset`.
        """
        w = self.world
        if w is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            return {}, {}, {}, {}, {}
        agents = self.agents
        moves: dict[str, Action | int | str] = {a: int(v) for a, v in actions.items() if a in self._alive}
        rng = self._ctl_rng
        for sid, c in self._controllers.items():
            moves[sid] = c.act(w, rng)
        self.last_events = w.step(moves)
        totals = w._rewards
        last = self._last_rewards
        index = w._index
        rewards = {}
        for a in agents:
            i = index[a]
            rewards[a] = float(totals[i] - last[i])
        self._last_rewards = list(totals)
        done = w.done
        term = done and not w.truncated
        trunc = done and w.truncated
        if not done and self.max_cycles is not None and w.tick >= self.max_cycles:
            done = trunc = True
        obs = {a: self._observe(a) for a in agents}
        terminations = dict.fromkeys(agents, term)
        truncations = dict.fromkeys(agents, trunc)
        tick = w.tick
        infos: dict[str, dict] = {a: {"tick": tick} for a in agents}
        if done:
            self.agents = []
            self._alive = frozenset()
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def render(self) -> str | None:
        """``ansi``: the ASCII picture as a string; ``human``: print it; ``None``: nothing."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode")
            return None
        text = self.world.render() if self.world is not None else ""
        if self.render_mode == "human":
            print(text + "\n")
            return None
        return text

    def close(self) -> None:
        """Nothing to release."""


def _copy_space(space: gymnasium.spaces.Dict) -> gymnasium.spaces.Dict:
    return gymnasium.spaces.Dict({k: gymnasium.spaces.Box(s.low, s.high, s.shape, s.dtype) for k, s in space.items()})


def parallel_env(scenario: str | Scenario | WorldSpec = "elevator", **options: Any) -> ComityParallelEnv:
    """The parallel env of ``scenario`` (options as :class:`ComityParallelEnv`)."""
    return ComityParallelEnv(scenario, **options)


def raw_env(scenario: str | Scenario | WorldSpec = "elevator", **options: Any):  # noqa: ANN201 - a PettingZoo AECEnv
    """The AEC version without wrappers."""
    return parallel_to_aec(parallel_env(scenario, **options))


def env(scenario: str | Scenario | WorldSpec = "elevator", **options: Any):  # noqa: ANN201 - a wrapped PettingZoo AECEnv
    """The AEC version with the usual wrappers (assert out of bounds, order enforcing)."""
    e = raw_env(scenario, **options)
    e = wrappers.AssertOutOfBoundsWrapper(e)
    e = wrappers.OrderEnforcingWrapper(e)
    return e
