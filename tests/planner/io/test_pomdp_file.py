"""The .pomdp reader takes the whole pomdp-solve grammar and the writer round-trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.errors import ModelError, ParseError
from planner.core.pomdp import POMDP
from planner.io.pomdp_reader import parse_pomdp, read_pomdp
from planner.io.pomdp_writer import format_pomdp, write_pomdp

#: The models shipped in the repository (models/README.md says where they come from).
SHARED = Path(__file__).resolve().parents[3] / "models"
FIXTURES = Path(__file__).parent / "fixtures"

#: (file, states, actions, observations) as models/README.md gives them.
SHARED_FILES = [
    ("benchmarks/Tiger.pomdp", 2, 3, 2),
    ("benchmarks/Hallway.pomdp", 60, 5, 21),
    ("benchmarks/Hallway2.pomdp", 92, 5, 17),
    ("benchmarks/TagAvoid.pomdp", 870, 5, 30),
    ("seed/teleporting-tiger-2.pomdp", 2, 3, 2),
    ("seed/teleporting-tiger-6.pomdp", 6, 3, 2),
    ("seed/elevator-noise10.pomdp", 13, 2, 4),
    ("seed/elevator-noise20.pomdp", 13, 2, 4),
    ("seed/elevator-noise30.pomdp", 13, 2, 4),
    ("seed/elevator-noise40.pomdp", 13, 2, 4),
]

HEAD = "discount: 0.95\nvalues: reward\nstates: a b\nactions: x y\nobservations: o p\n"
DYN = "T: * identity\nO: * uniform\n"


def shared(rel: str) -> Path:
    path = SHARED / rel
    return path


# ---------------------------------------------------------------- shared files
@pytest.mark.parametrize(("rel", "S", "A", "Z"), SHARED_FILES)
def test_every_shared_file_loads_with_the_sizes_its_readme_gives(rel, S, A, Z):
    m = read_pomdp(shared(rel))
    assert (m.n_states, m.n_actions, m.n_observations) == (S, A, Z)
    assert m.meta["file"].endswith(rel)


@pytest.mark.parametrize("rel", [f[0] for f in SHARED_FILES])
def test_every_shared_file_reads_back_equal_after_writing(rel, tmp_path):
    m = read_pomdp(shared(rel))
    out = tmp_path / "m.pomdp"
    write_pomdp(m, out)
    again = read_pomdp(out)
    assert again.equals(m)
    if m.R_detail is not None:
        assert again.R_detail is not None


def test_tiger_rewards_and_dynamics_are_the_classic_ones():
    m = read_pomdp(shared("benchmarks/Tiger.pomdp"))
    assert np.allclose(m.R, [[-1, -1], [-100, 10], [10, -100]])
    assert np.allclose(m.T[0].toarray(), np.eye(2))
    assert np.allclose(m.O[0].toarray(), [[0.85, 0.15], [0.15, 0.85]])
    assert np.allclose(m.initial, [0.5, 0.5])  # no start: means uniform
    assert m.R_detail is None


def test_elevator_reward_on_door_closing_is_expected_over_next_states():
    m = read_pomdp(shared("seed/elevator-noise10.pomdp"))
    s = m.state_index("DoRoPiPGs")
    # R: * : DoRoPiPGs : DcRoPiPGs : * -20, reached with probability 0.12 under wait.
    assert m.R[m.action_index("wait"), s] == pytest.approx(-20 * 0.12)
    assert m.R_detail is not None


def test_tag_catch_reward_overrides_the_wildcard_line_before_it():
    m = read_pomdp(shared("benchmarks/TagAvoid.pomdp"))
    catch = m.action_index("Catch")
    assert m.R[catch, m.state_index("s0")] == 10.0
    assert m.R[catch, m.state_index("s1")] == -10.0
    assert m.R[catch, m.state_index("s29")] == 0.0
    assert np.all(m.R[m.action_index("North")] == -1.0)


# ---------------------------------------------------------------- preamble
def test_counts_give_index_names_and_names_may_spread_over_lines():
    m = parse_pomdp("states: 3\nactions:\n  go\n  stop\nobservations : 2\ndiscount:1\n" + DYN)
    assert m.states == ("0", "1", "2") and m.actions == ("go", "stop") and m.observations == ("0", "1")
    assert m.discount == 1.0


def test_header_lines_come_in_any_order_with_spaces_and_tabs_before_colons():
    m = parse_pomdp("observations\t:\to p\nactions :x y\nstates :a b\nvalues :reward\ndiscount :0.5\n" + DYN)
    assert m.states == ("a", "b") and m.discount == 0.5


def test_values_cost_negates_the_rewards():
    m = parse_pomdp(HEAD.replace("reward", "cost") + DYN + "R: x : a : * : * 3\n")
    assert m.R[0, 0] == -3.0


def test_every_form_fixture_reads_as_written_by_hand():
    m = read_pomdp(FIXTURES / "every_form.pomdp")
    assert m.states == ("left", "right", "middle")
    assert np.allclose(m.initial, [0.5, 0.5, 0])
    assert np.allclose(m.T[1].toarray(), np.full((3, 3), 1 / 3))
    assert np.allclose(m.T[2].toarray(), [[0.5, 0.5, 0], [0.5, 0.5, 0], [0.25, 0, 0.75]])
    assert np.allclose(m.O[0].toarray(), [[0.85, 0.15], [0.15, 0.85], [0.5, 0.5]])
    assert np.allclose(m.R, [[-1, -1, 0], [-100, 10, 0], [10, -100, 0]])  # values: cost


# ---------------------------------------------------------------- start
@pytest.mark.parametrize(
    ("start", "expected"),
    [
        ("", [1 / 3, 1 / 3, 1 / 3]),
        ("start: uniform", [1 / 3, 1 / 3, 1 / 3]),
        ("start: 0.2 0.3 .5", [0.2, 0.3, 0.5]),
        ("start:\n0.2\n0.3\n0.5", [0.2, 0.3, 0.5]),
        ("start: c", [0, 0, 1]),
        ("start: 1", [0, 1, 0]),
        ("start include: a c", [0.5, 0, 0.5]),
        ("start include: 0 b", [0.5, 0.5, 0]),
        ("start exclude: b", [0.5, 0, 0.5]),
        ("start exclude : 0 1", [0, 0, 1]),
    ],
)
def test_every_start_form_gives_its_belief(start, expected):
    m = parse_pomdp(
        f"discount: 0.9\nstates: a b c\nactions: 1\nobservations: 1\n{start}\nT: 0 identity\nO: 0 uniform\n"
    )
    assert np.allclose(m.initial, expected)


def test_start_that_does_not_sum_to_one_is_a_model_error_naming_the_line():
    with pytest.raises(ModelError, match=r"f\.pomdp:7: the start belief sums to 0\.9"):
        parse_pomdp(HEAD + "\nstart: 0.4 0.5\n" + DYN, "f.pomdp")


# ---------------------------------------------------------------- T and O
def test_t_single_entries_rows_and_matrices_and_value_on_next_line():
    text = HEAD + (
        "T: x\n1.0 0.0\n0.0 1.0\n"
        "T: x : a\n0.25 0.75\n"
        "T: x : b : a\n0.5\nT: x : b : 1 0.5\n"
        "T: y uniform\n"
        "O: * : * : o 1.0\n"
    )
    m = parse_pomdp(text)
    assert np.allclose(m.T[0].toarray(), [[0.25, 0.75], [0.5, 0.5]])
    assert np.allclose(m.T[1].toarray(), [[0.5, 0.5], [0.5, 0.5]])
    assert np.allclose(m.O[1].toarray(), [[1, 0], [1, 0]])


def test_a_row_line_clears_what_earlier_entries_set_in_that_row():
    m = parse_pomdp(HEAD + "T: * : * : a 1.0\nT: x : b\n0 1\nO: * uniform\n")
    assert np.allclose(m.T[0].toarray(), [[1, 0], [0, 1]])
    assert np.allclose(m.T[1].toarray(), [[1, 0], [1, 0]])


def test_wildcards_and_identity_and_later_lines_override_earlier_ones():
    m = parse_pomdp(HEAD + "T: * : * : * 0.0\nT: * identity\nT: y : a : a 0\nT: y : a : b 1\nO: * : * uniform\n")
    assert np.allclose(m.T[0].toarray(), np.eye(2))
    assert np.allclose(m.T[1].toarray(), [[0, 1], [0, 1]])


def test_reset_row_goes_to_the_start_belief():
    m = parse_pomdp(HEAD + "start: 0.25 0.75\nT: * identity\nT: x : b reset\nO: * uniform\n")
    assert np.allclose(m.T[0].toarray(), [[1, 0], [0.25, 0.75]])


def test_names_and_indices_mix_and_numbers_take_every_form():
    m = parse_pomdp(HEAD + "T: 0 : a : 1 +1\nT: x : 1 : b 1.\nT: y identity\nO: * : * : 0 .5\nO: * : * : p 5e-1\n")
    assert np.allclose(m.T[0].toarray(), [[0, 1], [0, 1]])
    assert np.allclose(m.O[0].toarray(), [[0.5, 0.5], [0.5, 0.5]])


def test_comments_may_sit_anywhere():
    text = "# top\ndiscount: # here\n 0.95 # and here\nvalues: reward\nstates: a # b\n b\n" + (
        "actions: x y\nobservations: o p\nT: * # mid-line\n identity # after\nO: * uniform #"
    )
    assert parse_pomdp(text).states == ("a", "b")


# ---------------------------------------------------------------- R
def test_r_later_specific_line_overrides_earlier_wildcard_only_where_it_covers():
    m = parse_pomdp(HEAD + DYN + "R: * : * : * : * -1\nR: y : b : * : * 10\n")
    assert np.allclose(m.R, [[-1, -1], [-1, 10]])
    assert m.R_detail is None


def test_r_earlier_specific_line_is_overridden_by_a_later_wildcard():
    m = parse_pomdp(HEAD + DYN + "R: y : b : * : * 10\nR: * : * : * : * -1\n")
    assert np.allclose(m.R, [[-1, -1], [-1, -1]])


def test_rewards_on_next_state_and_observation_fill_r_detail_and_its_expectation():
    m = read_pomdp(FIXTURES / "depends_on_next.pomdp")
    assert np.allclose(m.R, [[0.7 * (0.5 * 10 + 0.5 * 4), 0.0], [5.0, 3.5]])
    assert m.R_detail is not None
    Z = m.n_observations
    assert m.R_detail[0][0, 1 * Z + 0] == 10 and m.R_detail[0][0, 1 * Z + 1] == 4
    again = parse_pomdp(format_pomdp(m))
    assert again.equals(m) and again.R_detail is not None


def test_r_row_over_observations_and_matrix_over_next_states():
    text = HEAD + "T: * uniform\nO: * uniform\nR: x : a : b\n2 4\nR: y : b\n1 1\n1 1\n"
    m = parse_pomdp(text)
    assert np.allclose(m.R, [[0.5 * 3, 0], [0, 1]])


# ---------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("text", "where", "message"),
    [
        (HEAD + "T: z : a : a 1\n", (6, 4), "unknown action 'z'"),
        (HEAD + "T: x : 5 : a 1\n", (6, 8), "state index 5 is out of range"),
        (HEAD + "T: x : a\n0.5\n", (8, 1), "expected 2 numbers for a row of T"),
        (HEAD + "O: x : a o 1\n", (6, 10), "expected a row of O (one per observation): 2 numbers, got 'o'"),
        (HEAD + "T: x : a : a 1.5\n", (6, 14), "probability between 0 and 1"),
        (HEAD + "T x\n", (6, 3), "expected ':' after 'T'"),
        (HEAD + "Q: x\n", (6, 2), "got ':' ('Q' was read as a name; a line must start with T, O or R)"),
        (HEAD + DYN + "7\n", (8, 1), "expected 'T:', 'O:' or 'R:', got '7'"),
        (HEAD + "R: x\n1\n", (7, 1), "expected ':' and a start state"),
        (HEAD + "T: x : a : a\n", (7, 1), "expected a probability, got end of input"),
        ("states: 2\nactions: 2\nobservations: 2\nT: 0 identity\n", (4, 1), "expected 'discount:'"),
        ("discount: 1.5\n", (1, 11), "discount must be in (0, 1]"),
        ("discount: 0.9\nstates: a a\n", (2, 11), "'a' appears twice"),
        ("discount: 0.9\nstates: a uniform\n", (2, 11), "reserved word"),
        ("discount: 0.9\nstates: 2 discount: 0.9\n", (2, 11), "'discount:' is given twice (first on line 1)"),
        (HEAD + DYN + "start: uniform\n", (8, 1), "'start' must come right after the preamble"),
        (HEAD + "T: x : a : a 1 @\n", (6, 16), "got '@'"),
    ],
)
def test_malformed_text_is_a_parse_error_naming_line_column_and_expectation(text, where, message):
    with pytest.raises(ParseError) as info:
        parse_pomdp(text, "m.pomdp")
    e = info.value
    assert (e.file, e.line, e.column) == ("m.pomdp", *where), str(e)
    assert message in e.message
    assert str(e).startswith(f"m.pomdp:{where[0]}:{where[1]}: ")


def test_row_not_summing_to_one_is_a_model_error_naming_file_line_action_state_and_sum():
    text = HEAD + "T: * identity\nT: y : b : a 0.3\nO: * uniform\n"
    with pytest.raises(ModelError, match=r"^f\.pomdp:7: transition row for action 'y', state 'b' sums to 1\.3"):
        parse_pomdp(text, "f.pomdp")


def test_missing_observation_row_names_the_file_and_says_no_line_sets_it():
    with pytest.raises(ModelError, match=r"^f\.pomdp: observation row for action 'x', end state 'a' sums to 0"):
        parse_pomdp(HEAD + "T: * identity\n", "f.pomdp")


def test_unreadable_and_non_utf8_files_are_parse_errors(tmp_path):
    with pytest.raises(ParseError, match="cannot read file"):
        read_pomdp(tmp_path / "missing.pomdp")
    bad = tmp_path / "bad.pomdp"
    bad.write_bytes(b"discount: 0.9\n\xff\xfe")
    with pytest.raises(ParseError, match="not UTF-8") as info:
        read_pomdp(bad)
    assert (info.value.line, info.value.column) == (2, 1)


def test_huge_wildcard_expansion_is_refused_with_a_parse_error():
    with pytest.raises(ParseError, match="more than"):
        parse_pomdp("discount: 0.9\nstates: 100000\nactions: 1\nobservations: 1\nT: 0 : * : * 0.5\n")


# ---------------------------------------------------------------- names
def compiler_like_model() -> POMDP:
    names = (
        "door=open,npc=outside,clock=3",
        "door=closed,npc=inside,clock=0",
        "start",
        "3d",
        "door_open__npc_outside__clock_3",
    )
    S = len(names)
    T = np.roll(np.eye(S), 1, axis=1)
    return POMDP.create(
        states=names,
        actions=("move", "wait=1"),
        observations=("T", "o k"),
        T=[T, np.eye(S)],
        O=[np.tile([0.25, 0.75], (S, 1))] * 2,
        R=np.arange(2 * S, dtype=float).reshape(2, S) - 3,
        discount=0.9,
    )


def test_names_the_format_cannot_hold_are_sanitised_and_restored_from_comments():
    m = compiler_like_model()
    text = format_pomdp(m)
    assert "door_open__npc_outside__clock_3_2" in text  # clashes with a legal name, so suffixed
    assert "start_" in text and "s3d" in text and "wait_1" in text and "T_" in text
    assert '# comity-name state 0 door_open__npc_outside__clock_3_2 "door=open,npc=outside,clock=3"' in text
    again = parse_pomdp(text)
    assert again.states == m.states and again.actions == m.actions and again.observations == m.observations
    assert again.equals(m)


def test_without_the_comment_block_the_sanitised_names_are_read():
    text = "\n".join(ln for ln in format_pomdp(compiler_like_model()).splitlines() if not ln.startswith("#"))
    m = parse_pomdp(text)
    assert m.states[0] == "door_open__npc_outside__clock_3_2" and m.states[2] == "start_"


def test_reader_also_accepts_equals_and_commas_inside_names():
    m = parse_pomdp("discount: 0.9\nstates: door=open,npc=out door=shut\nactions: 1\nobservations: 1\n" + DYN)
    assert m.states == ("door=open,npc=out", "door=shut")
