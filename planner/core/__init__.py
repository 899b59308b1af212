"""The planner's core: the POMDP type, the interfaces (policy, updater, solver), alpha-vector
policies, Bayesian beliefs, Monte Carlo evaluation and the planner's exception tree.

Imports nothing of the planner outside this package.
"""
