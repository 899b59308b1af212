"""Social verification of an NPC policy (the seed's section 4.2).

    "The policy obtained for the robot can be added into this model as if it were
    one of the human agents. Then, the model governing the behavior of one of the
    human agents can be removed from the POGSMDP. The new model is solved as
    before, and the resulting policy for the human agent is compared to the model
    of its behavior."

:func:`verify` does exactly that, on the model's exact timed dynamics:

1. **The NPC joins the environment.** Its policy acts on its belief, which it
   filters in its own compiled model from the observations the world produces.
   The environment's state is the pair (world state, NPC belief); the pairs
   reachable from the start are enumerated (:mod:`planner.verify.graph`) with
   NPC beliefs merged into nodes by a key. That is the one approximation: the
   NPC's action at a merged node, and its later beliefs, are those of the first
   belief that reached it. ``belief_key="joint"`` rounds the belief to
   ``belief_decimals`` (exact when no two different beliefs round alike);
   ``"marginals"`` merges beliefs whose marginals (per variable, per event clock)
   round alike; ``"policy"`` merges beliefs at which the policy picks the same
   alpha vector and whose per-variable marginals round alike (1 decimal by
   default): exact for the NPC's action at the merged belief, approximate for its
   later beliefs. ``"auto"`` (default) is ``joint`` for small NPC models, else
   ``policy``. The report's ``approximation`` audits the merges
   (:class:`planner.verify.graph.MergeAudit`), including how often the NPC's next
   action after a merged belief is the node's.
2. **The person's modelled behaviour is removed** and becomes their choice. At
   every step the person may do any subset of the things their behaviour model
   lets them do in that state — each of their events whose enabling condition
   holds, intention included — or nothing. The intention fixes their repertoire;
   the best response chooses *whether* and *when*. Two readings of a modelled
   delay (``mode``):

   * ``"timing"`` (default): the delay is the person's hesitation, so they may
     make the event happen at any step; a chosen event fires in that step at the
     point where the modelled event would have fired (an NPC that steps into the
     doorway in the same step still blocks it). The modelled person does a
     subset of their events with the probability their clocks give (each running
     clock fires with its phase's exit probability). The person's clocks are not
     part of their choice problem's state.
   * ``"gate"``: the delay is a duration the person cannot shorten (walking
     across a bridge); each step they choose which running activities go on,
     and a held clock pauses. The modelled person lets every activity go on.
3. **The person's best response** is solved by value iteration on the MDP over
   the reachable joint states, under the person's *own* reward (their agent's
   goal and step terms, not the global reward), undiscounted within the model's
   horizon unless a ``discount`` is given. The
   person sees the world state and the NPC's belief (an optimistic person: the
   verdict is conservative). Scenarios declare no observation model for people,
   so none is used.
4. **The comparison.** Under the modelled behaviour (events with their phase-type
   clocks; the world's chains are exact unless ``world_max_phases`` is given)
   the joint chain is enumerated too. *Agreement* is the
   probability, weighted by how often each state occurs (expected visits in the
   first ``horizon`` steps, normalised to sum to 1), that what the modelled
   person does is a best response there (its value within ``tolerance`` of the
   best). *Gain* is the person's value at the start under the best response minus
   under the modelled behaviour.

5. **Harm** (a second criterion, beside the seed's): the seed's test finds
   incentives to deviate, not harm — an NPC that blocks a doorway the person can do
   nothing about passes it. So the person's value at the start under the modelled
   behaviour is compared with their value in a *reference* world where the NPC is
   inert: the same model with the NPC's actions replaced by one that does nothing
   (the NPC stays where it starts, and step terms tied to its actions are not paid),
   the person's behaviour as modelled, the same horizon and discount
   (``harm_reference="informed"``: the fully observable optimal NPC instead; see
   :mod:`planner.verify.harm`). *Harm* is the reference value minus the value with
   the NPC.

The policy is **socially acceptable** when ``agreement >= agreement_threshold``
(default 0.9), ``gain < epsilon`` (default 1.0, in the person's reward units) and,
unless ``harm_threshold`` is ``None``, ``harm < harm_threshold`` (default 5.0).
The report lists the states where the person would do otherwise, by variable
values and the NPC's action, with their weight.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from planner.pogsmdp.compile import Compiled, event_chain
from planner.pogsmdp.expr import evaluate
from planner.pogsmdp.model import POGSMDPModel
from planner.pogsmdp.reach import Chain, initial_rows, prepare
from planner.verify.graph import JointGraph, MergeAudit, NPCFilter, VerificationError, explore, resolve_belief_key
from planner.verify.harm import HARM_REFERENCES, reference_value, value_iteration

__all__ = [
    "AGREEMENT_THRESHOLD",
    "EPSILON",
    "HARM_THRESHOLD",
    "MODES",
    "Deviation",
    "VerificationError",
    "VerificationReport",
    "default_person",
    "verify",
]

#: Default: the modelled behaviour must be a best response this often (occupancy-weighted).
AGREEMENT_THRESHOLD = 0.9
#: Default: the person may gain less than this (their reward units) by deviating.
EPSILON = 1.0
#: Default: the NPC may cost the person less than this (their reward units) against the reference NPC.
HARM_THRESHOLD = 5.0
#: What the person may choose (see :func:`verify`).
MODES: tuple[str, ...] = ("timing", "gate")
#: Most events one person may own (their choices are the subsets: 2**k).
MAX_PERSON_EVENTS = 5


@dataclass(frozen=True, slots=True)
class Deviation:
    """A state where the person would do otherwise than their model says.

    Attributes:
        state: the world's variable values (``{variable: value}``).
        npc_action: what the NPC does there (at the belief it holds).
        weight: occupancy weight times the probability that the modelled choice is not a best response.
        modelled: the modelled person's most likely choice there that is not a best response.
        best: the best response's choice.
        regret: how much the person loses there by doing what the model says (value units).
    """

    state: dict[str, str]
    npc_action: str
    weight: float
    modelled: str
    best: str
    regret: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "state": dict(self.state),
            "npc_action": self.npc_action,
            "weight": self.weight,
            "modelled": self.modelled,
            "best": self.best,
            "regret": self.regret,
        }


@dataclass(frozen=True, slots=True)
class VerificationReport:
    """The outcome of :func:`verify`.

    Attributes:
        model: the model's name.
        person: whose behaviour was replaced by their best response.
        mode: what the person chose (``timing`` or ``gate``).
        acceptable: the verdict (see the module docstring).
        agreement: occupancy-weighted probability that the modelled behaviour is a best response.
        gain: the person's value under the best response minus under the modelled behaviour.
        harm: the person's value with the reference NPC minus with this one (both modelled
            behaviour; ``None`` when the harm criterion is off).
        person_value_reference: the person's value at the start with the reference NPC (``None`` when off).
        harm_threshold: the harm tolerance used (``None``: the criterion is off).
        harm_reference: the reference NPC of the harm criterion (``inert`` or ``informed``).
        person_value_modelled: the person's value at the start, modelled behaviour.
        person_value_best: the person's value at the start, best response.
        agreement_threshold: the threshold used.
        epsilon: the gain tolerance used.
        choices: the person's choice names (``idle`` or events joined by ``+``).
        deviations: where the person would do otherwise, heaviest first.
        joint_states: reachable joint states, modelled world.
        choice_states: reachable joint states of the person's choice problem.
        npc_beliefs: distinct NPC belief nodes met.
        approximation: what merging NPC beliefs cost
            (:meth:`planner.verify.graph.MergeAudit.to_dict`; empty when nothing was verified).
        zero_probability_updates: NPC belief updates whose observation its model deems impossible.
        seconds: wall-clock time.
        notes: remarks (for example why nothing was verified).
    """

    model: str
    person: str | None
    mode: str
    acceptable: bool
    agreement: float
    gain: float
    person_value_modelled: float
    person_value_best: float
    agreement_threshold: float
    epsilon: float
    harm: float | None = None
    person_value_reference: float | None = None
    harm_threshold: float | None = None
    harm_reference: str | None = None
    choices: tuple[str, ...] = ()
    deviations: tuple[Deviation, ...] = ()
    joint_states: int = 0
    choice_states: int = 0
    npc_beliefs: int = 0
    approximation: dict[str, Any] = field(default_factory=dict)
    zero_probability_updates: int = 0
    seconds: float = 0.0
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "model": self.model,
            "person": self.person,
            "mode": self.mode,
            "acceptable": self.acceptable,
            "agreement": self.agreement,
            "gain": self.gain,
            "person_value_modelled": self.person_value_modelled,
            "person_value_best": self.person_value_best,
            "agreement_threshold": self.agreement_threshold,
            "epsilon": self.epsilon,
            "harm": self.harm,
            "person_value_reference": self.person_value_reference,
            "harm_threshold": self.harm_threshold,
            "harm_reference": self.harm_reference,
            "choices": list(self.choices),
            "deviations": [d.to_dict() for d in self.deviations],
            "joint_states": self.joint_states,
            "choice_states": self.choice_states,
            "npc_beliefs": self.npc_beliefs,
            "approximation": dict(self.approximation),
            "zero_probability_updates": self.zero_probability_updates,
            "seconds": self.seconds,
            "notes": list(self.notes),
        }


def default_person(model: POGSMDPModel) -> str | None:
    """The first person agent that owns events (``None`` if there is none)."""
    for ag in model.agents:
        if ag.kind == "person" and model.events_of(ag.name):
            return ag.name
    owners = [e.agent for e in model.events if e.agent is not None]
    return owners[0] if owners else None


# ----------------------------------------------------------------------------- chains
_FIRE = Chain(alpha=np.ones(1), T=np.zeros((1, 1)), exit=np.ones(1), start=np.ones(1))
_HOLD = Chain(alpha=np.ones(1), T=np.ones((1, 1)), exit=np.zeros(1), start=np.ones(1))


def _person_reward(
    model: POGSMDPModel, person: str, g: JointGraph, npc_acts: np.ndarray, names: list[str]
) -> list[np.ndarray]:
    """Per variant, the person's expected reward ``(N,)`` at each joint state."""
    V = len(model.variables)
    x = g.rows[:, :V]
    live = ~g.terminal
    if not any(a.name == person for a in model.agents):
        raise VerificationError(f"{person!r} owns events but has no agent (reward) in the model")
    ag = model.agent(person)
    step = np.zeros(g.n)
    for term in ag.terms:
        mask = live & evaluate(term.when, x)
        if term.actions is not None:
            ok = np.isin(npc_acts, [i for i, n in enumerate(names) if n in term.actions])
            mask &= ok
        step[mask] += term.reward
    goal = np.zeros(g.n)
    if ag.goal is not None:
        ok = evaluate(ag.goal, x)
        goal = np.where(g.terminal, np.where(ok, ag.success, ag.failure), 0.0)
    return [step + np.where(live, P @ goal, 0.0) for P in g.P]


def verify(
    model: POGSMDPModel,
    npc_policy: Any,
    compiled: Compiled,
    *,
    person: str | None = None,
    agreement_threshold: float = AGREEMENT_THRESHOLD,
    epsilon: float = EPSILON,
    harm_threshold: float | None = HARM_THRESHOLD,
    harm_reference: str = "inert",
    belief_decimals: int | None = None,
    belief_key: str = "auto",
    world_max_phases: int | None = None,
    horizon: int | None = None,
    mode: str = "timing",
    discount: float | None = 1.0,
    tolerance: float = 1e-6,
    max_states: int = 1_000_000,
    top: int = 10,
    progress: Callable[[str], None] | None = None,
) -> VerificationReport:
    """Check whether an NPC policy is socially acceptable to one person.

    Args:
        model: the POGSMDP (its people's behaviour as agent-owned events).
        npc_policy: the NPC's policy over ``compiled``'s states (``actions(beliefs)``).
        compiled: the NPC's compiled model (:class:`planner.pogsmdp.compile.Compiled`), where
            it tracks its belief.
        person: whose behaviour to replace (default: :func:`default_person`).
        agreement_threshold: least agreement for a verdict of acceptable.
        epsilon: the person must gain less than this by deviating.
        harm_threshold: the NPC must cost the person less than this against the
            reference NPC (see the module docstring); ``None`` turns the harm criterion off.
        harm_reference: the reference NPC (:data:`planner.verify.harm.HARM_REFERENCES`):
            ``"inert"`` (default) does nothing; ``"informed"`` is the fully observable
            optimal NPC for the model's global reward.
        belief_decimals: NPC beliefs whose key agrees to this many decimals are one node
            (default: 6 for ``joint`` and ``marginals``, 1 for ``policy``).
        belief_key: ``"auto"`` (default): ``joint`` for an NPC model of at most
            :data:`planner.verify.graph.AUTO_EXACT_STATES` states, else ``policy``.
            ``"joint"`` rounds the belief itself; ``"marginals"`` its marginal
            over each variable and each clock (coarser, for large models); ``"policy"``
            merges beliefs at which the policy picks the same alpha vector and whose
            marginals round alike (coarsest: exact for the NPC's action at the merged
            belief, approximate beyond; the report's ``approximation`` measures it).
        world_max_phases: phases per event clock of the world (``None``: exact chains).
        horizon: steps of occupancy and of undiscounted value iteration (default: the
            model's horizon, else 100); discounted value iteration stops after
            ``50 * horizon`` sweeps at most.
        discount: the person's discount. Default 1: their reward undiscounted within
            ``horizon`` steps, as the seed scores episodes (a discount would make a
            person "gain" by ending an episode sooner, which is no social matter);
            ``None``: the model's discount.
        mode: what the person chooses. ``"timing"``: at each step, which of their
            enabled events happen now (the person decides when; the modelled delay is
            their hesitation). ``"gate"``: at each step, which of their running
            activities go on (a held clock pauses); when one completes follows its
            modelled delay (the delay is a duration the person cannot shorten).
        tolerance: a choice within this of the best value counts as a best response.
        max_states: fail beyond this many joint states.
        top: how many deviation states to list.
        progress: called with a line now and then.

    Returns:
        A :class:`VerificationReport`. A model in which nobody's behaviour is modelled
        gets a vacuous verdict of acceptable, with a note saying so.

    Raises:
        VerificationError: if ``person`` owns no events, owns more than
            :data:`MAX_PERSON_EVENTS`, has no reward, ``mode`` is unknown, the policy does not fit the
            compiled model, or more than ``max_states`` joint states are reachable.
        planner.core.errors.ModelError: if the model's event delays cannot be fitted at its step.
    """
    t0 = time.perf_counter()
    if mode not in MODES:
        raise VerificationError(f"unknown mode {mode!r} (one of {', '.join(MODES)})")
    if harm_reference not in HARM_REFERENCES:
        raise VerificationError(f"unknown harm reference {harm_reference!r} (one of {', '.join(HARM_REFERENCES)})")
    pomdp = compiled.pomdp
    person = default_person(model) if person is None else person
    if person is None:
        return VerificationReport(
            model=model.name,
            person=None,
            mode=mode,
            acceptable=True,
            agreement=1.0,
            gain=0.0,
            person_value_modelled=0.0,
            person_value_best=0.0,
            agreement_threshold=agreement_threshold,
            epsilon=epsilon,
            seconds=time.perf_counter() - t0,
            notes=("no person's behaviour is modelled (no event has an agent): nothing to verify",),
        )
    mine = [i for i, e in enumerate(model.events) if e.agent == person]
    if not mine:
        owners = sorted({e.agent for e in model.events if e.agent is not None})
        raise VerificationError(f"no event belongs to {person!r} (people with events: {', '.join(owners) or 'none'})")
    if len(mine) > MAX_PERSON_EVENTS:
        raise VerificationError(f"{person!r} owns {len(mine)} events; at most {MAX_PERSON_EVENTS} are supported")
    dt = compiled.states.dt
    H = int(horizon if horizon is not None else (model.horizon or 100))
    npc = NPCFilter(compiled, npc_policy, model, belief_decimals, resolve_belief_key(belief_key, pomdp.n_states))
    names = list(pomdp.actions)

    # the modelled world: every event with its own (exact) clock
    chains = [event_chain(ev, dt, "phase", world_max_phases)[0] for ev in model.events]
    world = prepare(model, chains)
    rows0, p0 = initial_rows(model, world)
    gm = explore(model, [world], npc, [(rows0, p0)], max_states=max_states, progress=progress)

    # the person's choices: a subset of their events each step
    V = len(model.variables)
    subsets = [s for k in range(len(mine) + 1) for s in itertools.combinations(mine, k)]
    empty = "idle" if mode == "timing" else "hold"
    choice_names = tuple("+".join(model.events[i].name for i in s) or empty for s in subsets)
    variants = []
    for s in subsets:
        ch = list(chains)
        for i in mine:
            if mode == "timing":
                ch[i] = _FIRE if i in s else _HOLD
            elif i not in s:
                K = chains[i].n_phases
                ch[i] = Chain(alpha=chains[i].alpha, T=np.eye(K), exit=np.zeros(K), start=chains[i].start)
        variants.append(prepare(model, ch))
    proj = gm.rows.copy()
    cols = [V + i for i in mine]
    if mode == "timing":
        proj[:, cols] = (proj[:, cols] > 0).astype(np.int32)
    live_m = ~gm.terminal
    seed_rows = proj[live_m]
    masks = [sum(1 << mine.index(i) for i in s) for s in subsets]

    def running(rows: np.ndarray) -> np.ndarray:
        out = np.zeros(rows.shape[0], dtype=np.int64)
        for j, i in enumerate(mine):
            out |= (rows[:, V + i] > 0).astype(np.int64) << j
        return out

    gc = explore(
        model,
        variants,
        npc,
        [(seed_rows, np.zeros(seed_rows.shape[0]))],
        masks=masks,
        running=running,
        max_states=max_states,
        progress=progress,
    )
    # map each modelled node to its choice node
    index = {(gc.rows[i].tobytes(), int(gc.bids[i])): i for i in range(gc.n)}
    pm = np.full(gm.n, -1, dtype=np.int64)
    for node in np.flatnonzero(live_m):
        pm[node] = index[(proj[node].astype(np.int32).tobytes(), int(gm.bids[node]))]

    gamma = model.discount if discount is None else float(discount)
    sweeps = H if gamma >= 1.0 else 50 * H
    acts_c = np.where(gc.bids >= 0, npc.action_of(np.maximum(gc.bids, 0)), -1)
    acts_m = np.where(gm.bids >= 0, npc.action_of(np.maximum(gm.bids, 0)), -1)
    rc = _person_reward(model, person, gc, acts_c, names)
    Q = value_iteration(list(gc.P), rc, gamma, max_iter=sweeps)
    Vstar = Q.max(axis=0)
    rm = _person_reward(model, person, gm, acts_m, names)[0]
    Vm = value_iteration([gm.P[0]], [rm], gamma, max_iter=sweeps)[0]

    # what the modelled person does at each modelled state
    if mode == "timing":  # each running clock fires with its phase's exit probability
        haz = np.zeros((gm.n, len(mine)))
        for j, i in enumerate(mine):
            code = gm.rows[:, V + i]
            run = code > 0
            haz[run, j] = chains[i].exit[code[run] - 1]
        probs = np.ones((gm.n, len(subsets)))
        for k, s in enumerate(subsets):
            for j, i in enumerate(mine):
                probs[:, k] *= haz[:, j] if i in s else (1.0 - haz[:, j])
    else:  # every running activity goes on
        probs = (np.asarray(masks)[None, :] == running(gm.rows)[:, None]).astype(np.float64)
    # occupancy: expected visits in the first H steps, normalised
    d = gm.initial.copy()
    occ = np.zeros(gm.n)
    PT = sp.csr_array(gm.P[0].T)
    for _ in range(H):
        occ += np.where(live_m, d, 0.0)
        d = PT @ d
        if d.sum() < 1e-12:
            break
    w = occ / occ.sum() if occ.sum() > 0 else occ
    live_idx = np.flatnonzero(live_m)
    Qm = Q[:, pm[live_idx]].T  # (n_live, K)
    Vs = Vstar[pm[live_idx]]
    scale = tolerance * max(1.0, float(np.max(np.abs(Vstar), initial=0.0)))
    ok = Qm >= Vs[:, None] - scale
    pr = probs[live_idx]
    agree_here = (pr * ok).sum(axis=1)
    agreement = float((w[live_idx] * agree_here).sum())
    regret = Vs - (pr * Qm).sum(axis=1)
    start = np.flatnonzero(gm.initial > 0)
    v_model = float(gm.initial[start] @ Vm[start])
    start_live = start[live_m[start]]
    v_best = float(gm.initial[start_live] @ Vstar[pm[start_live]]) + float(
        gm.initial[start[~live_m[start]]] @ Vm[start[~live_m[start]]]
    )
    gain = v_best - v_model
    deviations = _deviations(
        model, gm, live_idx, w, agree_here, regret, pr * ~ok, Qm, scale, choice_names, acts_m, names, top
    )
    v_ref: float | None = None
    harm: float | None = None
    if harm_threshold is not None:
        v_ref = reference_value(
            model, person, dt, harm_reference, world_max_phases=world_max_phases, horizon=H, discount=gamma
        )
        harm = v_ref - v_model
    acceptable = bool(
        agreement >= agreement_threshold
        and gain < epsilon
        and (harm is None or harm_threshold is None or harm < harm_threshold)
    )
    audit = npc.audit()
    failed = [
        f"agreement {agreement:.4f} < {agreement_threshold:g}" if agreement < agreement_threshold else "",
        f"gain {gain:.3f} >= epsilon {epsilon:g}" if gain >= epsilon else "",
        f"harm {harm:.3f} >= {harm_threshold:g}"
        if harm is not None and harm_threshold is not None and harm >= harm_threshold
        else "",
    ]
    notes = tuple(
        [f"not acceptable: {'; '.join(f for f in failed if f)}"] * (not acceptable)
        + [_merge_note(audit)] * bool(audit.merges)
    )
    return VerificationReport(
        model=model.name,
        person=person,
        mode=mode,
        acceptable=acceptable,
        agreement=agreement,
        gain=gain,
        person_value_modelled=v_model,
        person_value_best=v_best,
        harm=harm,
        person_value_reference=v_ref,
        harm_threshold=harm_threshold,
        harm_reference=None if harm_threshold is None else harm_reference,
        agreement_threshold=agreement_threshold,
        epsilon=epsilon,
        choices=choice_names,
        deviations=deviations,
        joint_states=gm.n,
        choice_states=gc.n,
        npc_beliefs=npc.n_beliefs,
        approximation=audit.to_dict(),
        zero_probability_updates=npc.zero_updates,
        seconds=time.perf_counter() - t0,
        notes=notes,
    )


def _merge_note(a: MergeAudit) -> str:
    """One line on what merging NPC beliefs approximated."""
    what = {
        "joint": f"beliefs equal to {a.decimals} decimals",
        "marginals": f"beliefs whose variable and clock marginals agree to {a.decimals} decimals",
        "policy": f"beliefs at which the policy picks the same alpha vector and whose marginals agree to "
        f"{a.decimals} decimal(s) (exact for the NPC's action there)",
    }[a.key]
    return (
        f"NPC {what} were merged: {a.merges} of {a.updates} belief updates joined a node holding another belief "
        f"(L1 distance mean {a.mean_l1:.3g}, max {a.max_l1:.3g}; same action {a.same_action:.4f}); "
        f"one step later the NPC's action agrees with the node's in {a.next_action_agreement:.4f} "
        f"(probability over its observations, {a.audited} merges audited)"
    )


def _deviations(
    model: POGSMDPModel,
    gm: JointGraph,
    live_idx: np.ndarray,
    w: np.ndarray,
    agree_here: np.ndarray,
    regret: np.ndarray,
    wrong: np.ndarray,
    Qm: np.ndarray,
    scale: float,
    choice_names: tuple[str, ...],
    acts_m: np.ndarray,
    names: list[str],
    top: int,
) -> tuple[Deviation, ...]:
    """Group disagreeing states by variable values and NPC action, heaviest first."""
    V = len(model.variables)
    bad = (1.0 - agree_here) > 1e-9
    if not bad.any():
        return ()
    idx = live_idx[bad]
    weight = w[idx] * (1.0 - agree_here[bad])
    keys = np.concatenate([gm.rows[idx, :V], acts_m[idx, None]], axis=1)
    uk, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    tot = np.bincount(inv, weights=weight, minlength=uk.shape[0])
    out = []
    for g in np.argsort(-tot)[:top]:
        members = np.flatnonzero(inv == g)
        heaviest = members[np.argmax(weight[members])]
        j = np.flatnonzero(bad)[heaviest]
        wm = weight[members]
        reg = float((regret[bad][members] * wm).sum() / wm.sum()) if wm.sum() > 0 else 0.0
        state = {var.name: var.values[int(uk[g, v])] for v, var in enumerate(model.variables)}
        out.append(
            Deviation(
                state=state,
                npc_action=names[int(uk[g, V])],
                weight=float(tot[g]),
                modelled=choice_names[int(np.argmax(wrong[j]))],
                best=choice_names[int(np.argmax(Qm[j] >= Qm[j].max() - scale))],
                regret=reg,
            )
        )
    return tuple(out)
