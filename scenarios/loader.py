"""Load a scenario: YAML text -> validated, frozen :class:`Scenario`.

The steps, each of which may raise a located :class:`~scenarios.errors.ScenarioError`
(never a traceback):

1. read and parse the YAML, keeping every value's line and column;
2. resolve ``parameters:`` and apply command-line overrides (``--set noise=0.4``);
3. substitute ``${...}`` everywhere else, then expand ``model.indices``
   (:mod:`scenarios.templating`);
4. validate against ``scenarios/schema.json`` (:mod:`scenarios.schema_check`);
5. build the POGSMDP model (:mod:`scenarios.model_section`);
6. if the file has ``map:``/``world:``/``grounding:`` sections, hand them to
   :func:`scenarios.world_spec.parse_world` with the model's event delays.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from planner.pogsmdp.model import POGSMDPModel
from scenarios.errors import ScenarioError
from scenarios.model_section import parse_model
from scenarios.schema_check import validate_doc
from scenarios.source import YamlDoc, parse_yaml
from scenarios.templating import expand_indices, index_values, substitute_parameters
from scenarios.world_spec import WorldSpec, parse_world

__all__ = [
    "DATA_DIR",
    "Parameter",
    "Scenario",
    "list_scenarios",
    "load_scenario",
    "load_scenario_text",
    "prepare_document",
    "resolve_scenario_path",
]

#: Where the shipped scenarios live.
DATA_DIR = Path(__file__).with_name("data")


@dataclass(frozen=True, slots=True)
class Parameter:
    """A declared parameter: its default, bounds and documentation."""

    name: str
    default: float | int | str
    minimum: float | None = None
    maximum: float | None = None
    doc: str = ""


@dataclass(frozen=True, slots=True)
class Scenario:
    """A loaded scenario.

    Attributes:
        name: the scenario's name (``name:`` or the file's stem).
        path: the file it came from.
        content_hash: sha256 (hex) of the file text and the overrides.
        parameters: every parameter's final value (defaults with overrides applied).
        tick_hz: world ticks per second.
        model: the POGSMDP model.
        world: the world spec, or ``None`` for a scenario without ``map:``/``world:``/``grounding:``.
        declared: the declared parameters (defaults, bounds, docs).
        overrides: the overrides that were applied, as given.
        doc: the scenario's description.
        world_hash: with a people model applied, the scenario's own content hash (what
            session logs record and replay checks); ``None`` otherwise.
        people_model: with a people model applied (:mod:`scenarios.people_model`), its
            ``{path, sha256, scenario, population}``; ``None`` otherwise.
    """

    name: str
    path: str
    content_hash: str
    parameters: Mapping[str, Any]
    tick_hz: float
    model: POGSMDPModel
    world: WorldSpec | None = None
    declared: tuple[Parameter, ...] = ()
    overrides: Mapping[str, str] = field(default_factory=dict)
    doc: str = ""
    world_hash: str | None = None
    people_model: Mapping[str, Any] | None = None

    @property
    def log_hash(self) -> str:
        """The content hash session logs record: the scenario file's (a people model changes only the plan)."""
        return self.world_hash or self.content_hash


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios (files in ``scenarios/data/``), sorted."""
    return sorted(p.stem for p in DATA_DIR.glob("*.yaml"))


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A shipped scenario's name or a path -> the file.

    Raises:
        ScenarioError: if neither a file of that path nor a shipped scenario of that name exists.
    """
    p = Path(name_or_path)
    if p.is_file():
        return p
    for cand in (DATA_DIR / f"{name_or_path}.yaml", DATA_DIR / f"{name_or_path}"):
        if cand.is_file():
            return cand
    shipped = ", ".join(list_scenarios()) or "none"
    raise ScenarioError(str(name_or_path), 0, 0, "", f"no such scenario file or shipped scenario (shipped: {shipped})")


def _parameters(doc: YamlDoc, overrides: Mapping[str, str]) -> tuple[tuple[Parameter, ...], dict[str, Any]]:
    data = doc.data
    raw = data.get("parameters", {}) if isinstance(data, dict) else {}
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise doc.error(("parameters",), "expected a mapping of parameter names to values")
    declared = []
    for name, spec in raw.items():
        p = ("parameters", name)
        if isinstance(spec, dict):
            unknown = [k for k in spec if k not in ("default", "min", "max", "doc")]
            if unknown:
                raise doc.error(
                    p + (unknown[0],), f"unknown field {unknown[0]!r} (expected one of: default, min, max, doc)"
                )
            if "default" not in spec:
                raise doc.error(p, "missing required field 'default'")
            default = spec["default"]
            lo, hi = spec.get("min"), spec.get("max")
            for key, b in (("min", lo), ("max", hi)):
                if b is not None and (isinstance(b, bool) or not isinstance(b, int | float)):
                    raise doc.error(p + (key,), f"expected a number, got {b!r}")
            par = Parameter(name, default, lo, hi, str(spec.get("doc", "")))
        else:
            par = Parameter(name, spec)
        if isinstance(par.default, bool) or not isinstance(par.default, int | float | str):
            raise doc.error(p, f"expected a number or a duration, got {par.default!r}")
        _check_bounds(doc, par, par.default, p, "default")
        declared.append(par)
    values: dict[str, Any] = {par.name: par.default for par in declared}
    known = {par.name: par for par in declared}
    for key, text in overrides.items():
        if key not in known:
            names = ", ".join(known) or "none"
            raise ScenarioError(
                doc.file, 0, 0, f"parameters.{key}", f"--set {key}: no such parameter (parameters: {names})"
            )
        par = known[key]
        try:
            value = yaml.safe_load(str(text)) if str(text).strip() and len(str(text)) <= 200 else text
        except (yaml.YAMLError, ValueError, RecursionError):
            value = text
        if isinstance(par.default, int | float) and not isinstance(par.default, bool):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ScenarioError(
                    doc.file, 0, 0, f"parameters.{key}", f"--set {key}={text}: expected a number, got {text!r}"
                )
            if isinstance(par.default, float):
                value = float(value)
        elif not isinstance(value, str):
            value = str(text)
        _check_bounds(doc, par, value, ("parameters", key), f"--set {key}={text}", located=False)
        values[key] = value
    return tuple(declared), values


def _check_bounds(doc: YamlDoc, par: Parameter, value: Any, path: tuple, what: str, located: bool = True) -> None:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return
    bad = None
    if par.minimum is not None and value < par.minimum:
        bad = f"{what}: {value} is below the minimum {par.minimum}"
    if par.maximum is not None and value > par.maximum:
        bad = f"{what}: {value} is above the maximum {par.maximum}"
    if bad:
        if located:
            raise doc.error(path, bad)
        raise ScenarioError(doc.file, 0, 0, ".".join(map(str, path)), bad)


def load_scenario(
    name_or_path: str | Path, overrides: Mapping[str, str] | None = None, *, with_world: bool = True
) -> Scenario:
    """Load, validate and build a scenario.

    Args:
        name_or_path: a shipped scenario's name (``elevator``) or a file path.
        overrides: parameter name -> value as text (``{"noise": "0.4"}``).
        with_world: also parse the ``map:``/``world:``/``grounding:`` sections
            (``False``: the model only, as the compiler needs; ``world`` is ``None``).

    Returns:
        The scenario.

    Raises:
        ScenarioError: if the file is missing or unreadable, is not valid YAML, breaks
            the schema, or means nothing (unknown names, bad probabilities, bad
            durations, an override of an unknown parameter or of the wrong type);
            the message names file, line, column and field.
    """
    path = resolve_scenario_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(path), 0, 0, "", f"cannot read file: {e}") from None
    return load_scenario_text(text, str(path), overrides, with_world=with_world)


def load_scenario_text(
    text: str, file: str = "<string>", overrides: Mapping[str, str] | None = None, *, with_world: bool = True
) -> Scenario:
    """Like :func:`load_scenario`, from text (``file`` is used in messages)."""
    overrides = dict(overrides or {})
    doc, declared, values = prepare_document(text, file, overrides)
    validate_doc(doc)
    data = doc.data
    name = str(data.get("name", Path(file).stem))
    tick_hz = _tick_hz(doc)
    model = parse_model(doc, values, tick_hz, name)
    world = _world(doc, model, values) if with_world else None
    digest = hashlib.sha256()
    digest.update(text.encode("utf-8"))
    digest.update(json.dumps(sorted(overrides.items())).encode("utf-8"))
    return Scenario(
        name=name,
        path=file,
        content_hash=digest.hexdigest(),
        parameters=values,
        tick_hz=tick_hz,
        model=model,
        world=world,
        declared=declared,
        overrides=overrides,
        doc=str(data.get("doc", "")),
    )


def prepare_document(
    text: str, file: str = "<string>", overrides: Mapping[str, str] | None = None
) -> tuple[YamlDoc, tuple[Parameter, ...], dict[str, Any]]:
    """Steps 1-3 of loading: parse, resolve parameters, substitute ``${...}``, expand indices.

    The result is what ``scenarios/schema.json`` describes (any JSON Schema validator
    can check its ``data``).

    Returns:
        ``(document, declared parameters, final parameter values)``.

    Raises:
        ScenarioError: on a YAML error, a bad parameter or override, a bad ``${...}``
            or a bad index.
    """
    doc = parse_yaml(text, file)
    if not isinstance(doc.data, dict):
        raise doc.error((), "a scenario is a mapping with at least a 'model' section")
    declared, values = _parameters(doc, dict(overrides or {}))
    doc = substitute_parameters(doc, values)
    model_raw = doc.data.get("model")
    if isinstance(model_raw, dict) and isinstance(model_raw.get("indices"), dict):
        indices = {ix: index_values(doc, raw, ("model", "indices", ix)) for ix, raw in model_raw["indices"].items()}
        doc = expand_indices(doc, indices)
    return doc, declared, values


def _tick_hz(doc: YamlDoc) -> float:
    data = doc.data
    top = data.get("tick_hz")
    world = data.get("world")
    inner = world.get("tick_hz") if isinstance(world, dict) else None
    if top is not None and isinstance(inner, int | float) and float(inner) != float(top):
        raise doc.error(("world", "tick_hz"), f"world.tick_hz {inner} differs from tick_hz {top}")
    value = top if top is not None else inner
    if value is None:
        return 1.0
    if isinstance(value, bool) or not isinstance(value, int | float) or value <= 0:
        raise doc.error(("world", "tick_hz"), f"expected a positive number of ticks a second, got {value!r}")
    return float(value)


def _world(doc: YamlDoc, model: POGSMDPModel, values: Mapping[str, Any]) -> WorldSpec | None:
    data = doc.data
    if not any(k in data for k in ("map", "world", "grounding")):
        return None
    # the world section sees the final parameter values, not the declarations
    world_doc = YamlDoc(file=doc.file, data={**data, "parameters": dict(values)}, marks=doc.marks)
    events = {e.name: e.delay for e in model.events}
    return parse_world(world_doc, events)
