"""Questionnaire screens: one Likert item at a time, pure state plus rendering.

:class:`Questionnaire` holds the items of an ``episode_end`` and the answers so far;
the curses app and ``--plain`` mode both drive it, and send one ``answer`` message
per item as it is confirmed.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Questionnaire", "render_item"]


@dataclass(slots=True)
class Questionnaire:
    """Progress through a list of Likert items.

    Attributes:
        items: the items (``item``, ``text``, ``min``, ``max``, optional ``labels``).
        index: the item on screen.
        selected: the value highlighted on the current item.
        answers: item -> confirmed value.
    """

    items: Sequence[Mapping[str, Any]]
    index: int = 0
    selected: int | None = None
    answers: dict[str, int] = field(default_factory=dict)
    typed: str = ""

    @property
    def done(self) -> bool:
        """Every item has an answer."""
        return self.index >= len(self.items)

    @property
    def current(self) -> Mapping[str, Any] | None:
        """The item on screen, or ``None`` when done."""
        return None if self.done else self.items[self.index]

    def _middle(self) -> int:
        item = self.items[self.index]
        return (int(item["min"]) + int(item["max"])) // 2

    def move(self, delta: int) -> None:
        """Move the highlight left or right, within the scale."""
        if self.done:
            return
        item = self.items[self.index]
        value = (self.selected if self.selected is not None else self._middle()) + delta
        self.selected = max(int(item["min"]), min(int(item["max"]), value))

    def choose(self, value: int) -> bool:
        """Highlight ``value`` if it is on the scale; ``False`` otherwise."""
        if self.done:
            return False
        item = self.items[self.index]
        if int(item["min"]) <= value <= int(item["max"]):
            self.selected = value
            return True
        return False

    def type_digit(self, digit: str) -> bool:
        """A digit key: extends the number being typed (``1`` then ``5`` is 15 on a 1..21
        scale) or, when that is off the scale, starts a new one. ``False`` if nothing fits."""
        if self.done or not digit.isdigit():
            return False
        for candidate in (self.typed + digit, digit):
            if self.choose(int(candidate)):
                self.typed = candidate
                return True
        self.typed = ""
        return False

    def confirm(self) -> tuple[str, int] | None:
        """Confirm the highlighted value and go to the next item.

        Returns:
            ``(item, value)`` to send, or ``None`` if nothing is highlighted (or done).
        """
        if self.done or self.selected is None:
            return None
        item = str(self.items[self.index]["item"])
        value = self.selected
        self.answers[item] = value
        self.index += 1
        self.selected = None
        self.typed = ""
        return item, value


def render_item(q: Questionnaire, width: int = 80, *, plain: bool = False) -> list[str]:
    """The screen for the current item: progress, the statement (wrapped to ``width``), the scale.

    Args:
        q: the questionnaire.
        width: columns available.
        plain: for the line-mode client, where a number is typed and Enter pressed
            (no arrow keys, no ``q`` key).
    """
    if q.done:
        thanks = "Thank you! Your answers were sent."
        return [thanks] if plain else [thanks, "", "Press q to quit."]
    item = q.items[q.index]
    lo, hi = int(item["min"]), int(item["max"])
    labels = list(item.get("labels") or [])
    if hi - lo < 11:
        scale = "  ".join(f"[{v}]" if v == q.selected else f" {v} " for v in range(lo, hi + 1))
    else:  # a long scale (NASA-TLX's 21 marks): a bar with the chosen mark
        bar = "".join("#" if q.selected is not None and v <= q.selected else "-" for v in range(lo, hi + 1))
        scale = f"{lo} {bar} {hi}   chosen: {q.selected if q.selected is not None else '-'}"
    lines = [
        f"Question {q.index + 1} of {len(q.items)}",
        "",
        *(textwrap.wrap(str(item["text"]), max(20, width - 1)) or [""]),
        "",
        scale,
    ]
    if len(labels) >= 2:
        lines.append(f"{lo} = {labels[0]}, {hi} = {labels[-1]}")
    if plain:
        lines += ["", f"Type a number from {lo} to {hi}, then Enter."]
    else:
        lines += ["", f"Press {lo}-{hi} (or left/right) to choose, Enter to confirm."]
    return lines
