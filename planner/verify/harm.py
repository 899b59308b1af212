"""The harm criterion's reference: the person's value with another NPC in its place.

The seed's test of social acceptability (:mod:`planner.verify.check`) finds incentives to
deviate; it cannot see harm the person can do nothing about (an NPC that blocks a
doorway for good leaves the passenger no better choice). The harm criterion compares
the person's value with the NPC under verification against their value with a
*reference* NPC, in the same world (the person's behaviour as modelled, the exact
event clocks unless ``world_max_phases``, the same horizon and discount):

* ``"inert"`` — an NPC that does nothing: the model's actions are replaced by one,
  :data:`INERT_ACTION`, without effects; the NPC stays where it starts and step terms
  tied to its actions are not paid. It answers "is the person worse off than if the
  NPC had not acted at all?". Where the person's own model waits for the NPC (a
  player who lets the NPC cross first), the inert NPC is itself harmful and the
  harm of a good policy comes out negative.
* ``"informed"`` — the fully observable optimal NPC for the model's global reward
  (the MDP policy, discounted by the model's discount): "does the NPC's uncertainty
  cost the person?". It does not catch harm the reward itself prescribes (an MDP that
  boards at the passenger's expense is its own reference).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from planner.pogsmdp.model import Action, POGSMDPModel
from planner.verify.graph import VerificationError

__all__ = ["HARM_REFERENCES", "INERT_ACTION", "reference_value", "value_iteration"]

#: The reference NPCs (see the module docstring).
HARM_REFERENCES: tuple[str, ...] = ("inert", "informed")
#: The name of the inert NPC's only action.
INERT_ACTION = "inert"


def value_iteration(
    P: list[sp.csr_array], r: list[np.ndarray], gamma: float, max_iter: int, tol: float = 1e-12
) -> np.ndarray:
    """Optimal values over choices by value iteration.

    ``Q[k] = r[k] + gamma P[k] V`` and ``V = max_k Q[k]``, from ``V = 0``, for at most
    ``max_iter`` sweeps or until ``V`` moves less than ``tol``. With one choice this
    evaluates a Markov chain (``max_iter`` steps undiscounted when ``gamma`` is 1).

    Args:
        P: per choice, an ``(N, N)`` transition matrix (rows may sum to less than 1).
        r: per choice, an ``(N,)`` reward.
        gamma: the discount.
        max_iter: most sweeps.
        tol: convergence tolerance on ``V``.

    Returns:
        ``Q`` as a ``(K, N)`` array (``np.stack(r)`` when ``max_iter`` is 0).
    """
    V = np.zeros(r[0].shape[0])
    Q = np.stack(r)
    for _ in range(max_iter):
        Q = np.stack([rk + gamma * (Pk @ V) for Pk, rk in zip(P, r, strict=True)])
        V2 = Q.max(axis=0)
        if np.max(np.abs(V2 - V), initial=0.0) < tol:
            break
        V = V2
    return Q


def reference_value(
    model: POGSMDPModel,
    person: str,
    dt: float,
    reference: str = "inert",
    *,
    world_max_phases: int | None = None,
    horizon: int = 100,
    discount: float = 1.0,
) -> float:
    """The person's value at the start with the reference NPC.

    Args:
        model: the POGSMDP (the person's behaviour as agent-owned events).
        person: whose value (an agent of the model).
        dt: the step in seconds.
        reference: ``"inert"`` or ``"informed"`` (see the module docstring).
        world_max_phases: phases per event clock (``None``: exact chains).
        horizon: steps summed when ``discount`` is 1; else sweeps are at most ``50 * horizon``.
        discount: the person's discount.

    Returns:
        The person's expected value under the model's initial distribution.

    Raises:
        VerificationError: if ``person`` has no agent in the model or ``reference`` is unknown.
        planner.core.errors.ModelError: if an event delay cannot be fitted at ``dt``.
    """
    from planner.pogsmdp.compile import compile_model

    if not any(a.name == person for a in model.agents):
        raise VerificationError(f"{person!r} has no agent (reward) in the model")
    if reference not in HARM_REFERENCES:
        raise VerificationError(f"unknown harm reference {reference!r} (one of {', '.join(HARM_REFERENCES)})")
    sweeps = horizon if discount >= 1.0 else 50 * horizon
    if reference == "inert":
        c = compile_model(model.with_actions([Action(name=INERT_ACTION)]), dt=dt, max_phases=world_max_phases)
        P = sp.csr_array(c.pomdp.T[0])
        r = np.asarray(c.agent_rewards[person], dtype=np.float64)[0]
    else:
        c = compile_model(model, dt=dt, max_phases=world_max_phases, intent="full")
        T = [sp.csr_array(t) for t in c.pomdp.T]
        R = np.asarray(c.pomdp.R, dtype=np.float64)
        H = max(1, int(model.horizon or horizon))
        Q = value_iteration(T, list(R), float(model.discount), max_iter=50 * H, tol=1e-9)
        pi = np.argmax(Q.max(axis=0) - 1e-9 <= Q, axis=0)  # the first action within tolerance of the best
        N = pi.shape[0]
        P = sp.csr_array((N, N))
        for a, Ta in enumerate(T):
            P = P + sp.csr_array(sp.diags_array((pi == a).astype(np.float64)) @ Ta)
        Rp = np.asarray(c.agent_rewards[person], dtype=np.float64)
        r = Rp[pi, np.arange(N)]
    V = value_iteration([P], [r], discount, max_iter=sweeps)[0]
    return float(np.asarray(c.pomdp.initial, dtype=np.float64) @ V)
