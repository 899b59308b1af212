"""RockSample(n, k) has the sizes, dynamics and rewards of Smith & Simmons (2004)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.errors import ModelError
from planner.generators import ROCKSAMPLE_7_8, rocksample
from planner.generators.__main__ import main
from planner.io.pomdp_reader import parse_pomdp, read_pomdp
from planner.io.pomdp_writer import format_pomdp


@pytest.fixture(scope="module")
def rs78():
    return rocksample(7, 8)


def test_rocksample_7_8_has_12545_states_13_actions_2_observations(rs78):
    assert (rs78.n_states, rs78.n_actions, rs78.n_observations) == (12545, 13, 2)
    assert rs78.meta["rocks"] == ROCKSAMPLE_7_8["rocks"]
    rs78.validate()


def test_rocksample_starts_at_west_middle_with_every_rock_quality_equally_likely(rs78):
    support = np.flatnonzero(rs78.initial)
    assert support.size == 256 and np.allclose(rs78.initial[support], 1 / 256)
    assert {rs78.states[s][:4] for s in support} == {"x0y3"}


def step(m, state: str, action: str) -> tuple[str, float]:
    s, a = m.state_index(state), m.action_index(action)
    row = m.T[a][[s], :].toarray()[0]
    assert row.max() == 1.0  # deterministic
    return m.states[int(row.argmax())], float(m.R[a, s])


def test_moving_east_off_the_grid_exits_with_ten():
    m = rocksample(3, 2, rocks=[(1, 1), (2, 0)])
    assert step(m, "x2y1r10", "east") == ("exit", 10.0)
    assert step(m, "x1y1r10", "east") == ("x2y1r10", 0.0)
    assert step(m, "exit", "north") == ("exit", 0.0)


def test_moves_into_other_walls_stay_put():
    m = rocksample(3, 2, rocks=[(1, 1), (2, 0)])
    assert step(m, "x0y2r00", "north") == ("x0y2r00", 0.0)
    assert step(m, "x0y0r00", "south") == ("x0y0r00", 0.0)
    assert step(m, "x0y0r00", "west") == ("x0y0r00", 0.0)


def test_sampling_a_good_rock_pays_ten_and_makes_it_bad():
    m = rocksample(3, 2, rocks=[(1, 1), (2, 0)])
    assert step(m, "x1y1r11", "sample") == ("x1y1r01", 10.0)
    assert step(m, "x2y0r01", "sample") == ("x2y0r00", 10.0)
    assert step(m, "x1y1r01", "sample") == ("x1y1r01", -10.0)
    assert step(m, "x0y0r11", "sample") == ("x0y0r11", 0.0)


def test_check_is_exact_on_the_rock_and_noisier_far_away():
    m = rocksample(5, 1, rocks=[(0, 0)])
    check = m.action_index("check1")
    good, bad = m.observation_index("good"), m.observation_index("bad")
    O = m.O[check]
    assert O[m.state_index("x0y0r1"), good] == 1.0 and O[m.state_index("x0y0r0"), bad] == 1.0
    far = O[m.state_index("x4y4r1"), good]
    assert far == pytest.approx((1 + 2 ** (-np.hypot(4, 4) / 20)) / 2)
    assert 0.5 < far < O[m.state_index("x1y0r1"), good] < 1.0
    assert np.allclose(m.T[check].toarray(), np.eye(m.n_states))


def test_random_layout_is_the_same_for_the_same_seed_and_differs_for_another():
    a = rocksample(5, 3, rng=np.random.default_rng(4))
    b = rocksample(5, 3, rng=np.random.default_rng(4))
    c = rocksample(5, 3, rng=np.random.default_rng(5))
    assert a.meta["rocks"] == b.meta["rocks"] and a.equals(b)
    assert a.meta["rocks"] != c.meta["rocks"]


def test_small_rocksample_reads_back_equal_after_writing():
    m = rocksample(4, 3)
    assert parse_pomdp(format_pomdp(m)).equals(m, atol=0.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n": 0, "k": 0}, "needs n >= 1"),
        ({"n": 2, "k": 5}, "needs n >= 1"),
        ({"n": 3, "k": 1, "rocks": [(3, 0)]}, "off the 3x3 grid"),
        ({"n": 3, "k": 2, "rocks": [(1, 1), (1, 1)]}, "distinct rock positions"),
        ({"n": 3, "k": 1, "start": (-1, 0)}, "start position"),
    ],
)
def test_bad_sizes_and_positions_are_model_errors(kwargs, message):
    with pytest.raises(ModelError, match=message):
        rocksample(**kwargs)


def test_script_writes_a_pomdp_file_that_loads(tmp_path, capsys):
    out = tmp_path / "rs.pomdp"
    assert main(["rocksample", "3", "2", "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    m = read_pomdp(out)
    assert (m.n_states, m.n_actions, m.n_observations) == (3 * 3 * 4 + 1, 7, 2)


def test_script_reports_bad_sizes_without_a_traceback(tmp_path, capsys):
    assert main(["rocksample", "2", "9", "-o", str(tmp_path / "x.pomdp")]) == 2
    assert "error: RockSample needs" in capsys.readouterr().err
