"""Tokens of Cassandra's ``.pomdp`` format, and where they are in the text.

The format is a stream of tokens; line breaks mean nothing to the grammar (a value
may sit on the line after its ``T:`` entry, a name list may spread over lines).
Tokens are:

* identifiers ``[A-Za-z][A-Za-z0-9_-]*`` (this reader also accepts ``=``, ``,`` and
  ``.`` inside an identifier, so that names such as ``door=open,npc=outside``
  read back; the writer never emits them);
* numbers ``[+-]?(digits[.digits] | .digits)([eE][+-]?digits)?`` — ``1.``, ``.5``,
  ``1e-3``, ``+1`` are all numbers;
* ``:`` and ``*``;
* any other single visible character, which the parser then reports as unexpected.

``#`` starts a comment that runs to the end of the line.

For speed the tokenizer returns bare strings (one ``re.findall`` over the whole
text); the position of a token is recomputed only when an error needs it
(:func:`locate`).
"""

from __future__ import annotations

import re

from planner.core.errors import ParseError

__all__ = [
    "KEYWORDS",
    "LEGAL_NAME",
    "NUMBER_START",
    "RESERVED",
    "SECTION_WORDS",
    "locate",
    "read_text",
    "tokenize",
]

_SKIP = r"(?:\s|\#[^\n]*)*+"
_IDENT = r"[A-Za-z][A-Za-z0-9_\-=,.]*"
_NUMBER = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
#: One token after any whitespace and comments; ``\Z`` makes the final match succeed
#: (as an empty token) so that the scanner never restarts inside a trailing comment.
_TOKEN_RE = re.compile(f"{_SKIP}({_IDENT}|{_NUMBER}|[:*]|[^\\s#]|\\Z)")

#: Names the strict grammar allows (pomdp-solve's lexer): a letter, then letters,
#: digits, ``_`` or ``-``.
LEGAL_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*\Z")

#: Words that start a preamble line, the start belief or a parameter line.
SECTION_WORDS = frozenset({"discount", "values", "states", "actions", "observations", "start", "T", "O", "R"})

#: All reserved words of the grammar; none of them can name a state, action or observation.
KEYWORDS = SECTION_WORDS | {"uniform", "identity", "reward", "cost", "include", "exclude", "reset"}
RESERVED = KEYWORDS

#: First characters of a number token.
NUMBER_START = frozenset("0123456789.+-")


def tokenize(text: str) -> list[str]:
    """Split ``.pomdp`` text into tokens.

    Args:
        text: the whole file.

    Returns:
        The tokens in order, ending with one empty string that marks the end of input.
    """
    toks = _TOKEN_RE.findall(text)
    while toks and toks[-1] == "":
        toks.pop()
    toks.append("")
    return toks


def locate(text: str, index: int) -> tuple[int, int]:
    """Line and column (both 1-based) of token number ``index`` of :func:`tokenize`.

    Args:
        text: the same text that was tokenized.
        index: a token index; an index past the end means the end of input.

    Returns:
        ``(line, column)``.
    """
    pos = len(text)
    for k, m in enumerate(_TOKEN_RE.finditer(text)):
        if k == index:
            pos = m.start(1)
            break
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return line, col


def read_text(path: str) -> str:
    """The contents of a model or policy file, decoded as UTF-8.

    Args:
        path: the file.

    Returns:
        Its text.

    Raises:
        ParseError: if the file cannot be read (line 1, column 1) or is not UTF-8
            (at the line and column of the first bad byte).
    """
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise ParseError(path, 1, 1, f"cannot read file: {e.strerror or e}") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        col = e.start - (raw.rfind(b"\n", 0, e.start) + 1) + 1
        raise ParseError(path, line, col, "the file is not UTF-8 text") from None
