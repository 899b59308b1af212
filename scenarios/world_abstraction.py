"""The ``grounding.abstraction`` section: how each model variable is read from the world as truth.

The abstraction is the world-to-model map every offline reading of an episode uses
(:mod:`game_server.world.abstraction` applies it): fitting people models from logs
(``comity fit``), the model's own return along a logged episode, and the check that
logged episodes are possible under the compiled model. Unlike the observation rules
it is noise-free and reads the true state, hidden variables included::

    grounding:
      features: {...}                  # the grounding's features, shared with the observations
      abstraction:
        door:                          # rules: the first whose `when` matches gives the value
          - {when: {door_open: true}, value: open}
          - {value: closed}            # the last rule has no `when`
        intent: {intention: intent}    # the value the world drew for intention `intent`
        mood: {undetermined: "the world has no notion of a mood"}

Every model variable is declared, once: by rules, by ``intention`` (a name in
``world.intentions`` whose values are the variable's), or as ``undetermined`` with the
reason. :func:`parse_abstraction` checks features, values and intentions and raises
located errors (file, line, field).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["AbstractionSpec", "ValueRule", "VariableReading", "parse_abstraction"]


@dataclass(frozen=True, slots=True)
class ValueRule:
    """Read ``value`` when every feature in ``when`` has the given value (first rule wins)."""

    value: str
    when: Mapping[str, float]


@dataclass(frozen=True, slots=True)
class VariableReading:
    """How one model variable is read from the world.

    Exactly one of ``rules``, ``intention`` and ``undetermined`` is set.

    Attributes:
        variable: the model variable's name.
        rules: value rules over grounding features (first match wins; the last has no ``when``).
        intention: a ``world.intentions`` name whose drawn value is the variable's value.
        undetermined: why the world cannot determine the variable.
    """

    variable: str
    rules: tuple[ValueRule, ...] = ()
    intention: str | None = None
    undetermined: str | None = None


@dataclass(frozen=True, slots=True)
class AbstractionSpec:
    """One reading per model variable, in the model's variable order."""

    readings: tuple[VariableReading, ...]

    @property
    def determined(self) -> tuple[str, ...]:
        """The variables the world determines."""
        return tuple(r.variable for r in self.readings if r.undetermined is None)


def _model_variables(p: Any) -> dict[str, tuple[str, ...]]:
    """The model's variables and their values, from the raw ``model.variables`` (in order)."""
    data = p.doc.data if isinstance(p.doc.data, dict) else {}
    model = data.get("model") if isinstance(data.get("model"), dict) else {}
    out: dict[str, tuple[str, ...]] = {}
    for name, spec in (model.get("variables") or {}).items():
        if not isinstance(spec, dict):
            continue
        if isinstance(spec.get("values"), list):
            out[str(name)] = tuple(str(v) for v in spec["values"])
        elif isinstance(spec.get("range"), list) and len(spec["range"]) == 2:
            lo, hi = spec["range"]
            out[str(name)] = tuple(str(i) for i in range(int(lo), int(hi) + 1))
    return out


def parse_abstraction(
    p: Any, raw: Any, fnames: set[str], intentions: Mapping[str, Any], path: tuple = ("grounding", "abstraction")
) -> AbstractionSpec:
    """Parse ``grounding.abstraction`` (see the module docstring).

    Args:
        p: the located-error helper of :mod:`scenarios.world_spec`.
        raw: the section's data.
        fnames: the grounding's feature names.
        intentions: the world's intention variables by name (each with a ``prior``).
        path: where the section is, for messages.

    Returns:
        The readings, in the model's variable order.

    Raises:
        ScenarioError: if a name is not a model variable, a model variable is not
            declared, a rule names an unknown feature or a value the variable does not
            have, the last rule has a ``when``, an intention is unknown or its values
            differ from the variable's, or a reading is not one of the three forms.
    """
    sec = p.mapping(raw, path, "abstraction")
    variables = _model_variables(p)
    readings: dict[str, VariableReading] = {}
    for name, spec in sec.items():
        vp = path + (name,)
        if name not in variables:
            raise p.err(vp, f"{name!r} is not a model variable (model.variables has: {', '.join(variables)})")
        values = variables[name]
        if isinstance(spec, dict):
            p.keys(spec, vp, ("intention", "undetermined"))
            if len(spec) != 1:
                raise p.err(vp, "give one of: a list of rules, {intention: NAME} or {undetermined: WHY}")
            if "undetermined" in spec:
                why = spec["undetermined"]
                if not isinstance(why, str) or not why.strip():
                    raise p.err(vp + ("undetermined",), "say why the world cannot determine it (a text)")
                readings[name] = VariableReading(name, undetermined=why.strip())
                continue
            iname = p.name(spec["intention"], vp + ("intention",), "intention")
            if iname not in intentions:
                known = ", ".join(sorted(intentions)) or "none"
                raise p.err(vp + ("intention",), f"unknown intention {iname!r} (world.intentions has: {known})")
            ivals = tuple(str(v) for v in intentions[iname].prior)
            if set(ivals) != set(values):
                raise p.err(
                    vp + ("intention",),
                    f"intention {iname!r} takes {list(ivals)}, but variable {name!r} takes {list(values)}",
                )
            readings[name] = VariableReading(name, intention=iname)
            continue
        if not isinstance(spec, list) or not spec:
            raise p.err(vp, "give one of: a list of rules, {intention: NAME} or {undetermined: WHY}")
        rules: list[ValueRule] = []
        for i, r in enumerate(spec):
            rp = vp + (i,)
            r = p.mapping(r, rp, "rule")
            p.keys(r, rp, ("when", "value"))
            if "value" not in r:
                raise p.err(rp, "a rule needs 'value'")
            value = str(r["value"])
            if value not in values:
                raise p.err(rp + ("value",), f"{value!r} is not a value of {name!r} ({', '.join(values)})")
            when: dict[str, float] = {}
            for fn, fv in p.mapping(r.get("when", {}), rp + ("when",), "when").items():
                if fn not in fnames:
                    raise p.err(
                        rp + ("when", fn),
                        f"unknown feature {fn!r} (grounding.features has: {', '.join(sorted(fnames))})",
                    )
                when[fn] = float(p.number(float(fv) if isinstance(fv, bool) else fv, rp + ("when", fn), fn))
            rules.append(ValueRule(value, when))
        if rules[-1].when:
            raise p.err(vp + (len(rules) - 1,), "the last rule must have no 'when' (the default value)")
        readings[name] = VariableReading(name, rules=tuple(rules))
    missing = [v for v in variables if v not in readings]
    if missing:
        raise p.err(
            path,
            f"model variable(s) {', '.join(missing)} not declared: give rules, "
            "{intention: NAME} or {undetermined: WHY} for each",
        )
    return AbstractionSpec(tuple(readings[v] for v in variables))
