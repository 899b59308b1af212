"""The end of a solver run: time it, record the last bounds, report, and build the result."""

from __future__ import annotations

import time

from planner.core.interfaces import Progress, SolveResult
from planner.core.policy import AlphaVectorPolicy

__all__ = ["finish"]


def finish(
    solver: str,
    policy: AlphaVectorPolicy,
    lower: float,
    upper: float | None,
    t0: float,
    iterations: int,
    converged: bool,
    history: list[tuple[float, float, float | None]],
    progress: Progress | None,
    count: str,
    detail: str,
    record: bool = True,
    setup_seconds: float | None = None,
) -> SolveResult:
    """Close a run that started at ``t0``: append ``(seconds, lower, upper)`` to ``history``.

    If ``progress`` is given it gets one line,
    ``"<solver>: done, <count>, <seconds>s, <detail>"`` (without ``<count>, `` when
    ``count`` is empty).

    Args:
        solver: the solver's name.
        policy: the policy found.
        lower: the lower bound of the value at the initial belief.
        upper: its upper bound, or ``None`` if the solver has none.
        t0: the ``time.perf_counter()`` value at which the run started.
        iterations: how many iterations (sweeps, backups, trials) ran.
        converged: whether the solver's stopping test was met.
        history: the ``(seconds, lower, upper)`` records so far; appended to.
        progress: where to report, or ``None``.
        count: the iterations as the report names them, e.g. ``"12 trials"``.
        detail: the rest of the report, e.g. ``"lower 1.5, vectors 8"``.
        record: whether to append the final record (``False`` for a solver whose
            history already ends with its last iteration's bounds).
        setup_seconds: seconds from ``t0`` to the first backup, if the solver measured it.

    Returns:
        The result, with ``seconds`` measured from ``t0``.
    """
    seconds = time.perf_counter() - t0
    if record:
        history.append((seconds, lower, upper))
    if progress:
        head = f"{count}, " if count else ""
        progress(f"{solver}: done, {head}{seconds:.2f}s, {detail}")
    return SolveResult(
        policy=policy,
        solver=solver,
        value_lower=lower,
        value_upper=upper,
        seconds=seconds,
        iterations=iterations,
        converged=converged,
        history=history,
        setup_seconds=setup_seconds,
    )
