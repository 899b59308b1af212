"""Generators of standard POMDP models, built as :class:`planner.core.pomdp.POMDP` objects.

* :func:`rocksample` — RockSample(n, k) of Smith & Simmons (2004).

Run ``python -m planner.generators rocksample 7 8 -o out/rocksample_7_8.pomdp`` to
write one as a ``.pomdp`` file.
"""

from planner.generators.rocksample import ROCKSAMPLE_7_8, rocksample

__all__ = ["ROCKSAMPLE_7_8", "rocksample"]
