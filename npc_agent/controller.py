"""NPC controllers: the interface, the policy controllers and the registry.

Every controller has ``act(world, rng) -> Action`` (called once a world tick, before
the world steps) and ``last_decision`` (a JSON-able dict, or ``None``), which the
server logs per tick as the NPC's ``beliefs`` (``belief()`` returns the same).

Kinds (:data:`KINDS`), all on the same scenario and the same reward:

``pogsmdp``
    The scenario compiled with phase-type clocks and hidden intentions
    (``time_model="phase", intent="hidden"``), solved (Perseus by default; see below); acts on
    its belief.
``pomdp``
    The memoryless compilation (``time_model="memoryless"``): every event fires with
    a constant probability per step, the seed's section 5.4 POMDP.
``mdp``
    Intention assumed observable: the policy is solved on the observable-intent
    compilation (``intent="observable"``: phase-type clocks, the hidden variables
    observed). The controller tracks its belief in the hidden-intent POMDP like
    ``pogsmdp``, then conditions it on the most likely value of every hidden
    variable (as if that were what it saw) and takes the observable-intent policy's
    action there: an agent that commits to its best guess of the intention.
``reactive``
    The scenario's hand-written convention (the NPC seat's scripted controller,
    :mod:`npc_agent.scripted`, polite preset). No model.

A person can take the NPC's seat through the client (``comity client`` with role
npc), and a controller can run as its own process (:mod:`npc_agent.remote`). Every
kind is also a name in :mod:`game_server.controllers`' registry (entry points,
:mod:`npc_agent.factory`): ``parallel_env(..., scripted={"npc_0": "pogsmdp"})``;
the factory gets the scenario the seat plays in its
:class:`~game_server.controllers.ControllerContext`.

Decision timing: the model's step is ``dt`` seconds and the world ticks ``tick_hz``
times a second, so the controller decides every ``k = max(1, round(dt * tick_hz))``
ticks. At a decision it reads the world's observation label (``observe_symbol``),
updates its belief with the previous action and that observation through the
planner's own filter (:class:`planner.core.belief.BeliefUpdater` with the ``"resync"``
rule, the one ``comity simulate --on-zero resync`` uses; each resync is counted in
:attr:`PolicyController.resyncs` and the decision record), and takes the action of
the best alpha vector (:class:`planner.core.policy.AlphaVectorPolicy`); between decisions
it keeps executing the grounded action (:class:`npc_agent.grounding.MacroStep`). The
first decision acts on the model's initial belief. Which grid action a decision is
carried out as follows the scenario's declared grounding options
(``grounding.actions``: ``noop``, ``timed_by``, ``persist``;
:class:`npc_agent.grounding.DecisionRules`): the controller itself knows no scenario.
Per decision the work is one sparse mat-vec and one ``(K, S) @ (S,)`` product;
compiling and solving happen in :func:`prepare` before any episode (and are cached
on disk, :mod:`npc_agent.cache`).

Why Perseus and not SARSOP by default: the controller picks, at every decision, the
best alpha vector at whatever belief the *world* led it to. SARSOP's lower-bound
vectors are tight along the beliefs its search sampled, and on the elevator (83
states, 7 vectors) it keeps ``wait`` after the passenger has visibly got off at 2 s
until the door closes — the value at b0 is right (69.71), the vectors off that path
are not. Perseus backs up a random-walk belief set and covers those beliefs (28
vectors, same b0 value, boards at once). ``PlanOptions(solver="sarsop")`` is there.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from game_server.world import Action, World
from npc_agent.cache import PolicyCache, cache_key
from npc_agent.grounding import DecisionRules, MacroStep, ObservationIndex, decision_rules
from npc_agent.progress import ProgressLine
from npc_agent.scripted import make_controller as make_scripted
from planner.core.belief import BeliefUpdater
from planner.core.errors import ModelError
from planner.core.policy import AlphaVectorPolicy
from planner.pogsmdp.compile import Compiled, compile_model

if TYPE_CHECKING:
    from npc_agent.tracking import GoalTracker
    from scenarios.loader import Scenario

__all__ = [
    "KINDS",
    "POLICY_KINDS",
    "Plan",
    "PlanOptions",
    "PolicyController",
    "ReactiveController",
    "prepare",
    "solve_cached",
]

#: Controller kinds (``comity arena --npc``, ``comity serve --npc``).
KINDS: tuple[str, ...] = ("pogsmdp", "pomdp", "mdp", "reactive")
#: The kinds that need a compiled model and a solved policy.
POLICY_KINDS: tuple[str, ...] = ("pogsmdp", "pomdp", "mdp")

_COMPILE = {
    "pogsmdp": ("phase", "hidden"),
    "pomdp": ("memoryless", "hidden"),
    "mdp": ("phase", "hidden"),  # the belief model; the policy comes from the observable one
}


@dataclass(frozen=True, slots=True)
class PlanOptions:
    """How a policy controller's model is compiled and solved.

    Attributes:
        solver: a :mod:`planner.solvers` name.
        time_limit: solver seconds.
        precision: stop once upper - lower < precision.
        dt: model step in seconds (``None``: the scenario's ``model.step``).
        max_phases: most phases per event chain (``None``: exact).
        courtesy: the NPC steps aside while waiting in someone's way (see
            :mod:`npc_agent.grounding`).
        shield: the social safety layer (:mod:`npc_agent.shield`) filters every grid move.
        unmodelled: weight of the unmodelled-delay component mixed into every person
            event's delay before compiling (:func:`planner.timing.delay_mixture.model_with_unmodelled`);
            0: the authored delays as they are.
        max_iterations: stop the solver after this many stages (``None``: only the time
            limit and the precision stop it). With a time limit that is never reached, a
            seeded solver (Perseus' default seed 0) then gives the same policy on every
            run, however loaded the machine: what an experiment needs.
        keep_trying: when the policy's action at a decision is a ``wait`` (no effects in
            the model) and a one-step lookahead on the policy's own value gives an action
            with effects a value at least as high (within :data:`TIE`), take that one
            (:meth:`PolicyController.choose`). Where the model sees nothing to gain from
            acting (it thinks the door closes before it can get in: its robot needs two
            1 s steps, the world's walks the last cells in under one) the world may be
            kinder, and trying costs the model nothing. Not part of the policy's key (the
            solve is the same).
    """

    solver: str = "perseus"
    time_limit: float = 30.0
    precision: float = 1e-2
    dt: float | None = None
    max_phases: int | None = None
    courtesy: bool = True
    shield: bool = True
    unmodelled: float = 0.0
    max_iterations: int | None = None
    keep_trying: bool = False


#: Values within this of each other are a tie for :attr:`PlanOptions.keep_trying`.
TIE = 1e-6


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything a policy controller needs, built once (by :func:`prepare`) per kind.

    Attributes:
        kind: ``pogsmdp``, ``pomdp`` or ``mdp``.
        scenario: the scenario's name.
        content_hash: the scenario's content hash.
        compiled: the model the belief is tracked in.
        policy: the alpha vectors (over ``compiled``'s states).
        report: compile and solve reports (states, solver, bounds, seconds, cached).
        options: the options used.
        hidden: per hidden variable, the state indices of each of its values
            (for the ``mdp`` conditioning).
        rules: the scenario's declared grounding options over ``compiled``'s states
            (which grid action a decision is carried out as); ``None``: none declared.
    """

    kind: str
    scenario: str
    content_hash: str
    compiled: Compiled
    policy: AlphaVectorPolicy
    report: Mapping[str, Any]
    options: PlanOptions
    hidden: Mapping[str, tuple[np.ndarray, ...]] = field(default_factory=dict)
    rules: DecisionRules | None = None


def _compile(scenario: Scenario, time_model: str, intent: str, options: PlanOptions, cache: PolicyCache) -> Compiled:
    opts = {"time_model": time_model, "intent": intent, "dt": options.dt, "max_phases": options.max_phases}
    model = scenario.model
    if options.unmodelled:  # only then in the key: the caches of the authored delays stay valid
        from planner.timing.delay_mixture import model_with_unmodelled

        opts["unmodelled"] = options.unmodelled
        model = model_with_unmodelled(model, options.unmodelled)
    key = cache_key("compiled", scenario.content_hash, opts)
    c = cache.load_compiled(key)
    if c is None:
        c = compile_model(model, dt=options.dt, time_model=time_model, intent=intent, max_phases=options.max_phases)
        c.report["unmodelled"] = options.unmodelled
        cache.store_compiled(key, c)
    return c


def solve_cached(
    compiled: Compiled,
    scenario: Scenario,
    *,
    solver: str,
    time_limit: float,
    precision: float,
    dt: float | None,
    max_phases: int | None,
    cache: PolicyCache,
    progress: Callable[[str], None] | None = None,
    max_iterations: int | None = None,
) -> tuple[AlphaVectorPolicy, dict[str, Any]]:
    """Solve a compiled model of ``scenario`` through the on-disk policy cache.

    The key is the scenario's content hash plus the compile and solve options, so
    ``comity verify``, ``comity serve`` and the arena share one solve.

    Returns:
        The policy (with the model's action names) and a report (solver, bounds,
        seconds, iterations, vectors, the cache key, whether it was ``cached``).

    Raises:
        planner.core.errors.ModelError: if the solver gives no alpha-vector policy.
    """
    from planner.solvers import get_solver

    r = compiled.report
    opts = {
        "time_model": r["time_model"],
        "intent": r["intent"],
        "dt": dt,
        "max_phases": max_phases,
        "solver": solver,
        "time_limit": time_limit,
        "precision": precision,
    }
    if r.get("unmodelled"):
        opts["unmodelled"] = r["unmodelled"]
    if max_iterations is not None:  # only then in the key: the caches of time-limited solves stay valid
        opts["max_iterations"] = int(max_iterations)
    key = cache_key("policy", scenario.content_hash, opts)
    hit = cache.load_policy(key)
    if hit is not None:
        pol, rep = hit
        if pol.n_states == compiled.pomdp.n_states:
            return pol, {**rep, "cached": True}
    built = get_solver(solver) if max_iterations is None else get_solver(solver, max_iterations=int(max_iterations))
    res = built.solve(compiled.pomdp, time_limit, precision, progress)
    pol = res.policy
    if not isinstance(pol, AlphaVectorPolicy):
        raise ModelError(f"solver {solver!r} did not give an alpha-vector policy")
    if not pol.action_names:
        pol = AlphaVectorPolicy(pol.alphas, pol.alpha_actions, tuple(compiled.pomdp.actions))
    rep = {
        "solver": res.solver,
        "value_lower": res.value_lower,
        "value_upper": res.value_upper,
        "seconds": res.seconds,
        "iterations": res.iterations,
        "converged": res.converged,
        "vectors": len(pol),
        "key": key,
    }
    cache.store_policy(key, pol, rep)
    return pol, {**rep, "cached": False}


def _solve(
    compiled: Compiled, scenario: Scenario, what: str, options: PlanOptions, cache: PolicyCache, quiet: bool
) -> tuple[AlphaVectorPolicy, dict[str, Any]]:
    label = f"solving {scenario.name} ({what}, {compiled.report['states']} states)"
    printer = ProgressLine(label, interval=0.5, width=150)
    try:
        return solve_cached(
            compiled,
            scenario,
            solver=options.solver,
            time_limit=options.time_limit,
            precision=options.precision,
            dt=options.dt,
            max_phases=options.max_phases,
            cache=cache,
            progress=None if quiet else printer,
            max_iterations=options.max_iterations,
        )
    finally:
        printer.end()


def _hidden_index(compiled: Compiled) -> dict[str, tuple[np.ndarray, ...]]:
    st = compiled.states
    out: dict[str, tuple[np.ndarray, ...]] = {}
    for name in st.hidden:
        v = st.variable_index(name)
        col = st.state_values[:, v]
        out[name] = tuple(np.flatnonzero(col == i) for i in range(len(st.values[v])))
    return out


def prepare(
    kind: str,
    scenario: Scenario,
    options: PlanOptions = PlanOptions(),
    *,
    cache: PolicyCache | None = None,
    quiet: bool = False,
) -> Plan:
    """Compile and solve a scenario for one controller kind (both cached on disk).

    Args:
        kind: one of :data:`POLICY_KINDS`.
        scenario: a loaded :class:`scenarios.loader.Scenario`.
        options: compile and solve options.
        cache: the cache (default: :class:`PolicyCache` at its default place).
        quiet: no progress on stderr.

    Returns:
        The plan.

    Raises:
        ValueError: if ``kind`` is not a policy kind.
        planner.core.errors.ModelError: if compiling or solving fails, the ``mdp``
            compilation's states do not line up with the hidden-intent one, or a
            grounding option names an event the model does not have.
    """
    if kind not in POLICY_KINDS:
        raise ValueError(f"unknown policy controller {kind!r} (one of: {', '.join(POLICY_KINDS)})")
    cache = cache or PolicyCache()
    t0 = time.perf_counter()
    tm, it = _COMPILE[kind]
    compiled = _compile(scenario, tm, it, options, cache)
    if kind == "mdp":
        acting = _compile(scenario, "phase", "observable", options, cache)
        if tuple(acting.pomdp.states) != tuple(compiled.pomdp.states):
            raise ModelError(f"scenario {scenario.name!r}: the observable-intent compilation has other states")
        policy, srep = _solve(acting, scenario, "intent observable", options, cache, quiet)
    else:
        policy, srep = _solve(compiled, scenario, f"{tm} time, hidden intent", options, cache, quiet)
    report = {
        "kind": kind,
        "scenario": scenario.name,
        "states": compiled.report["states"],
        "observations": compiled.report["observations"],
        "time_model": tm,
        "intent": "observable" if kind == "mdp" else it,
        "dt": compiled.report["dt"],
        "solve": srep,
        "prepare_seconds": time.perf_counter() - t0,
    }
    grounding = scenario.world.grounding.actions if scenario.world is not None else None
    return Plan(
        kind,
        scenario.name,
        scenario.content_hash,
        compiled,
        policy,
        report,
        options,
        _hidden_index(compiled),
        decision_rules(compiled, grounding),
    )


class PolicyController:
    """An NPC acting on an alpha-vector policy over a compiled model's belief.

    Args:
        plan: the plan (from :func:`prepare`).
        agent_id: the NPC's seat.
        tracker: also run a goal tracker (:mod:`npc_agent.tracking`) and log its
            posterior in ``last_decision["goals"]``.
        observed_start: start each episode's belief from what the NPC sees at its
            first tick (:func:`npc_agent.situated.observed_belief`: a town occurrence
            that starts from a situation) instead of the model's initial belief.

    Attributes:
        resyncs: this episode's belief updates that hit an observation of zero
            probability and were resynchronised (the ``"resync"`` rule of
            :mod:`planner.core.belief`); also in every decision record.
        decisions: this episode's decisions so far.
    """

    def __init__(self, plan: Plan, agent_id: str, *, tracker: bool = True, observed_start: bool = False) -> None:
        self.plan = plan
        self.observed_start = observed_start
        self.start: dict[str, Any] = {"from": "model", "seen": {}}
        self.agent_id = agent_id
        self.kind = plan.kind
        pomdp = plan.compiled.pomdp
        self._pomdp = pomdp
        self.updater = BeliefUpdater(pomdp, on_zero="resync")
        self._obs = ObservationIndex(pomdp.observations)
        self._actions = tuple(pomdp.actions)
        self._use_tracker = tracker
        self._world: World | None = None
        self.belief_vector: np.ndarray = pomdp.initial.copy()
        self.last_decision: dict[str, Any] | None = None
        self.decisions = 0
        self.resyncs = 0

    # ------------------------------------------------------------------ lifecycle
    def reset(self, world: World) -> None:
        """Start a new episode in ``world`` (called by :meth:`act` when the world changes)."""
        self._world = world
        hz = float(world.tick_hz)
        self.k = max(1, int(round(self.plan.report["dt"] * hz)))
        self.belief_vector = self._pomdp.initial.copy()
        self.start = {"from": "model", "seen": {}}
        if self.observed_start:
            from npc_agent.situated import observed_belief

            self.belief_vector, self.start = observed_belief(self.plan.compiled, world, self.agent_id)
        self._last_action: int | None = None
        self._next = world.tick
        self._macro = MacroStep(world, self.agent_id, courtesy=self.plan.options.courtesy, peek=self._peek)
        from npc_agent.shield import Shield

        self.shield = Shield(world, self.agent_id) if self.plan.options.shield else None
        self._carried: str | None = None
        self.last_decision = None
        self.decisions = 0
        self.resyncs = 0
        self.tracker: GoalTracker | None = None
        if self._use_tracker:
            from npc_agent.tracking import GoalTracker

            self.tracker = GoalTracker(world, observer=self.agent_id)

    def update(self, belief: np.ndarray, action: int, label: str) -> tuple[np.ndarray, str]:
        """One belief update with the world's observation label (:class:`planner.core.belief.BeliefUpdater`).

        Returns:
            ``(posterior, how)``: ``how`` is ``"update"``; ``"unknown"`` (a label the
            model does not have: prediction only); ``"resync"`` (probability zero after
            this belief: the world did something the model's timing rules out, such as
            crossing the bridge a step early; the updater's ``"resync"`` rule moves the
            belief to the states that agree with what it sees — its own position above
            all — instead of staying where the model expected it); or ``"impossible"``
            (no state gives the label after the action: prediction only).
        """
        o = self._obs(label)
        if o is None:
            return self.updater.predict(belief, action), "unknown"
        r = self.updater.update_flagged(belief, action, o)
        if not r.zero_probability:
            return r.belief, "update"
        return r.belief, "resync" if r.resynced else "impossible"

    def _peek(self) -> str | None:
        """The grounded action the policy would take now, mid-step, from the belief updated with what
        the NPC sees (noise drawn from a generator of its own: the world's is not touched); the belief
        and the decision record are not changed. ``None`` before the first decision."""
        if self._last_action is None or self._world is None:
            return None
        w = self._world
        label = w.grounder.observe(w.agent(self.agent_id).index, np.random.default_rng([int(w.tick), 17]))
        b, _ = self.update(self.belief_vector, self._last_action, label)
        a, _ = self.choose(b)
        rules = self.plan.rules
        return self._actions[a] if rules is None else rules.ground(a, b, self._carried).action

    def lookahead(self, belief: np.ndarray) -> np.ndarray:
        """Every action's one-step lookahead value at ``belief`` on the policy's value function:
        ``Q(b, a) = R(b, a) + discount * sum_o P(o | b, a) V(b_ao)`` (``V``: :meth:`AlphaVectorPolicy.value`)."""
        pomdp, pol = self._pomdp, self.plan.policy
        q = np.empty(len(pomdp.actions))
        for a in range(len(pomdp.actions)):
            pred = pomdp.T[a].T @ belief
            joint = np.asarray(pomdp.O[a].multiply(pred[:, None]).todense())
            po = joint.sum(axis=0)
            v = sum(float(po[o]) * pol.value(joint[:, o] / po[o]) for o in np.flatnonzero(po > 1e-12))
            q[a] = float(pomdp.R[a] @ belief) + pomdp.discount * v
        return q

    def choose(self, belief: np.ndarray) -> tuple[int, float]:
        """The policy's action and value at ``belief`` (for ``mdp``: at the conditioned belief).

        With :attr:`PlanOptions.keep_trying` (``pogsmdp`` and ``pomdp``), a ``wait`` that ties
        in lookahead value with an action that does something where the belief has at least
        half its mass gives way to the best such action."""
        a, value = self._choose(belief)
        rules = self.plan.rules
        if not self.plan.options.keep_trying or self.kind == "mdp" or rules is None or rules.active is None:
            return a, value
        if not rules.effectless[a]:
            return a, value
        act = rules.active
        q = self.lookahead(belief)
        best = float(q.max())
        # an action that does something where the belief has most of its mass, and loses nothing
        doing = [x for x in range(len(q)) if not rules.effectless[x] and float(belief[act[x]].sum()) >= 0.5]
        tied = [x for x in doing if q[x] >= max(float(q[a]), best) - TIE]
        if not tied:
            return a, value
        x = max(tied, key=lambda i: float(q[i]))
        return x, float(q[x])

    def _choose(self, belief: np.ndarray) -> tuple[int, float]:
        b = belief
        if self.kind == "mdp" and self.plan.hidden:
            b = belief.copy()
            for groups in self.plan.hidden.values():
                mass = np.array([b[g].sum() for g in groups])
                best = int(np.argmax(mass))
                for i, g in enumerate(groups):
                    if i != best:
                        b[g] = 0.0
            z = b.sum()
            b = b / z if z > 0 else belief
        return self.plan.policy.action_value(b)

    def decide(self, world: World) -> dict[str, Any]:
        """Make one decision now: observe, update, choose, ground (also records ``last_decision``)."""
        label = world.observe_symbol(self.agent_id)
        how = "initial"
        if self._last_action is not None:
            self.belief_vector, how = self.update(self.belief_vector, self._last_action, label)
            if how == "resync":
                self.resyncs += 1
        a, value = self.choose(self.belief_vector)
        self._last_action = a
        self.decisions += 1
        rules = self.plan.rules
        if rules is None:
            grounded, noop = self._actions[a], False
        else:
            g = rules.ground(a, self.belief_vector, self._carried)
            grounded, noop, self._carried = g.action, g.noop, g.persist
        marg = self.plan.compiled.marginals(self.belief_vector)
        hidden = {v: marg[v] for v in self.plan.hidden} if self.plan.hidden else {}
        self.last_decision = {
            "tick": int(world.tick),
            "kind": self.kind,
            "observation": label,
            "update": how,
            "resyncs": self.resyncs,
            "action": self._actions[a],
            "noop": noop,
            "grounded": grounded,
            "value": value,
            "intentions": hidden,
            "marginals": marg,
        }
        if how == "initial":
            self.last_decision["start"] = self.start
        return self.last_decision

    def act(self, world: World, rng: np.random.Generator) -> Action:
        """The move for this tick (decides every ``k`` ticks).

        Args:
            world: the world (read only).
            rng: unused (the policy is deterministic); part of the controller contract.
        """
        if world is not self._world:
            self.reset(world)
        if self.tracker is not None:
            self.tracker.observe(world)
        if world.tick >= self._next:
            d = self.decide(world)
            self._next = world.tick + self.k
            self._macro.start(d["grounded"])
        if self.tracker is not None and self.last_decision is not None:
            self.last_decision["goals"] = self.tracker.posterior()
        return self._macro.tick(None if self.shield is None else self.shield.filter)

    def belief(self) -> dict[str, Any] | None:
        """The last decision (for the session log's per-tick ``beliefs``)."""
        return self.last_decision


class ReactiveController:
    """The scenario's hand-written convention for the NPC seat (no model).

    Args:
        agent_id: the NPC's seat.
        preset: the scripted preset (``scripted:polite``).
        tracker: run a goal tracker and log its posterior.
        shield: put the social safety layer (:class:`npc_agent.shield.Shield`) below the
            rule, as below every policy NPC (the arena's ``reactive+shield``): to compare
            the rule and the policies under the same grid-level rules.
    """

    kind = "reactive"

    def __init__(
        self, agent_id: str, preset: str = "scripted:polite", *, tracker: bool = True, shield: bool = False
    ) -> None:
        self.agent_id = agent_id
        self.inner = make_scripted(preset, agent_id)
        self._use_tracker = tracker
        self._use_shield = shield
        self.shield: Any = None
        self._world: World | None = None
        self.tracker = None
        self.last_decision: dict[str, Any] | None = None

    def act(self, world: World, rng: np.random.Generator) -> Action:
        """The convention's move for this tick."""
        if world is not self._world:
            self._world = world
            self.tracker = None
            if self._use_tracker:
                from npc_agent.tracking import GoalTracker

                self.tracker = GoalTracker(world, observer=self.agent_id)
            if self._use_shield:
                from npc_agent.shield import Shield

                self.shield = Shield(world, self.agent_id)
        move = self.inner.act(world, rng)
        if self.shield is not None:
            move = self.shield.filter(move)
        if self.tracker is not None:
            self.tracker.observe(world)
            self.last_decision = {"tick": int(world.tick), "kind": "reactive", "goals": self.tracker.posterior()}
        return move

    def belief(self) -> dict[str, Any] | None:
        """The last tick's record (goal posterior) for the session log."""
        return self.last_decision
