"""Parameters and indices: the two ways a scenario writes one thing many times.

* ``${expr}`` in any text of a scenario (outside ``parameters:``) is replaced by the
  value of an arithmetic expression over the parameters (``${noise}``,
  ``${1 - noise}``, ``${people}``). A text that is nothing but ``${...}`` becomes
  the value itself (a number, or a parameter's text such as ``"8 s"``); inside a
  longer text the value is spliced in.
* An index declared in ``model.indices`` (``i: "1..${people}"`` or ``i: [a, b]``)
  replicates every mapping entry whose key contains ``{i}`` once per value, with
  ``{i}`` replaced everywhere inside it, and every list item that has
  ``for_each: i``.

Both keep source positions: a replicated entry reports errors at the template's line.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from planner.pogsmdp.expr import ExprError, parse_number
from scenarios.source import YamlDoc

__all__ = ["expand_indices", "index_values", "substitute_parameters"]

PathT = tuple[str | int, ...]
_REF = re.compile(r"\$\{([^}]*)\}")
_RANGE = re.compile(r"^\s*(-?[0-9]+)\s*\.\.\s*(-?[0-9]+)\s*$")


def _value_text(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


def _evaluate(doc: YamlDoc, path: PathT, expr: str, params: Mapping[str, Any]) -> Any:
    name = expr.strip()
    if name in params:
        return params[name]
    numeric = {k: float(v) for k, v in params.items() if isinstance(v, int | float) and not isinstance(v, bool)}
    try:
        x = parse_number(expr, numeric)
    except ExprError as e:
        raise doc.error(path, f"in ${{{expr}}}: {e.message}") from None
    return int(x) if x.is_integer() else x


def substitute_parameters(
    doc: YamlDoc, params: Mapping[str, Any], *, skip: tuple[str, ...] = ("parameters",)
) -> YamlDoc:
    """Replace every ``${expr}`` in the document's text values.

    Args:
        doc: the parsed scenario.
        params: parameter name -> value (number or text).
        skip: top-level sections left as they are.

    Returns:
        A new document (same marks) with the values substituted.

    Raises:
        ScenarioError: if an expression is malformed or names an unknown parameter,
            located at the text that holds it.
    """

    def walk(node: Any, path: PathT) -> Any:
        if isinstance(node, dict):
            return {k: (v if len(path) == 0 and k in skip else walk(v, path + (k,))) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v, path + (i,)) for i, v in enumerate(node)]
        if isinstance(node, str) and "${" in node:
            m = _REF.fullmatch(node.strip())
            if m:
                return _evaluate(doc, path, m.group(1), params)
            if node.count("${") != len(_REF.findall(node)):
                raise doc.error(path, f"unclosed ${{ in {node!r}")
            return _REF.sub(lambda mm: _value_text(_evaluate(doc, path, mm.group(1), params)), node)
        return node

    return YamlDoc(file=doc.file, data=walk(doc.data, ()), marks=dict(doc.marks))


def index_values(doc: YamlDoc, raw: Any, path: PathT) -> list[str]:
    """The values of one index: a list, or ``"FIRST..LAST"`` (inclusive).

    Raises:
        ScenarioError: if it is neither, or the range is empty.
    """
    if isinstance(raw, list):
        return [str(v) for v in raw]
    if isinstance(raw, int) and not isinstance(raw, bool):
        raw = f"1..{raw}"
    if isinstance(raw, str):
        m = _RANGE.match(raw)
        if m:
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise doc.error(path, f"empty index range {raw!r}")
            return [str(i) for i in range(lo, hi + 1)]
    raise doc.error(path, f'expected a list of values or a range like "1..4", got {raw!r}')


def _replace(node: Any, index: str, value: str) -> Any:
    token = "{" + index + "}"
    if isinstance(node, dict):
        return {k.replace(token, value): _replace(v, index, value) for k, v in node.items()}
    if isinstance(node, list):
        return [_replace(v, index, value) for v in node]
    if isinstance(node, str):
        return node.replace(token, value)
    return node


def _copy_marks(
    old: Mapping[PathT, Any], new: dict[PathT, Any], src: PathT, dst: PathT, node: Any, index: str, value: str
) -> None:
    """Give ``dst`` and its sub-paths the marks of the template at ``src``."""
    if src in old:
        new[dst] = old[src]
    token = "{" + index + "}"
    if isinstance(node, dict):
        for k, v in node.items():
            _copy_marks(old, new, src + (k,), dst + (k.replace(token, value),), v, index, value)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _copy_marks(old, new, src + (i,), dst + (i,), v, index, value)


def expand_indices(doc: YamlDoc, indices: Mapping[str, list[str]], root: PathT = ("model",)) -> YamlDoc:
    """Replicate ``{i}`` entries and ``for_each: i`` items under ``root``.

    Args:
        doc: the document (parameters already substituted).
        indices: index name -> its values.
        root: the section to expand.

    Returns:
        A new document; replicated entries carry their template's marks.

    Raises:
        ScenarioError: if ``for_each`` names an unknown index, or a replicated key
            collides with another entry.
    """
    old = doc.marks
    marks: dict[PathT, Any] = dict(old)

    def walk(node: Any, src: PathT, dst: PathT) -> Any:
        if src in old:
            marks[dst] = old[src]
        if isinstance(node, dict):
            out: dict[str, Any] = {}
            for k, v in node.items():
                used = [ix for ix in indices if "{" + ix + "}" in k]
                if used:
                    ix = used[0]
                    for val in indices[ix]:
                        nk = k.replace("{" + ix + "}", val)
                        nv = _replace(v, ix, val)
                        if nk in out or nk in node:
                            raise doc.error(src + (k,), f"entry {nk!r} made from {k!r} already exists")
                        _copy_marks(old, marks, src + (k,), dst + (nk,), v, ix, val)
                        sub_old = {p: m for p, m in marks.items() if p[: len(dst) + 1] == dst + (nk,)}
                        out[nk] = walk_nested(nv, dst + (nk,), sub_old)
                else:
                    out[k] = walk(v, src + (k,), dst + (k,))
            return out
        if isinstance(node, list):
            items: list[Any] = []
            for i, v in enumerate(node):
                if isinstance(v, dict) and "for_each" in v:
                    ix = v["for_each"]
                    if not isinstance(ix, str) or ix not in indices:
                        known = ", ".join(indices) or "none declared in model.indices"
                        raise doc.error(src + (i, "for_each"), f"unknown index {ix!r} (indices: {known})")
                    body = {k: w for k, w in v.items() if k != "for_each"}
                    for val in indices[ix]:
                        j = len(items)
                        _copy_marks(old, marks, src + (i,), dst + (j,), body, ix, val)
                        sub_old = {p: m for p, m in marks.items() if p[: len(dst) + 1] == dst + (j,)}
                        items.append(walk_nested(_replace(body, ix, val), dst + (j,), sub_old))
                else:
                    j = len(items)
                    items.append(walk(v, src + (i,), dst + (j,)))
            return items
        return node

    def walk_nested(node: Any, path: PathT, sub_marks: Mapping[PathT, Any]) -> Any:
        nonlocal old
        saved = old
        old = {**saved, **sub_marks}
        try:
            return walk(node, path, path)
        finally:
            old = saved

    data = doc.data
    if not isinstance(data, dict):
        return doc
    node: Any = data
    for part in root:
        if not isinstance(node, dict) or part not in node:
            return doc
        node = node[part]
    expanded = walk(node, root, root)
    new_data = _set_in(data, root, expanded)
    return YamlDoc(file=doc.file, data=new_data, marks=marks)


def _set_in(data: Any, path: PathT, value: Any) -> Any:
    if not path:
        return value
    out = dict(data)
    out[path[0]] = _set_in(data[path[0]], path[1:], value)
    return out
