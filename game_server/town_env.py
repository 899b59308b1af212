"""A town as a PettingZoo parallel environment: every person an agent, the town's own rules, no I/O.

``town_parallel_env("harbour", people=4)`` gives a :class:`pettingzoo.ParallelEnv`
over a :class:`~game_server.town.world.TownWorld`; ``town_env(...)`` the AEC version
(``parallel_to_aec`` and the usual wrappers). Named ``comity_town_<name>_v0``.

* Agents: ``person_0`` .. ``person_{n-1}``, joined as town persons at the town's
  first spawn when the episode starts. NPCs the town file declares (and every
  occurrence's extras) are played by the town itself.
* Observations: ``{"grid": Box(uint8, (2r+1, 2r+1)), "features": Box(float32, (6,))}``:
  the local view of the agent's level (codes of
  :data:`game_server.world.grounding.VIEW_CODES`: tiles, zone objects open or
  blocking, ``self``, NPCs, persons, and an occurrence's extras as ``background``)
  and ``[x, y, level index, in an occurrence (0/1), zone index + 1 (0: streets),
  people within the near radius]``.
* Actions: ``Discrete(6)``, :class:`game_server.world.Action`; in an occurrence the
  agent's action goes to its seat, as a client's would.
* Rewards: when an occurrence the agent took part in ends, the reward its seat got
  there (the scenario's, as in the per-encounter env); 0 otherwise.
* Terminations: never (the town goes on); truncations: every agent after
  ``max_cycles`` steps (default 200).
* Seeding: ``reset(seed=s)`` builds ``TownWorld(town, s)``; without a seed the next
  one comes from the env's own generator.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from game_server.town.view import TownView
from game_server.town.world import TownWorld
from game_server.world import Action
from game_server.world.grounding import VIEW_CODES
from scenarios.town import TownSpec, load_town

__all__ = ["ComityTownParallelEnv", "town_env", "town_parallel_env"]

_ROLE_CODES = {"npc": VIEW_CODES["npc"], "person": VIEW_CODES["person"], "extra": VIEW_CODES["background"]}


class ComityTownParallelEnv(ParallelEnv):
    """A town as a PettingZoo parallel environment (see the module docstring).

    Args:
        town: a shipped town's name, a town file, or a loaded :class:`TownSpec`.
        people: how many agents (town persons) to expose.
        view_radius: radius of the local grid view.
        max_cycles: steps before every agent is truncated.
        extras: who plays the seats of an occurrence no agent takes.
        render_mode: ``None``, ``"ansi"`` or ``"human"``.

    Raises:
        ValueError: for fewer than one person, more than the town holds, a
            ``max_cycles`` below 1 or an unknown render mode.
        scenarios.errors.ScenarioError: if the town file is wrong.
    """

    metadata: dict[str, Any] = {"name": "comity_town_v0", "render_modes": ["ansi", "human"], "is_parallelizable": True}

    def __init__(
        self,
        town: str | TownSpec = "harbour",
        *,
        people: int = 4,
        view_radius: int = 3,
        max_cycles: int = 200,
        extras: str = "scripted:polite",
        render_mode: str | None = None,
    ) -> None:
        self.town_spec = town if isinstance(town, TownSpec) else load_town(town)
        if not 1 <= people <= self.town_spec.max_people:
            raise ValueError(f"people must be 1 to {self.town_spec.max_people} (the town's max_people), got {people}")
        if max_cycles < 1:
            raise ValueError(f"max_cycles must be at least 1, got {max_cycles}")
        if render_mode not in (None, "ansi", "human"):
            raise ValueError(f"render_mode must be None, 'ansi' or 'human', got {render_mode!r}")
        self.render_mode = render_mode
        self.max_cycles = int(max_cycles)
        self.extras = extras
        self.view_radius = int(view_radius)
        self.metadata = dict(
            self.metadata, name=f"comity_town_{self.town_spec.name}_v0", render_fps=self.town_spec.tick_hz
        )
        self.possible_agents = [f"person_{i}" for i in range(people)]
        self._levels = list(self.town_spec.levels)
        self._zones = list(self.town_spec.zones)
        size = 2 * self.view_radius + 1
        biggest = max(max(m.width, m.height) for m in self.town_spec.levels.values())
        high = float(max(biggest, len(self._zones) + 1, self.town_spec.max_people) + 1)
        self._obs_spaces = {
            a: gymnasium.spaces.Dict(
                {
                    "grid": gymnasium.spaces.Box(0, 255, (size, size), np.uint8),
                    "features": gymnasium.spaces.Box(0.0, high, (6,), np.float32),
                }
            )
            for a in self.possible_agents
        }
        self._act_spaces = {a: gymnasium.spaces.Discrete(len(Action)) for a in self.possible_agents}
        self._seed_rng = np.random.default_rng()
        self._tiles = {
            name: np.array([[VIEW_CODES[t] for t in row] for row in mp.tiles], dtype=np.uint8)
            for name, mp in self.town_spec.levels.items()
        }
        self.world: TownWorld | None = None
        self.view: TownView | None = None
        self.agents: list[str] = []
        self.cycles = 0

    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        """The observation space of ``agent`` (the same object every call)."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        """``Discrete(6)``: stay, north, south, east, west, interact (the same object every call)."""
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode: a new town of ``seed``, every agent joined at the first spawn.

        Returns:
            ``(observations, infos)`` for every agent.
        """
        if seed is not None:
            self._seed_rng = np.random.default_rng(seed)
            town_seed = int(seed)
        else:
            town_seed = int(self._seed_rng.integers(2**31 - 1))
        self.world = TownWorld(self.town_spec, town_seed, extras=self.extras)
        spawns = [s for mp in self.town_spec.levels.values() for s in mp.spawns]
        for i, a in enumerate(self.possible_agents):
            self.world.join(a, name=a, spawn=self._spawn_for(i, spawns))
        self.view = TownView(self.world)
        self.view.refresh()
        self.agents = list(self.possible_agents)
        self.cycles = 0
        return {a: self._observe(a) for a in self.agents}, {a: {"tick": 0} for a in self.agents}

    def _spawn_for(self, i: int, spawns: list[str]) -> str:
        """The spawn agent ``i`` joins at: the first one with a free cell left."""
        assert self.world is not None
        held = {p.cell for p in self.world.people.values()}
        for s in spawns:
            level = next(lv for lv, mp in self.town_spec.levels.items() if s in mp.spawns)
            if any(c not in held for c in self.town_spec.levels[level].spawns[s]):
                return s
        raise ValueError(f"the town's spawns hold fewer than {i + 1} people")

    def _observe(self, agent: str) -> dict[str, np.ndarray]:
        w, view = self.world, self.view
        assert w is not None and view is not None
        p = w.people[agent]
        r = self.view_radius
        x, y = p.cell
        tiles = self._tiles[p.level]
        h, wd = tiles.shape
        grid = np.zeros((2 * r + 1, 2 * r + 1), dtype=np.uint8)
        y0, y1, x0, x1 = max(0, y - r), min(h, y + r + 1), max(0, x - r), min(wd, x + r + 1)
        grid[y0 - (y - r) : y1 - (y - r), x0 - (x - r) : x1 - (x - r)] = tiles[y0:y1, x0:x1]
        for o in view.objects_in(p.level, x - r, y - r, x + r, y + r):
            zone = w.zones[o["zone"]].spec
            blocking = o["state"] in zone.scenario.world.objects[o["id"]].blocking
            code = VIEW_CODES["object_blocking" if blocking else "object_open"]
            for cx, cy in o["cells"]:
                if abs(cx - x) <= r and abs(cy - y) <= r:
                    grid[cy - y + r, cx - x + r] = code
        near = view.near(agent, r)
        for _d, _i, e in near:
            grid[e.cell[1] - y + r, e.cell[0] - x + r] = _ROLE_CODES.get(e.role, VIEW_CODES["background"])
        grid[r, r] = VIEW_CODES["self"]
        info = view.zone_info(agent)
        zone = 0 if info is None else self._zones.index(info["id"]) + 1
        features = np.array(
            [x, y, self._levels.index(p.level), 1.0 if p.zone else 0.0, zone, len(view.near(agent, view.near_radius))],
            dtype=np.float32,
        )
        return {"grid": grid, "features": features}

    def step(self, actions: Mapping[str, int | np.integer]) -> tuple[dict, dict, dict, dict, dict]:
        """One town tick with the agents' actions (missing agents stay).

        Returns:
            ``(observations, rewards, terminations, truncations, infos)`` for the agents
            alive before the step; every agent is removed after ``max_cycles`` steps.

        Raises:
            game_server.town.world.TownError: on an unknown action.
            RuntimeError: if called before :meth:`reset`.
        """
        w, view = self.world, self.view
        if w is None or view is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            return {}, {}, {}, {}, {}
        agents = self.agents
        moves = {a: int(v) for a, v in actions.items() if a in w.people}
        events = w.step(moves)
        view.refresh()
        rewards = dict.fromkeys(agents, 0.0)
        ended = {(e.zone, e.number) for e in events if e.type == "occurrence_ended"}
        for rec in w.records:
            if (rec.zone, rec.number) in ended:
                for pid, seat in rec.participants.items():
                    if pid in rewards:
                        rewards[pid] += float(
                            ((rec.outcome or {}).get("agents") or {}).get(seat, {}).get("reward", 0.0)
                        )
        w.records.clear()  # the env reads each record once; a long episode keeps none
        self.cycles += 1
        trunc = self.cycles >= self.max_cycles
        obs = {a: self._observe(a) for a in agents}
        infos: dict[str, dict] = {a: {"tick": w.tick, "zone": w.people[a].zone} for a in agents}
        if trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, dict.fromkeys(agents, False), dict.fromkeys(agents, trunc), infos

    def render(self) -> str | None:
        """``ansi``: every level as text with everyone on it; ``human``: print it; ``None``: nothing."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode")
            return None
        w = self.world
        out = []
        if w is not None:
            for name, gm_rows in ((n, [list(r) for r in w.town.levels[n].rows]) for n in self._levels):
                for p in w.people.values():
                    if p.level == name:
                        gm_rows[p.cell[1]][p.cell[0]] = "N" if p.role == "npc" else "P"
                out.append(f"{name} (tick {w.tick})")
                out += ["".join(r) for r in gm_rows]
        text = "\n".join(out)
        if self.render_mode == "human":
            print(text + "\n")
            return None
        return text

    def close(self) -> None:
        """Nothing to release."""


def town_parallel_env(town: str | TownSpec = "harbour", **options: Any) -> ComityTownParallelEnv:
    """The parallel env of a town (options as :class:`ComityTownParallelEnv`)."""
    return ComityTownParallelEnv(town, **options)


def town_env(town: str | TownSpec = "harbour", **options: Any):  # noqa: ANN201 - a PettingZoo AECEnv
    """The AEC version, wrapped as the per-encounter env is (bounds checked, order enforced)."""
    e = parallel_to_aec(town_parallel_env(town, **options))
    e = wrappers.AssertOutOfBoundsWrapper(e)
    return wrappers.OrderEnforcingWrapper(e)
