"""Read and write Cassandra's ``.pomdp`` format (pomdp-solve, SARSOP, APPL, POMDPs.jl).

The reader takes the whole grammar that pomdp-solve documents:

* a preamble, in any order: ``discount:``, ``values: reward|cost`` (cost negates the
  values), ``states:``, ``actions:``, ``observations:`` — each a count or a list of
  names, spread over lines as you like;
* an optional start belief: a probability vector, ``uniform``, one state,
  ``start include: <states>`` or ``start exclude: <states>`` (none means uniform);
* ``T:``, ``O:`` and ``R:`` lines as single entries, rows, matrices, ``uniform``,
  ``identity`` and (for a T row) ``reset``; ``*`` in any position; names and indices
  mixed; later lines override earlier ones on the cells they share.

Every malformed input raises :class:`planner.core.errors.ParseError` naming file, line,
column and what was expected; a well-formed file that is not a valid model raises
:class:`planner.core.errors.ModelError` naming the file (and the line of the T or O entry
that set an offending row last). Nothing else escapes.

Rewards become ``POMDP.R`` (expected immediate reward per action and state) and, when
they depend on the next state or the observation, ``POMDP.R_detail``.

The writer (:func:`format_pomdp`, :func:`write_pomdp`, in
:mod:`planner.io.pomdp_writer`) emits the plain subset every tool reads; see
``docs/formats.md``.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from planner.core.errors import ModelError, ParseError
from planner.core.pomdp import POMDP, ROW_SUM_TOLERANCE
from planner.io.entries import MAX_CELLS, EntryTable, ExpansionTooLarge, resolve, strides_of
from planner.io.lexer import KEYWORDS, NUMBER_START, SECTION_WORDS, locate, read_text, tokenize
from planner.io.pomdp_writer import NAME_COMMENT

__all__ = ["MAX_ITEMS", "MAX_ROWS", "parse_pomdp", "read_pomdp"]

#: Most states, actions or observations a file may declare.
MAX_ITEMS = 10_000_000
#: Most (action, state) rows of T or O a file may imply, so a small hostile header
#: ("states: 100000  actions: 1000") is refused at once instead of checked row by row.
MAX_ROWS = 20_000_000
#: Probabilities may exceed 1 by this much (rounding in files).
_PROB_SLACK = ROW_SUM_TOLERANCE
_HEADER = ("discount", "values", "states", "actions", "observations")
_KIND_OF = {"states": "state", "actions": "action", "observations": "observation"}
_NAME_LINE = re.compile(
    r"^#\s*" + NAME_COMMENT + r"\s+(state|action|observation)\s+(\d+)\s+(\S+)\s+(\".*\")\s*$", re.MULTILINE
)


def read_pomdp(path: str | os.PathLike[str]) -> POMDP:
    """Read a ``.pomdp`` file.

    Args:
        path: the file.

    Returns:
        The model, with ``meta["file"]`` set to ``path``.

    Raises:
        ParseError: if the file cannot be read or decoded (line 1, column 1) or is
            malformed (naming line, column and what was expected).
        ModelError: if the file is well formed but not a valid POMDP (a row that
            does not sum to 1, a bad start belief); the message names the file.
    """
    name = os.fspath(path)
    return parse_pomdp(read_text(name), name)


def parse_pomdp(text: str, file: str = "<string>") -> POMDP:
    """Parse ``.pomdp`` text.

    Args:
        text: the file's contents.
        file: the name to use in error messages and ``meta["file"]``.

    Returns:
        The model.

    Raises:
        ParseError: if the text is malformed; names line, column and what was expected.
        ModelError: if it is well formed but not a valid POMDP; names the file.
    """
    return _Parser(text, file).parse()


@dataclass(frozen=True, slots=True)
class _ProbLine:
    """What tells a ``T:`` line from an ``O:`` line to the parser (and its messages)."""

    label: str
    #: What the second axis of a row counts.
    col_kind: str
    row_what: str
    matrix_what: str
    #: The message for a row form that does not allow ``{word}`` (reset or identity).
    row_refuses: str


_T_LINE = _ProbLine(
    "T",
    "state",
    "a row of T (one per end state)",
    "a T matrix (states x states)",
    "'identity' needs the matrix form 'T: <action>' followed by identity",
)
_O_LINE = _ProbLine(
    "O",
    "observation",
    "a row of O (one per observation)",
    "an O matrix (states x observations)",
    "{word} is not allowed in an O row",
)


def _describe(tok: str) -> str:
    return "end of input" if tok == "" else repr(tok)


def _is_int(tok: str) -> bool:
    return tok.isascii() and tok.isdigit()


def _is_name(tok: str) -> bool:
    return bool(tok) and tok.isascii() and tok[0].isalpha()


class _Parser:
    """One pass over the tokens; collects entries, then builds the model."""

    def __init__(self, text: str, file: str) -> None:
        self.text = text
        self.file = file
        self.tk = tokenize(text)
        self.i = 0
        self.order = 0
        self.stmt_tok: list[int] = []  # token index of each T/O/R statement
        self.T = EntryTable(3)
        self.O = EntryTable(3)
        self.R = EntryTable(4)

    # ------------------------------------------------------------------ helpers
    def err(self, message: str, at: int | None = None) -> ParseError:
        line, col = locate(self.text, self.i if at is None else at)
        return ParseError(self.file, line, col, message)

    def line_of(self, tok_index: int) -> int:
        return locate(self.text, tok_index)[0]

    def expect_colon(self, after: str) -> None:
        if self.tk[self.i] != ":":
            raise self.err(f"expected ':' after {after}, got {_describe(self.tk[self.i])}")
        self.i += 1

    def number(self, what: str) -> float:
        tk, i = self.tk, self.i
        t = tk[i]
        if t and t[0] in NUMBER_START:
            if t in ("+", "-") and tk[i + 1] and tk[i + 1][0] in "0123456789.":
                t = t + tk[i + 1]
                self.i += 1
            try:
                v = float(t)
            except ValueError:
                raise self.err(f"expected {what}, got {_describe(tk[i])}", at=i) from None
            if v != v or v in (float("inf"), float("-inf")):
                raise self.err(f"number {tk[i]!r} is out of range", at=i)
            self.i += 1
            return v
        raise self.err(f"expected {what}, got {_describe(t)}", at=i)

    def prob(self, what: str = "a probability") -> float:
        at = self.i
        v = self.number(what)
        if not (0.0 <= v <= 1.0 + _PROB_SLACK):
            raise self.err(f"expected a probability between 0 and 1, got {v!r}", at=at)
        return v

    def numbers(self, count: int, what: str, probs: bool) -> np.ndarray | list[float]:
        """Read a run of numbers (greedy), which must have exactly ``count`` entries.

        Short runs come back as a list (cheaper for the many small rows of big files),
        long ones as an array.
        """
        tk, i = self.tk, self.i
        j = i
        while tk[j] and tk[j][0] in NUMBER_START:
            j += 1
        try:
            if j - i <= 32:
                vals: np.ndarray | list[float] = [float(t) for t in tk[i:j]]
            else:
                vals = np.array(tk[i:j], dtype=np.float64)
        except ValueError:
            merged = []
            while self.i < j:
                merged.append(self.number("a number"))
            vals = merged
            self.i = i
        n = len(vals)
        if n == 0:
            raise self.err(f"expected {what}: {count} numbers, got {_describe(tk[i])}")
        if n != count:
            at = j if n < count else i + count
            raise self.err(f"expected {count} numbers for {what}, found {n}", at=at)
        arr = np.asarray(vals) if isinstance(vals, list) and n > 32 else vals
        if isinstance(arr, list):
            for k, v in enumerate(arr):
                if v - v != 0.0:
                    raise self.err("number is out of range", at=i + k)
                if probs and not (0.0 <= v <= 1.0 + _PROB_SLACK):
                    raise self.err(f"expected a probability between 0 and 1, got {v!r}", at=i + k)
        else:
            if not np.all(np.isfinite(arr)):
                k = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise self.err("number is out of range", at=i + k)
            if probs:
                bad = np.flatnonzero((arr < 0) | (arr > 1.0 + _PROB_SLACK))
                if bad.size:
                    raise self.err(f"expected a probability between 0 and 1, got {arr[bad[0]]!r}", at=i + int(bad[0]))
        self.i = j
        return arr

    def ref(self, kind: str) -> int:
        """A state/action/observation reference: a name, an index or ``*`` (-1)."""
        t = self.tk[self.i]
        if t == "*":
            self.i += 1
            return -1
        v = self.index[kind].get(t)
        if v is None:
            n = self.sizes[kind]
            if _is_int(t):
                v = int(t)
                if v >= n:
                    raise self.err(f"{kind} index {v} is out of range: there are {n} {kind}s (0..{n - 1})")
            elif _is_name(t) and t not in KEYWORDS:
                raise self.err(f"unknown {kind} {t!r}")
            else:
                raise self.err(f"expected a {kind} (name, index or '*'), got {_describe(t)}")
        self.i += 1
        return v

    # ------------------------------------------------------------------ preamble
    def header_value(self, word: str) -> object:
        tk = self.tk
        t = tk[self.i]
        if word == "discount":
            at = self.i
            d = self.number("a discount factor")
            if not (0.0 < d <= 1.0):
                raise self.err(f"discount must be in (0, 1], got {d!r}", at=at)
            return d
        if word == "values":
            if t not in ("reward", "cost"):
                raise self.err(f"expected 'reward' or 'cost' after 'values:', got {_describe(t)}")
            self.i += 1
            return t
        kind = _KIND_OF[word]
        if _is_int(t):
            n = int(t)
            if not 1 <= n <= MAX_ITEMS:
                raise self.err(f"the number of {word} must be between 1 and {MAX_ITEMS}, got {n}")
            self.i += 1
            return n
        names: list[str] = []
        seen: dict[str, int] = {}
        while _is_name(tk[self.i]) and tk[self.i] not in SECTION_WORDS:
            t = tk[self.i]
            if t in KEYWORDS:
                raise self.err(f"{t!r} is a reserved word and cannot name a {kind}")
            if t in seen:
                raise self.err(f"{kind} name {t!r} appears twice")
            seen[t] = len(names)
            names.append(t)
            self.i += 1
        if not names:
            raise self.err(f"expected a count or a list of {kind} names after '{word}:', got {_describe(tk[self.i])}")
        if len(names) > MAX_ITEMS:
            raise self.err(f"more than {MAX_ITEMS} {word}")
        return names

    def parse(self) -> POMDP:
        tk = self.tk
        header: dict[str, tuple[object, int]] = {}
        while tk[self.i] in _HEADER:
            word, at = tk[self.i], self.i
            if word in header:
                raise self.err(f"'{word}:' is given twice (first on line {self.line_of(header[word][1])})")
            self.i += 1
            self.expect_colon(f"'{word}'")
            header[word] = (self.header_value(word), at)
        for word in ("discount", "states", "actions", "observations"):
            if word not in header:
                t = tk[self.i]
                if t == "":
                    got = "end of input"
                else:
                    got = _describe(t)
                raise self.err(f"expected '{word}:' in the preamble (before start:, T:, O: and R: lines), got {got}")
        self.cost = header.get("values", ("reward", 0))[0] == "cost"
        self.discount = float(header["discount"][0])  # type: ignore[arg-type]
        self.names: dict[str, tuple[str, ...]] = {}
        self.sizes: dict[str, int] = {}
        self.index: dict[str, dict[str, int]] = {}
        for word, kind in _KIND_OF.items():
            v = header[word][0]
            if isinstance(v, int):
                self.names[kind] = tuple(str(k) for k in range(v))
                self.index[kind] = {}
            else:
                self.names[kind] = tuple(v)  # type: ignore[arg-type]
                self.index[kind] = {n: k for k, n in enumerate(self.names[kind])}
            self.sizes[kind] = len(self.names[kind])
        S, A, Z = self.sizes["state"], self.sizes["action"], self.sizes["observation"]
        if A * S * S * Z >= 2**62 or A * S > MAX_ROWS or A * S * Z > 2**40:
            raise self.err(
                f"model too large for this reader ({S} states, {A} actions, {Z} observations; "
                f"at most {MAX_ROWS} action-state rows)",
                at=0,
            )
        self.start_tok = self.i
        self.initial = np.full(S, 1.0 / S)
        if tk[self.i] == "start":
            self.parse_start()
        while True:
            t = tk[self.i]
            if t == "T":
                self.parse_t()
            elif t == "O":
                self.parse_o()
            elif t == "R":
                self.parse_r()
            elif t == "":
                break
            elif t == "start":
                raise self.err("'start' must come right after the preamble, before any T:, O: or R: line")
            elif t in _HEADER:
                raise self.err(f"'{t}:' belongs to the preamble, before any start:, T:, O: or R: line")
            else:
                hint = ""
                if t == ":" and _is_name(tk[self.i - 1]):
                    hint = f" ({tk[self.i - 1]!r} was read as a name; a line must start with T, O or R)"
                raise self.err(f"expected 'T:', 'O:' or 'R:', got {_describe(t)}{hint}")
        return self.build()

    def parse_start(self) -> None:
        tk = self.tk
        S = self.sizes["state"]
        at = self.i
        self.i += 1
        mode = ""
        if tk[self.i] in ("include", "exclude"):
            mode = tk[self.i]
            self.i += 1
        self.expect_colon(f"'start {mode}'" if mode else "'start'")
        if mode:
            chosen = np.zeros(S, dtype=bool)
            count = 0
            while True:
                t = tk[self.i]
                if t == "*" or _is_int(t) or (_is_name(t) and t not in KEYWORDS):
                    k = self.ref("state")
                    if k < 0:
                        chosen[:] = True
                    else:
                        chosen[k] = True
                    count += 1
                else:
                    break
            if count == 0:
                raise self.err(f"expected a list of states after 'start {mode}:', got {_describe(tk[self.i])}")
            keep = chosen if mode == "include" else ~chosen
            if not keep.any():
                raise self.err("'start exclude:' excludes every state", at=at)
            self.initial = keep / keep.sum()
            return
        t = tk[self.i]
        if t == "uniform":
            self.i += 1
            return
        if _is_name(t) and t not in KEYWORDS:
            k = self.ref("state")
            b = np.zeros(S)
            b[k] = 1.0
            self.initial = b
            return
        if t and t[0] in NUMBER_START:
            j = self.i
            while tk[j] and tk[j][0] in NUMBER_START:
                j += 1
            if j - self.i == 1 and S > 1 and _is_int(t):
                k = self.ref("state")
                b = np.zeros(S)
                b[k] = 1.0
                self.initial = b
                return
            b = np.asarray(self.numbers(S, "the start belief", probs=True), dtype=np.float64)
            total = float(b.sum())
            if abs(total - 1.0) > ROW_SUM_TOLERANCE:
                line, _ = locate(self.text, at)
                raise ModelError(f"{self.file}:{line}: the start belief sums to {total:.6g}, not 1")
            self.initial = b
            return
        raise self.err(f"expected a start belief (probabilities, 'uniform' or a state), got {_describe(t)}")

    # ------------------------------------------------------------------ T / O / R
    def _stmt(self) -> int:
        self.stmt_tok.append(self.i)
        self.order += 1
        return 2 * (self.order - 1)

    def parse_t(self) -> None:
        self._parse_probabilities(_T_LINE)

    def parse_o(self) -> None:
        self._parse_probabilities(_O_LINE)

    def _parse_probabilities(self, spec: _ProbLine) -> None:
        """A ``T:`` or ``O:`` line: an entry, a row or a matrix for one action.

        The two differ only in what their second axis counts (end states or
        observations) and in which of ``reset`` and ``identity`` they allow where.
        """
        tk = self.tk
        S = self.sizes["state"]
        n = self.sizes[spec.col_kind]
        o = self._stmt()
        self.i += 1
        self.expect_colon(f"'{spec.label}'")
        a = self.ref("action")
        tab = self.T if spec.label == "T" else self.O
        if tk[self.i] == ":":
            self.i += 1
            s = self.ref("state")
            if tk[self.i] == ":":
                self.i += 1
                c = self.ref(spec.col_kind)
                tab.add((a, s, c), self.prob(), o + 1)
                return
            t = tk[self.i]
            if t == "uniform":
                self.i += 1
                tab.add_block([a, s, -1], 1.0 / n, o + 1)
            elif t == "reset" and spec.label == "T":
                self.i += 1
                self._row(tab, [a, s], self.initial, o)
            elif t in ("reset", "identity"):
                raise self.err(spec.row_refuses.format(word=repr(t)))
            else:
                self._row(tab, [a, s], self.numbers(n, spec.row_what, probs=True), o)
            return
        t = tk[self.i]
        if t == "uniform":
            self.i += 1
            tab.add_block([a, -1, -1], 1.0 / n, o + 1)
        elif t == "identity":
            if n != S:
                raise self.err(f"'identity' for O needs as many observations as states ({n} != {S})")
            self.i += 1
            tab.add_block([a, -1, -1], 0.0, o)
            r = np.arange(S)
            tab.add_block([a, r, r], np.ones(S), o + 1)
        else:
            self._matrix(tab, a, S, n, spec.matrix_what, o)

    def parse_r(self) -> None:
        tk = self.tk
        S, Z = self.sizes["state"], self.sizes["observation"]
        o = self._stmt()
        self.i += 1
        self.expect_colon("'R'")
        a = self.ref("action")
        if tk[self.i] != ":":
            raise self.err(f"expected ':' and a start state after the action of an R line, got {_describe(tk[self.i])}")
        self.i += 1
        s = self.ref("state")
        tab = self.R
        if tk[self.i] == ":":
            self.i += 1
            s2 = self.ref("state")
            if tk[self.i] == ":":
                self.i += 1
                z = self.ref("observation")
                tab.add((a, s, s2, z), self.number("a reward value"), o + 1)
                return
            self._row(tab, [a, s, s2], self.numbers(Z, "a row of R (one per observation)", probs=False), o)
            return
        m = np.asarray(self.numbers(S * Z, "an R matrix (end states x observations)", probs=False))
        tab.add_block([a, s, -1, -1], 0.0, o)
        nz = np.flatnonzero(m)
        tab.add_block([a, s, nz // Z, nz % Z], m[nz], o + 1)

    @staticmethod
    def _row(tab: EntryTable, head: list[int], row: np.ndarray | list[float], o: int) -> None:
        """A row line: clear the row (wildcard zero), then its non-zero cells."""
        if isinstance(row, list):
            head_t = tuple(head)
            tab.add((*head_t, -1), 0.0, o)
            for c, v in enumerate(row):
                if v:
                    tab.add((*head_t, c), v, o + 1)
            return
        tab.add_block([*head, -1], 0.0, o)
        nz = np.flatnonzero(row)
        tab.add_block([*head, nz], row[nz], o + 1)

    def _matrix(self, tab: EntryTable, a: int, rows: int, cols: int, what: str, o: int) -> None:
        if rows * cols > MAX_CELLS:
            raise self.err(f"{what} would have {rows * cols} entries, more than this reader's limit of {MAX_CELLS}")
        m = np.asarray(self.numbers(rows * cols, what, probs=True))
        tab.add_block([a, -1, -1], 0.0, o)
        nz = np.flatnonzero(m)
        tab.add_block([a, nz // cols, nz % cols], m[nz], o + 1)

    # ------------------------------------------------------------------ build
    def _resolve(
        self, tab: EntryTable, dims: tuple[int, ...], **kw: object
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        idx, vals, orders = tab.arrays()
        if len(dims) < idx.shape[0]:
            idx = idx[: len(dims)]
        try:
            return resolve(idx, vals, orders, dims, **kw)  # type: ignore[arg-type]
        except ExpansionTooLarge as e:
            raise self.err(
                f"this line expands to more than {MAX_CELLS} entries, more than this reader handles",
                at=self.stmt_tok[e.order // 2],
            ) from None

    def _probabilities(self, tab: EntryTable, label: str, cols: int) -> list[sp.csr_array]:
        A, S = self.sizes["action"], self.sizes["state"]
        _, comps, vals, orders = self._resolve(tab, (A, S, cols))
        keep = vals != 0
        a, r, c, v, win = comps[0][keep], comps[1][keep], comps[2][keep], vals[keep], orders[keep]
        sums = np.bincount(a * S + r, weights=v, minlength=A * S)
        bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
        what = "transition" if label == "T" else "observation"
        if bad.size:
            k = int(bad[0])
            ba, bs = divmod(k, S)
            row_orders = win[(a == ba) & (r == bs)]
            where = f"{self.file}"
            extra = f"; no {label}: line gives it any probability"
            if row_orders.size:
                where += f":{self.line_of(self.stmt_tok[int(row_orders.max()) // 2])}"
                extra = f" (the {label}: line here set it last)"
            more = f"; {bad.size} rows in all" if bad.size > 1 else ""
            raise ModelError(
                f"{where}: {what} row for action {self.names['action'][ba]!r}, "
                f"{'state' if label == 'T' else 'end state'} {self.names['state'][bs]!r} "
                f"sums to {sums[k]:.6g}, not 1{extra}{more}"
            )
        starts = np.searchsorted(a, np.arange(A + 1))
        return [
            sp.csr_array(
                (v[starts[k] : starts[k + 1]], (r[starts[k] : starts[k + 1]], c[starts[k] : starts[k + 1]])),
                shape=(S, cols),
            )
            for k in range(A)
        ]

    def build(self) -> POMDP:
        _A, S, Z = self.sizes["action"], self.sizes["state"], self.sizes["observation"]
        T = self._probabilities(self.T, "T", S)
        O = self._probabilities(self.O, "O", Z)
        R, R_detail = self._rewards(T, O)
        names = {k: list(v) for k, v in self.names.items()}
        self._restore_names(names)
        try:
            return POMDP.create(
                states=names["state"],
                actions=names["action"],
                observations=names["observation"],
                T=T,
                O=O,
                R=R,
                discount=self.discount,
                initial=self.initial,
                R_detail=R_detail,
                meta={"file": self.file},
            )
        except ModelError as e:
            raise ModelError(f"{self.file}: {e}") from None

    def _rewards(self, T: list[sp.csr_array], O: list[sp.csr_array]) -> tuple[np.ndarray, list[np.ndarray] | None]:
        A, S, Z = self.sizes["action"], self.sizes["state"], self.sizes["observation"]
        r_idx = self.R.single_index()[2:]
        if np.all(r_idx == -1) and all(np.all(c[2:] == -1) for c, _, _ in self.R.blocks):
            # Every R line has '*' for the end state and the observation: R(a, s) directly.
            cells = np.arange(A * S, dtype=np.int64)
            _, _, vals, _ = self._resolve(self.R, (A, S), extra_keys=cells, expand_wildcards=False)
            return (-vals if self.cost else vals).reshape(A, S), None
        # Support: cells (a, s, s2, o) the dynamics can produce, with weight T * O.
        parts = []
        for a in range(A):
            t = T[a].tocoo()
            ob = O[a]
            cnt = np.diff(ob.indptr)[t.col]
            total = int(cnt.sum())
            first = np.repeat(ob.indptr[t.col], cnt)
            offs = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            pos = first + offs
            parts.append(
                (
                    np.full(total, a, dtype=np.int64),
                    np.repeat(t.row.astype(np.int64), cnt),
                    np.repeat(t.col.astype(np.int64), cnt),
                    ob.indices[pos].astype(np.int64),
                    np.repeat(t.data, cnt) * ob.data[pos],
                )
            )
        sa, ss, ss2, so, w = (np.concatenate([p[k] for p in parts]) for k in range(5))
        dims = (A, S, S, Z)
        st = strides_of(dims)
        skeys = sa * st[0] + ss * st[1] + ss2 * st[2] + so
        if skeys.size > MAX_CELLS:
            raise self.err(f"the model has more than {MAX_CELLS} reachable reward cells", at=self.start_tok)
        keys, comps, vals, _ = self._resolve(self.R, dims, extra_keys=skeys, expand_wildcards=False)
        if self.cost:
            vals = -vals
        r = vals[np.searchsorted(keys, skeys)]
        row = sa * S + ss
        wsum = np.bincount(row, weights=w, minlength=A * S)
        mean = np.bincount(row, weights=w * r, minlength=A * S)
        with np.errstate(divide="ignore", invalid="ignore"):
            avg = np.where(wsum > 0, mean / np.where(wsum > 0, wsum, 1.0), 0.0)
        dev = np.abs(r - avg[row])
        if not np.any(dev > 1e-9 * np.maximum(1.0, np.abs(r))):
            R: np.ndarray = np.zeros(A * S)
            R[row] = r
            return R.reshape(A, S), None
        R = mean.reshape(A, S)
        keep = vals != 0
        ka, ks, ks2, ko, kv = comps[0][keep], comps[1][keep], comps[2][keep], comps[3][keep], vals[keep]
        starts = np.searchsorted(ka, np.arange(A + 1))
        detail = []
        for a in range(A):
            sl = slice(starts[a], starts[a + 1])
            detail.append(sp.csr_array((kv[sl], (ks[sl], ks2[sl] * Z + ko[sl])), shape=(S, S * Z)))
        return R, detail

    def _restore_names(self, names: dict[str, list[str]]) -> None:
        """Put back original names the writer had to sanitise (see docs/formats.md)."""
        if NAME_COMMENT not in self.text:
            return
        changes: dict[str, dict[int, str]] = {"state": {}, "action": {}, "observation": {}}
        for m in _NAME_LINE.finditer(self.text):
            kind, k, written, orig = m.group(1), int(m.group(2)), m.group(3), m.group(4)
            try:
                original = json.loads(orig)
            except ValueError:
                continue
            if isinstance(original, str) and k < len(names[kind]) and names[kind][k] == written:
                changes[kind][k] = original
        for kind, ch in changes.items():
            if not ch:
                continue
            new = list(names[kind])
            for k, v in ch.items():
                new[k] = v
            if len(set(new)) == len(new):
                names[kind] = new
