"""Time: delay distributions (``delays``) and the phase-type chains that stand in for them
(``phase_type``), fitted per time step (``ph_fit``) or in continuous time (``ph_cph``);
and what data say about delays: :mod:`planner.timing.survival` fits person-event delays
from right-censored samples (Kaplan–Meier, parametric maximum likelihood, phase-type EM
in :mod:`planner.timing.ph_em`, model choice).

Imports only :mod:`planner.core`.
"""

import planner.timing.delay_mixture  # noqa: E402,F401  (registers the ``mixture`` delay kind with delay_from_spec)
