"""Policies read and write as pomdp-solve .alpha files and read from SARSOP .policy XML."""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.core.errors import ParseError
from planner.core.policy import AlphaVectorPolicy
from planner.io.policy_file import format_alpha, read_alpha, read_sarsop_policy, write_alpha

FIXTURES = Path(__file__).parent / "fixtures"
TIGER_ALPHAS = [[-81.5975, 3.01448], [3.01448, -81.5975], [24.7526, -2.75849]]


def test_alpha_file_gives_vectors_and_actions():
    p = read_alpha(FIXTURES / "tiger.alpha", action_names=("listen", "open-left", "open-right"))
    assert np.allclose(p.alphas, TIGER_ALPHAS)
    assert p.alpha_actions.tolist() == [0, 0, 1]
    assert p.action_names == ("listen", "open-left", "open-right")


def test_written_alpha_file_is_action_line_vector_line_blank_line(tmp_path):
    p = AlphaVectorPolicy(np.array([[1.0, -2.5], [0.1, 3.0]]), np.array([2, 0]))
    write_alpha(p, tmp_path / "p.alpha")
    assert (tmp_path / "p.alpha").read_text() == "2\n1.0 -2.5\n\n0\n0.1 3.0\n\n"


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.integers(1, 5), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_alpha_files_read_back_exactly(tmp_path_factory, K, S, seed):
    rng = np.random.default_rng(seed)
    p = AlphaVectorPolicy(rng.normal(0, 100, (K, S)), rng.integers(0, 4, K))
    path = tmp_path_factory.mktemp("alpha") / "p.alpha"
    write_alpha(p, path)
    q = read_alpha(path)
    assert np.array_equal(q.alphas, p.alphas) and np.array_equal(q.alpha_actions, p.alpha_actions)


def test_written_alpha_lines_split_on_single_spaces_as_line_based_readers_do():
    text = format_alpha(AlphaVectorPolicy(np.array([[1e-7, 2.0, -3.0]]), np.array([1])))
    action, vector, blank = text.split("\n")[:3]
    assert int(action) == 1 and [float(x) for x in vector.split(" ")] == [1e-7, 2.0, -3.0] and blank == ""


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("", 1, "no alpha vectors"),
        ("0\n1 2\n\n1\n", 4, "action index without a vector"),
        ("0 1\n1 2\n", 1, "expected an action index alone"),
        ("x\n1 2\n", 1, "expected an action index alone"),
        ("0\n1 two\n", 2, "expected a number, got 'two'"),
        ("0\n1 2\n\n0\n1 2 3\n", 5, "vector has 3 values, the first vector had 2"),
        ("0\n1 inf\n", 2, "not finite"),
        ("7\n1 2\n", 1, "action index 7 is out of range: the model has 3 actions"),
        ("99999999999999999999\n1 2\n", 1, "too large"),
    ],
)
def test_malformed_alpha_file_names_file_and_line(tmp_path, text, line, message):
    path = tmp_path / "bad.alpha"
    path.write_text(text)
    with pytest.raises(ParseError) as info:
        read_alpha(path, action_names=("a", "b", "c"))
    assert info.value.file == str(path) and info.value.line == line
    assert message in info.value.message


def test_sarsop_dense_policy_gives_vectors_and_actions():
    p = read_sarsop_policy(FIXTURES / "tiger.policy")
    assert np.allclose(p.alphas, TIGER_ALPHAS)
    assert p.alpha_actions.tolist() == [0, 0, 2]


def test_sarsop_sparse_policy_fills_missing_entries_with_zero():
    p = read_sarsop_policy(FIXTURES / "sparse.policy")
    assert np.allclose(p.alphas, [[1.5, 0, 0, -2], [0, 0, 7.25, 0]])
    assert p.alpha_actions.tolist() == [1, 0]


POLICY_HEAD = '<?xml version="1.0"?>\n<Policy version="0.1" type="value">\n'


@pytest.mark.parametrize(
    ("body", "line", "message"),
    [
        ('<AlphaVector vectorLength="2" numObsValue="1">\n<Vector action="0">1 2 3</Vector>\n', 4, "has 3 values"),
        ('<AlphaVector vectorLength="2" numObsValue="1">\n<Vector action="0">1 x</Vector>\n', 4, "expected a number"),
        ('<AlphaVector vectorLength="2" numObsValue="1">\n<Vector action="-1">1 2</Vector>\n', 4, "action="),
        ('<AlphaVector vectorLength="2" numObsValue="1">\n<Vector action="0">1 2\n', 5, "not well-formed XML"),
        ('<AlphaVector vectorLength="2" numObsValue="3">\n', 3, "MOMDP"),
        ('<AlphaVector numObsValue="1">\n', 3, "vectorLength"),
        (
            '<AlphaVector vectorLength="2" numObsValue="1">\n'
            '<SparseVector action="0">\n<Entry>5 1</Entry></SparseVector>\n',
            4,
            "index 5 is out of range",
        ),
        (
            '<AlphaVector vectorLength="2" numObsValue="1" numVectors="2">\n<Vector action="0">1 2</Vector>\n',
            1,
            "numVectors is 2",
        ),
        ("<Junk/>\n", 3, "unexpected <Junk>"),
        ('<AlphaVector vectorLength="99999999999999999999" numObsValue="1">\n', 3, "below"),
        ('<AlphaVector vectorLength="999999999" numObsValue="1">\n', 3, "more than 10000000 states"),
    ],
)
def test_malformed_sarsop_policy_names_file_and_line(tmp_path, body, line, message):
    path = tmp_path / "bad.policy"
    closing = "</AlphaVector></Policy>\n" if "AlphaVector" in body and "1 2\n" not in body else "</Policy>\n"
    path.write_text(POLICY_HEAD + body + closing)
    with pytest.raises(ParseError) as info:
        read_sarsop_policy(path)
    assert info.value.file == str(path) and info.value.line == line, str(info.value)
    assert message in info.value.message


def test_policy_files_that_are_missing_or_not_xml_are_parse_errors(tmp_path):
    with pytest.raises(ParseError, match="cannot read file"):
        read_sarsop_policy(tmp_path / "none.policy")
    with pytest.raises(ParseError, match="cannot read file"):
        read_alpha(tmp_path / "none.alpha")
    (tmp_path / "x.policy").write_text("0\n1 2\n")
    with pytest.raises(ParseError, match="not well-formed XML"):
        read_sarsop_policy(tmp_path / "x.policy")
    (tmp_path / "y.policy").write_text('<!DOCTYPE x [<!ENTITY a "b">]><Policy/>')
    with pytest.raises(ParseError, match="DOCTYPE"):
        read_sarsop_policy(tmp_path / "y.policy")


def test_non_utf8_alpha_file_names_the_line_and_column_of_the_bad_byte(tmp_path):
    path = tmp_path / "bad.alpha"
    path.write_bytes(b"0\n1 2\xff\n")
    with pytest.raises(ParseError, match="not UTF-8") as info:
        read_alpha(path)
    assert (info.value.line, info.value.column) == (2, 4)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.binary(max_size=300))
def test_random_bytes_give_only_parse_errors(tmp_path_factory, raw):
    d = tmp_path_factory.mktemp("junk")
    for name, reader in (("p.alpha", read_alpha), ("p.policy", read_sarsop_policy)):
        (d / name).write_bytes(raw)
        with contextlib.suppress(ParseError):
            reader(d / name)


def test_pomdp_py_reads_our_alpha_files_when_it_is_installed(tmp_path):
    conversion = pytest.importorskip(
        "pomdp_py.utils.interfaces.conversion", reason="needs the bench extra (pomdp-py): pip install -e '.[bench]'"
    )
    p = AlphaVectorPolicy(np.array([[1.5, -2.0, 1e-9], [0.0, 3.25, -7.0]]), np.array([1, 0]))
    write_alpha(p, tmp_path / "p.alpha")
    got = conversion.parse_pomdp_solve_output(str(tmp_path / "p.alpha"))
    assert [a for _, a in got] == [1, 0]
    assert np.array_equal(np.array([v for v, _ in got]), p.alphas)
