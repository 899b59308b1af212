"""Study files: conditions, how participants are assigned to them, and what they are asked.

A study file is YAML::

    name: pilot
    scenario: elevator                 # the scenario every condition plays
    design: within                     # within (each participant plays every condition) | between
    counterbalance: balanced_latin_square   # within: balanced_latin_square | latin_square | none
    episodes_per_condition: 2
    seed: 100                          # episode seeds and the between-subjects assignment
    consent: "..."                     # shown once: at each participant's first episode
    instructions: "..."
    questionnaires: {instruments: [godspeed, custom], after: condition}   # or after: episode
    participants: [P01, P02, P03]      # optional: the participant codes handed out
    conditions:
      - {id: polite, npc: "scripted:polite", overrides: {door_time: "8 s"}, label: "..."}
      - {id: rude, npc: "scripted:rude"}

Rules:

- Participants are pseudonyms (the name they join with); the k-th distinct pseudonym
  gets row ``k`` of the design. Nothing else about a person is kept. With a
  ``participants`` list the pseudonyms are participant codes: only a listed code may
  join, code ``i`` (0-based) takes design row ``i``, and joining again with the same
  code resumes that participant's schedule (a mistyped code is refused instead of
  becoming a new participant).
- The consent is shown once per participant, in the welcome of their first episode;
  the instructions in every welcome.
- ``within``: row ``k`` of the Latin square is the participant's order of conditions.
  A balanced Latin square (Williams design) has each condition once in each position
  and each condition immediately followed by each other one exactly once; for an odd
  number of conditions it needs ``2n`` rows (the square and its mirror).
- ``between``: participants are assigned in permuted blocks (each block of ``n``
  participants gets each condition once, in an order drawn from the study's seed),
  so groups stay balanced.
- Questionnaires are asked after every episode (``after: episode``) or after the last
  episode of each condition block (``after: condition``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import yaml

from game_server.controllers import SeatControllers
from game_server.questionnaires import Instrument, InstrumentError, load_instrument, questionnaire_items

__all__ = [
    "Condition",
    "Episode",
    "Study",
    "StudyError",
    "StudyPlan",
    "balanced_latin_square",
    "build_study_server",
    "cyclic_latin_square",
    "describe_orders",
    "load_study",
]

_DESIGNS: Final = ("within", "between")
_COUNTERBALANCE: Final = ("balanced_latin_square", "latin_square", "none")


class StudyError(ValueError):
    """A study file is missing or malformed (the message names file and field)."""


def cyclic_latin_square(n: int) -> list[list[int]]:
    """The ``n x n`` cyclic Latin square: row ``r`` is ``r, r+1, ... (mod n)``.

    Raises:
        ValueError: if ``n < 1``.
    """
    if n < 1:
        raise ValueError(f"a Latin square needs at least one condition, got {n}")
    return [[(r + c) % n for c in range(n)] for r in range(n)]


def balanced_latin_square(n: int) -> list[list[int]]:
    """A Williams design: each condition once per position, first-order carry-over balanced.

    For even ``n``: ``n`` rows; the first is ``0, 1, n-1, 2, n-2, ...`` and row ``r``
    adds ``r`` (mod n), so every ordered pair of different conditions is adjacent
    exactly once. For odd ``n``: those ``n`` rows followed by their mirrors (``2n`` rows),
    so every ordered pair is adjacent exactly twice.

    Raises:
        ValueError: if ``n < 1``.
    """
    if n < 1:
        raise ValueError(f"a Latin square needs at least one condition, got {n}")
    first = [0]
    lo, hi = 1, n - 1
    for j in range(1, n):
        if j % 2 == 1:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2 == 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


@dataclass(frozen=True, slots=True)
class Condition:
    """One condition of a study.

    Attributes:
        id: short id, logged in every header (``conditions.condition``).
        npc: who drives the NPC seat (``comity serve --npc`` values).
        overrides: scenario parameter overrides.
        label: a description for reports.
    """

    id: str
    npc: str = "scripted"
    overrides: Mapping[str, str] = field(default_factory=dict)
    label: str = ""


@dataclass(frozen=True, slots=True)
class Episode:
    """One scheduled episode of one participant.

    Attributes:
        participant: the pseudonym.
        row: the participant's design row (arrival order).
        index: the episode's number for this participant (0-based).
        condition: the condition played.
        position: the condition's position in the participant's order (0-based).
        repeat: the episode's number within its condition block (0-based).
        questionnaire: whether the questionnaire is asked after it.
        seed: the world's seed.
    """

    participant: str
    row: int
    index: int
    condition: Condition
    position: int
    repeat: int
    questionnaire: bool
    seed: int


@dataclass(frozen=True, slots=True)
class Study:
    """A loaded study file."""

    name: str
    scenario: str
    design: str
    counterbalance: str
    conditions: tuple[Condition, ...]
    episodes_per_condition: int
    seed: int
    consent: str
    instructions: str
    instruments: tuple[Instrument, ...]
    questionnaire_after: str
    path: str = ""
    participants: tuple[str, ...] = ()

    @property
    def questionnaire(self) -> tuple[dict[str, Any], ...]:
        """The items asked (``episode_end.questionnaire``)."""
        return questionnaire_items(self.instruments)

    @property
    def episodes_per_participant(self) -> int:
        """Episodes a participant plays."""
        per = self.episodes_per_condition
        return per * (len(self.conditions) if self.design == "within" else 1)

    def order(self, row: int) -> list[Condition]:
        """The conditions of design row ``row`` in the order played."""
        n = len(self.conditions)
        if self.design == "between":
            block, pos = divmod(row, n)
            perm = np.random.default_rng([self.seed, 17, block]).permutation(n)
            return [self.conditions[int(perm[pos])]]
        if self.counterbalance == "none":
            return list(self.conditions)
        square = balanced_latin_square(n) if self.counterbalance == "balanced_latin_square" else cyclic_latin_square(n)
        return [self.conditions[i] for i in square[row % len(square)]]

    def episode(self, participant: str, row: int, index: int) -> Episode:
        """The ``index``-th episode (0-based) of the participant in design row ``row``.

        Raises:
            StudyError: if ``index`` is past the participant's last episode.
        """
        if not 0 <= index < self.episodes_per_participant:
            raise StudyError(
                f"study {self.name}: participant {participant} has played all {self.episodes_per_participant} episodes"
            )
        position, repeat = divmod(index, self.episodes_per_condition)
        cond = self.order(row)[position]
        ask = self.questionnaire_after == "episode" or repeat == self.episodes_per_condition - 1
        seed = self.seed + 1000 * row + index
        return Episode(participant, row, index, cond, position, repeat, ask and bool(self.instruments), seed)

    def to_welcome(self, consent: bool = True) -> dict[str, str]:
        """The welcome message's ``study`` field (consent and instructions only; never the condition).

        Args:
            consent: include the consent text (a participant's first episode only).

        Returns:
            ``{name, instructions}``, plus ``consent`` when asked for.
        """
        out = {"name": self.name, "instructions": self.instructions}
        if consent:
            out["consent"] = self.consent
        return out


def _fail(file: str, where: str, msg: str) -> StudyError:
    return StudyError(f"{file}: {where}: {msg}")


def load_study(path: str | Path) -> Study:
    """Load and check a study file.

    Raises:
        StudyError: if the file cannot be read, is not YAML, or a field is missing or
            wrong (the message names file and field); an unknown instrument too.
    """
    file = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise StudyError(f"{file}: cannot read study file: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise StudyError(f"{file}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise _fail(file, "top level", "a study file is a mapping")
    design = str(data.get("design", "within"))
    if design not in _DESIGNS:
        raise _fail(file, "field 'design'", f"{design!r} is not one of {', '.join(_DESIGNS)}")
    cb = str(data.get("counterbalance", "balanced_latin_square"))
    if cb not in _COUNTERBALANCE:
        raise _fail(file, "field 'counterbalance'", f"{cb!r} is not one of {', '.join(_COUNTERBALANCE)}")
    raw_conds = data.get("conditions")
    if not isinstance(raw_conds, list) or not raw_conds:
        raise _fail(file, "field 'conditions'", "needs a list of at least one condition")
    conds = []
    for i, c in enumerate(raw_conds):
        if not isinstance(c, dict) or not isinstance(c.get("id"), str):
            raise _fail(file, f"conditions[{i}]", "each condition needs an 'id'")
        ov = c.get("overrides") or {}
        if not isinstance(ov, dict):
            raise _fail(file, f"conditions[{i}].overrides", "must map parameter names to values")
        overrides = {str(k): str(v) for k, v in ov.items()}
        conds.append(Condition(c["id"], str(c.get("npc", "scripted")), overrides, str(c.get("label", ""))))
    ids = [c.id for c in conds]
    if len(set(ids)) != len(ids):
        raise _fail(file, "field 'conditions'", f"condition ids must be unique, got {ids}")
    per = data.get("episodes_per_condition", 1)
    if not isinstance(per, int) or per < 1:
        raise _fail(file, "field 'episodes_per_condition'", f"must be a positive integer, got {per!r}")
    seed = data.get("seed", 0)
    if not isinstance(seed, int):
        raise _fail(file, "field 'seed'", f"must be an integer, got {seed!r}")
    q = data.get("questionnaires") or {}
    if not isinstance(q, dict):
        raise _fail(file, "field 'questionnaires'", "must be a mapping with 'instruments' and 'after'")
    after = str(q.get("after", "episode"))
    if after not in ("episode", "condition"):
        raise _fail(file, "questionnaires.after", f"{after!r} is not episode or condition")
    try:
        instruments = tuple(load_instrument(str(n)) for n in q.get("instruments") or ())
        questionnaire_items(instruments)
    except InstrumentError as exc:
        raise _fail(file, "questionnaires.instruments", str(exc)) from None
    scenario = data.get("scenario")
    if not isinstance(scenario, str):
        raise _fail(file, "field 'scenario'", "names the scenario every condition plays")
    codes = data.get("participants") or []
    if not isinstance(codes, list) or not all(isinstance(c, str | int) and str(c).strip() for c in codes):
        raise _fail(file, "field 'participants'", "must be a list of participant codes (non-empty strings)")
    codes = [str(c).strip() for c in codes]
    if len(set(codes)) != len(codes):
        raise _fail(file, "field 'participants'", "participant codes must be unique")
    return Study(
        str(data.get("name", Path(file).stem)),
        scenario,
        design,
        cb,
        tuple(conds),
        per,
        seed,
        str(data.get("consent", "")).strip(),
        str(data.get("instructions", "")).strip(),
        instruments,
        after,
        file,
        tuple(codes),
    )


class StudyPlan:
    """A running study: hands each new instance the participant's next episode.

    The lobby calls :meth:`setup` when it opens an instance for a person; the plan
    counts each pseudonym's episodes and builds that episode's instance settings.

    Args:
        study: the study.
        base: the server's instance settings (log dir, tick rate, timeouts ...).
        make_world_for: ``overrides -> (scenario name, content hash, make_world(seed))``.
        controllers_for: ``condition -> SeatControllers`` (the command layer's, so
            ``game_server`` never imports ``npc_agent``; per condition, since a policy
            NPC is compiled from that condition's scenario overrides).
    """

    def __init__(
        self,
        study: Study,
        base: Any,
        make_world_for: Any,
        controllers_for: Callable[[Condition], SeatControllers],
    ) -> None:
        self.study = study
        self.base = base
        self.make_world_for = make_world_for
        self.controllers_for = controllers_for
        self.rows: dict[str, int] = {}
        self.played: dict[str, int] = {}
        self._cache: dict[tuple[tuple[str, str], ...], Any] = {}

    def resume(self, log_dir: str | Path) -> int:
        """Pick up a study after a server restart from the logs already in ``log_dir``.

        Each log of this study (header ``conditions.study``) restores its participant's
        design row and counts as a played episode, so nobody replays a condition or
        loses their place in the Latin square.

        Returns:
            The number of logs taken into account.
        """
        from game_server.session_log import LogError, read_log

        seen = 0
        for path in sorted(Path(log_dir).glob("*.jsonl")):
            try:
                header = read_log(path).header or {}
            except (LogError, OSError):
                continue
            cond = header.get("conditions") or {}
            if cond.get("study") != self.study.name or not cond.get("participant"):
                continue
            who = str(cond["participant"])
            self.rows[who] = int(cond.get("row", 0))
            self.played[who] = max(self.played.get(who, 0), int(cond.get("episode", 0)) + 1)
            seen += 1
        return seen

    def next_episode(self, participant: str) -> Episode:
        """The participant's next episode (a new pseudonym gets the next design row).

        Raises:
            StudyError: if the participant has played every episode, or the study lists
                participant codes and this is not one of them.
        """
        codes = self.study.participants
        if codes and participant not in codes:
            raise StudyError(
                f"study {self.study.name}: {participant!r} is not a participant code of this study "
                "(join with the code you were given: --name CODE)"
            )
        fresh = codes.index(participant) if codes else max(self.rows.values(), default=-1) + 1
        row = self.rows.setdefault(participant, fresh)
        return self.study.episode(participant, row, self.played.get(participant, 0))

    def setup(self, participant: str | None) -> tuple[Any, Any, Any, int]:
        """Settings for a new instance for ``participant``.

        Returns:
            ``(InstanceConfig, make_world, controllers, seed)``.

        Raises:
            StudyError: if the participant has played every episode (or gave no name).
        """
        import dataclasses

        if not participant:
            raise StudyError(f"study {self.study.name}: join with a pseudonym (--name)")
        ep = self.next_episode(participant)
        self.played[participant] = ep.index + 1
        key = tuple(sorted(ep.condition.overrides.items()))
        if key not in self._cache:
            self._cache[key] = self.make_world_for(dict(ep.condition.overrides))
        name, content_hash, make_world = self._cache[key]
        conditions = {
            **dict(self.base.conditions),
            "npc": ep.condition.npc,
            "overrides": dict(ep.condition.overrides),
            "study": self.study.name,
            "design": self.study.design,
            "condition": ep.condition.id,
            "participant": participant,
            "row": ep.row,
            "episode": ep.index,
            "position": ep.position,
            "repeat": ep.repeat,
            "order": [c.id for c in self.study.order(ep.row)],
        }
        seats = dict(self.base.seats)
        if ep.condition.npc == "remote":  # an NPC process connects with role npc
            from game_server.instance import SeatKind

            seats = {a: (SeatKind.REMOTE if k == SeatKind.NPC else k) for a, k in seats.items()}
        config = dataclasses.replace(
            self.base,
            seats=seats,
            scenario=name,
            content_hash=content_hash,
            conditions=conditions,
            questionnaire=self.study.questionnaire if ep.questionnaire else (),
            study=self.study.to_welcome(consent=ep.index == 0),  # consent once per participant
        )
        return config, make_world, self.controllers_for(ep.condition), ep.seed


def describe_orders(study: Study, rows: int) -> list[Sequence[str]]:
    """The condition orders of the first ``rows`` design rows (for reports and docs)."""
    return [[c.id for c in study.order(r)] for r in range(rows)]


def build_study_server(
    study_path: str | Path,
    seat_controllers: Callable[..., SeatControllers],
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    log_dir: str | None = "sessions",
    tick_hz: float | None = None,
    grace: float = 30.0,
    max_ticks: int = 100_000,
    fsync_every: int = 0,
    questionnaire_timeout_s: float = 300.0,
    limits: Mapping[str, Any] | None = None,
) -> Any:
    """A :class:`~game_server.server.GameServer` running a study (not started).

    Args:
        study_path: the study file.
        seat_controllers: ``seat_controllers(npc, scenario=...) -> SeatControllers``
            (``comity.commands.serve.seat_controllers``), called once per condition.
        host: interface to listen on.
        port: TCP port (0: any free one).
        log_dir: where session logs go.
        tick_hz: ticks a second (default: the scenario's).
        grace: seconds a dropped person's seat is held.
        max_ticks: hard cap on an episode's ticks.
        fsync_every: fsync session logs every N lines.
        questionnaire_timeout_s: how long answers are awaited.
        limits: :class:`~game_server.server.ServerConfig` limits (NPC secret, rates).

    Returns:
        The server; ``server.lobby.study`` is its :class:`StudyPlan`.

    Raises:
        StudyError: if the study file is bad.
        ScenarioError: if the scenario cannot be loaded with a condition's overrides.
        ValueError: for a scenario without a world or an unknown NPC kind.
    """
    from game_server.instance import InstanceConfig, SeatKind
    from game_server.server import GameServer, ServerConfig
    from game_server.world import World
    from scenarios.loader import load_scenario

    study = load_study(study_path)
    scenarios = {c.id: load_scenario(study.scenario, dict(c.overrides)) for c in study.conditions}
    first = scenarios[study.conditions[0].id]
    if first.world is None:
        raise ValueError(f"scenario {first.name!r} has no map/world section: it cannot be played")
    probe = World(first.world, study.seed)
    seats = {a: SeatKind.NPC for a in probe.agent_ids if probe.roles[a] == "npc"}
    by_condition: dict[str, SeatControllers] = {}
    for c in study.conditions:  # build (and compile) every condition's controllers before serving
        by_condition[c.id] = seat_controllers(c.npc, scenario=scenarios[c.id])

    def make_world_for(overrides: Mapping[str, str]) -> tuple[str, str, Any]:
        cond = next(c for c in study.conditions if dict(c.overrides) == dict(overrides))
        sc = scenarios[cond.id]
        spec = sc.world
        return sc.name, sc.content_hash, (lambda s: World(spec, s))

    base = InstanceConfig(
        scenario=first.name,
        content_hash=first.content_hash,
        tick_hz=float(tick_hz or first.tick_hz),
        seats=seats,
        log_dir=log_dir,
        grace_s=grace,
        max_ticks=max_ticks,
        conditions={"seats": {a: k.value for a, k in seats.items()}, "world_tick_hz": first.tick_hz},
        fsync_every=fsync_every,
        questionnaire_timeout_s=questionnaire_timeout_s,
        questionnaire=study.questionnaire,
        study=study.to_welcome(),
        start_on_action=True,
    )
    plan = StudyPlan(study, base, make_world_for, lambda cond: by_condition[cond.id])
    if log_dir is not None and Path(log_dir).is_dir():
        plan.resume(log_dir)
    server = GameServer(
        base,
        lambda s: World(first.world, s),
        by_condition[study.conditions[0].id],
        ServerConfig(host=host, port=port, **dict(limits or {})),
    )
    server.lobby.study = plan
    return server
