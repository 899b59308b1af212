"""Bridge between the world's grounding and a compiled model's indices.

The world already gives the NPC its perceived joint observation label
(``World.observe_symbol``, the compiled model's naming) and the grid move behind
an abstract action (``World.ground_action``). What is left for the NPC side:

* :class:`ObservationIndex` — label -> the model's observation index. A label the
  compiled model never produces (for example an ``intent=...`` part the observable
  compilation adds, or a combination the model rules out) maps to ``None``, and the
  controller then predicts without conditioning on it.
* :class:`DecisionRules` — the scenario's declared grounding options
  (``grounding.actions``: ``noop``, ``timed_by``, ``persist``; see
  :mod:`scenarios.world_grounding` and ``docs/scenarios.md``) over a compiled model's
  states: which abstract action a policy decision is carried out as. The generic
  controller knows no scenario; every special case is declared in the file.
* :class:`MacroStep` — how one abstract action is carried out over the ``k`` world
  ticks of one model step (``k = dt * tick_hz``). Every tick it re-grounds the action
  (``move`` = one step along a shortest path from where the NPC now stands). Once
  the NPC's own abstract position has changed (a noiseless observation channel such
  as ``position``: ``outside -> doorway``) the action has had its one abstract effect
  and the NPC holds still for the rest of the step, as in the model, where one
  ``back`` is one step out of the doorway and not four — unless the controller's
  ``peek`` (the policy asked now, from a belief updated with what the NPC sees at the
  new position) chooses the same action again: then it goes on with it, a step early,
  instead of standing in the doorway until the next decision while the door's timer
  runs (its next decision resynchronises to where it got, if the model's step did not
  allow that far).
* A courtesy reflex while holding still (a chosen ``wait``, a finished step, or a
  step the social safety layer refused): if its standing cell stopped someone's
  move on the last tick (the world's ``ticks_blocking`` counter went up), or is the
  next step of a person walking toward their goal next to it, it steps
  to a free neighbouring cell that keeps its own abstract position. The models
  assume that a waiting NPC is not in anyone's way (``robot == outside`` never
  blocks the passenger); on the grid, standing in front of a door does, and this is
  the smallest rule that makes the world agree with the model. It can be turned off
  (``courtesy=False``) to measure what it changes.
* Arrival off the paths: once the NPC has reached its own goal region and holds
  still (a finished step or a ``wait``), if its cell lies on a shortest path of another agent still on its way to a
  region goal, it steps to a free neighbouring cell of its goal region (same abstract
  position) that lies on none of those paths. On the bridge the first cell past the
  gate is the only way onto the bridge from the east bank: an NPC that stopped there
  blocked the waiting player for one tick before the reflex above moved it. Turned
  off with ``courtesy=False`` too.
* Served, off the counter: once a counter has served the NPC (its ``served`` goal), it
  walks to its seat's exit (``scripted: {exit: REGION}``, as the seat's convention does;
  without one it steps to a free cell outside the counter's serving region). The
  counter serves whoever stands there, and the queue model's ``npc == served`` frees
  the counter at once; on the grid a served NPC that kept standing at the counter (the
  persisting ``cut`` grounds to ``stay`` there) kept the queuing person right behind it
  from being served until closing, and one that only stepped beside the counter stood
  in that person's way out. Turned off with ``courtesy=False`` too. Once served, no abstract
  action is carried out any more (the model's ``served`` is absorbing): a persisting ``cut``
  walked the NPC back onto the counter every other tick, and a slow shopper behind it never
  stepped up before closing.
* A served person's way out: the courtesy reflex also steps aside when the NPC stands
  next to a person the counter has served and nearer than them to their seat's exit
  (``scripted: {exit: REGION}``): beside the counter, with the line on the other side,
  it was the served shopper's only way out, and they and the next in line stood there
  until closing.
* A detour: if a ``toward`` move was stopped by another agent on the last tick, the
  next step follows a shortest path that goes around the agents standing there (the
  world's own ``step_toward`` ignores them and would push into a browser who stands
  still, until the world calls it a deadlock). Under the social safety layer such a step
  never reaches the world (the layer refuses it), so a refused step into the cell of
  someone who stood still detours at once, through the layer too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from game_server.world import Action, World
from game_server.world.maps import UNREACHABLE
from planner.core.errors import ModelError

if TYPE_CHECKING:
    from planner.pogsmdp.compile import Compiled
    from scenarios.world_grounding import ActionGrounding

__all__ = ["DecisionRules", "Grounded", "MacroStep", "ObservationIndex", "decision_rules", "self_signature"]

_MOVES = (Action.NORTH, Action.SOUTH, Action.EAST, Action.WEST)


class ObservationIndex:
    """Map the world's joint observation labels to a compiled model's indices.

    Args:
        labels: the compiled model's observation names, in index order.
    """

    def __init__(self, labels: Sequence[str]) -> None:
        self.labels = tuple(labels)
        self._index = {s: i for i, s in enumerate(self.labels)}

    def __call__(self, label: str) -> int | None:
        """The index of ``label``, or ``None`` if the model has no such observation."""
        return self._index.get(label)


@dataclass(frozen=True, slots=True)
class Grounded:
    """How one policy decision is carried out.

    Attributes:
        action: the abstract action to carry out on the grid (``None``: stand still).
        noop: the model says the decided action does nothing here and its ``noop: stay``
            option made the NPC stand still (or walk a ``timed_by`` action instead).
        persist: what a later idle decision carries on (``None``: nothing).
    """

    action: str | None
    noop: bool
    persist: str | None


@dataclass(frozen=True, slots=True, eq=False)
class DecisionRules:
    """The declared grounding options of a scenario's actions, over a compiled model's states.

    Built by :func:`decision_rules`; applied by :meth:`ground` at every decision.

    Attributes:
        names: the model's action names, in index order.
        active: ``(A, S)`` bool: where each action does something in the model (its
            precondition holds and, if it has effects, one of their conditions);
            ``None`` without a POGSMDP model (a ``.pomdp`` file): no action is a no-op.
        effectless: per action, ``True`` if it has no effects in the model (a ``wait``).
        noop_stay: per action, its ``noop: stay`` option.
        persist: per action, its ``persist`` option.
        timed: ``(action index, (S,) bool)`` per action with ``timed_by``: where one of
            its events is enabled.
    """

    names: tuple[str, ...]
    active: np.ndarray | None
    effectless: tuple[bool, ...]
    noop_stay: tuple[bool, ...]
    persist: tuple[bool, ...]
    timed: tuple[tuple[int, np.ndarray], ...] = ()

    def ground(self, action: int, belief: np.ndarray, carried: str | None) -> Grounded:
        """The abstract action that decision ``action`` at ``belief`` is carried out as.

        In order: a ``noop: stay`` action that does nothing where the belief has more
        than half its mass is a no-op (stand still); an *idle* decision (a no-op, or an
        action without effects) becomes the first ``timed_by`` action whose events are
        enabled with belief at least one half, else goes on with ``carried`` (the last
        ``persist`` action). A decision that is not idle sets what is carried on: itself
        if it has ``persist``, else nothing.

        Args:
            action: the decided action's index.
            belief: the belief it was decided at, ``(S,)``.
            carried: what the last decisions carry on (from the previous :class:`Grounded`).

        Returns:
            The :class:`Grounded` decision.
        """
        act = self.active
        noop = act is not None and self.noop_stay[action] and float(belief[act[action]].sum()) < 0.5
        grounded: str | None = None if noop else self.names[action]
        idle = noop or (act is not None and self.effectless[action])
        if idle:
            timed = next((i for i, on in self.timed if float(belief[on].sum()) >= 0.5), None)
            if timed is not None:
                grounded = self.names[timed]  # the model's clock moves the NPC: walk
            elif carried is not None:
                grounded = carried  # no self-observation: finish what was started
            return Grounded(grounded, noop, carried)
        return Grounded(grounded, noop, grounded if self.persist[action] else None)


def decision_rules(compiled: Compiled, actions: Mapping[str, ActionGrounding] | None) -> DecisionRules:
    """The declared options of ``actions`` (a scenario's ``grounding.actions``) over ``compiled``'s states.

    Args:
        compiled: the compiled model the NPC's belief lives in.
        actions: the world grounding of each model action (``None``: no world; no options).

    Returns:
        The rules.

    Raises:
        ModelError: if a ``timed_by`` names an event the compiled model does not have.
    """
    from planner.pogsmdp.expr import evaluate

    names = tuple(compiled.pomdp.actions)
    A = len(names)
    opts = [None if actions is None else actions.get(n) for n in names]
    noop_stay = tuple(o is not None and o.noop == "stay" for o in opts)
    persist = tuple(o is not None and o.persist for o in opts)
    model = compiled.model
    if model is None:
        return DecisionRules(names, None, (False,) * A, noop_stay, persist)
    x = compiled.states.state_values
    S = x.shape[0]
    active = np.ones((A, S), dtype=bool)
    for i, act in enumerate(model.actions):
        m = np.asarray(evaluate(act.precondition, x), dtype=bool) & np.ones(S, dtype=bool)
        if act.effects:
            any_case = np.zeros(S, dtype=bool)
            for eff in act.effects:
                any_case |= np.asarray(evaluate(eff.when, x), dtype=bool)
            m &= any_case
        active[i] = m
    events = {e.name: e for e in model.events}
    timed: list[tuple[int, np.ndarray]] = []
    for i, o in enumerate(opts):
        if o is None or not o.timed_by:
            continue
        on = np.zeros(S, dtype=bool)
        for name in o.timed_by:
            if name not in events:
                raise ModelError(
                    f"grounding of action {names[i]!r}: timed_by {name!r} is not an event of the model "
                    f"(events: {', '.join(events)})"
                )
            on |= np.asarray(evaluate(events[name].enabled, x), dtype=bool) & np.ones(S, dtype=bool)
        timed.append((i, on))
    effectless = tuple(not a.effects for a in model.actions)
    return DecisionRules(names, active, effectless, noop_stay, persist, tuple(timed))


def self_signature(world: World, me: int) -> tuple[str, ...]:
    """The true symbols of the observer's noiseless channels (its own abstract position)."""
    g = world.grounder
    true = g.true_symbols(me)
    return tuple(true[c.name] for c, groups in g._channels if not groups)


class MacroStep:
    """Carries out one abstract action over the world ticks of one model step.

    Args:
        world: the world.
        agent_id: the NPC's seat.
        courtesy: step aside while holding still if standing in someone's way.
    """

    def __init__(
        self, world: World, agent_id: str, *, courtesy: bool = True, peek: Callable[[], str | None] | None = None
    ) -> None:
        self.world = world
        self.agent_id = agent_id
        self.me = world.agent(agent_id).index
        self.courtesy = courtesy
        self.peek = peek
        self.carried_on = 0  #: steps carried on past their abstract effect (``peek``)
        self.action: str | None = None
        self._start_sig: tuple[str, ...] = ()
        self._done = False
        self._blocking = 0
        self._blocked = 0

    def start(self, action: str | None) -> None:
        """Begin executing abstract ``action`` (at a decision tick); ``None``: stand still."""
        self.action = action
        self._start_sig = self_signature(self.world, self.me)
        self._done = False

    def tick(self, allow: Callable[[Action], Action] | None = None) -> Action:
        """The grid move for this tick.

        Args:
            allow: a filter of grid moves below the policy (the social safety layer,
                :meth:`npc_agent.shield.Shield.filter`): it returns the move itself or the
                move the NPC may make instead. A move it turns into ``STAY`` is a refused
                step, and the courtesy reflexes then apply as they do to a chosen ``STAY``
                (the NPC that may not walk on does not stand in the way it came to wait
                in); every reflex's move goes through ``allow`` too.

        Raises:
            game_server.world.WorldError: if the scenario does not ground the action.
        """
        w = self.world
        blocking = w.measures.ticks_blocking[self.me]
        blocked_someone = blocking > self._blocking
        self._blocking = blocking
        blocked = w.measures.ticks_blocked[self.me]
        was_blocked = blocked > self._blocked
        self._blocked = blocked
        if not self._done and self._start_sig and self_signature(w, self.me) != self._start_sig:
            self._done = True
            if self.peek is not None and self.action is not None and self.peek() == self.action:
                # the policy, asked now, takes the same action from the new abstract position: go on with it
                # instead of standing still for the rest of the step (its next decision sees where it got)
                self._done = False
                self._start_sig = self_signature(w, self.me)
                self.carried_on += 1
        # served: its goal is reached and the model's ``served`` is absorbing, so no abstract action has
        # anything left to do (a persisting ``cut`` would walk it back onto the counter it just left)
        idle = self._done or self.action is None or w.agents[self.me].served
        move = Action.STAY if idle else w.ground_action(self.agent_id, self.action)  # type: ignore[arg-type]
        if move != Action.STAY and was_blocked and self.action is not None:
            g = w.spec.grounding.actions.get(self.action)
            if g is not None and g.kind == "toward":  # someone stands in the way: walk around them
                move = self._detour(g.region)
        if allow is not None:
            wanted, move = move, allow(move)
            if move == Action.STAY and wanted != Action.STAY and self._into_someone_standing(wanted):
                move = self._detour_refused(wanted, allow)
        if move == Action.STAY and self.courtesy:
            off = self._off_counter()  # served: the counter's place is the next person's
            if off == Action.STAY:
                off = self._off_paths()  # a wait or a finished step alike, once arrived
            if off != Action.STAY:
                return off if allow is None else allow(off)
            if blocked_someone or self._in_the_way():
                aside = self._step_aside()
                return aside if allow is None else allow(aside)
        return move

    def _into_someone_standing(self, move: Action) -> bool:
        """Whether ``move`` steps into the cell of another agent who stood still on the last tick."""
        w = self.world
        j = w.map.step_to[w.agents[self.me].cell][move]
        other = w._occupied.get(j) if j >= 0 else None
        return other is not None and other != self.me and w.agents[other].still_ticks >= 1

    def _detour_refused(self, wanted: Action, allow: Callable[[Action], Action]) -> Action:
        """The move of a ``toward`` step that the safety layer refused (it stepped into someone standing
        there): one step around the agents standing in the way, through ``allow`` too; or stay.

        Without the layer the world counts the blocked step and the next tick detours; with it the
        step never reaches the world, and an NPC that decided to walk to the counter stood behind a
        browser who was not going anywhere until they wandered off.
        """
        g = self.world.spec.grounding.actions.get(self.action) if self.action is not None else None
        if g is None or g.kind != "toward":
            return Action.STAY
        alt = self._detour(g.region)  # type: ignore[arg-type]
        return Action.STAY if alt in (Action.STAY, wanted) else allow(alt)

    def _in_the_way(self) -> bool:
        """Whether the NPC stands on the next step of a person walking to their goal region.

        A person walking (moved on the last tick) who stands next to the NPC, with the NPC's
        cell closer to the person's goal than their own: they are about to be stopped by it.
        Stepping aside now, not after the world counts the block, frees the way a tick sooner.
        """
        w = self.world
        here = w.agents[self.me].cell
        row = w.map.step_to[here]
        for a in w.agents:
            if a.index == self.me or w.roles[a.id] != "person" or a.reached or a.goal is None:
                continue
            if a.goal.kind != "region" or a.goal.target not in w.map.regions:
                continue
            if a.cell == a.prev_cell or a.still_ticks != 0 or a.cell not in row:
                continue
            field = w.map.distance_field(a.goal.target)
            if field[here] < field[a.cell]:
                return True
        return self._on_a_way_out()

    def _on_a_way_out(self) -> bool:
        """Whether the NPC stands next to a served person, nearer than them to their seat's exit.

        A person the counter has served leaves for their seat's ``scripted: {exit: REGION}``;
        an NPC standing beside the counter on their way out (the other way being the line)
        held them there, and the next in line behind them, until closing.
        """
        w = self.world
        here = w.agents[self.me].cell
        row = w.map.step_to[here]
        for a in w.agents:
            if a.index == self.me or w.roles[a.id] != "person" or not a.served or a.cell not in row:
                continue
            out = a.seat.scripted.get("exit")
            if not isinstance(out, str) or out not in w.map.regions or a.cell in w.map.regions[out]:
                continue
            field = w.map.distance_field(out)
            if field[here] < field[a.cell]:
                return True
        return False

    def _paths(self) -> set[int]:
        """The cells on a shortest path of any other agent still on its way to a region goal."""
        w = self.world
        cells: set[int] = set()
        for a in w.agents:
            if a.index == self.me or a.goal is None or a.reached or a.goal.kind != "region":
                continue
            if a.goal.target not in w.map.regions:
                continue
            to_goal = w.map.distance_field(a.goal.target)
            from_a = w.map.field_to(frozenset((a.cell,)))
            total = to_goal[a.cell]
            if total >= UNREACHABLE:
                continue
            cells.update(c for c, (d, e) in enumerate(zip(from_a, to_goal, strict=True)) if d + e == total)
        return cells

    def _off_paths(self) -> Action:
        """After arriving: a move off the others' shortest paths within the goal region, or stay."""
        w = self.world
        me = w.agents[self.me]
        g = me.goal
        if g is None or not me.reached or g.kind != "region" or me.cell not in w.map.regions.get(g.target, ()):
            return Action.STAY
        paths = self._paths()
        if me.cell not in paths:
            return Action.STAY
        region = w.map.regions[g.target]
        return self._free_neighbour(lambda j: j in region and j not in paths)

    def _off_counter(self) -> Action:
        """Once served: a step toward the seat's exit (its ``scripted: {exit: REGION}``, the way
        the seat's convention leaves), else off the serving region of every counter; or stay.

        A counter serves whoever stands in its region (:meth:`game_server.world.World`'s
        service): a served NPC that stays there keeps everyone behind it from being served,
        and one that only steps beside it stands in the way of the next served person's exit.
        """
        w = self.world
        me = w.agents[self.me]
        if not me.served:
            return Action.STAY
        exit_region = me.seat.scripted.get("exit")
        if isinstance(exit_region, str) and exit_region in w.map.regions:
            if me.cell in w.map.regions[exit_region]:
                return Action.STAY
            return self._detour(exit_region)  # leave as the seat's convention leaves, around people
        serving: set[int] = set()
        for o in w.objects.values():
            if o.spec.serves is not None:
                serving |= w.map.regions.get(o.spec.serves.region, frozenset())
        if me.cell not in serving:
            return Action.STAY
        return self._free_neighbour(lambda j: j not in serving)

    def _detour(self, region: str) -> Action:
        """One step along a shortest path to ``region`` that goes around the other agents, or stay."""
        from collections import deque

        w = self.world
        here = w.agents[self.me].cell
        target = w.map.regions.get(region, frozenset())
        avoid = {c for c, i in w._occupied.items() if i != self.me} | set(w._blocked_cells)
        step_to = w.map.step_to
        dist = {c: 0 for c in target if c not in avoid}
        q = deque(dist)
        while q and here not in dist:
            i = q.popleft()
            for j in step_to[i][1:5]:
                if j >= 0 and j not in dist and j not in avoid:
                    dist[j] = dist[i] + 1
                    q.append(j)
        if here not in dist:
            return Action.STAY
        for a in _MOVES:
            j = step_to[here][a]
            if j >= 0 and dist.get(j, 1 << 30) < dist[here]:
                return a
        return Action.STAY

    def _step_aside(self) -> Action:
        """A move to a free neighbouring cell that keeps the NPC's abstract position, or stay."""
        return self._free_neighbour(lambda j: True)

    def _free_neighbour(self, allowed: Callable[[int], bool]) -> Action:
        """A move to a free, ``allowed`` neighbouring cell that keeps the abstract position, or stay.

        Of several, the one with the most free neighbours (out of corridors).
        """
        w = self.world
        me = w.agents[self.me]
        sig = self_signature(w, self.me)
        row = w.map.step_to[me.cell]
        best: tuple[int, Action] | None = None
        here = me.cell
        for a in _MOVES:
            j = row[a]
            if j < 0 or j in w._blocked_cells or j in w._occupied or not allowed(j):
                continue
            me.cell = j  # probe the abstract position there
            try:
                same = self_signature(w, self.me) == sig
            finally:
                me.cell = here
            if not same:
                continue
            # prefer the cell with the most free neighbours (out of corridors)
            free = sum(1 for b in _MOVES if w.map.step_to[j][b] >= 0 and w.map.step_to[j][b] not in w._occupied)
            if best is None or free > best[0]:
                best = (free, a)
        return Action.STAY if best is None else best[1]
