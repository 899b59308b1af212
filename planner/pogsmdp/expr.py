"""The small, safe expression language of POGSMDP conditions and values.

Conditions such as ``door == open and npc == outside`` are parsed once into a
tree of frozen nodes, bound to the model's variables, and evaluated on whole
arrays of states at once (one numpy operation per node). Nothing is ever passed
to ``eval``.

Grammar (lowest precedence first)::

    expr    := or
    or      := and ("or" and)*
    and     := not ("and" not)*
    not     := "not" not | compare
    compare := sum (("==" | "!=" | "<" | "<=" | ">" | ">=") sum | "in" "[" names "]")?
    sum     := product (("+" | "-") product)*
    product := unary (("*" | "/") unary)*
    unary   := "-" unary | atom
    atom    := NUMBER | NAME | "true" | "false" | "(" expr ")"
             | ("any" | "all" | "count") "(" INDEX ":" expr ")"

* ``NAME`` is a state variable, a value of the variable it is compared with,
  or (only where the caller allows it) a parameter, which is a number.
* ``var == value`` / ``var != value`` / ``var in [a, b]`` test a variable's value;
  ``<``, ``<=``, ``>``, ``>=`` compare values in their declared order (or as
  numbers when both sides are numbers). ``var == other_var`` compares value names.
* A variable whose values are all numerals (``range: [0, 5]``) can be used as a number.
* ``any(i: body)``, ``all(i: body)`` and ``count(i: body)`` expand the body once per
  value of the index ``i`` (declared by the model), replacing ``{i}`` inside names:
  ``count(i: status_{i} == waiting) >= 2``.

A boolean used as a number is 0 or 1.

Limits (expressions come from scenario files a stranger may hand in; each breach is
an :class:`ExprError`, found in bounded time): at most :data:`MAX_EXPR_CHARS`
characters, :data:`MAX_EXPR_DEPTH` levels of nesting (brackets, ``not``, unary
minus, quantifiers), :data:`MAX_ARITH_OPS` arithmetic operators, and numbers of
at most :data:`MAX_NUMBER_CHARS` characters that are finite. A division whose
divisor is zero for some value of the variables it reads (or a constant zero) is
refused when the expression is bound, and
:func:`parse_number` refuses a result that is not a finite number.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

#: What the parser builds before binding: ``(kind, *parts)`` tuples nested.
RawTree = tuple[Any, ...]

__all__ = [
    "MAX_ARITH_OPS",
    "MAX_EXPR_CHARS",
    "MAX_EXPR_DEPTH",
    "MAX_NUMBER_CHARS",
    "And",
    "Compare",
    "Const",
    "Expr",
    "ExprError",
    "In",
    "Not",
    "Num",
    "Or",
    "VarValue",
    "Arith",
    "bind",
    "evaluate",
    "evaluate_number",
    "parse",
    "parse_condition",
    "parse_number",
    "variables_of",
]


class ExprError(ValueError):
    """An expression is malformed or names something unknown.

    Attributes:
        message: what is wrong.
        position: 0-based character offset into the expression text, or ``-1``.
    """

    def __init__(self, message: str, position: int = -1) -> None:
        self.message = message
        self.position = position
        super().__init__(message if position < 0 else f"{message} (at character {position + 1})")


#: Longest expression text accepted.
MAX_EXPR_CHARS: Final = 2000
#: Deepest nesting of brackets, ``not``, unary minus and quantifiers.
MAX_EXPR_DEPTH: Final = 40
#: Most arithmetic operators in one expression (each nests the tree one level).
MAX_ARITH_OPS: Final = 200
#: Longest number literal, in characters.
MAX_NUMBER_CHARS: Final = 40
#: Most states a divisor is checked on for zero (larger ones are checked when evaluated).
_DIVISOR_STATES: Final = 100_000

# ----------------------------------------------------------------------------- tokens
_TOKEN = re.compile(
    r"\s*(?:(?P<num>\d+(?:\.\d*)?(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)"
    r"|(?P<name>[A-Za-z_{][A-Za-z0-9_{}\-]*(?<!-))"
    r"|(?P<op>==|!=|<=|>=|<|>|\(|\)|\[|\]|,|:|\+|-|\*|/))"
)
_KEYWORDS = {"and", "or", "not", "in", "true", "false", "any", "all", "count"}


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    out: list[tuple[str, str, int]] = []
    pos = 0
    n = len(text)
    while pos < n:
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if not m or m.end() == pos:
            start = pos + (len(text[pos:]) - len(text[pos:].lstrip()))
            raise ExprError(f"unexpected character {text[start]!r} in {text!r}", start)
        kind = m.lastgroup or "op"
        start = m.start(kind)
        if kind == "num" and len(m.group(kind)) > MAX_NUMBER_CHARS:
            raise ExprError(f"a number of {len(m.group(kind))} characters (at most {MAX_NUMBER_CHARS})", start)
        out.append((kind, m.group(kind), start))
        pos = m.end()
    out.append(("end", "", n))
    return out


# ----------------------------------------------------------------------------- raw tree
# Raw nodes are plain tuples: ("num", float) ("name", str) ("bool", b) ("not", x)
# ("and", [xs]) ("or", [xs]) ("cmp", op, l, r) ("in", x, [names]) ("arith", op, l, r)
# ("neg", x) ("quant", kind, index, body); each carries its text position last.


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _tokenize(text)
        self.i = 0
        self.depth = 0
        self.ops = 0

    def operator(self, pos: int) -> None:
        self.ops += 1
        if self.ops > MAX_ARITH_OPS:
            raise ExprError(f"more than {MAX_ARITH_OPS} arithmetic operators", pos)

    def deeper(self, pos: int) -> None:
        self.depth += 1
        if self.depth > MAX_EXPR_DEPTH:
            raise ExprError(f"nested more than {MAX_EXPR_DEPTH} levels deep", pos)

    def peek(self) -> tuple[str, str, int]:
        return self.toks[self.i]

    def take(self) -> tuple[str, str, int]:
        t = self.toks[self.i]
        self.i += 1
        return t

    def accept(self, value: str) -> bool:
        k, v, _ = self.peek()
        if k in ("op", "name") and v == value:
            self.i += 1
            return True
        return False

    def expect(self, value: str) -> None:
        k, v, p = self.peek()
        if not self.accept(value):
            got = "end of expression" if k == "end" else repr(v)
            raise ExprError(f"expected {value!r}, got {got} in {self.text!r}", p)

    def parse(self) -> RawTree:
        if self.peek()[0] == "end":
            raise ExprError("empty expression", 0)
        node = self.or_()
        k, v, p = self.peek()
        if k != "end":
            raise ExprError(f"unexpected {v!r} in {self.text!r}", p)
        return node

    def or_(self) -> RawTree:
        p = self.peek()[2]
        items = [self.and_()]
        while self.accept("or"):
            items.append(self.and_())
        return items[0] if len(items) == 1 else ("or", items, p)

    def and_(self) -> RawTree:
        p = self.peek()[2]
        items = [self.not_()]
        while self.accept("and"):
            items.append(self.not_())
        return items[0] if len(items) == 1 else ("and", items, p)

    def not_(self) -> RawTree:
        p = self.peek()[2]
        if self.accept("not"):
            self.deeper(p)
            node = ("not", self.not_(), p)
            self.depth -= 1
            return node
        return self.compare()

    def compare(self) -> RawTree:
        p = self.peek()[2]
        left = self.sum_()
        k, v, _ = self.peek()
        if k == "op" and v in ("==", "!=", "<", "<=", ">", ">="):
            self.take()
            return ("cmp", v, left, self.sum_(), p)
        if k == "name" and v == "in":
            self.take()
            self.expect("[")
            names: list[tuple[str, int]] = []
            while True:
                k2, v2, p2 = self.take()
                if k2 not in ("name", "num") or v2 in _KEYWORDS:
                    raise ExprError(f"expected a value name in the list, got {v2!r}", p2)
                names.append((v2, p2))
                if self.accept("]"):
                    break
                self.expect(",")
            return ("in", left, names, p)
        return left

    def sum_(self) -> RawTree:
        p = self.peek()[2]
        node = self.product()
        while True:
            k, v, _ = self.peek()
            if k == "op" and v in ("+", "-"):
                self.operator(self.take()[2])
                node = ("arith", v, node, self.product(), p)
            else:
                return node

    def product(self) -> RawTree:
        p = self.peek()[2]
        node = self.unary()
        while True:
            k, v, _ = self.peek()
            if k == "op" and v in ("*", "/"):
                self.operator(self.take()[2])
                node = ("arith", v, node, self.unary(), p)
            else:
                return node

    def unary(self) -> RawTree:
        p = self.peek()[2]
        if self.accept("-"):
            self.deeper(p)
            node = ("neg", self.unary(), p)
            self.depth -= 1
            return node
        return self.atom()

    def atom(self) -> RawTree:
        k, v, p = self.take()
        if k == "num":
            value = float(v)
            if not math.isfinite(value):
                raise ExprError(f"the number {v[:20]}... is too large", p)
            return ("num", value, p)
        if k == "op" and v == "(":
            self.deeper(p)
            node = self.or_()
            self.expect(")")
            self.depth -= 1
            return node
        if k == "name":
            if v in ("true", "false"):
                return ("bool", v == "true", p)
            if v in ("any", "all", "count") and self.peek()[1] == "(":
                self.take()
                k2, idx, p2 = self.take()
                if k2 != "name" or idx in _KEYWORDS:
                    raise ExprError(f"expected an index name after {v}(, got {idx!r}", p2)
                self.expect(":")
                self.deeper(p)
                body = self.or_()
                self.expect(")")
                self.depth -= 1
                return ("quant", v, idx, body, p)
            if v in _KEYWORDS:
                raise ExprError(f"unexpected keyword {v!r} in {self.text!r}", p)
            return ("name", v, p)
        got = "end of expression" if k == "end" else repr(v)
        raise ExprError(f"expected a name, number or '(' but got {got} in {self.text!r}", p)


def parse(text: str) -> RawTree:
    """Parse expression text into a raw (unbound) tree.

    Args:
        text: the expression.

    Returns:
        The raw tree (nested tuples); pass it to :func:`bind`.

    Raises:
        ExprError: if the text is not a well-formed expression.
    """
    if not isinstance(text, str):
        raise ExprError(f"expected an expression as text, got {text!r}")
    if len(text) > MAX_EXPR_CHARS:
        raise ExprError(f"the expression has {len(text)} characters (at most {MAX_EXPR_CHARS})")
    try:
        return _Parser(text).parse()
    except RecursionError:
        raise ExprError(f"nested more than {MAX_EXPR_DEPTH} levels deep") from None


# ----------------------------------------------------------------------------- bound nodes
@dataclass(frozen=True, slots=True)
class Const:
    """A constant: a boolean or a number."""

    value: float | bool


@dataclass(frozen=True, slots=True)
class VarValue:
    """The value of variable number ``var`` (its index; or its number if ``numbers``)."""

    var: int
    name: str
    numbers: tuple[float, ...] | None = None


@dataclass(frozen=True, slots=True)
class Num:
    """A boolean sub-expression used as a number (0 or 1)."""

    arg: Expr


@dataclass(frozen=True, slots=True)
class Arith:
    """``left op right`` on numbers."""

    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True, slots=True)
class Compare:
    """``left op right``: on value indices of one variable, or on numbers."""

    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True, slots=True)
class In:
    """Whether variable ``var`` holds one of the value indices ``values``."""

    var: int
    values: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Not:
    """Logical negation."""

    arg: Expr


@dataclass(frozen=True, slots=True)
class And:
    """Conjunction."""

    args: tuple[Expr, ...]


@dataclass(frozen=True, slots=True)
class Or:
    """Disjunction."""

    args: tuple[Expr, ...]


@dataclass(frozen=True, slots=True)
class _Table:
    """``table[v1, v2]`` — the comparison of two variables' values by name."""

    var1: int
    var2: int
    table: tuple[tuple[bool, ...], ...]


Expr = Const | VarValue | Num | Arith | Compare | In | Not | And | Or | _Table


# ----------------------------------------------------------------------------- binding
@dataclass(frozen=True, slots=True)
class _Env:
    names: Mapping[str, int]
    values: Sequence[Sequence[str]]
    numbers: Sequence[tuple[float, ...] | None]
    params: Mapping[str, float]
    indices: Mapping[str, Sequence[str]]


def _subst(raw: RawTree, index: str, value: str) -> RawTree:
    tag = raw[0]
    if tag == "name":
        return ("name", raw[1].replace("{" + index + "}", value), raw[2])
    if tag in ("num", "bool"):
        return raw
    if tag in ("not", "neg"):
        return (tag, _subst(raw[1], index, value), raw[2])
    if tag in ("and", "or"):
        return (tag, [_subst(x, index, value) for x in raw[1]], raw[2])
    if tag in ("cmp", "arith"):
        return (tag, raw[1], _subst(raw[2], index, value), _subst(raw[3], index, value), raw[4])
    if tag == "in":
        names = [(n.replace("{" + index + "}", value), p) for n, p in raw[2]]
        return (tag, _subst(raw[1], index, value), names, raw[3])
    if tag == "quant":
        if raw[2] == index:
            return raw
        return (tag, raw[1], raw[2], _subst(raw[3], index, value), raw[4])
    raise AssertionError(tag)  # pragma: no cover


def _kind(node: Expr) -> str:
    if isinstance(node, VarValue):
        return "num" if node.numbers is not None else "var"
    if isinstance(node, Const):
        return "bool" if isinstance(node.value, bool) else "num"
    if isinstance(node, Arith):
        return "num"
    return "bool"


def _as_bool(node: Expr, pos: int) -> Expr:
    k = _kind(node)
    if k == "bool":
        return node
    raise ExprError("expected a condition (true/false) here, got a value", pos)


def _as_num(node: Expr, pos: int) -> Expr:
    k = _kind(node)
    if k == "num":
        return node
    if k == "bool":
        return Num(node)
    assert isinstance(node, VarValue)
    raise ExprError(f"variable {node.name!r} has non-numeric values; compare it with a value instead", pos)


def _bind(raw: RawTree, env: _Env) -> Expr:
    tag, pos = raw[0], raw[-1]
    if tag == "num":
        return Const(float(raw[1]))
    if tag == "bool":
        return Const(bool(raw[1]))
    if tag == "name":
        name = raw[1]
        if "{" in name or "}" in name:
            raise ExprError(f"name {name!r} uses an index outside any(i: ...), all(i: ...) or count(i: ...)", pos)
        if name in env.names:
            v = env.names[name]
            return VarValue(v, name, env.numbers[v])
        if name in env.params:
            return Const(float(env.params[name]))
        raise ExprError(f"unknown name {name!r} (not a variable{' or parameter' if env.params else ''})", pos)
    if tag == "not":
        return Not(_as_bool(_bind(raw[1], env), pos))
    if tag in ("and", "or"):
        args = tuple(_as_bool(_bind(x, env), x[-1]) for x in raw[1])
        return And(args) if tag == "and" else Or(args)
    if tag == "neg":
        return Arith("-", Const(0.0), _as_num(_bind(raw[1], env), pos))
    if tag == "arith":
        node = Arith(raw[1], _as_num(_bind(raw[2], env), pos), _as_num(_bind(raw[3], env), pos))
        if node.op == "/":
            _check_divisor(node.right, env, raw[3][-1])
        return node
    if tag == "quant":
        kind, index, body = raw[1], raw[2], raw[3]
        if index not in env.indices:
            known = ", ".join(env.indices) or "none declared"
            raise ExprError(f"unknown index {index!r} in {kind}({index}: ...) (indices: {known})", pos)
        parts = [_bind(_subst(body, index, str(val)), env) for val in env.indices[index]]
        if kind == "count":
            nums = [_as_num(p, pos) for p in parts]
            out: Expr = Const(0.0)
            for p in nums:
                out = p if out == Const(0.0) else Arith("+", out, p)
            return out
        bools = tuple(_as_bool(p, pos) for p in parts)
        if not bools:
            return Const(kind == "all")
        return And(bools) if kind == "all" else Or(bools)
    if tag == "in":
        left = raw[1]
        if left[0] != "name" or left[1] not in env.names:
            raise ExprError("'in' needs a variable on its left", pos)
        v = env.names[left[1]]
        idx = []
        for n, p in raw[2]:
            vals = env.values[v]
            if n not in vals:
                raise ExprError(f"{n!r} is not a value of {left[1]!r} (values: {', '.join(vals)})", p)
            idx.append(list(vals).index(n))
        return In(v, tuple(idx))
    if tag == "cmp":
        op, lraw, rraw = raw[1], raw[2], raw[3]
        left = _bind_side(lraw, rraw, env)
        right = _bind_side(rraw, lraw, env)
        lk, rk = _kind(left), _kind(right)
        if isinstance(left, VarValue) and isinstance(right, VarValue) and left.var != right.var:
            if op in ("==", "!="):
                va, vb = env.values[left.var], env.values[right.var]
                tab = tuple(tuple((a == b) == (op == "==") for b in vb) for a in va)
                return _Table(left.var, right.var, tab)
            if lk == "num" and rk == "num":
                return Compare(op, left, right)
            raise ExprError(f"cannot order-compare variables {left.name!r} and {right.name!r}", pos)
        if isinstance(left, VarValue) and isinstance(right, Const) and lk == "var":
            return Compare(op, left, right)
        if isinstance(right, VarValue) and isinstance(left, Const) and rk == "var":
            return Compare(op, left, right)
        if lk == "bool" and rk == "bool" and op in ("==", "!="):
            return Compare(op, Num(left), Num(right))
        return Compare(op, _as_num(left, lraw[-1]), _as_num(right, rraw[-1]))
    raise AssertionError(tag)  # pragma: no cover


def _check_divisor(divisor: Expr, env: _Env, pos: int) -> None:
    """Refuse a divisor that is zero for some value of the variables it reads (or always)."""
    reads = sorted(variables_of(divisor))
    sizes = [len(env.values[v]) for v in reads]
    if math.prod(sizes) > _DIVISOR_STATES:
        return
    width = max(reads, default=-1) + 1
    combos = list(itertools.product(*(range(n) for n in sizes)))
    states = np.zeros((len(combos), width), dtype=np.int64)
    for row, combo in enumerate(combos):
        for v, value in zip(reads, combo, strict=True):
            states[row, v] = value
    values = evaluate_number(divisor, states)
    zero = np.flatnonzero(values == 0)
    if zero.size:
        when = ", ".join(f"{env.values[v][i]!s}" for v, i in zip(reads, combos[int(zero[0])], strict=True))
        names = [n for n, i in env.names.items() if i in reads]
        where = f" when {', '.join(names)} = {when}" if reads else ""
        raise ExprError(f"division by zero{where}", pos)


def _bind_side(raw: RawTree, other: RawTree, env: _Env) -> Expr:
    """Bind one side of a comparison; a bare name may be a value of the other side's variable."""
    if raw[0] in ("name", "num") and other[0] == "name" and other[1] in env.names:
        name = raw[1] if raw[0] == "name" else _numeral(raw[1])
        if not (raw[0] == "name" and name in env.names):
            v = env.names[other[1]]
            vals = list(env.values[v])
            if name in vals:
                # a value index of the other side's variable, as an index constant
                i = vals.index(name)
                nums = env.numbers[v]
                return Const(float(i)) if nums is None else Const(float(nums[i]))
            if env.numbers[v] is None:
                if raw[0] == "name" and name in env.params:
                    raise ExprError(f"parameter {name!r} compared with non-numeric variable {other[1]!r}", raw[-1])
                raise ExprError(f"{name!r} is not a value of {other[1]!r} (values: {', '.join(vals)})", raw[-1])
    return _bind(raw, env)


def _numeral(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(x)


def bind(
    raw: RawTree,
    variables: Mapping[str, Sequence[str]],
    *,
    params: Mapping[str, float] | None = None,
    indices: Mapping[str, Sequence[str]] | None = None,
) -> Expr:
    """Resolve names in a raw tree against variables (in their order), parameters and indices.

    Args:
        raw: a tree from :func:`parse`.
        variables: variable name -> its value names, in the model's variable order.
        params: numeric parameters a name may refer to.
        indices: index name -> the values ``any``/``all``/``count`` range over.

    Returns:
        The bound expression.

    Raises:
        ExprError: if a name is unknown, a value does not belong to its variable, a
            condition and a number are mixed up, or a divisor can be zero.
    """
    names = {n: i for i, n in enumerate(variables)}
    values = [tuple(v) for v in variables.values()]
    numbers: list[tuple[float, ...] | None] = []
    for vals in values:
        try:
            numbers.append(tuple(float(v) for v in vals))
        except ValueError:
            numbers.append(None)
    env = _Env(names, values, numbers, dict(params or {}), dict(indices or {}))
    try:
        return _bind(raw, env)
    except RecursionError:
        raise ExprError(f"the expression is too long to bind (at most {MAX_EXPR_DEPTH} levels)") from None


def parse_condition(
    text: str | bool,
    variables: Mapping[str, Sequence[str]],
    *,
    params: Mapping[str, float] | None = None,
    indices: Mapping[str, Sequence[str]] | None = None,
) -> Expr:
    """Parse and bind a condition (``true``/``false`` YAML booleans are accepted as such).

    Raises:
        ExprError: if the text is malformed, names something unknown, or is a number.
    """
    if isinstance(text, bool):
        return Const(text)
    raw = parse(text)
    return _as_bool(bind(raw, variables, params=params, indices=indices), 0)


def parse_number(text: str, params: Mapping[str, float]) -> float:
    """Evaluate an arithmetic expression over parameters (``1 - noise``) to a number.

    Raises:
        ExprError: if it is malformed, names an unknown parameter, is not a number, or
            is not finite (an overflow).
    """
    node = bind(parse(text), {}, params=params)
    if _kind(node) != "num":
        raise ExprError(f"expected a number, got a condition in {text!r}")
    value = float(evaluate_number(node, np.zeros((1, 0), dtype=np.int64))[0])
    if not math.isfinite(value):
        raise ExprError(f"{text!r} is not a finite number ({value})")
    return value


def variables_of(expr: Expr) -> frozenset[int]:
    """Indices of the variables an expression reads."""
    if isinstance(expr, VarValue | In):
        return frozenset({expr.var})
    if isinstance(expr, _Table):
        return frozenset({expr.var1, expr.var2})
    if isinstance(expr, Not | Num):
        return variables_of(expr.arg)
    if isinstance(expr, And | Or):
        out: frozenset[int] = frozenset()
        for a in expr.args:
            out |= variables_of(a)
        return out
    if isinstance(expr, Arith | Compare):
        return variables_of(expr.left) | variables_of(expr.right)
    return frozenset()


# ----------------------------------------------------------------------------- evaluation
_CMP = {
    "==": np.equal,
    "!=": np.not_equal,
    "<": np.less,
    "<=": np.less_equal,
    ">": np.greater,
    ">=": np.greater_equal,
}


def evaluate(expr: Expr, states: np.ndarray) -> np.ndarray:
    """Evaluate a condition on many states.

    Args:
        expr: a bound condition.
        states: ``(N, V)`` integer array, column ``v`` the value index of variable ``v``.

    Returns:
        A boolean array of shape ``(N,)``.
    """
    n = states.shape[0]
    if isinstance(expr, Const):
        return np.full(n, bool(expr.value))
    if isinstance(expr, In):
        return np.isin(states[:, expr.var], np.asarray(expr.values))
    if isinstance(expr, Not):
        return ~evaluate(expr.arg, states)
    if isinstance(expr, And):
        out = evaluate(expr.args[0], states)
        for a in expr.args[1:]:
            out = out & evaluate(a, states)
        return out
    if isinstance(expr, Or):
        out = evaluate(expr.args[0], states)
        for a in expr.args[1:]:
            out = out | evaluate(a, states)
        return out
    if isinstance(expr, _Table):
        tab = np.asarray(expr.table, dtype=bool)
        return tab[states[:, expr.var1], states[:, expr.var2]]
    if isinstance(expr, Compare):
        left = _operand(expr.left, states)
        right = _operand(expr.right, states)
        out = _CMP[expr.op](left, right)
        return out if isinstance(out, np.ndarray) else np.full(n, bool(out))
    raise TypeError(f"not a condition: {expr!r}")  # pragma: no cover


def _operand(expr: Expr, states: np.ndarray) -> np.ndarray | float:
    if isinstance(expr, VarValue) and expr.numbers is None:
        return states[:, expr.var]
    if isinstance(expr, Const):
        return float(expr.value)  # broadcasts
    return evaluate_number(expr, states)


def evaluate_number(expr: Expr, states: np.ndarray) -> np.ndarray:
    """Evaluate a numeric expression on many states (shape ``(N,)`` floats).

    Division by zero gives ``inf`` or ``nan`` as numpy does; callers check.
    """
    n = states.shape[0]
    if isinstance(expr, Const):
        return np.full(n, float(expr.value))
    if isinstance(expr, VarValue):
        if expr.numbers is None:
            raise TypeError(f"variable {expr.name} is not numeric")  # pragma: no cover
        return np.asarray(expr.numbers, dtype=np.float64)[states[:, expr.var]]
    if isinstance(expr, Num):
        return evaluate(expr.arg, states).astype(np.float64)
    if isinstance(expr, Arith):
        a = evaluate_number(expr.left, states)
        b = evaluate_number(expr.right, states)
        with np.errstate(divide="ignore", invalid="ignore"):
            return {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[expr.op](a, b)
    raise TypeError(f"not a number: {expr!r}")  # pragma: no cover
