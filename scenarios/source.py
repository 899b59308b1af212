"""Read YAML while remembering where every value came from.

:func:`read_yaml` parses a file into plain Python data (dicts, lists, str, int,
float, bool, None) and keeps, for every path into that data, the line and column
where it was written, so any later check can raise a :class:`ScenarioError` that
names file, line, column and field.

Limits (a scenario is data a stranger may hand in; each breach is a located
:class:`ScenarioError`, bounded in time and memory): at most :data:`MAX_SOURCE_BYTES`
of text, :data:`MAX_DEPTH` levels of nesting, :data:`MAX_NODES` values after alias
expansion (so nested aliases, the "billion laughs", stop early), no alias that
contains itself, and numbers of at most :data:`MAX_NUMBER_CHARS` characters.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import yaml

from scenarios.errors import ScenarioError

__all__ = ["MAX_DEPTH", "MAX_NODES", "MAX_NUMBER_CHARS", "MAX_SOURCE_BYTES", "YamlDoc", "parse_yaml", "read_yaml"]

PathT = tuple[str | int, ...]

#: Largest scenario text accepted, in bytes.
MAX_SOURCE_BYTES: Final = 1_000_000
#: Deepest nesting of mappings and lists.
MAX_DEPTH: Final = 64
#: Most values in the document once every alias is expanded.
MAX_NODES: Final = 100_000
#: Longest number (digits, sign, point, exponent) in characters.
MAX_NUMBER_CHARS: Final = 64


@dataclass
class YamlDoc:
    """Parsed YAML plus source positions.

    Attributes:
        file: the file name used in errors.
        data: the plain Python data.
        marks: ``path -> (line, column)`` (1-based) of each node, keys included.
    """

    file: str
    data: Any
    marks: dict[PathT, tuple[int, int]] = field(default_factory=dict)

    def where(self, path: PathT) -> tuple[int, int]:
        """Line and column of ``path``, or of its nearest ancestor that has a mark."""
        p = tuple(path)
        while p:
            if p in self.marks:
                return self.marks[p]
            p = p[:-1]
        return self.marks.get((), (1, 1))

    def error(self, path: PathT, message: str) -> ScenarioError:
        """Build (not raise) a :class:`ScenarioError` located at ``path``."""
        line, col = self.where(path)
        return ScenarioError(self.file, line, col, dotted(path), message)


def dotted(path: PathT) -> str:
    """``("events", "door", "after")`` -> ``"events.door.after"``; list items as ``[i]``."""
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


_SCALARS = yaml.SafeLoader("")


class _Budget:
    """What is left of the node budget while converting one document."""

    def __init__(self) -> None:
        self.nodes = 0


def _where(node: yaml.Node) -> tuple[int, int]:
    return node.start_mark.line + 1, node.start_mark.column + 1


def _convert(
    node: yaml.Node,
    path: PathT,
    marks: dict,
    file: str,
    budget: _Budget | None = None,
    stack: tuple[int, ...] = (),
) -> Any:
    budget = budget if budget is not None else _Budget()
    budget.nodes += 1
    if budget.nodes > MAX_NODES:
        raise ScenarioError(
            file, *_where(node), dotted(path), f"the document expands to more than {MAX_NODES} values (nested aliases?)"
        )
    if len(path) > MAX_DEPTH:
        raise ScenarioError(file, *_where(node), dotted(path), f"nested more than {MAX_DEPTH} levels deep")
    if id(node) in stack:
        raise ScenarioError(file, *_where(node), dotted(path), "an alias refers to a value that contains it")
    if path not in marks:  # an alias's later uses keep their own first mark
        marks[path] = _where(node)
    inner = (*stack, id(node))
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise ScenarioError(file, *_where(knode), dotted(path), "mapping keys must be plain names")
            key = knode.value
            if key in out:
                raise ScenarioError(file, *_where(knode), dotted(path + (key,)), f"key {key!r} appears twice")
            out[key] = _convert(vnode, path + (key,), marks, file, budget, inner)
            marks[path + (key,)] = _where(knode)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(v, path + (i,), marks, file, budget, inner) for i, v in enumerate(node.value)]
    # scalar: let the safe constructor resolve its type (int, float, bool, null, str)
    if node.tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float") and len(str(node.value)) > MAX_NUMBER_CHARS:
        raise ScenarioError(
            file,
            *_where(node),
            dotted(path),
            f"a number of {len(str(node.value))} characters (at most {MAX_NUMBER_CHARS})",
        )
    try:
        return _SCALARS.construct_object(node, deep=True)  # type: ignore[arg-type]
    except (ValueError, OverflowError, yaml.YAMLError) as exc:
        raise ScenarioError(file, *_where(node), dotted(path), f"bad value {str(node.value)[:40]!r}: {exc}") from None


def parse_yaml(text: str, file: str = "<string>") -> YamlDoc:
    """Parse YAML text.

    Raises:
        ScenarioError: on a YAML syntax error (with its line and column), a duplicate
            key, a document that holds more than one YAML document, or a breach of the
            limits above (size, depth, expanded values, self-containing alias, number
            length).
    """
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_SOURCE_BYTES:
        raise ScenarioError(file, 0, 0, "", f"the file is {size} bytes; a scenario may have at most {MAX_SOURCE_BYTES}")
    try:
        nodes = list(yaml.compose_all(text, Loader=yaml.SafeLoader))
    except RecursionError:
        raise ScenarioError(file, 0, 0, "", f"nested too deeply (at most {MAX_DEPTH} levels)") from None
    except yaml.MarkedYAMLError as e:
        m = e.problem_mark
        line, col = (m.line + 1, m.column + 1) if m is not None else (0, 0)
        raise ScenarioError(file, line, col, "", f"YAML syntax error: {e.problem}") from None
    except yaml.YAMLError as e:  # pragma: no cover - other YAML errors carry no mark
        raise ScenarioError(file, 0, 0, "", f"YAML error: {e}") from None
    if len(nodes) > 1:
        n = nodes[1]
        raise ScenarioError(file, n.start_mark.line + 1, 1, "", "a scenario file holds one YAML document")
    marks: dict[PathT, tuple[int, int]] = {}
    try:
        data = _convert(nodes[0], (), marks, file) if nodes else None
    except RecursionError:
        raise ScenarioError(file, 0, 0, "", f"nested too deeply (at most {MAX_DEPTH} levels)") from None
    return YamlDoc(file=file, data=data, marks=marks)


def read_yaml(path: str | Path) -> YamlDoc:
    """Read and parse a YAML file.

    Raises:
        ScenarioError: if the file cannot be read or decoded, or is not valid YAML.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(p), 0, 0, "", f"cannot read file: {e}") from None
    return parse_yaml(text, str(p))
