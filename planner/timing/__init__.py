"""Timing: how long until things happen, and what data say about it.

:mod:`planner.timing.survival` fits person-event delays from right-censored samples
(Kaplan–Meier, parametric maximum likelihood, phase-type EM, model choice);
:mod:`planner.timing.ph_em` holds the EM for Erlang mixtures it uses.
"""
