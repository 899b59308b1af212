"""Policy files: pomdp-solve's ``.alpha`` (read and write) and SARSOP's ``.policy`` XML (read).

``.alpha`` (pomdp-solve): for each vector, a line with the action index, a line with
the vector's values (one per state, separated by single spaces), and a blank line.

SARSOP ``.policy``::

    <Policy version="0.1" type="value" model="..." ...>
      <AlphaVector vectorLength="S" numObsValue="1" numVectors="K">
        <Vector action="0" obsValue="0">v0 v1 ... </Vector>
        <SparseVector action="1" obsValue="0"><Entry>3 1.5</Entry> ...</SparseVector>
      </AlphaVector>
    </Policy>

Every malformed file raises :class:`planner.core.errors.ParseError` with file, line and
column; nothing else escapes (an unreadable file is a ``ParseError`` at 1:1).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from xml.parsers import expat

import numpy as np

from planner.core.errors import ModelError, ParseError
from planner.core.policy import AlphaVectorPolicy
from planner.io.lexer import read_text
from planner.io.pomdp_writer import format_number

__all__ = ["format_alpha", "read_alpha", "read_policy", "read_sarsop_policy", "write_alpha"]

#: Action indices and XML sizes must stay below this.
_MAX_ACTION = 2**31
#: Longest alpha vector a policy file may declare (as many states as a .pomdp may have).
_MAX_LENGTH = 10_000_000


def format_alpha(policy: AlphaVectorPolicy) -> str:
    """The policy as ``.alpha`` text.

    Args:
        policy: the alpha vectors and their actions.

    Returns:
        The file's text: action line, vector line, blank line, per vector.
    """
    out = []
    for a, vec in zip(policy.alpha_actions.tolist(), policy.alphas.tolist(), strict=True):
        out.append(f"{a}\n{' '.join(format_number(v) for v in vec)}\n\n")
    return "".join(out)


def write_alpha(policy: AlphaVectorPolicy, path: str | os.PathLike[str]) -> None:
    """Write the policy as a pomdp-solve ``.alpha`` file.

    Args:
        policy: the alpha vectors and their actions.
        path: the file to create or replace.

    Raises:
        OSError: if the file cannot be written.
    """
    with open(os.fspath(path), "w", encoding="utf-8", newline="\n") as f:
        f.write(format_alpha(policy))


def read_alpha(path: str | os.PathLike[str], action_names: Sequence[str] = ()) -> AlphaVectorPolicy:
    """Read a pomdp-solve ``.alpha`` file.

    Args:
        path: the file.
        action_names: the model's action names; when given, every action index must
            be below their number, and they are attached to the policy.

    Returns:
        The policy.

    Raises:
        ParseError: if the file is unreadable, empty, has a bad action index or
            number, vectors of different lengths, or an action line without a vector.
    """
    name = os.fspath(path)
    text = read_text(name)
    actions: list[int] = []
    rows: list[list[float]] = []
    width = -1
    pending: tuple[int, int] | None = None  # (action, line)
    for ln, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if pending is None:
            if len(parts) != 1 or not (parts[0].isascii() and parts[0].isdigit()):
                col = line.index(parts[0]) + 1
                raise ParseError(
                    name, ln, col, f"expected an action index alone on its line, got {line.strip()[:40]!r}"
                )
            a = int(parts[0])
            if a >= _MAX_ACTION:
                raise ParseError(name, ln, 1, f"action index {a} is too large")
            if action_names and a >= len(action_names):
                raise ParseError(
                    name, ln, 1, f"action index {a} is out of range: the model has {len(action_names)} actions"
                )
            pending = (a, ln)
            continue
        vec = []
        col = 0
        for p in parts:
            col = line.index(p, col)
            try:
                v = float(p)
            except ValueError:
                raise ParseError(name, ln, col + 1, f"expected a number, got {p[:40]!r}") from None
            if not math.isfinite(v):
                raise ParseError(name, ln, col + 1, f"value {p[:40]!r} is not finite")
            vec.append(v)
            col += len(p)
        if width < 0:
            width = len(vec)
        elif len(vec) != width:
            raise ParseError(name, ln, 1, f"vector has {len(vec)} values, the first vector had {width}")
        actions.append(pending[0])
        rows.append(vec)
        pending = None
    if pending is not None:
        raise ParseError(name, pending[1], 1, "action index without a vector after it")
    if not rows:
        raise ParseError(name, 1, 1, "no alpha vectors in the file")
    try:
        return AlphaVectorPolicy(np.array(rows), np.array(actions), tuple(action_names))
    except ModelError as e:
        raise ParseError(name, 1, 1, str(e)) from None


class _PolicyXML:
    """Expat handlers collecting SARSOP's alpha vectors with their lines."""

    def __init__(self, name: str, parser: expat.XMLParserType) -> None:
        self.name = name
        self.p = parser
        self.stack: list[str] = []
        self.length = -1
        self.declared = -1
        self.actions: list[int] = []
        self.vectors: list[np.ndarray] = []
        self.text: list[str] = []
        self.cur: dict[str, object] | None = None
        self.seen_av = False

    def fail(self, message: str, line: int | None = None, col: int | None = None) -> ParseError:
        return ParseError(
            self.name,
            self.p.CurrentLineNumber if line is None else line,
            (self.p.CurrentColumnNumber + 1) if col is None else col,
            message,
        )

    def _int_attr(self, attrs: dict[str, str], key: str, tag: str) -> int:
        v = attrs.get(key)
        if v is None or not (v.isascii() and v.isdigit()) or int(v) >= _MAX_ACTION:
            raise self.fail(f"<{tag}> needs a non-negative integer attribute {key}= below {_MAX_ACTION}, got {v!r}")
        return int(v)

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        parent = self.stack[-1] if self.stack else None
        self.stack.append(tag)
        if parent is None:
            if tag != "Policy":
                raise self.fail(f"expected a <Policy> root element, got <{tag}>")
        elif tag == "AlphaVector" and parent == "Policy":
            if self.seen_av:
                raise self.fail("more than one <AlphaVector> element")
            self.seen_av = True
            self.length = self._int_attr(attrs, "vectorLength", tag)
            if self.length > _MAX_LENGTH:
                raise self.fail(f"vectorLength {self.length} is more than {_MAX_LENGTH} states")
            self.declared = self._int_attr(attrs, "numVectors", tag) if "numVectors" in attrs else -1
            n_obs = attrs.get("numObsValue", "1")
            if n_obs != "1":
                raise self.fail(
                    f"numObsValue={n_obs!r}: only POMDP policies (numObsValue=1) are supported, not MOMDP ones"
                )
        elif tag in ("Vector", "SparseVector") and parent == "AlphaVector":
            a = self._int_attr(attrs, "action", tag)
            self.cur = {"tag": tag, "action": a, "line": self.p.CurrentLineNumber, "entries": []}
            self.text = []
        elif tag == "Entry" and parent == "SparseVector":
            self.text = []
            self.entry_pos = (self.p.CurrentLineNumber, self.p.CurrentColumnNumber + 1)
        elif parent == "Policy" or parent == "AlphaVector" or parent in ("Vector", "SparseVector", "Entry"):
            raise self.fail(f"unexpected <{tag}> inside <{parent}>")

    def chars(self, data: str) -> None:
        self.text.append(data)

    def end(self, tag: str) -> None:
        self.stack.pop()
        cur = self.cur
        if tag == "Entry" and cur is not None:
            parts = "".join(self.text).split()
            line, col = self.entry_pos
            if len(parts) != 2 or not (parts[0].isascii() and parts[0].isdigit()):
                raise self.fail(f"<Entry> must hold 'index value', got {' '.join(parts)[:40]!r}", line, col)
            v = self._float(parts[1], line, col)
            cur["entries"].append((int(parts[0]), v))  # type: ignore[attr-defined]
            self.text = []
        elif tag in ("Vector", "SparseVector") and cur is not None:
            line = int(cur["line"])  # type: ignore[call-overload]
            if self.length < 0:
                raise self.fail("vector before vectorLength is known", line, 1)
            if tag == "Vector":
                vals = [self._float(p, line, 1) for p in "".join(self.text).split()]
                if len(vals) != self.length:
                    raise self.fail(f"<Vector> has {len(vals)} values, vectorLength is {self.length}", line, 1)
                vec = np.array(vals, dtype=np.float64)
            else:
                vec = np.zeros(self.length)
                for k, v in cur["entries"]:  # type: ignore[attr-defined]
                    if k >= self.length:
                        raise self.fail(f"<Entry> index {k} is out of range (vectorLength {self.length})", line, 1)
                    vec[k] = v
            self.actions.append(int(cur["action"]))  # type: ignore[call-overload]
            self.vectors.append(vec)
            self.cur = None

    def _float(self, s: str, line: int, col: int) -> float:
        try:
            v = float(s)
        except ValueError:
            raise self.fail(f"expected a number, got {s[:40]!r}", line, col) from None
        if not math.isfinite(v):
            raise self.fail(f"value {s[:40]!r} is not finite", line, col)
        return v


def _is_sarsop(name: str) -> bool:
    """Whether ``name`` is a SARSOP policy: a ``.policy`` suffix, else XML at the start of the file."""
    if name.lower().endswith(".policy"):
        return True
    if name.lower().endswith(".alpha"):
        return False
    try:
        with open(name, "rb") as f:
            head = f.read(256).lstrip(b"\xef\xbb\xbf \t\r\n")
    except OSError:
        return False  # read_alpha names the file in its error
    return head.startswith(b"<")


def read_policy(path: str | os.PathLike[str], action_names: Sequence[str] = ()) -> AlphaVectorPolicy:
    """Read a policy file of either kind: SARSOP ``.policy`` XML or pomdp-solve ``.alpha``.

    The kind is the suffix (``.policy`` / ``.alpha``), else the content (XML starts with ``<``).

    Args:
        path: the file.
        action_names: the model's action names; every action index must be below their
            number, and they are attached to the policy.

    Returns:
        The policy.

    Raises:
        ParseError: as :func:`read_sarsop_policy` or :func:`read_alpha` raise it, and for a
            SARSOP action number outside ``action_names``.
    """
    name = os.fspath(path)
    if not _is_sarsop(name):
        return read_alpha(name, action_names)
    policy = read_sarsop_policy(name)
    if action_names:
        top = int(policy.alpha_actions.max())
        if top >= len(action_names):
            raise ParseError(name, 1, 1, f"action {top} out of range: the model has {len(action_names)} actions")
        policy = AlphaVectorPolicy(policy.alphas, policy.alpha_actions, tuple(action_names))
    return policy


def read_sarsop_policy(path: str | os.PathLike[str]) -> AlphaVectorPolicy:
    """Read a SARSOP ``.policy`` XML file (dense ``<Vector>`` or ``<SparseVector>`` entries).

    Args:
        path: the file.

    Returns:
        The policy (without action names; SARSOP's action numbers are the model's indices).

    Raises:
        ParseError: if the file is unreadable, not well-formed XML, not a SARSOP policy,
            a MOMDP policy (``numObsValue`` > 1), or holds bad numbers, lengths or
            indices; the error names the line.
    """
    name = os.fspath(path)
    try:
        with open(name, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise ParseError(name, 1, 1, f"cannot read file: {e.strerror or e}") from None
    p = expat.ParserCreate()
    h = _PolicyXML(name, p)
    p.StartElementHandler = h.start
    p.EndElementHandler = h.end
    p.CharacterDataHandler = h.chars

    def no_dtd(*_: object) -> None:
        raise h.fail("DOCTYPE declarations are not allowed in a policy file")

    p.StartDoctypeDeclHandler = no_dtd
    try:
        p.Parse(raw, True)
    except expat.ExpatError as e:
        raise ParseError(name, e.lineno, e.offset + 1, f"not well-formed XML: {expat.ErrorString(e.code)}") from None
    if not h.seen_av:
        raise ParseError(name, 1, 1, "no <AlphaVector> element in the policy")
    if not h.vectors:
        raise ParseError(name, 1, 1, "the policy holds no vectors")
    if h.declared >= 0 and h.declared != len(h.vectors):
        raise ParseError(name, 1, 1, f"numVectors is {h.declared} but the file holds {len(h.vectors)} vectors")
    if h.length == 0:
        raise ParseError(name, 1, 1, "vectorLength is 0")
    return AlphaVectorPolicy(np.vstack(h.vectors), np.array(h.actions))
