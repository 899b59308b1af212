"""Per-episode objective measures, read from session logs alone.

One :class:`EpisodeRecord` per log: who played which condition, whether the NPC and
the people reached their goals, how long it took, rewards, blocking, deadlock, and how
well the NPC's logged belief recognised the person's true intention. Subjective
answers are carried along (scored in :mod:`game_server.analysis.report`).

Rules: every number comes from the log's footer (``outcome`` and ``metrics``: the
world's own :meth:`World.outcome` and :meth:`World.metrics`) or its tick lines; a log
without a footer (a crash, a cut last line) is still read: it is marked incomplete
and its footer-only measures are ``None``. Time is world time: ticks divided by the
scenario's tick rate (``conditions.world_tick_hz``), not the server's wall rate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from game_server.session_log import SessionLogContents, read_log

__all__ = [
    "EpisodeRecord",
    "belief_on_truth",
    "episode_record",
    "intention_distribution",
    "read_records",
]


@dataclass(frozen=True, slots=True)
class EpisodeRecord:
    """The measures of one logged episode (one CSV row).

    Attributes:
        log: the log file.
        scenario: scenario name.
        condition: the study condition (else the NPC kind of the header).
        npc_kind: who drove the NPC seat.
        participant: the pseudonym of the person (``None`` without one).
        episode: the participant's episode number in a study.
        repeat: the episode's number within its condition block.
        position: the condition's position in the participant's order.
        seed: the world seed.
        complete: the log has a footer.
        truncated: the log's last line was cut.
        reason: why the episode ended (``goals``, ``end_condition``, ``deadlock``, ``max_ticks`` ...).
        ticks: ticks played.
        seconds: ticks in world seconds.
        success: the NPC reached its goal.
        person_success: every person with a goal reached it.
        joint_success: the NPC and every person with a goal reached their goals.
        time_to_goal_s: world seconds until the NPC reached its goal.
        reward: the NPC's return.
        person_reward: the people's mean return.
        team_reward: every agent's return, summed (the arena's ``team_reward``, the same name).
        modelled_return: the scenario's own discounted return along the episode, every
            declared reward counted, agents combined by the model's weights
            (:mod:`game_server.model_trajectory`; ``None`` where the log cannot be read
            through the scenario's abstraction).
        modelled_npc_return: the NPC agents' part of it.
        modelled_person_return: the person agents' part of it (summed).
        npc_ticks_blocking: ticks the NPC stood in someone's way.
        npc_ticks_blocked: ticks the NPC was blocked.
        person_ticks_blocked: ticks people were blocked (summed).
        intrusions: personal-space intrusions by the NPC.
        deadlock: the episode ended in (or counted) a deadlock.
        true_intention: the person's true intention (from the footer).
        belief_ticks: tick lines with an NPC belief about it.
        recognition_accuracy: share of those ticks whose most likely intention was the true one.
        final_p_true: the belief's probability of the true intention at the last such tick.
        mean_p_true: its mean over those ticks.
        answers: questionnaire item -> value (the person's).
    """

    log: str
    scenario: str
    condition: str
    npc_kind: str
    participant: str | None
    episode: int | None
    repeat: int | None
    position: int | None
    seed: int | None
    complete: bool
    truncated: bool
    reason: str | None
    ticks: int
    seconds: float
    success: bool | None
    person_success: bool | None
    joint_success: bool | None
    time_to_goal_s: float | None
    reward: float | None
    person_reward: float | None
    team_reward: float | None
    modelled_return: float | None
    modelled_npc_return: float | None
    modelled_person_return: float | None
    npc_ticks_blocking: int | None
    npc_ticks_blocked: int | None
    person_ticks_blocked: int | None
    intrusions: int | None
    deadlock: bool | None
    true_intention: str | None
    belief_ticks: int
    recognition_accuracy: float | None
    final_p_true: float | None
    mean_p_true: float | None
    answers: Mapping[str, float] = field(default_factory=dict)

    def row(self) -> dict[str, Any]:
        """A flat dict for CSV/JSON (answers as ``q_<item>`` columns)."""
        out = asdict(self)
        answers = out.pop("answers")
        for k, v in sorted(answers.items()):
            out[f"q_{k}"] = v
        return out


def intention_distribution(entry: Any, person: str | None = None) -> dict[str, float] | None:
    """The NPC's distribution over a person's intention from one logged belief entry.

    Accepts the policy controllers' ``last_decision`` (``intentions: {var: {value: p}}``,
    then the goal tracker's ``goals: {person: {goal: p}}``), a flat ``{value: p}``
    or ``{person: {value: p}}``.

    Returns:
        ``{intention: p}``, or ``None`` if the entry holds no such distribution.
    """
    if not isinstance(entry, Mapping):
        return None

    def flat(d: Any) -> dict[str, float] | None:
        if isinstance(d, Mapping) and d and all(isinstance(v, int | float) for v in d.values()):
            return {str(k): float(v) for k, v in d.items()}
        return None

    ints = entry.get("intentions")
    if isinstance(ints, Mapping) and ints:
        got = flat(next(iter(ints.values())))
        if got:
            return got
    goals = entry.get("goals")
    if isinstance(goals, Mapping) and goals:
        got = flat(goals.get(person) if person in goals else next(iter(goals.values())))
        if got:
            return got
    got = flat(entry)
    if got:
        return got
    if person is not None and isinstance(entry.get(person), Mapping):
        return flat(entry[person])
    return None


def belief_on_truth(
    contents: SessionLogContents, npc: str, person: str | None, truth: str | None
) -> list[tuple[int, float, bool]]:
    """Per tick with a belief: ``(tick, P(true intention), most likely == true)``.

    Args:
        contents: the log.
        npc: the NPC seat whose logged beliefs are read.
        person: the person the belief is about.
        truth: the person's true intention (from the footer).

    Returns:
        The series (empty without beliefs or without the true intention); a tie for the
        most likely intention does not count as recognised.
    """
    if truth is None:
        return []
    out = []
    for rec in contents.ticks:
        beliefs = rec.get("beliefs")
        if not isinstance(beliefs, Mapping) or npc not in beliefs:
            continue
        dist = intention_distribution(beliefs[npc], person)
        if not dist or truth not in dist:
            continue
        p = dist[truth]
        best = max(dist.values())
        out.append(
            (
                int(rec.get("tick", 0)),
                p,
                math.isclose(p, best) and sum(math.isclose(v, best) for v in dist.values()) == 1,
            )
        )
    return out


def _f(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else None


def episode_record(contents: SessionLogContents) -> EpisodeRecord:
    """Measure one log.

    Args:
        contents: the log, read with :func:`game_server.session_log.read_log` (a cut
            last line is fine).

    Returns:
        Its record; footer-only measures are ``None`` when the log has no footer.
    """
    header = contents.header or {}
    cond = dict(header.get("conditions") or {})
    seats = dict(header.get("seats") or {})
    roles = {a: (s or {}).get("role") for a, s in seats.items()}
    footer = contents.footer
    outcome = (footer or {}).get("outcome") or {}
    metrics = (footer or {}).get("metrics") or {}
    o_agents = outcome.get("agents") or {}
    m_agents = metrics.get("agents") or {}
    if not roles and o_agents:
        roles = {a: v.get("role") for a, v in o_agents.items()}
    npcs = [a for a, r in roles.items() if r == "npc"]
    people = [a for a, r in roles.items() if r == "person"]
    npc = npcs[0] if npcs else None
    humans = [a for a in people if (seats.get(a) or {}).get("participant")]
    person = humans[0] if humans else (people[0] if people else None)
    hz = float(cond.get("world_tick_hz") or header.get("world_tick_hz") or header.get("tick_hz") or 10.0)
    last_tick = int(contents.ticks[-1].get("tick", 0)) if contents.ticks else 0
    ticks = int(footer["ticks"]) if footer and isinstance(footer.get("ticks"), int) else last_tick

    def goal_ok(a: str) -> bool | None:
        v = o_agents.get(a) or {}
        if v.get("goal") is None:
            return None
        return bool(v.get("goal_reached"))

    success = goal_ok(npc) if npc and footer else None
    if footer:
        pg = [goal_ok(a) for a in people]
        pg = [g for g in pg if g is not None]
        person_success = all(pg) if pg else None
        joint = None if success is None or person_success is None else (success and person_success)
    else:
        person_success = joint = None
    t_goal = None
    if npc and success:
        tr = (o_agents.get(npc) or {}).get("tick_reached")
        t_goal = float(tr) / hz if isinstance(tr, int) else None
    truth = (o_agents.get(person) or {}).get("intention") if person else None
    series = belief_on_truth(contents, npc, person, truth) if npc else []
    episode_m = metrics.get("episode") or {}
    participant = cond.get("participant") or ((seats.get(person) or {}).get("participant") if person else None)
    answers: dict[str, float] = {}
    for a in contents.answers:
        if person is None or a.get("seat") in (None, person):
            answers[str(a.get("item"))] = float(a.get("value"))
    nm = m_agents.get(npc) or {} if npc else {}
    modelled = _modelled(contents)
    return EpisodeRecord(
        log=contents.path,
        scenario=str(header.get("scenario", "")),
        condition=str(cond.get("condition") or cond.get("npc") or "unknown"),
        npc_kind=str(cond.get("npc", "")),
        participant=participant,
        episode=cond.get("episode"),
        repeat=cond.get("repeat"),
        position=cond.get("position"),
        seed=header.get("seed"),
        complete=footer is not None,
        truncated=contents.truncated,
        reason=(footer or {}).get("reason") if footer else None,
        ticks=ticks,
        seconds=ticks / hz,
        success=success,
        person_success=person_success,
        joint_success=joint,
        time_to_goal_s=t_goal,
        reward=_f((o_agents.get(npc) or {}).get("reward")) if npc and footer else None,
        person_reward=(
            sum(_f((o_agents.get(a) or {}).get("reward")) or 0.0 for a in people) / len(people)
            if people and footer
            else None
        ),
        team_reward=sum(_f(v.get("reward")) or 0.0 for v in o_agents.values()) if footer and o_agents else None,
        modelled_return=modelled[0],
        modelled_npc_return=modelled[1],
        modelled_person_return=modelled[2],
        npc_ticks_blocking=nm.get("ticks_blocking") if footer else None,
        npc_ticks_blocked=nm.get("ticks_blocked") if footer else None,
        person_ticks_blocked=sum(int((m_agents.get(a) or {}).get("ticks_blocked") or 0) for a in people)
        if footer
        else None,
        intrusions=nm.get("personal_space_intrusions") if footer else None,
        deadlock=bool(episode_m.get("deadlock")) if footer and "deadlock" in episode_m else None,
        true_intention=truth,
        belief_ticks=len(series),
        recognition_accuracy=(sum(ok for _t, _p, ok in series) / len(series)) if series else None,
        final_p_true=series[-1][1] if series else None,
        mean_p_true=(sum(p for _t, p, _ok in series) / len(series)) if series else None,
        answers=answers,
    )


def _modelled(contents: SessionLogContents) -> tuple[float | None, float | None, float | None]:
    """``(total, npc part, people part)`` of the log's modelled return (``None`` each if it has none)."""
    from game_server.model_trajectory import logged_modelled_return

    m = logged_modelled_return(contents) if contents.footer is not None else None
    if m is None:
        return None, None, None
    kinds = m.get("kinds", {})
    npc = sum(v for a, v in m["agents"].items() if kinds.get(a) == "npc")
    person = sum(v for a, v in m["agents"].items() if kinds.get(a) == "person")
    return m["total"], npc, person


def read_records(paths: Sequence[str | Path]) -> tuple[list[EpisodeRecord], list[SessionLogContents]]:
    """Read and measure logs.

    Raises:
        LogError: if a log has a broken line other than a cut last line.
        OSError: if a file cannot be read.
    """
    contents = [read_log(p) for p in paths]
    return [episode_record(c) for c in contents], contents
