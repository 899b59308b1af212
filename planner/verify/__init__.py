"""Social verification of an NPC policy: the joint graph of NPC and person (``graph``), the
person's reference values (``harm``) and the check and its report (``check``).

Imports :mod:`planner.core`, :mod:`planner.timing` and :mod:`planner.pogsmdp`.
"""
