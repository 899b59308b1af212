"""The planner: POMDPs, their files, solvers, beliefs, evaluation, phase-type delays,
the POGSMDP model and its compilation, and social verification.

Subpackages, each importing only those above it in this list:

* :mod:`planner.core`: the POMDP type, interfaces, policies, beliefs, evaluation, errors;
* :mod:`planner.timing`: delay distributions and their phase-type fits;
* :mod:`planner.io`: ``.pomdp``, ``.alpha`` and SARSOP ``.policy`` files;
* :mod:`planner.solvers`: the POMDP solvers behind one interface;
* :mod:`planner.pogsmdp`: the POGSMDP model, its expressions and its compilation;
* :mod:`planner.verify`: social verification of an NPC policy;
* :mod:`planner.generators`: standard benchmark models built in code.

Knows nothing of grids or games; depends on numpy and scipy only.
"""
