"""Exceptions raised by the planner.

One tree, split by fault::

    PlannerError                   base of everything the planner raises on purpose
    ├── ModelError                 a POMDP (or POGSMDP) is not a valid model: a row that
    │                              does not sum to 1, a shape that does not match, a bad name
    ├── ParseError                 a ``.pomdp`` / ``.alpha`` / ``.policy`` file is malformed;
    │                              carries file, line, column and what was expected
    └── ZeroProbabilityObservation an observation that has zero probability under the
                                   belief and action it follows (the belief is kept)

    PlannerBug(AssertionError)     an internal invariant broke: our bug, never the user's

Every message names its inputs, so that the error alone tells what went wrong.
"""

from __future__ import annotations

__all__ = [
    "ModelError",
    "ParseError",
    "PlannerBug",
    "PlannerError",
    "ZeroProbabilityObservation",
]


class PlannerError(Exception):
    """Base class of the errors the planner raises for bad input or impossible requests."""


class ModelError(PlannerError):
    """A model is invalid: raised by :meth:`planner.core.pomdp.POMDP.validate` and the compilers."""


class ParseError(PlannerError):
    """A model or policy file is malformed.

    Attributes:
        file: the path (or ``"<string>"``) that was read.
        line: 1-based line of the problem.
        column: 1-based column of the problem.
        message: what was wrong or what was expected there.
    """

    def __init__(self, file: str, line: int, column: int, message: str) -> None:
        self.file = file
        self.line = line
        self.column = column
        self.message = message
        super().__init__(f"{file}:{line}:{column}: {message}")


class ZeroProbabilityObservation(PlannerError):
    """An observation has probability zero after the given belief and action.

    Attributes:
        action: the action index.
        observation: the observation index.
        belief_indices: indices of the beliefs (in a batch) for which it happened.
    """

    def __init__(self, action: int, observation: int, belief_indices: list[int], detail: str = "") -> None:
        self.action = action
        self.observation = observation
        self.belief_indices = belief_indices
        msg = (
            f"observation {observation} has zero probability after action {action} "
            f"for belief(s) {belief_indices[:10]}{'...' if len(belief_indices) > 10 else ''}"
        )
        if detail:
            msg += f": {detail}"
        super().__init__(msg)


class PlannerBug(AssertionError):
    """An internal invariant failed. This is a bug in Comity, not in the input."""
