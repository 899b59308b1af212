"""Write a :class:`planner.core.pomdp.POMDP` as a ``.pomdp`` file every tool reads.

The output keeps to the plain subset of Cassandra's grammar that pomdp-solve, SARSOP
and line-based readers all accept:

* a comment header, then ``discount:``, ``values: reward``, ``states:``,
  ``actions:``, ``observations:`` (names, or a count when the names are exactly
  ``0 .. n-1``), ``start:`` with the full probability vector;
* per action: ``T: a`` + ``identity`` when the matrix is the identity, otherwise one
  ``T: a : s : s' p`` line per non-zero (or ``T: a : s`` and a dense row when more than
  half of a row is non-zero); O likewise, with ``O: a : * : o p`` when every end state
  has the same observation row;
* rewards as ``R: a : s : * : * v`` (after an ``R: a : * : * : * v`` for the most common
  value of the action), or, when the model has ``R_detail``, one
  ``R: a : s : s' : o v`` line per non-zero (``R: a : s : s' : * v`` when the value is
  the same for every observation ``s'`` can produce).

Every number is written with ``repr`` (shortest exact form), with a digit on both
sides of the decimal point as the grammar asks, so ``read(write(m))`` equals ``m``.

Names the grammar does not allow (it allows ``[A-Za-z][A-Za-z0-9_-]*`` except the
reserved words) are sanitised deterministically — ``=`` becomes ``_``, ``,`` becomes
``__``, any other illegal character ``_``; a name not starting with a letter gets the
prefix ``s``/``a``/``o``; a reserved word gets a trailing ``_``; clashes get ``_2``,
``_3``, ... — and the originals go in ``# comity-name`` comment lines, which
:func:`planner.io.pomdp_reader.read_pomdp` uses to restore them.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence

import numpy as np

from planner.core.errors import ModelError
from planner.core.pomdp import POMDP
from planner.io.lexer import KEYWORDS, LEGAL_NAME

__all__ = ["NAME_COMMENT", "format_number", "format_pomdp", "sanitize_names", "write_pomdp"]

#: The comment keyword of a name-restoring line: ``# comity-name state 3 written "original"``.
NAME_COMMENT = "comity-name"
_ILLEGAL = re.compile(r"[^A-Za-z0-9_\-]")
_PREFIX = {"state": "s", "action": "a", "observation": "o"}
_PER_LINE = 12


def format_number(x: float) -> str:
    """Shortest exact decimal form of ``x`` with digits both sides of the point (``1e-05`` -> ``1.0e-05``)."""
    s = repr(float(x))
    if "e" in s:
        mant, exp = s.split("e")
        if "." not in mant:
            mant += ".0"
        return f"{mant}e{exp}"
    return s


def _sanitize_one(name: str, kind: str) -> str:
    s = name.replace("=", "_").replace(",", "__")
    s = _ILLEGAL.sub("_", s)
    if not s or not s[0].isalpha():
        s = _PREFIX[kind] + s
    if s in KEYWORDS:
        s += "_"
    return s


def sanitize_names(names: Sequence[str], kind: str) -> list[str]:
    """Legal, distinct identifiers for ``names`` (legal names are kept as they are).

    Args:
        names: the names, in index order (distinct).
        kind: ``"state"``, ``"action"`` or ``"observation"`` (chooses the prefix).

    Returns:
        One legal identifier per name, deterministic in the input.
    """
    legal = [bool(LEGAL_NAME.match(n)) and n not in KEYWORDS for n in names]
    taken = {n for n, ok in zip(names, legal, strict=True) if ok}
    out: list[str] = []
    for n, ok in zip(names, legal, strict=True):
        if ok:
            out.append(n)
            continue
        base = _sanitize_one(n, kind)
        cand, j = base, 2
        while cand in taken:
            cand = f"{base}_{j}"
            j += 1
        taken.add(cand)
        out.append(cand)
    return out


def _is_count_form(names: Sequence[str]) -> bool:
    return all(n == str(k) for k, n in enumerate(names))


def _wrap(items: list[str]) -> str:
    return "\n  ".join(" ".join(items[k : k + _PER_LINE]) for k in range(0, len(items), _PER_LINE))


def _matrix_lines(out: list[str], label: str, an: str, m: object, row_names: list[str], col_names: list[str]) -> None:
    """Lines for one action's T or O matrix (csr, rows sum to 1)."""
    n_rows, n_cols = m.shape  # type: ignore[attr-defined]
    indptr, indices, data = m.indptr, m.indices, m.data  # type: ignore[attr-defined]
    counts = np.diff(indptr)
    square_diagonal = label == "T" and n_rows == n_cols and np.all(counts == 1)
    if square_diagonal and np.all(indices == np.arange(n_rows)) and np.all(data == 1.0):
        out.append(f"T: {an}\nidentity\n")
        return
    if n_rows > 1 and np.all(counts == counts[0]) and counts[0] > 0:
        first = slice(indptr[0], indptr[1])
        k = int(counts[0])
        if np.array_equal(indices.reshape(-1, k), np.broadcast_to(indices[first], (n_rows, k))) and np.array_equal(
            data.reshape(-1, k), np.broadcast_to(data[first], (n_rows, k))
        ):
            for c, v in zip(indices[first].tolist(), data[first].tolist(), strict=True):
                out.append(f"{label}: {an} : * : {col_names[c]} {format_number(v)}\n")
            return
    dense_rows = np.flatnonzero(counts * 2 > n_cols)
    dense = set(dense_rows.tolist())
    fmt = format_number
    for r in range(n_rows):
        lo, hi = indptr[r], indptr[r + 1]
        if lo == hi:
            continue
        if r in dense:
            row = np.zeros(n_cols)
            row[indices[lo:hi]] = data[lo:hi]
            out.append(f"{label}: {an} : {row_names[r]}\n{' '.join(fmt(v) for v in row.tolist())}\n")
        else:
            rn = row_names[r]
            out.extend(
                f"{label}: {an} : {rn} : {col_names[c]} {fmt(v)}\n"
                for c, v in zip(indices[lo:hi].tolist(), data[lo:hi].tolist(), strict=True)
            )


def _check_detail(pomdp: POMDP) -> None:
    Z = pomdp.n_observations
    for a in range(pomdp.n_actions):
        rd = pomdp.R_detail[a].tocoo()  # type: ignore[index]
        s2, o = rd.col // Z, rd.col % Z
        w = np.asarray(pomdp.T[a][rd.row, s2]).ravel() * np.asarray(pomdp.O[a][s2, o]).ravel()
        exp = np.bincount(rd.row, weights=w * rd.data, minlength=pomdp.n_states)
        bad = np.flatnonzero(np.abs(exp - pomdp.R[a]) > 1e-6 * np.maximum(1.0, np.abs(pomdp.R[a])))
        if bad.size:
            s = int(bad[0])
            raise ModelError(
                f"R[{pomdp.actions[a]!r}, {pomdp.states[s]!r}] = {pomdp.R[a, s]:.6g} is not the expectation "
                f"of R_detail under T and O ({exp[s]:.6g}); a .pomdp file cannot hold both"
            )


def _detail_lines(out: list[str], an: str, rd: object, ob: object, S: list[str], Z: list[str]) -> None:
    """``R: a : s : s' : o v`` lines for one action's ``R_detail``.

    Where the values for ``(s, s')`` are equal and cover exactly the observations
    ``s'`` can produce, one ``R: a : s : s' : * v`` line says it (it reads back the same).
    """
    coo = rd.tocoo()  # type: ignore[attr-defined]
    n_obs = len(Z)
    s, s2, o, v = coo.row, coo.col // n_obs, coo.col % n_obs, coo.data
    if v.size == 0:
        return
    order = np.lexsort((o, s2, s))
    s, s2, o, v = s[order], s2[order], o[order], v[order]
    key = s.astype(np.int64) * len(S) + s2
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    counts = np.diff(np.r_[starts, key.size])
    in_support = np.asarray(ob[s2, o]).ravel() > 0  # type: ignore[index]
    all_in = np.minimum.reduceat(in_support.astype(np.int64), starts) == 1
    equal = np.minimum.reduceat(v, starts) == np.maximum.reduceat(v, starts)
    whole = all_in & equal & (counts == np.diff(ob.indptr)[s2[starts]])  # type: ignore[attr-defined]
    fmt = format_number
    for g, (lo, n) in enumerate(zip(starts.tolist(), counts.tolist(), strict=True)):
        sn, s2n = S[s[lo]], S[s2[lo]]
        if whole[g]:
            out.append(f"R: {an} : {sn} : {s2n} : * {fmt(v[lo])}\n")
        else:
            out.extend(f"R: {an} : {sn} : {s2n} : {Z[o[k]]} {fmt(v[k])}\n" for k in range(lo, lo + n))


def format_pomdp(pomdp: POMDP) -> str:
    """The model as ``.pomdp`` text (see the module docstring for the form).

    Args:
        pomdp: the model.

    Returns:
        The file's text.

    Raises:
        ModelError: if the model has ``R_detail`` whose expectation is not ``R``.
    """
    if pomdp.R_detail is not None:
        _check_detail(pomdp)
    kinds = (("state", pomdp.states), ("action", pomdp.actions), ("observation", pomdp.observations))
    out: list[str] = [
        "# Written by Comity (planner.io.pomdp_writer): "
        f"{pomdp.n_states} states, {pomdp.n_actions} actions, {pomdp.n_observations} observations.\n"
    ]
    written: dict[str, list[str]] = {}
    decl: dict[str, str] = {}
    for kind, names in kinds:
        if _is_count_form(names):
            written[kind] = list(names)
            decl[kind] = str(len(names))
            continue
        w = sanitize_names(names, kind)
        written[kind] = w
        decl[kind] = _wrap(w)
        renamed = [(k, w[k], n) for k, n in enumerate(names) if w[k] != n]
        if renamed:
            out.append(f"# Original {kind} names (the format's identifiers cannot hold them):\n")
            out.extend(f"# {NAME_COMMENT} {kind} {k} {wn} {json.dumps(n)}\n" for k, wn, n in renamed)
    S, Z = written["state"], written["observation"]
    out.append(f"discount: {format_number(pomdp.discount)}\nvalues: reward\n")
    out.append(f"states: {decl['state']}\nactions: {decl['action']}\nobservations: {decl['observation']}\n")
    b = [format_number(v) for v in pomdp.initial.tolist()]
    out.append(f"\nstart:\n{_wrap(b)}\n\n")
    for a, an in enumerate(written["action"]):
        _matrix_lines(out, "T", an, pomdp.T[a], S, S)
    out.append("\n")
    for a, an in enumerate(written["action"]):
        _matrix_lines(out, "O", an, pomdp.O[a], S, Z)
    out.append("\n")
    fmt = format_number
    for a, an in enumerate(written["action"]):
        if pomdp.R_detail is not None:
            _detail_lines(out, an, pomdp.R_detail[a], pomdp.O[a], S, Z)
            continue
        row = pomdp.R[a]
        vals, counts = np.unique(row, return_counts=True)
        common = float(vals[np.argmax(counts)])
        base = 0.0
        if common != 0.0 and counts.max() > 1:
            out.append(f"R: {an} : * : * : * {fmt(common)}\n")
            base = common
        idx = np.flatnonzero(row != base)
        out.extend(f"R: {an} : {S[s]} : * : * {fmt(v)}\n" for s, v in zip(idx.tolist(), row[idx].tolist(), strict=True))
    return "".join(out)


def write_pomdp(pomdp: POMDP, path: str | os.PathLike[str]) -> None:
    """Write the model to ``path`` as ``.pomdp`` text (UTF-8).

    Args:
        pomdp: the model.
        path: the file to create or replace.

    Raises:
        ModelError: if the model has ``R_detail`` whose expectation is not ``R``.
        OSError: if the file cannot be written.
    """
    text = format_pomdp(pomdp)
    with open(os.fspath(path), "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
