"""People models: an overlay on a scenario's model of people, for the NPC's planning only.

A people model (written by ``comity fit`` from session logs, or by hand, or as the
oracle of a population) replaces the delays of person-owned events, the priors of
hidden variables and the confusion of observation channels given a hidden variable::

    people_model: 1                 # format version
    scenario: elevator              # the scenario's name
    content_hash: "..."             # optional: checked against the scenario if present
    population: polite              # optional: what it was fitted from / describes
    events:                         # person-owned events: a delay in the scenario's delay syntax
      passenger_exits: {dist: lognormal, mean: 5 s, cv: 0.7}
    priors:                         # hidden variables' initial distributions
      intent: {exit: 0.5, stay: 0.5}
    observations:                   # a channel's symbols given a hidden variable's value
      cue: {given: intent, confusion: {exit: {px: 0.8, ps: 0.2}, stay: {px: 0.3, ps: 0.7}}}
    fit: {...}                      # optional: the fit's report (kept, not interpreted)

:func:`load_people_model` reads and checks the file (errors name file, line and field,
like the scenario loader's); :func:`apply_people_model` returns a new scenario whose
*model* plans with the overlay. The world section, and so the scripted players, are
unchanged: a people model never changes how the world's people behave. The result's
``content_hash`` differs (so compiled models and policies are cached apart); its
``people_model`` names the file and its hash, and ``world_hash`` keeps the scenario's
own hash for session logs and replay.

A confusion replaces, in the channel's cases, those that read only the given variable
and pick out one of its values (``intent == exit``, and a final catch-all case for the
value left); other cases (``door == closed``: ``ec``) stay as authored.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Final

import numpy as np

from planner.pogsmdp.expr import evaluate, variables_of
from planner.pogsmdp.model import ObservationVar, Variable
from scenarios.durations import TimeBase
from scenarios.errors import ScenarioError
from scenarios.model_section import parse_delay
from scenarios.source import YamlDoc, parse_yaml

__all__ = [
    "PEOPLE_MODEL_FORMAT",
    "PeopleModel",
    "apply_people_model",
    "load_people_model",
    "load_people_model_text",
    "people_model_info",
]

#: The format version this module reads and writes.
PEOPLE_MODEL_FORMAT: Final = 1
_KEYS = ("people_model", "scenario", "content_hash", "population", "events", "priors", "observations", "fit")
_TOL = 1e-6


@dataclass(frozen=True, slots=True)
class PeopleModel:
    """A loaded people model (see the module docstring).

    Attributes:
        path: the file.
        sha256: hash of the file's text (recorded in logs and arena JSON).
        scenario: the scenario's name it is for.
        content_hash: the scenario content hash it is for (``None``: not checked).
        population: the population it was fitted from or describes (``None``: not said).
        events: event name -> delay spec (raw, the scenario's delay syntax).
        priors: hidden variable -> value -> probability.
        observations: channel -> ``{"given": variable, "confusion": {value: {symbol: p}}}``.
        fit: the fit report, as written.
        doc: the parsed file (to locate errors found when applying it).
    """

    path: str
    sha256: str
    scenario: str
    content_hash: str | None = None
    population: str | None = None
    events: Mapping[str, Any] = field(default_factory=dict)
    priors: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    observations: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    fit: Mapping[str, Any] = field(default_factory=dict)
    doc: YamlDoc | None = None

    def info(self) -> dict[str, Any]:
        """What logs and arena JSON record: ``{path, sha256, scenario, population}``."""
        return {"path": self.path, "sha256": self.sha256, "scenario": self.scenario, "population": self.population}


def _distribution(doc: YamlDoc, raw: Any, path: tuple, what: str) -> dict[str, float]:
    if not isinstance(raw, dict) or not raw:
        raise doc.error(path, f"{what} must be a mapping of values to probabilities, got {raw!r}")
    out: dict[str, float] = {}
    for k, v in raw.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 1:
            raise doc.error(path + (k,), f"expected a probability between 0 and 1, got {v!r}")
        out[str(k)] = float(v)
    if abs(sum(out.values()) - 1.0) > _TOL:
        raise doc.error(path, f"{what}: probabilities sum to {sum(out.values()):.6g}, not 1")
    return out


def load_people_model_text(text: str, file: str = "<string>") -> PeopleModel:
    """Like :func:`load_people_model`, from text (``file`` is used in messages)."""
    doc = parse_yaml(text, file)
    data = doc.data
    if not isinstance(data, dict):
        raise doc.error((), "a people model is a mapping with 'people_model: 1' and 'scenario'")
    for k in data:
        if k not in _KEYS:
            raise doc.error((k,), f"unknown field {k!r} (expected one of: {', '.join(_KEYS)})")
    if data.get("people_model") != PEOPLE_MODEL_FORMAT:
        raise doc.error(
            ("people_model",), f"expected 'people_model: {PEOPLE_MODEL_FORMAT}', got {data.get('people_model')!r}"
        )
    scenario = data.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise doc.error(("scenario",), f"'scenario' must be the scenario's name, got {scenario!r}")
    for key in ("content_hash", "population"):
        if data.get(key) is not None and not isinstance(data[key], str):
            raise doc.error((key,), f"'{key}' must be a text, got {data[key]!r}")
    events = data.get("events") or {}
    if not isinstance(events, dict):
        raise doc.error(("events",), "events must be a mapping of event names to delays")
    for name, spec in events.items():
        if not isinstance(spec, str | dict):
            raise doc.error(("events", name), f"expected a delay (a duration or {{dist: ...}}), got {spec!r}")
        parse_delay(doc, spec, ("events", name), TimeBase())  # the syntax now, the scenario's ticks when applied
    raw_priors = data.get("priors") or {}
    if not isinstance(raw_priors, dict):
        raise doc.error(("priors",), "priors must be a mapping of hidden variables to distributions")
    priors = {str(v): _distribution(doc, d, ("priors", v), f"prior of {v!r}") for v, d in raw_priors.items()}
    raw_obs = data.get("observations") or {}
    if not isinstance(raw_obs, dict):
        raise doc.error(("observations",), "observations must be a mapping of channels to {given, confusion}")
    observations: dict[str, dict[str, Any]] = {}
    for ch, spec in raw_obs.items():
        p = ("observations", ch)
        if not isinstance(spec, dict) or set(spec) - {"given", "confusion"} or "given" not in spec:
            raise doc.error(p, "expected {given: VARIABLE, confusion: {value: {symbol: p}}}")
        conf = spec.get("confusion")
        if not isinstance(conf, dict) or not conf:
            raise doc.error(p + ("confusion",), "confusion must map each value of 'given' to symbol probabilities")
        observations[str(ch)] = {
            "given": str(spec["given"]),
            "confusion": {
                str(v): _distribution(doc, d, p + ("confusion", v), f"confusion of {ch!r} given {v!r}")
                for v, d in conf.items()
            },
        }
    fit = data.get("fit") or {}
    return PeopleModel(
        path=file,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        scenario=scenario,
        content_hash=data.get("content_hash"),
        population=data.get("population"),
        events=dict(events),
        priors=priors,
        observations=observations,
        fit=dict(fit) if isinstance(fit, dict) else {},
        doc=doc,
    )


def load_people_model(path: str | Path) -> PeopleModel:
    """Read and check a people-model file.

    Args:
        path: the YAML file.

    Returns:
        The people model (not yet checked against a scenario: :func:`apply_people_model` does that).

    Raises:
        ScenarioError: if the file cannot be read, is not valid YAML, has an unknown
            field or the wrong format version, a delay that does not parse, or a
            distribution that is not one (file, line, field in the message).
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(path), 0, 0, "", f"cannot read people model: {e}") from None
    return load_people_model_text(text, str(path))


def _err(pm: PeopleModel, path: tuple, msg: str) -> ScenarioError:
    if pm.doc is not None:
        return pm.doc.error(path, msg)
    return ScenarioError(pm.path, 0, 0, ".".join(map(str, path)), msg)


def _confused(
    pm: PeopleModel, ch: str, obs: ObservationVar, var: int, given: Variable, conf: Mapping
) -> ObservationVar:
    """The channel with the cases that pick out one value of ``given`` replaced by the confusion."""
    for v in conf:
        if v not in given.values:
            raise _err(pm, ("observations", ch, "confusion", v), f"{v!r} is not a value of {given.name!r}")
        for s in conf[v]:
            if s not in obs.symbols:
                raise _err(
                    pm,
                    ("observations", ch, "confusion", v, s),
                    f"{s!r} is not a symbol of channel {ch!r} ({', '.join(obs.symbols)})",
                )
    covered: set[int] = set()
    cases = []
    replaced = set()
    for case in obs.cases:
        reads = variables_of(case.when)
        if reads <= {var}:
            rows = np.zeros((len(given.values), var + 1), dtype=np.int64)
            rows[:, var] = np.arange(len(given.values))
            new = [i for i in np.flatnonzero(evaluate(case.when, rows)) if i not in covered]
            covered.update(int(i) for i in new)
            if len(new) == 1 and given.values[new[0]] in conf:
                d = conf[given.values[new[0]]]
                cases.append(replace(case, probabilities=tuple(float(d.get(s, 0.0)) for s in obs.symbols)))
                replaced.add(given.values[new[0]])
                continue
        cases.append(case)
    missing = [v for v in conf if v not in replaced]
    if missing:
        raise _err(
            pm,
            ("observations", ch, "confusion"),
            f"channel {ch!r} has no case that picks out {given.name} == {missing[0]} alone (nothing to replace)",
        )
    return replace(obs, cases=tuple(cases))


def apply_people_model(scenario: Any, pm: PeopleModel) -> Any:
    """A new scenario whose model plans with the people model (the world unchanged).

    Args:
        scenario: a loaded :class:`scenarios.loader.Scenario`.
        pm: the people model.

    Returns:
        The scenario with the overlay applied to ``model``; ``content_hash`` is a new hash
        of the scenario's and the file's, ``world_hash`` the scenario's own and
        ``people_model`` the file's :meth:`PeopleModel.info`.

    Raises:
        ScenarioError: if the people model is for another scenario or content hash, names
            an event that does not exist or is not a person's, a variable that is not
            hidden, a value or symbol that does not exist, or a delay that does not parse
            (located in the people-model file).
    """
    if getattr(scenario, "people_model", None) is not None:
        raise _err(pm, (), f"scenario {scenario.name!r} already has a people model ({scenario.people_model['path']})")
    if pm.scenario != scenario.name:
        raise _err(pm, ("scenario",), f"this people model is for scenario {pm.scenario!r}, not {scenario.name!r}")
    if pm.content_hash and pm.content_hash != scenario.content_hash:
        raise _err(
            pm,
            ("content_hash",),
            f"this people model was fitted for {pm.scenario!r} content hash {pm.content_hash}, but the scenario "
            f"(with its --set overrides) has content hash {scenario.content_hash}: fit again from logs of this "
            "version, or delete the file's content_hash line to apply it anyway",
        )
    model = scenario.model
    base = TimeBase(scenario.tick_hz, model.step_seconds)
    events = list(model.events)
    for name, spec in pm.events.items():
        idx = next((i for i, e in enumerate(events) if e.name == name), None)
        if idx is None:
            raise _err(pm, ("events", name), f"no event {name!r} (events: {', '.join(e.name for e in events)})")
        if events[idx].agent is None:
            raise _err(pm, ("events", name), f"event {name!r} is not a person's (it has no 'agent')")
        doc = pm.doc or YamlDoc(pm.path, {})
        events[idx] = replace(events[idx], delay=parse_delay(doc, spec, ("events", name), base))
    variables = list(model.variables)
    for vname, dist in pm.priors.items():
        idx = next((i for i, v in enumerate(variables) if v.name == vname), None)
        if idx is None or not variables[idx].hidden:
            hidden = ", ".join(model.hidden_variables) or "none"
            raise _err(pm, ("priors", vname), f"{vname!r} is not a hidden variable (hidden: {hidden})")
        v = variables[idx]
        for val in dist:
            if val not in v.values:
                raise _err(pm, ("priors", vname, val), f"{val!r} is not a value of {vname!r} ({', '.join(v.values)})")
        variables[idx] = replace(v, initial=tuple(float(dist.get(val, 0.0)) for val in v.values))
    observations = list(model.observations)
    for ch, spec in pm.observations.items():
        idx = next((i for i, o in enumerate(observations) if o.name == ch), None)
        if idx is None:
            names = ", ".join(o.name for o in observations)
            raise _err(pm, ("observations", ch), f"no observation channel {ch!r} (channels: {names})")
        vi = next((i for i, v in enumerate(variables) if v.name == spec["given"]), None)
        if vi is None:
            raise _err(pm, ("observations", ch, "given"), f"no variable {spec['given']!r}")
        observations[idx] = _confused(pm, ch, observations[idx], vi, variables[vi], spec["confusion"])
    new_model = replace(model, events=tuple(events), variables=tuple(variables), observations=tuple(observations))
    digest = hashlib.sha256(f"{scenario.content_hash}\n{pm.sha256}".encode()).hexdigest()
    return replace(
        scenario,
        model=new_model,
        content_hash=digest,
        world_hash=getattr(scenario, "world_hash", None) or scenario.content_hash,
        people_model=pm.info(),
    )


def people_model_info(scenario: Any, population: str | None = None) -> dict[str, Any] | None:
    """What a log header or arena JSON records about the people model a scenario plans with.

    Args:
        scenario: a scenario, with or without a people model applied.
        population: the population the run's people were drawn from (``None``: not said).

    Returns:
        ``{path, sha256, scenario, population (of the fit), run_population}`` or ``None``
        when the scenario plans with its authored model.
    """
    info = getattr(scenario, "people_model", None)
    if info is None:
        return None
    return {**dict(info), "run_population": population}
