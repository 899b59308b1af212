"""POGSMDPs: the factored model (``model``), its expression language (``expr``), the states
reachable from the initial belief (``reach``) and the compilation into a POMDP (``compile``).

Imports :mod:`planner.core` and :mod:`planner.timing`.
"""
