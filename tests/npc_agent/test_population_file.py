"""Population files: the shipped presets, mixtures drawn per episode, located errors, the arena's --players."""

from __future__ import annotations

import json

import numpy as np
import pytest

from comity.cli import main
from game_server.world import World
from game_server.world.testing import shipped_world_spec
from npc_agent.population import fill_seats, play_episode
from npc_agent.population_file import load_population, parse_population, shipped_populations
from npc_agent.scripted import PRESETS, ScriptedParams, ScriptedPlayer, make_controller
from scenarios.errors import ScenarioError

#: The presets as they were written in code before they became files.
LEGACY = {
    "polite": ScriptedParams(),
    "rude": ScriptedParams(hesitation=0.0, rude=0.9, patience=0.0, door_patience=0.0),
    "hesitant": ScriptedParams(hesitation=2.0, patience=3.0, door_patience=6.0),
    "slow": ScriptedParams(speed=3),
    "noisy": ScriptedParams(noise=0.2),
}

LOGNORMAL = """\
population: 1
name: lognormal_passengers
scenario: elevator
types:
  brisk:
    weight: 0.7
    preset: polite
    delays: {passenger_exits: {dist: uniform, low: 0.5 s, high: 1.5 s}}
  hesitant:
    weight: 0.3
    preset: hesitant
    hesitation: 1.0
    speed: 2
    patience: 3 s
    delays: {passenger_exits: {dist: lognormal, mean: 5 s, cv: 0.7}}
"""


def test_the_shipped_presets_are_files_with_the_old_numbers():
    assert set(LEGACY) <= set(shipped_populations())
    for name, params in LEGACY.items():
        pop = load_population(name)
        assert len(pop.default.types) == 1 and pop.default.types[0].params == params
        assert PRESETS[name] == params
        assert make_controller(f"scripted:{name}", "player_0").params == params
    assert set(PRESETS) == set(LEGACY)


@pytest.mark.parametrize("scenario", ["elevator", "narrow_bridge", "queue"])
@pytest.mark.parametrize("preset", sorted(LEGACY))
def test_a_preset_file_plays_exactly_as_the_preset_in_code(scenario, preset):
    spec = shipped_world_spec(scenario)
    for seed in range(3):
        files = play_episode(spec, seed, fill_seats(spec, default=preset))
        code = play_episode(spec, seed, {sid: ScriptedPlayer(sid, LEGACY[preset]) for sid in spec.seats})
        assert files.state_hash() == code.state_hash() and files.outcome() == code.outcome()


def test_a_mixture_draws_each_episodes_type_by_weight_from_the_run_generator():
    pop = parse_population(LOGNORMAL, "mix.yaml")
    mix = pop.for_seat("player_0", "person")
    rng = np.random.default_rng(1)
    names = [mix.draw(rng).name for _ in range(4000)]
    assert abs(names.count("brisk") / 4000 - 0.7) < 0.03
    single = load_population("polite").default
    rng, ref = np.random.default_rng(2), np.random.default_rng(2)
    single.draw(rng)
    assert rng.random() == ref.random()  # one type: the generator is not touched


def test_a_type_s_own_delay_replaces_the_world_s_for_that_person(tmp_path):
    path = tmp_path / "mix.yaml"
    path.write_text(LOGNORMAL)
    spec = shipped_world_spec("elevator")
    ticks: dict[str, list[int]] = {"brisk": [], "hesitant": []}
    for seed in range(200):
        c = make_controller(str(path), "player_0")
        world = World(spec, seed)
        c.act(world, np.random.default_rng([seed, 2]))
        ticks[c.person_type].append(c.hesitation_ticks)  # type: ignore[index]
    assert 100 < len(ticks["brisk"]) < 180
    assert max(ticks["brisk"]) <= 6 and min(ticks["brisk"]) >= 2  # 0.5-1.5 s at 4 Hz
    assert np.mean(ticks["hesitant"]) / spec.tick_hz == pytest.approx(5.0, rel=0.3)  # lognormal mean 5 s


@pytest.mark.parametrize(
    "text, where, message",
    [
        ("population: 2\nname: x\ntypes: {a: {}}\n", "x.yaml:1:", "population: 1"),
        ("population: 1\nname: x\ntypes:\n  a: {speed: 0}\n", "x.yaml:4:", "types.a.speed"),
        ("population: 1\nname: x\ntypes:\n  a: {weight: 0.5}\n  b: {weight: 0.4}\n", "x.yaml:3:", "sum to 0.9"),
        ("population: 1\nname: x\ntypes:\n  a: {weight: 1}\n  b: {}\n", "x.yaml:5:", "needs a weight"),
        ("population: 1\nname: x\ntypes:\n  a: {patience: 3}\n", "x.yaml:4:", "types.a.patience"),
        ("population: 1\nname: x\ntypes:\n  a: {patience: 3 ticks}\n", "x.yaml:4:", "no tick rate"),
        ("population: 1\nname: x\ntypes:\n  a: {preset: grumpy}\n", "x.yaml:4:", "unknown preset 'grumpy'"),
        ("population: 1\nname: x\ntypes:\n  a: {convention: dance}\n", "x.yaml:4:", "unknown convention"),
        ("population: 1\nname: x\ntypes:\n  a: {rudeness: 1}\n", "x.yaml:4:", "unknown key 'rudeness'"),
        (
            "population: 1\nname: x\ntypes:\n  a:\n    delays: {e: {dist: uniform, low: 3 s, high: 1 s}}\n",
            "x.yaml:5:",
            "types.a.delays.e",
        ),
    ],
)
def test_bad_population_files_are_located_errors(text, where, message):
    with pytest.raises(ScenarioError) as e:
        parse_population(text, "x.yaml")
    assert str(e.value).startswith(where) and message in str(e.value)


def test_a_population_that_does_not_fit_the_scenario_is_a_located_error():
    spec = shipped_world_spec("queue")
    with pytest.raises(ScenarioError, match=r"mix.yaml:3:\d+: scenario: .*written for scenario 'elevator'"):
        parse_population(LOGNORMAL, "mix.yaml").check(spec)
    text = "population: 1\nname: x\ntypes:\n  a:\n    delays: {passenger_exits: 2 s}\n"
    with pytest.raises(ScenarioError, match=r"x.yaml:5:\d+: types.a.delays.passenger_exits: .*no delay for event"):
        parse_population(text, "x.yaml").check(spec)
    text = "population: 1\nname: x\ntypes: {a: {}}\nseats:\n  player_9: {preset: rude}\n"
    with pytest.raises(ScenarioError, match=r"x.yaml:5:\d+: seats.player_9: .*neither a seat"):
        parse_population(text, "x.yaml").check(spec)


def test_a_seat_or_role_entry_overrides_the_default_mixture():
    text = "population: 1\nname: x\ntypes: {a: {preset: polite}}\nseats:\n  player_1: {preset: rude}\n"
    pop = parse_population(text, "x.yaml")
    spec = shipped_world_spec("queue")
    pop.check(spec)
    assert pop.for_seat("player_1", "person").types[0].params.rude == 0.9
    assert pop.for_seat("player_0", "person").types[0].params.rude == 0.0


def test_arena_players_polite_and_scripted_polite_give_the_same_numbers(capsys, tmp_path):
    out = {}
    for players in ("polite", "scripted:polite"):
        argv = ["arena", "--npc", "reactive", "--episodes", "8", "--seed", "4", "--players", players, "--json"]
        assert main(argv) == 0
        out[players] = json.loads(capsys.readouterr().out)
    a, b = out["polite"], out["scripted:polite"]
    assert a["records"] == b["records"] and a["summary"] == b["summary"]
    assert a["population"]["name"] == "polite" and len(a["population"]["content_hash"]) == 64
    path = tmp_path / "mix.yaml"
    path.write_text(LOGNORMAL)
    argv = ["arena", "--npc", "reactive", "--episodes", "12", "--seed", "4", "--players", str(path), "--json"]
    assert main(argv) == 0
    mixed = json.loads(capsys.readouterr().out)
    types = [r["people_types"]["player_0"] for r in mixed["records"]]
    assert set(types) == {"brisk", "hesitant"}
    assert mixed["population"]["name"] == "lognormal_passengers"


def test_arena_refuses_a_population_for_another_scenario(capsys, tmp_path):
    path = tmp_path / "mix.yaml"
    path.write_text(LOGNORMAL)
    assert main(["arena", "--scenario", "queue", "--npc", "reactive", "--episodes", "1", "--players", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comity arena: error: --players:") and "written for scenario 'elevator'" in err


def test_the_pettingzoo_env_s_scripted_seats_draw_their_type_each_episode_from_its_seed(tmp_path):
    from game_server.env import parallel_env

    path = tmp_path / "mix.yaml"
    path.write_text(LOGNORMAL)

    def types(seeds):
        env = parallel_env("elevator", scripted={"player_0": f"scripted:{path}"})
        out = []
        for s in seeds:
            env.reset(seed=s)
            env.step({"npc_0": 0})
            out.append(env._controllers["player_0"].person_type)
        return out

    first = types(range(30))
    assert first == types(range(30)) and set(first) == {"brisk", "hesitant"}


def test_arena_session_logs_name_the_population_and_each_episode_s_types(tmp_path):
    from game_server.session_log import read_log
    from npc_agent.arena import ArenaConfig, run_arena

    path = tmp_path / "mix.yaml"
    path.write_text(LOGNORMAL)
    cfg = ArenaConfig(scenario="elevator", npcs=("reactive",), players=str(path), episodes=3, seed=1,
                      log_dir=str(tmp_path / "logs"))  # fmt: skip
    recs = run_arena(cfg, progress=False)
    logs = sorted((tmp_path / "logs").rglob("*.jsonl"))
    assert len(logs) == 3
    for rec, log in zip(recs, logs, strict=True):
        data = read_log(log)
        assert data.header["conditions"]["population"]["name"] == "lognormal_passengers"
        assert data.footer["record"]["people_types"] == rec["people_types"]
