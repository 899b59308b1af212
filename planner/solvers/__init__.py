"""POMDP solvers behind one interface (:class:`planner.core.interfaces.Solver`).

``SOLVERS`` maps the names ``comity solve --solver`` accepts to solver classes;
:func:`get_solver` builds one with options.

| name | solver | bounds at b0 |
| --- | --- | --- |
| ``vi`` | value iteration on the underlying MDP (policy as QMDP) | blind lower, MDP upper |
| ``qmdp`` | QMDP | blind lower, MDP upper |
| ``fib`` | fast informed bound | blind lower, FIB upper |
| ``pbvi`` | point-based value iteration (Pineau et al. 2003) | lower |
| ``perseus`` | randomized point-based VI (Spaan & Vlassis 2005) | lower |
| ``sarsop`` | HSVI2/SARSOP-style bound-tracking search | lower and upper |
| ``ip`` | incremental pruning, exact (Cassandra et al. 1997); tiny models | lower and upper |
"""

from __future__ import annotations

from typing import Any

from planner.core.errors import PlannerError
from planner.core.interfaces import Solver
from planner.solvers.exact import IncrementalPruningSolver
from planner.solvers.fib import FIBSolver
from planner.solvers.mdp import QMDPSolver, ValueIterationSolver
from planner.solvers.pbvi import PBVISolver, PerseusSolver
from planner.solvers.sarsop import SARSOPSolver

__all__ = ["SOLVERS", "get_solver"]

SOLVERS: dict[str, type] = {
    "vi": ValueIterationSolver,
    "qmdp": QMDPSolver,
    "fib": FIBSolver,
    "pbvi": PBVISolver,
    "perseus": PerseusSolver,
    "sarsop": SARSOPSolver,
    "ip": IncrementalPruningSolver,
}


def get_solver(name: str, **options: Any) -> Solver:
    """Build the solver called ``name``.

    Args:
        name: one of the keys of :data:`SOLVERS`.
        **options: passed to the solver's constructor.

    Returns:
        The solver.

    Raises:
        PlannerError: if ``name`` is not a known solver (the message lists the known
            ones), or if an option is not one that solver takes.
    """
    try:
        cls = SOLVERS[name]
    except KeyError:
        raise PlannerError(f"unknown solver {name!r} (known: {', '.join(SOLVERS)})") from None
    try:
        return cls(**options)
    except TypeError as e:
        raise PlannerError(f"bad option for solver {name!r}: {e}") from None
