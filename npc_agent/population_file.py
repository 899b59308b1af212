"""Population files: the world's scripted people as data, independent of the NPC's model.

A population says how the scripted people of a run behave: per seat (or per role) a
mixture of person types, each with its convention, its parameters
(:class:`npc_agent.scripted.ScriptedParams`) and its own delays in the scenario
language's delay syntax. A person's type is drawn per episode from the run's seeded
generator (no draw when a seat has one type, so a one-type population plays exactly as
the preset it stands for). The presets ``polite``, ``rude``, ``hesitant``, ``slow``
and ``noisy`` are shipped population files (``npc_agent/populations/NAME.yaml``), so
``--players polite``, ``--players scripted:polite`` and ``--players FILE.yaml`` all
name a population. The format::

    population: 1                   # format version
    name: brisk_hesitant
    scenario: elevator              # optional: the scenario it is written for (checked)
    doc: "..."                      # optional
    types:                          # the mixture for every scripted seat; weights sum to 1
      brisk:    {weight: 0.7, preset: polite,
                 delays: {passenger_exits: {dist: uniform, low: 0.5 s, high: 1.5 s}}}
      hesitant: {weight: 0.3, preset: hesitant, speed: 2, patience: 3 s,
                 delays: {passenger_exits: {dist: lognormal, mean: 5 s, cv: 0.7}}}
    seats:                          # optional: per seat id or role, a type or {types: ...}
      player_1: {preset: rude}

A type's keys: ``weight`` (in a mixture), ``preset`` (start from a shipped one-type
population's parameters), ``convention`` (override the seat's), ``speed`` (move every
``speed`` ticks, an integer >= 1), ``hesitation`` (>= 0, scales the seat's hesitation
delay), ``rude`` and ``noise`` (probabilities), ``patience`` and ``door_patience``
(durations) and ``delays`` (event name -> delay: replaces the world's delay of that
event for this person's own draws: the hesitation and browsing delays its seat's
``scripted`` options name). Durations take ``ms``, ``s`` or ``min`` (a population
knows no tick rate).

Errors are :class:`scenarios.errors.ScenarioError` naming file, line, column and field,
like a scenario's; :meth:`Population.check` also locates a mismatch with a scenario (an
unknown seat, an event the world has no delay for) in the population file.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.durations import DurationError, TimeBase, parse_duration
from scenarios.errors import ScenarioError
from scenarios.source import YamlDoc, parse_yaml

__all__ = [
    "CONVENTIONS",
    "PersonType",
    "Population",
    "ScriptedParams",
    "SeatPopulation",
    "load_population",
    "parse_population",
    "population_controller_name",
    "resolve_population",
    "shipped_populations",
]

#: The conventions a scripted player can follow (:mod:`npc_agent.scripted` implements them).
CONVENTIONS = ("lift_passenger", "lift_boarder", "bridge", "queue", "goal")


@dataclass(frozen=True, slots=True)
class ScriptedParams:
    """How a scripted player behaves: a person type's parameters (:mod:`npc_agent.scripted` has what each does).

    Attributes:
        speed: moves every ``speed`` ticks.
        hesitation: scale of the seat's hesitation delay.
        rude: probability, drawn once an episode, of ignoring the convention.
        noise: probability a tick of a random move.
        patience: seconds the people inside must stand still before a boarder walks in.
        door_patience: seconds a boarder lets someone waiting by the door get off first.
    """

    speed: int = 1
    hesitation: float = 1.0
    rude: float = 0.0
    noise: float = 0.0
    patience: float = 1.5
    door_patience: float = 5.0


#: Where the shipped populations live (``NAME.yaml``).
SHIPPED_DIR = Path(__file__).resolve().parent / "populations"
#: The seat roles a ``seats:`` key may name instead of a seat id.
ROLES = ("npc", "person", "background")

_TOP_KEYS = ("population", "name", "scenario", "doc", "types", "seats")
_TYPE_KEYS = ("weight", "preset", "convention", "delays", "doc") + tuple(f.name for f in fields(ScriptedParams))
_TIME_PARAMS = ("patience", "door_patience")
_PROB_PARAMS = ("rude", "noise")

PathT = tuple[str | int, ...]


@dataclass(frozen=True, slots=True)
class PersonType:
    """One kind of person in a population.

    Attributes:
        name: the type's name (logged per episode).
        weight: its probability in its seat's mixture.
        params: its behaviour parameters.
        convention: the convention it follows instead of its seat's, or ``None``.
        delays: event name -> the delay it draws instead of the world's.
        delay_specs: event name -> that delay as written (seconds), for reports.
        where: event name -> the ``(path)`` of its delay in the file, for errors.
    """

    name: str
    weight: float
    params: ScriptedParams
    convention: str | None = None
    delays: Mapping[str, Any] = field(default_factory=dict)
    delay_specs: Mapping[str, Any] = field(default_factory=dict)
    where: Mapping[str, PathT] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class SeatPopulation:
    """The mixture of person types of one seat (or of every seat without its own)."""

    types: tuple[PersonType, ...]

    def draw(self, rng: np.random.Generator) -> PersonType:
        """The type of this episode's person: drawn by weight with one ``rng.random()``;
        a single type is returned without touching ``rng``."""
        if len(self.types) == 1:
            return self.types[0]
        u = float(rng.random())
        acc = 0.0
        for t in self.types:
            acc += t.weight
            if u < acc:
                return t
        return self.types[-1]


@dataclass(frozen=True, eq=False)
class Population:
    """A loaded population file.

    Attributes:
        name: its name.
        file: the file it was read from.
        scenario: the scenario it is written for, or ``None``.
        default: the mixture of seats without their own entry.
        seats: seat id or role -> its mixture.
        content_hash: sha256 of the file's text (logged with the runs).
        doc: its description.
    """

    name: str
    file: str
    scenario: str | None
    default: SeatPopulation
    seats: Mapping[str, SeatPopulation]
    content_hash: str
    doc: str = ""
    _doc: YamlDoc | None = None

    def for_seat(self, seat_id: str, role: str | None = None) -> SeatPopulation:
        """The mixture of ``seat_id`` (its own entry, else its role's, else the default)."""
        if seat_id in self.seats:
            return self.seats[seat_id]
        if role is not None and role in self.seats:
            return self.seats[role]
        return self.default

    def all_types(self) -> list[tuple[str, PersonType]]:
        """Every ``(seat key, type)`` pair (seat key ``""`` for the default mixture)."""
        out = [("", t) for t in self.default.types]
        for key, sp in self.seats.items():
            out.extend((key, t) for t in sp.types)
        return out

    def _error(self, path: PathT, message: str) -> ScenarioError:
        if self._doc is None:  # pragma: no cover - a population built in code
            return ScenarioError(self.file, 0, 0, ".".join(map(str, path)), message)
        return self._doc.error(path, message)

    def check(self, spec: Any) -> None:
        """Check that this population fits a world spec.

        Raises:
            ScenarioError: located in the population file, if it is written for another
                scenario, a ``seats:`` key is neither a seat of the world nor a role, or a
                type's delay names an event the world has no delay for.
        """
        if self.scenario is not None and self.scenario != spec.name:
            raise self._error(("scenario",), f"population {self.name!r} is written for scenario "
                              f"{self.scenario!r}, not {spec.name!r}")  # fmt: skip
        for key in self.seats:
            if key not in spec.seats and key not in ROLES:
                raise self._error(("seats", key), f"{key!r} is neither a seat of {spec.name!r} "
                                  f"({', '.join(spec.seats)}) nor a role ({', '.join(ROLES)})")  # fmt: skip
        for _key, t in self.all_types():
            for event, path in t.where.items():
                if event not in spec.delays:
                    known = ", ".join(sorted(spec.delays)) or "none"
                    msg = f"scenario {spec.name!r} has no delay for event {event!r} (it has: {known})"
                    raise self._error(path, msg)


def _duration(doc: YamlDoc, raw: Any, path: PathT) -> float:
    if isinstance(raw, str) and any(u in raw for u in ("tick", "step")):
        raise doc.error(path, f"{raw!r}: a population knows no tick rate or model step; use ms, s or min")
    try:
        return parse_duration(raw, TimeBase(), allow_zero=True)
    except DurationError as e:
        raise doc.error(path, str(e)) from None


def _number(doc: YamlDoc, raw: Any, path: PathT, lo: float, hi: float = math.inf) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw) or not lo <= raw <= hi:
        bound = f"between {lo:g} and {hi:g}" if math.isfinite(hi) else f"at least {lo:g}"
        raise doc.error(path, f"expected a number {bound}, got {raw!r}")
    return float(raw)


def _mapping(doc: YamlDoc, raw: Any, path: PathT, what: str) -> Mapping[str, Any]:
    if not isinstance(raw, dict):
        raise doc.error(path, f"expected a mapping ({what}), got {raw!r}")
    return raw


def _person_type(doc: YamlDoc, name: str, raw: Any, path: PathT, *, mixture: bool) -> PersonType:
    from scenarios.model_section import TIME_KEYS, parse_delay

    raw = _mapping(doc, raw, path, "a person type")
    for k in raw:
        if k not in _TYPE_KEYS:
            raise doc.error(path + (k,), f"unknown key {k!r} (a person type takes: {', '.join(_TYPE_KEYS)})")
    base = ScriptedParams()
    if "preset" in raw:
        preset = raw["preset"]
        if not isinstance(preset, str) or preset not in shipped_populations():
            known = ", ".join(shipped_populations())
            raise doc.error(path + ("preset",), f"unknown preset {preset!r} (one of: {known})")
        shipped = load_population(preset)
        if len(shipped.default.types) != 1 or shipped.seats:
            raise doc.error(path + ("preset",), f"preset {preset!r} is not a one-type population")
        base = shipped.default.types[0].params
    values: dict[str, Any] = {}
    for k in raw:
        p = path + (k,)
        if k == "speed":
            if isinstance(raw[k], bool) or not isinstance(raw[k], int) or raw[k] < 1:
                raise doc.error(p, f"expected an integer >= 1 (move every SPEED ticks), got {raw[k]!r}")
            values[k] = int(raw[k])
        elif k == "hesitation":
            values[k] = _number(doc, raw[k], p, 0.0)
        elif k in _PROB_PARAMS:
            values[k] = _number(doc, raw[k], p, 0.0, 1.0)
        elif k in _TIME_PARAMS:
            values[k] = _duration(doc, raw[k], p)
    convention = raw.get("convention")
    if convention is not None and convention not in CONVENTIONS:
        raise doc.error(path + ("convention",), f"unknown convention {convention!r} (one of: {', '.join(CONVENTIONS)})")
    weight = 1.0
    if "weight" in raw:
        weight = _number(doc, raw["weight"], path + ("weight",), 0.0, 1.0)
        if weight <= 0:
            raise doc.error(path + ("weight",), "a type's weight must be positive")
    elif mixture:
        raise doc.error(path, f"type {name!r}: a mixture of several types needs a weight for each")
    delays: dict[str, Any] = {}
    specs: dict[str, Any] = {}
    where: dict[str, PathT] = {}
    for event, d in _mapping(doc, raw.get("delays", {}), path + ("delays",), "event -> delay").items():
        p = path + ("delays", event)
        if isinstance(d, str):
            _duration(doc, d, p)
        elif isinstance(d, dict):
            for k, v in d.items():
                if k in TIME_KEYS and isinstance(v, str):
                    _duration(doc, v, p + (k,))
        else:
            raise doc.error(p, f"expected a delay (a duration or {{dist: ...}}), got {d!r}")
        delays[event] = parse_delay(doc, d, p, TimeBase())
        specs[event] = d
        where[event] = p
    return PersonType(
        name=name,
        weight=weight,
        params=replace(base, **values),
        convention=convention,
        delays=delays,
        delay_specs=specs,
        where=where,
    )


def _mixture(doc: YamlDoc, raw: Any, path: PathT) -> SeatPopulation:
    raw = _mapping(doc, raw, path, "type name -> person type")
    if not raw:
        raise doc.error(path, "no person types")
    several = len(raw) > 1
    types = tuple(_person_type(doc, str(n), t, path + (n,), mixture=several) for n, t in raw.items())
    total = sum(t.weight for t in types)
    if several and abs(total - 1.0) > 1e-6:
        raise doc.error(path, f"the types' weights sum to {total:g}, not 1")
    return SeatPopulation(types if several else (replace(types[0], weight=1.0),))


def parse_population(text: str, file: str = "<string>") -> Population:
    """Parse a population file's text.

    Raises:
        ScenarioError: on the first problem, naming file, line, column and field.
    """
    doc = parse_yaml(text, file)
    data = _mapping(doc, doc.data, (), "a population file")
    for k in data:
        if k not in _TOP_KEYS:
            raise doc.error((k,), f"unknown key {k!r} (a population file takes: {', '.join(_TOP_KEYS)})")
    if data.get("population") != 1:
        got = data.get("population")
        raise doc.error(("population",), f"expected 'population: 1' (the format version), got {got!r}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise doc.error(("name",), f"expected the population's name, got {name!r}")
    scenario = data.get("scenario")
    if scenario is not None and not isinstance(scenario, str):
        raise doc.error(("scenario",), f"expected a scenario name, got {scenario!r}")
    if "types" not in data:
        raise doc.error((), "no 'types:' (the person types and their weights)")
    default = _mixture(doc, data["types"], ("types",))
    seats: dict[str, SeatPopulation] = {}
    for key, entry in _mapping(doc, data.get("seats", {}), ("seats",), "seat or role -> person type").items():
        p: PathT = ("seats", key)
        if isinstance(entry, dict) and "types" in entry:
            if len(entry) > 1:
                raise doc.error(p, "a seat takes either {types: ...} or the keys of one person type, not both")
            seats[key] = _mixture(doc, entry["types"], p + ("types",))
        else:
            seats[key] = SeatPopulation((_person_type(doc, str(key), entry, p, mixture=False),))
    return Population(
        name=name,
        file=file,
        scenario=scenario,
        default=default,
        seats=seats,
        content_hash=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        doc=str(data.get("doc", "")),
        _doc=doc,
    )


@cache
def shipped_populations() -> tuple[str, ...]:
    """The names of the shipped populations (``npc_agent/populations/*.yaml``), sorted."""
    return tuple(sorted(p.stem for p in SHIPPED_DIR.glob("*.yaml")))


def resolve_population(name: str) -> Path:
    """The file of a population name: ``polite``, ``scripted:polite`` or a path to a YAML file.

    Raises:
        ValueError: if the name is neither a shipped population nor an existing file.
    """
    bare = name.split(":", 1)[1] if name.startswith("scripted:") else name
    if bare == "scripted":
        bare = "polite"
    if bare in shipped_populations():
        return SHIPPED_DIR / f"{bare}.yaml"
    p = Path(bare)
    if p.suffix in (".yaml", ".yml") or "/" in bare or "\\" in bare:
        if not p.is_file():
            raise ValueError(f"population file {bare!r} does not exist")
        return p
    raise ValueError(
        f"unknown population {name!r}: a shipped one ({', '.join(shipped_populations())}) or a population.yaml"
    )


def population_controller_name(name: str) -> str:
    """The controller name (``scripted:NAME``) that plays population ``name`` (``polite``,
    ``scripted:polite``, a path), for :func:`game_server.controllers.build_controller`."""
    if name == "scripted":
        return "scripted:polite"
    return name if name.startswith("scripted:") else f"scripted:{name}"


@cache
def _load_file(path: str, mtime: float) -> Population:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(path, 0, 0, "", f"cannot read population file: {e}") from None
    shown = p.name if p.parent == SHIPPED_DIR else path
    return parse_population(text, shown)


def load_population(name: str) -> Population:
    """Load a population by name (shipped, with or without ``scripted:``) or path (cached by file and mtime).

    Raises:
        ValueError: if the name resolves to no file (:func:`resolve_population`).
        ScenarioError: if the file is invalid (file:line:column: field: message).
    """
    path = resolve_population(name)
    return _load_file(str(path), path.stat().st_mtime)
