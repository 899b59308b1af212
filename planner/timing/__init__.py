"""Time: delay distributions (``delays``) and the phase-type chains that stand in for them
(``phase_type``), fitted per time step (``ph_fit``) or in continuous time (``ph_cph``).

Imports only :mod:`planner.core`.
"""
