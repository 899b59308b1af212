"""Files the writer emits load in another tool's parser and obey the strict grammar.

Two independent checks: pomdp-toolkit's own ``.pomdp`` parser (the one light parser
installable from PyPI here; in the ``dev`` extra), and a small strict reading of
pomdp-solve's documented grammar written for this test alone (it does not reuse the
reader under test).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from planner.core.pomdp import POMDP
from planner.generators import rocksample
from planner.io.pomdp_reader import read_pomdp
from planner.io.pomdp_writer import format_pomdp, write_pomdp

SHARED = Path(__file__).resolve().parents[3] / "models"
SMALL_SHARED = [
    "benchmarks/Tiger.pomdp",
    "benchmarks/Hallway.pomdp",
    "benchmarks/Hallway2.pomdp",
    "seed/teleporting-tiger-2.pomdp",
    "seed/teleporting-tiger-6.pomdp",
    "seed/elevator-noise10.pomdp",
    "seed/elevator-noise40.pomdp",
]
ALL_SHARED = [*SMALL_SHARED, "benchmarks/TagAvoid.pomdp"]


def shared_model(rel: str):
    path = SHARED / rel
    return read_pomdp(path)


# ---------------------------------------------------------------- strict grammar
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*\Z")
_FLOAT = re.compile(r"[+-]?[0-9]+\.[0-9]+([eE][+-]?[0-9]+)?\Z")
_INT = re.compile(r"[0-9]+\Z")
_RESERVED = {
    "discount", "values", "states", "actions", "observations", "T", "O", "R",
    "uniform", "identity", "reward", "cost", "start", "include", "exclude", "reset",
}  # fmt: skip


class StrictGrammar:
    """pomdp-solve's grammar, read strictly: floats need digits on both sides of the point."""

    def __init__(self, text: str) -> None:
        self.tok = re.sub(r"#[^\n]*", " ", text).replace(":", " : ").split()
        self.i = 0

    def peek(self) -> str | None:
        return self.tok[self.i] if self.i < len(self.tok) else None

    def take(self, expected: str | None = None) -> str:
        t = self.peek()
        assert t is not None, f"unexpected end, wanted {expected}"
        assert expected is None or t == expected, f"token {self.i}: wanted {expected!r}, got {t!r}"
        self.i += 1
        return t

    def number(self) -> float:
        t = self.take()
        assert _FLOAT.match(t) or _INT.match(t.lstrip("+-")), f"not a strict number: {t!r}"
        return float(t)

    def names(self) -> list[str]:
        t = self.peek()
        if t is not None and _INT.match(t):
            self.i += 1
            return [str(k) for k in range(int(t))]
        out = []
        while (t := self.peek()) is not None and _IDENT.match(t) and t not in _RESERVED:
            out.append(self.take())
        assert out, f"no names at token {self.i}"
        return out

    def ref(self, names: list[str]) -> None:
        t = self.take()
        assert t == "*" or t in names or (_INT.match(t) and int(t) < len(names)), f"bad reference {t!r}"

    def run_of_numbers(self, count: int) -> None:
        for _ in range(count):
            self.number()

    def check(self) -> dict[str, list[str]]:
        seen: dict[str, object] = {}
        while self.peek() in ("discount", "values", "states", "actions", "observations"):
            word = self.take()
            assert word not in seen, f"{word} twice"
            self.take(":")
            if word == "discount":
                seen[word] = self.number()
            elif word == "values":
                assert self.take() in ("reward", "cost")
                seen[word] = True
            else:
                seen[word] = self.names()
        assert set(seen) == {"discount", "values", "states", "actions", "observations"}, seen.keys()
        S, A, Z = (seen[k] for k in ("states", "actions", "observations"))
        if self.peek() == "start":
            self.take()
            self.take(":")
            self.run_of_numbers(len(S))  # the writer always gives the vector
        while (t := self.peek()) is not None:
            assert t in ("T", "O", "R"), f"token {self.i}: {t!r}"
            self.take()
            self.take(":")
            self.ref(A)
            cols = len(S) if t == "T" else len(Z)
            if t == "R":
                self.take(":")
                self.ref(S)
                self.take(":")
                self.ref(S)
                self.take(":")
                self.ref(Z)
                self.number()
            elif self.peek() == ":":
                self.take()
                self.ref(S)
                if self.peek() == ":":
                    self.take()
                    self.ref(S if t == "T" else Z)
                    self.number()
                else:
                    self.run_of_numbers(cols)
            elif self.peek() in ("identity", "uniform"):
                self.take()
            else:
                self.run_of_numbers(len(S) * cols)
        return {"states": S, "actions": A, "observations": Z}  # type: ignore[dict-item]


def compiler_like_model() -> POMDP:
    """Names as the compiler makes them, which the format's identifiers cannot hold."""
    names = ("door=open,npc=outside", "door=closed,npc=inside", "start", "3d")
    S = len(names)
    return POMDP.create(
        states=names,
        actions=("move", "wait=1"),
        observations=("T", "o k"),
        T=[np.roll(np.eye(S), 1, axis=1), np.eye(S)],
        O=[np.tile([0.25, 0.75], (S, 1))] * 2,
        R=np.arange(2 * S, dtype=float).reshape(2, S) - 3,
        discount=0.9,
    )


@pytest.mark.parametrize("rel", ALL_SHARED)
def test_written_shared_files_obey_the_strict_grammar(rel):
    m = shared_model(rel)
    sizes = StrictGrammar(format_pomdp(m)).check()
    assert [len(sizes[k]) for k in ("states", "actions", "observations")] == [
        m.n_states,
        m.n_actions,
        m.n_observations,
    ]


def test_written_compiler_names_and_rocksample_obey_the_strict_grammar():
    for m in (compiler_like_model(), rocksample(3, 2)):
        StrictGrammar(format_pomdp(m)).check()


# ---------------------------------------------------------------- pomdp-toolkit
def toolkit_load(path: Path):
    parsers = pytest.importorskip("pomdp_toolkit.parsers")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return parsers.POMDPParser.parse(str(path))


def assert_toolkit_agrees(m, path: Path) -> None:
    p = toolkit_load(path)
    assert (len(p.state_labels), len(p.action_labels), len(p.observation_labels)) == (
        m.n_states,
        m.n_actions,
        m.n_observations,
    )
    T = np.stack([t.toarray() for t in m.T], axis=1)  # (S, A, S')
    O = np.stack([o.toarray() for o in m.O], axis=1)  # (S', A, Z)
    assert np.allclose(p.transition_table, T, atol=1e-12)
    assert np.allclose(p.observation_table, O, atol=1e-12)
    # Immediate rewards where the dynamics can reach them. (pomdp-toolkit's own
    # expected_reward_table weighs by O at the start state, not the end state, so it
    # is wrong for rewards that depend on the observation; we do not compare it.)
    W = np.einsum("sap,pao->sapo", T, O) > 0
    if m.R_detail is None:
        r = np.broadcast_to(m.R.T[:, :, None, None], W.shape)
    else:
        r = np.stack([d.toarray().reshape(m.n_states, m.n_states, m.n_observations) for d in m.R_detail], axis=1)
    assert np.allclose(p.immediate_reward_table[W], r[W], atol=1e-9)
    assert np.allclose(p.start_probabilities, m.initial, atol=1e-12)


@pytest.mark.parametrize("rel", SMALL_SHARED)
def test_pomdp_toolkit_reads_our_written_shared_files_with_the_same_numbers(rel, tmp_path):
    m = shared_model(rel)
    out = tmp_path / "m.pomdp"
    write_pomdp(m, out)
    assert_toolkit_agrees(m, out)


def test_pomdp_toolkit_reads_our_sanitised_names_and_a_rocksample(tmp_path):
    for k, m in enumerate((compiler_like_model(), rocksample(3, 1))):
        out = tmp_path / f"m{k}.pomdp"
        write_pomdp(m, out)
        assert_toolkit_agrees(m, out)
