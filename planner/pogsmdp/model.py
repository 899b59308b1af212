"""The factored POGSMDP model: variables, actions, timed events, observations, rewards.

A :class:`POGSMDPModel` is what a scenario's ``model:`` section becomes and what
:func:`planner.pogsmdp.compile.compile_model` turns into a POMDP. Every record is a frozen,
slotted dataclass; conditions are bound expressions of :mod:`planner.pogsmdp.expr`
(parsed once, evaluated on arrays of states, never ``eval``-ed).

The pieces, in the GSMDP reading of the seed's section 4.2:

* **State variables** (:class:`Variable`): finite domains; some are *hidden* (a
  person's intention) and carry a prior; the initial belief is the product of
  the variables' initial distributions.
* **Actions** (:class:`Action`) are the NPC's: a precondition and PPDDL-style
  probabilistic effects (:class:`Effect` cases, each a list of :class:`Outcome`). An
  action whose precondition is false in a state does nothing there.
* **Events** (:class:`Event`) are exogenous and timed: an enabling condition, a
  delay distribution (:mod:`planner.timing.delays`), probabilistic effects and a priority.
  Clock semantics are those of a GSMDP: a clock starts when its event becomes
  enabled, keeps running while it stays enabled, is discarded when the event is
  disabled; when it expires the event fires. People's behaviour is written as
  events whose ``agent`` is that person and whose conditions test the person's
  (hidden) intention, so it can be removed (:meth:`POGSMDPModel.without_agent`)
  when a verifier puts a fixed policy in its place.
* **Observations** (:class:`ObservationVar`): each observation variable draws a
  symbol from a distribution chosen by the first matching case (state reached and
  action taken); the observation is the tuple of all of them.
* **Agents** (:class:`Agent`): the NPC and every person have their own reward —
  a goal (success / failure reward paid when a terminal state is reached) plus
  per-step terms — composed into the global reward by a :class:`RewardRule`
  (sum, weights, and an extra penalty when several agents fail together).
* **Terminal** condition: terminal states are absorbing with zero reward.

The order of things inside one time step is documented in ``docs/compilation.md``
and implemented in :mod:`planner.pogsmdp.reach`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

from planner.core.errors import ModelError
from planner.pogsmdp.expr import Const, Expr
from planner.timing.delays import Delay

__all__ = [
    "Action",
    "Agent",
    "Effect",
    "Event",
    "Memoryless",
    "NPC",
    "ObservationCase",
    "ObservationVar",
    "Outcome",
    "POGSMDPModel",
    "RewardRule",
    "RewardTerm",
    "Variable",
]

#: Name of the agent that owns the actions unless told otherwise.
NPC = "npc"

ClockStart = Literal["fresh", "stationary"]


@dataclass(frozen=True, slots=True)
class Variable:
    """A finite-domain state variable.

    Attributes:
        name: the variable's name (an identifier).
        values: its value names, in order (comparisons ``<``/``>`` use this order).
        initial: prior probability of each value (sums to 1).
        hidden: whether the NPC cannot see it directly (an intention); the
            ``intent="observable"`` compilation reveals hidden variables.
        doc: a line of documentation.
    """

    name: str
    values: tuple[str, ...]
    initial: tuple[float, ...]
    hidden: bool = False
    doc: str = ""

    def index(self, value: str) -> int:
        """Index of a value name.

        Raises:
            ModelError: if ``value`` is not one of the variable's values.
        """
        try:
            return self.values.index(value)
        except ValueError:
            raise ModelError(f"{value!r} is not a value of {self.name!r} ({', '.join(self.values)})") from None


@dataclass(frozen=True, slots=True)
class Outcome:
    """One probabilistic outcome: with ``probability``, set variables.

    Attributes:
        probability: in ``[0, 1]``.
        assign: ``(variable index, value)`` pairs; a value is a value index (int)
            or a numeric expression (for a numeric variable; rounded to the nearest
            value and clamped to its domain).
    """

    probability: float
    assign: tuple[tuple[int, int | Expr], ...] = ()


@dataclass(frozen=True, slots=True)
class Effect:
    """A conditional effect: where ``when`` holds, one of ``outcomes`` happens.

    The outcomes' probabilities sum to at most 1; the remainder leaves the state
    unchanged. Within an action's or event's effect list the *first* case whose
    condition holds applies (PPDDL's ``when`` with an implicit ``else``).
    """

    when: Expr
    outcomes: tuple[Outcome, ...]


@dataclass(frozen=True, slots=True)
class Action:
    """An action of the NPC.

    Attributes:
        name: the action's name (as the compiled POMDP spells it).
        precondition: where false, the action does nothing.
        effects: conditional effects; the first matching case applies.
        agent: who takes it (the NPC unless a verifier reassigns it).
        doc: a line of documentation.
    """

    name: str
    precondition: Expr = Const(True)
    effects: tuple[Effect, ...] = ()
    agent: str = NPC
    doc: str = ""


@dataclass(frozen=True, slots=True)
class Memoryless:
    """How an event is made memoryless in the ``time_model="memoryless"`` compilation.

    By default the event fires with probability ``dt / mean`` per step of ``dt``
    (a geometric delay with the same mean). A scenario may instead give the
    per-step probability ``probability`` for steps of ``per`` seconds; for a step
    ``dt`` the probability is then ``1 - (1 - probability) ** (dt / per)``.
    """

    probability: float
    per: float


@dataclass(frozen=True, slots=True)
class Event:
    """An exogenous timed event.

    Attributes:
        name: identifier; its clock is called ``<name>_clock`` in state names.
        enabled: the enabling condition.
        delay: a :class:`planner.timing.delays.Delay` (times in seconds).
        effects: conditional effects applied when it fires.
        priority: events that fire in the same step apply in decreasing priority,
            ties in declaration order.
        agent: the person whose behaviour this is, or ``None`` for the environment.
        clock_start: ``"fresh"`` — at the start of an episode a clock of an enabled
            event starts at zero elapsed time; ``"stationary"`` — its elapsed time is
            unknown (the NPC arrives at a door that is already open), distributed
            as the age of a renewal process in equilibrium.
        memoryless: override of the memoryless mapping (see :class:`Memoryless`).
        doc: a line of documentation.
    """

    name: str
    enabled: Expr
    delay: Delay
    effects: tuple[Effect, ...]
    priority: int = 0
    agent: str | None = None
    clock_start: ClockStart = "fresh"
    memoryless: Memoryless | None = None
    doc: str = ""


@dataclass(frozen=True, slots=True)
class ObservationCase:
    """Where ``when`` holds after ``actions`` (``None``: any), draw with ``probabilities``."""

    when: Expr
    probabilities: tuple[float, ...]
    actions: tuple[str, ...] | None = None


@dataclass(frozen=True, slots=True)
class ObservationVar:
    """One observation variable: its symbols and the cases that give their distribution.

    The first case that matches the reached state and the action applies; where
    none does, every symbol is equally likely (the Cassandra files' ``uniform``).
    """

    name: str
    symbols: tuple[str, ...]
    cases: tuple[ObservationCase, ...]
    doc: str = ""


@dataclass(frozen=True, slots=True)
class RewardTerm:
    """A reward paid every step in which, before the action, ``when`` holds and the
    action is one of ``actions`` (``None``: any)."""

    reward: float
    when: Expr = Const(True)
    actions: tuple[str, ...] | None = None


@dataclass(frozen=True, slots=True)
class Agent:
    """One agent's reward: the NPC's or a person's.

    Attributes:
        name: the agent's name (``npc`` for the NPC by convention).
        kind: ``"npc"`` or ``"person"``.
        goal: evaluated in the terminal state reached; ``None``: no goal reward.
        success: reward when the goal holds there.
        failure: reward when it does not.
        terms: per-step reward terms.
        doc: a line of documentation.
    """

    name: str
    kind: Literal["npc", "person"] = "person"
    goal: Expr | None = None
    success: float = 0.0
    failure: float = 0.0
    terms: tuple[RewardTerm, ...] = ()
    doc: str = ""


@dataclass(frozen=True, slots=True)
class RewardRule:
    """How the agents' rewards make the global reward.

    ``global = sum_i weight_i * r_i`` (weights default to 1: ``sum``), plus
    ``simultaneous_failure`` once per step in which at least two agents fail
    their goals on reaching a terminal state.
    """

    weights: tuple[tuple[str, float], ...] = ()
    simultaneous_failure: float = 0.0

    def weight(self, agent: str) -> float:
        """The weight of an agent (1 unless declared)."""
        return dict(self.weights).get(agent, 1.0)


@dataclass(frozen=True, slots=True)
class POGSMDPModel:
    """A factored partially observable GSMDP.

    Attributes:
        name: the model's name.
        variables: state variables, in order.
        actions: the NPC's actions.
        events: timed exogenous events.
        observations: observation variables.
        agents: the agents and their rewards.
        reward_rule: how the agents' rewards combine.
        terminal: terminal condition (absorbing, zero reward); ``Const(False)``: none.
        discount: in ``(0, 1]``.
        horizon: steps an episode lasts at most (``None``: unbounded).
        step_seconds: the default compilation time step (the scenario's decision step).
        doc: free text.
    """

    name: str
    variables: tuple[Variable, ...]
    actions: tuple[Action, ...]
    events: tuple[Event, ...] = ()
    observations: tuple[ObservationVar, ...] = ()
    agents: tuple[Agent, ...] = ()
    reward_rule: RewardRule = field(default_factory=RewardRule)
    terminal: Expr = Const(False)
    discount: float = 0.95
    horizon: int | None = None
    step_seconds: float = 1.0
    doc: str = ""

    def __post_init__(self) -> None:
        for kind, items in (
            ("variable", self.variables),
            ("action", self.actions),
            ("event", self.events),
            ("observation", self.observations),
            ("agent", self.agents),
        ):
            seen: set[str] = set()
            for it in items:
                if it.name in seen:
                    raise ModelError(f"{kind} {it.name!r} is declared twice")
                seen.add(it.name)
        if not self.variables:
            raise ModelError("a model needs at least one state variable")
        if not self.actions:
            raise ModelError("a model needs at least one action")
        if not (0.0 < self.discount <= 1.0):
            raise ModelError(f"discount must be in (0, 1], got {self.discount}")
        if not self.step_seconds > 0:
            raise ModelError(f"step must be positive, got {self.step_seconds}")

    # ----------------------------------------------------------------- lookups
    @property
    def variable_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)

    @property
    def domains(self) -> dict[str, tuple[str, ...]]:
        """Variable name -> value names, in variable order (what expressions bind to)."""
        return {v.name: v.values for v in self.variables}

    def variable(self, name: str) -> Variable:
        """The variable called ``name``.

        Raises:
            ModelError: if there is none.
        """
        for v in self.variables:
            if v.name == name:
                return v
        raise ModelError(f"unknown variable {name!r} (variables: {', '.join(self.variable_names)})")

    def event(self, name: str) -> Event:
        """The event called ``name``.

        Raises:
            ModelError: if there is none.
        """
        for e in self.events:
            if e.name == name:
                return e
        raise ModelError(f"unknown event {name!r} (events: {', '.join(e.name for e in self.events)})")

    def agent(self, name: str) -> Agent:
        """The agent called ``name``.

        Raises:
            ModelError: if there is none.
        """
        for a in self.agents:
            if a.name == name:
                return a
        raise ModelError(f"unknown agent {name!r} (agents: {', '.join(a.name for a in self.agents)})")

    @property
    def hidden_variables(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables if v.hidden)

    # ----------------------------------------------------------------- variants
    def without_agent(self, agent: str) -> POGSMDPModel:
        """The model with a person's modelled behaviour (their events) removed.

        Their reward stays: a verifier puts a policy for them (or the NPC's fixed
        policy) in place of the removed events and solves for their response.

        Raises:
            ModelError: if no event belongs to ``agent``.
        """
        kept = tuple(e for e in self.events if e.agent != agent)
        if len(kept) == len(self.events):
            raise ModelError(f"no event belongs to agent {agent!r}")
        return replace(self, events=kept)

    def with_actions(self, actions: Sequence[Action]) -> POGSMDPModel:
        """The model with a different action set (for example a person's choices)."""
        return replace(self, actions=tuple(actions))

    def with_events(self, events: Sequence[Event]) -> POGSMDPModel:
        """The model with a different event set (for example the NPC's fixed policy as events)."""
        return replace(self, events=tuple(events))

    def events_of(self, agent: str | None) -> tuple[Event, ...]:
        """The events that model ``agent``'s behaviour (``None``: the environment's)."""
        return tuple(e for e in self.events if e.agent == agent)

    def describe(self) -> Mapping[str, object]:
        """A small summary for reports."""
        return {
            "name": self.name,
            "variables": {v.name: list(v.values) for v in self.variables},
            "hidden": list(self.hidden_variables),
            "actions": [a.name for a in self.actions],
            "events": [e.name for e in self.events],
            "observations": {o.name: list(o.symbols) for o in self.observations},
            "agents": [a.name for a in self.agents],
        }
