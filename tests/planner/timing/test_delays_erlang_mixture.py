"""The phase-type delay kind ``erlang_mixture``: the same distribution as its chain, and its spec."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.errors import ModelError
from planner.timing.delays import DelaySpecError, delay_from_spec, erlang_mixture

MIX = erlang_mixture([0.3, 0.7], [1, 4], [1.0, 6.0])


def test_it_is_exactly_its_phase_type_chain():
    ph = MIX.phase_type()
    assert ph.n_phases == MIX.n_phases == 5
    assert ph.mean() == pytest.approx(MIX.mean(), rel=1e-12)
    assert ph.moment(2) == pytest.approx(MIX.moment(2), rel=1e-12)
    assert ph.moment(3) == pytest.approx(MIX.moment(3), rel=1e-12)
    t = np.linspace(0.0, 30.0, 61)
    np.testing.assert_allclose(ph.cdf(t), MIX.cdf(t), atol=1e-12)


def test_closed_form_mean_and_variance():
    # mixture of exponential(1) and Erlang-4 with mean 6: E = 0.3 + 4.2, E[X^2] = 0.3*2 + 0.7*(36 + 36/4)
    assert MIX.mean() == pytest.approx(4.5)
    assert MIX.var() == pytest.approx(0.3 * 2.0 + 0.7 * 45.0 - 4.5**2)


def test_sample_mean_matches_within_its_standard_error():
    x = MIX.sample(np.random.default_rng(4), 20_000)
    assert abs(x.mean() - MIX.mean()) < 4.0 * math.sqrt(MIX.var() / x.size)
    assert x.shape == (20_000,)
    assert MIX.sample(np.random.default_rng(0), (2, 3)).shape == (2, 3)


def test_spec_builds_it_and_bad_specs_name_the_key():
    d = delay_from_spec({"dist": "erlang_mixture", "weights": [0.3, 0.7], "k": [1, 4], "means": [1.0, 6.0]})
    assert d == MIX
    for spec, key in [
        ({"dist": "erlang_mixture", "weights": [0.5, 0.4], "k": [1, 4], "means": [1.0, 6.0]}, "weights"),
        ({"dist": "erlang_mixture", "weights": [1.0], "k": [1.5], "means": [1.0]}, "k"),
        ({"dist": "erlang_mixture", "weights": [1.0], "k": [2], "means": [-1.0]}, "means"),
        ({"dist": "erlang_mixture", "weights": [1.0], "k": [2]}, "means"),
        ({"dist": "erlang_mixture", "weights": [0.5, 0.5], "k": [2], "means": [1.0]}, "weights"),
        ({"dist": "erlang_mixture", "weights": 1.0, "k": [2], "means": [1.0]}, "weights"),
    ]:
        with pytest.raises(DelaySpecError) as e:
            delay_from_spec(spec)
        assert e.value.key == key, (spec, str(e.value))


def test_invalid_mixtures_raise_model_error():
    with pytest.raises(ModelError, match="same length"):
        erlang_mixture([], [], [])
    with pytest.raises(ModelError, match="sum to 1"):
        erlang_mixture([0.2], [1], [1.0])
