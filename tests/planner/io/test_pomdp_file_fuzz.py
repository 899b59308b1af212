"""No input makes the .pomdp reader raise anything but ParseError or ModelError,
and every random POMDP reads back equal after writing.

Example counts are fixed (``max_examples``) so that the run stays short and the
same on every machine.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.core.errors import ModelError, ParseError
from planner.core.pomdp import POMDP
from planner.io.pomdp_reader import parse_pomdp, read_pomdp
from planner.io.pomdp_writer import format_pomdp

HERE = Path(__file__).parent
SHARED = Path(__file__).resolve().parents[3] / "models"

_TIGER = """discount: 0.95
values: reward
states: tiger-left tiger-right
actions: listen open-left open-right
observations: tiger-left tiger-right
start: 0.5 0.5
T:listen
identity
T:open-left
uniform
T: open-right : * : 0 0.5
T: open-right : * : 1 0.5
O:listen
0.85 0.15
0.15 0.85
O: open-left uniform
O : open-right : * uniform
R:listen : * : * : * -1
R:open-left : tiger-left : * : * -100
R:open-left : tiger-right : * : * 10
R:open-right : tiger-left : * : * 10
R:open-right : tiger-right : tiger-left : tiger-right -100
start include: 0
"""


def _seed_texts() -> list[str]:
    texts = [_TIGER]
    for p in sorted(HERE.glob("fixtures/*.pomdp")):
        texts.append(p.read_text())
    for rel in ("seed/teleporting-tiger-6.pomdp", "seed/elevator-noise10.pomdp"):
        texts.append((SHARED / rel).read_text())
    return texts


SEEDS = _seed_texts()
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)

_WORDS = [
    "discount", "values", "reward", "cost", "states", "actions", "observations", "start", "include",
    "exclude", "T", "O", "R", "uniform", "identity", "reset", ":", "*", "#", "\n", " ", "\t",
    "0", "1", "2", "0.5", "1.", ".5", "1e-3", "+1", "-1", "1e999", "99999999999", "a", "b", "x",
]  # fmt: skip


def only_planner_errors(text: str) -> None:
    try:
        m = parse_pomdp(text, "fuzz.pomdp")
    except (ParseError, ModelError) as e:
        assert str(e)
        if isinstance(e, ParseError):
            assert e.file == "fuzz.pomdp" and e.line >= 1 and e.column >= 1
        return
    m.validate()


@FUZZ
@given(st.text(max_size=400))
def test_random_text_raises_only_parse_or_model_errors(text):
    only_planner_errors(text)


@FUZZ
@given(st.lists(st.sampled_from(_WORDS), max_size=80))
def test_random_token_soup_raises_only_parse_or_model_errors(words):
    only_planner_errors(" ".join(words))


def _mutate(text: str, data: st.DataObject) -> str:
    tokens = text.split(" ")
    lines = text.split("\n")
    op = data.draw(st.sampled_from(["delete", "duplicate", "swap_lines", "replace", "insert_text", "truncate"]))
    if op == "delete" and tokens:
        k = data.draw(st.integers(0, len(tokens) - 1))
        return " ".join(tokens[:k] + tokens[k + 1 :])
    if op == "duplicate" and tokens:
        k = data.draw(st.integers(0, len(tokens) - 1))
        return " ".join(tokens[: k + 1] + tokens[k:])
    if op == "swap_lines" and len(lines) > 1:
        i = data.draw(st.integers(0, len(lines) - 1))
        j = data.draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
        return "\n".join(lines)
    if op == "replace" and tokens:
        k = data.draw(st.integers(0, len(tokens) - 1))
        tokens[k] = data.draw(st.sampled_from(_WORDS) | st.text(max_size=4))
        return " ".join(tokens)
    if op == "insert_text":
        k = data.draw(st.integers(0, len(text)))
        return text[:k] + data.draw(st.text(max_size=6)) + text[k:]
    k = data.draw(st.integers(0, len(text)))
    return text[:k]


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(st.data())
def test_mutated_valid_files_raise_only_parse_or_model_errors(data):
    text = data.draw(st.sampled_from(SEEDS))
    for _ in range(data.draw(st.integers(1, 3))):
        text = _mutate(text, data)
    only_planner_errors(text)


@FUZZ
@given(st.sampled_from(range(len(SEEDS))), st.integers(0, 10_000), st.binary(min_size=1, max_size=8))
def test_random_bytes_in_a_file_raise_only_parse_or_model_errors(tmp_path_factory, which, where, junk):
    raw = SEEDS[which].encode()
    k = where % (len(raw) + 1)
    path = tmp_path_factory.mktemp("fuzz") / "f.pomdp"
    path.write_bytes(raw[:k] + junk + raw[k:])
    with contextlib.suppress(ParseError, ModelError):
        read_pomdp(path)


# ---------------------------------------------------------------- round trip
_NAME = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1, max_size=8)


@st.composite
def random_pomdps(draw: st.DrawFn) -> POMDP:
    S = draw(st.integers(1, 6))
    A = draw(st.integers(1, 3))
    Z = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))

    def names(n: int) -> list[str]:
        if draw(st.booleans()):
            return [str(k) for k in range(n)]
        return draw(st.lists(_NAME, min_size=n, max_size=n, unique=True))

    def stochastic(rows: int, cols: int) -> np.ndarray:
        m = rng.random((rows, cols)) * (rng.random((rows, cols)) < 0.6)
        m[np.arange(rows), rng.integers(0, cols, rows)] += 0.1
        return m / m.sum(axis=1, keepdims=True)

    T = [stochastic(S, S) for _ in range(A)]
    O = [stochastic(S, Z) for _ in range(A)]
    detail = None
    if draw(st.booleans()):
        R = np.round(rng.normal(0, 10, (A, S)), draw(st.integers(0, 6)))
    else:
        detail = []
        R = np.zeros((A, S))
        for a in range(A):
            w = np.einsum("sp,po->spo", T[a], O[a])
            r = np.round(rng.normal(0, 5, (S, S, Z)), 2) * (w > 0)
            detail.append(r.reshape(S, S * Z))
            R[a] = (w * r).sum(axis=(1, 2))
    b0 = stochastic(1, S)[0]
    return POMDP.create(
        states=names(S),
        actions=names(A),
        observations=names(Z),
        T=T,
        O=O,
        R=R,
        discount=draw(st.floats(0.01, 1.0)),
        initial=b0,
        R_detail=detail,
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(random_pomdps())
def test_random_pomdps_read_back_equal_after_writing(m):
    again = parse_pomdp(format_pomdp(m))
    assert again.equals(m, atol=0.0 if m.R_detail is None else 1e-9)
    assert again.states == m.states and again.actions == m.actions and again.observations == m.observations


@pytest.mark.parametrize("seed", [0, 1])
def test_writing_is_deterministic(seed):
    rng = np.random.default_rng(seed)
    S = 4
    T = rng.random((2, S, S))
    T /= T.sum(axis=2, keepdims=True)
    m = POMDP.create(
        ("a=1", "b,c", "start", "x"), ("go", "go!"), ("o",), list(T), [np.ones((S, 1))] * 2, rng.random((2, S)), 0.9
    )
    assert format_pomdp(m) == format_pomdp(m)
    assert parse_pomdp(format_pomdp(m)).equals(m, atol=0.0)
