"""Fit a people model from session logs read through the scenario's abstraction.

``comity fit`` (:mod:`comity.commands.fit`) is a thin shell around :func:`fit_people_model`:

1. every log is re-simulated and read as a model trajectory
   (:func:`game_server.abstract_log.read_abstract_trajectory`); logs of another scenario
   or another content hash are refused;
2. per person-owned event, its *spells*: from the tick it becomes enabled (its
   condition, evaluated on the true abstract state) to the tick it fires (the state
   changes as one of its outcomes says), or right-censored where it is disabled first
   or the episode ends (:func:`event_spells`);
3. the spells are fitted with :func:`planner.timing.survival.fit_delay`; an event with
   fewer than ``min_observed`` observed firings keeps the scenario's authored delay
   (the report says so and why);
4. each hidden variable's prior from its true values at the episodes' start (add-one
   smoothed, so no value gets probability 0 from a few episodes; the report gives the
   counts and 95 % Wilson intervals);
5. each observation channel's confusion given a hidden variable: at the NPC's decision
   steps where the model's channel picks out that variable's value, the grounding
   rules' symbol (the person's behaviour, read noise-free), composed with the
   grounding's declared sensor noise (a property of the world, not of people).

The result is a people-model document (:mod:`scenarios.people_model`) with a ``fit``
report: per event n, censored, family, parameters, KM distance, mean with a 95 %
interval, and the phases the compile will use.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from game_server.abstract_log import AbstractTrajectory, TrajectoryError, read_abstract_trajectory
from game_server.model_trajectory import state_row
from npc_agent.arena_stats import wilson
from planner.pogsmdp.expr import evaluate, variables_of
from planner.pogsmdp.model import Event, POGSMDPModel

__all__ = ["FitError", "PeopleFit", "event_spells", "fit_people_model", "fit_summary", "log_paths"]


class FitError(ValueError):
    """The logs cannot be fitted: none given, unreadable, of another scenario or content hash,
    or without the truth a prior needs. The message names the file."""


@dataclass(slots=True)
class PeopleFit:
    """A fit's result.

    Attributes:
        document: the people-model document (``people_model: 1``, ...), ready to dump as YAML.
        samples: per event, ``(durations, observed)`` arrays (seconds; the data behind the fits).
        fits: per fitted event, the :class:`planner.timing.survival.DelayFit`.
        notes: what was kept authored and why, one line each.
    """

    document: dict[str, Any]
    samples: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    fits: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def log_paths(items: Sequence[str | Path]) -> list[Path]:
    """Files and directories (every ``*.jsonl`` inside, sorted) as log files.

    Raises:
        FitError: if an item does not exist, or no log is found.
    """
    out: list[Path] = []
    for it in items:
        p = Path(it)
        if p.is_dir():
            out.extend(sorted(p.rglob("*.jsonl")))
        elif p.is_file():
            out.append(p)
        else:
            raise FitError(f"{it}: no such file or directory")
    if not out:
        raise FitError(f"no session logs (*.jsonl) in {', '.join(map(str, items))}")
    return out


def _fires(event: Event, row: np.ndarray, nxt: np.ndarray) -> bool:
    """Whether the step ``row -> nxt`` is the event firing: an outcome's assignment that changes something."""
    for eff in event.effects:
        if not bool(evaluate(eff.when, row[None, :])[0]):
            continue
        for out in eff.outcomes:
            ints = [(i, v) for i, v in out.assign if isinstance(v, int)]
            if out.probability > 0 and ints and all(nxt[i] == v for i, v in ints) and any(row[i] != v for i, v in ints):
                return True
        return False
    return False


def event_spells(traj: AbstractTrajectory, model: POGSMDPModel, event: Event) -> tuple[list[float], list[bool]]:
    """The event's enabled spells in one episode: durations (seconds) and whether each fired.

    A spell starts at the first tick the event's condition holds and ends when it fires
    (observed), when the condition stops holding first (censored) or when the episode
    ends (censored). GSMDP semantics: a disabled event's clock is discarded.
    """
    rows = [state_row(model, s)[0] for s in traj.states]
    durations: list[float] = []
    fired: list[bool] = []
    start: int | None = None
    hz = traj.tick_hz
    for t in range(len(rows)):
        on = bool(evaluate(event.enabled, rows[t][None, :])[0]) and not bool(
            evaluate(model.terminal, rows[t][None, :])[0]
        )
        if start is not None:
            if _fires(event, rows[t - 1], rows[t]):
                durations.append((t - start) / hz)
                fired.append(True)
                start = None
            elif not on:
                durations.append((t - start) / hz)
                fired.append(False)
                start = None
        if start is None and on:
            start = t
    if start is not None:
        durations.append((len(rows) - 1 - start) / hz)
        fired.append(False)
    return durations, fired


def _read(paths: Sequence[Path], scenario: str, scenario_path: str | None) -> list[AbstractTrajectory]:
    import json

    trajs: list[AbstractTrajectory] = []
    hashes: dict[str, str] = {}
    for p in paths:
        try:
            with open(p, encoding="utf-8") as f:
                header = json.loads(f.readline() or "{}")
        except (OSError, ValueError) as e:
            raise FitError(f"{p}: cannot read the header: {e}") from None
        if not isinstance(header, dict) or header.get("kind") != "header":
            raise FitError(f"{p}:1: not a session log (the first line is not a header)")
        if scenario_path is None and header.get("scenario") != scenario:
            raise FitError(f"{p}: a log of scenario {header.get('scenario')!r}, not {scenario!r}")
        try:
            t = read_abstract_trajectory(p, scenario_path=scenario_path)
        except TrajectoryError as e:
            raise FitError(str(e)) from None
        if t.scenario.name != scenario and scenario_path is None:
            raise FitError(f"{p}: a log of scenario {t.scenario.name!r}, not {scenario!r}")
        hashes.setdefault(t.scenario.content_hash, str(p))
        if len(hashes) > 1:
            first = next(iter(hashes.values()))
            raise FitError(
                f"{p}: played with content hash {t.scenario.content_hash} (its --set values or file), but {first} "
                f"with {next(iter(hashes))}: fit the logs of one scenario version at a time"
            )
        trajs.append(t)
    return trajs


def _prior(trajs: Sequence[AbstractTrajectory], model: POGSMDPModel, var: str) -> tuple[dict[str, float], dict]:
    v = model.variable(var)
    counts = dict.fromkeys(v.values, 0)
    for t in trajs:
        val = t.states[0].get(var)
        if val is None:
            raise FitError(
                f"{t.path}: the log carries no true value of {var!r} (the abstraction declares it undetermined), "
                "so its prior cannot be fitted"
            )
        counts[val] += 1
    n = sum(counts.values())
    k = len(v.values)
    prior = {val: (c + 1) / (n + k) for val, c in counts.items()}
    interval = {val: [round(x, 4) for x in wilson(c, n)] for val, c in counts.items()}
    return prior, {"n": n, "counts": counts, "smoothing": "add-one", "interval_95": interval}


def _channel_given(model: POGSMDPModel, ch: Any) -> int | None:
    """The hidden variable a channel's cases pick out alone (the one a confusion is given), or ``None``."""
    hidden = {i for i, v in enumerate(model.variables) if v.hidden}
    for case in ch.cases:
        reads = variables_of(case.when)
        if len(reads) == 1 and next(iter(reads)) in hidden:
            return next(iter(reads))
    return None


def _noise_matrix(world_channel: Any, symbols: Sequence[str]) -> np.ndarray:
    """``N[i, j]`` = P(perceived ``symbols[j]`` | rule symbol ``symbols[i]``) under the grounding's noise."""
    n = len(symbols)
    m = np.eye(n)
    for g in world_channel.noise:
        for s in g.symbols:
            if s not in symbols:
                continue
            i = symbols.index(s)
            others = [o for o in g.symbols if o != s and o in symbols]
            if not others or g.p <= 0:
                continue
            m[i, i] = 1.0 - g.p
            for o in others:
                m[i, symbols.index(o)] = g.p / len(others)
    return m


def _confusions(
    trajs: Sequence[AbstractTrajectory], model: POGSMDPModel, min_steps: int, notes: list[str]
) -> tuple[dict[str, Any], dict[str, Any]]:
    out: dict[str, Any] = {}
    report: dict[str, Any] = {}
    spec = trajs[0].scenario.world.grounding
    channels = {c.name: c for c in spec.channels}
    lone = len(spec.channels) == 1
    for ch in model.observations:
        gi = _channel_given(model, ch)
        if gi is None:
            continue
        wch = channels.get(ch.name) or (spec.channels[0] if lone else None)
        if wch is None:
            continue
        given = model.variables[gi]
        symbols = list(ch.symbols)
        counts = {v: np.zeros(len(symbols)) for v in given.values}
        k = max(1, round(model.step_seconds * trajs[0].tick_hz))
        for t in trajs:
            for tick in range(k, len(t.states), k):  # what the NPC observes at its decisions
                row = state_row(model, t.states[tick])[0]
                case = next((c for c in ch.cases if bool(evaluate(c.when, row[None, :])[0])), None)
                if case is None or not variables_of(case.when) <= {gi}:
                    continue  # the symbol depends on something else here (door closed, person gone)
                sym = t.symbols[tick].get(wch.name)
                val = t.states[tick].get(given.name)
                if sym in symbols and val is not None:
                    counts[val][symbols.index(sym)] += 1
        noise = _noise_matrix(wch, symbols)
        conf: dict[str, dict[str, float]] = {}
        rep: dict[str, Any] = {"given": given.name, "steps": {}}
        for v, c in counts.items():
            n = int(c.sum())
            rep["steps"][v] = n
            if n < min_steps:
                notes.append(
                    f"observation {ch.name} given {given.name} == {v}: {n} step(s) in the logs, fewer than "
                    f"{min_steps}: kept the authored cue noise"
                )
                continue
            perceived = (c / n) @ noise
            conf[v] = {s: round(float(p), 6) for s, p in zip(symbols, perceived, strict=True) if p > 0}
            total = sum(conf[v].values())
            conf[v] = {s: p / total for s, p in conf[v].items()}
        if conf:
            out[ch.name] = {"given": given.name, "confusion": conf}
        report[ch.name] = rep
    return out, report


def _phases(event: Event, delay: Any, dt: float) -> int | None:
    from dataclasses import replace

    from planner.core.errors import ModelError
    from planner.pogsmdp.compile import event_chain

    try:
        _, rep = event_chain(replace(event, delay=delay), dt, "phase", None)
    except ModelError:
        return None
    n = rep.get("n_phases", rep.get("phases"))
    return int(n) if n is not None else None


def fit_people_model(
    logs: Sequence[str | Path],
    scenario: str,
    *,
    scenario_path: str | None = None,
    min_observed: int = 5,
    select: str = "aic",
    seed: int = 0,
) -> PeopleFit:
    """Fit a people model from session logs.

    Args:
        logs: log files or directories of logs.
        scenario: the scenario's name (every log must be of it).
        scenario_path: rebuild the worlds from this scenario file instead of the shipped one.
        min_observed: fewest observed firings to fit an event's delay from.
        select: ``"aic"`` or ``"heldout"`` (:func:`planner.timing.survival.fit_delay`).
        seed: the seed of the held-out split.

    Returns:
        The fit (see :class:`PeopleFit`).

    Raises:
        FitError: if no logs are found, a log cannot be read through the abstraction, is
            of another scenario or content hash, or lacks the truth a prior needs.
    """
    from planner.timing.survival import DelaySample, InsufficientData, fit_delay

    paths = log_paths(logs)
    trajs = _read(paths, scenario, scenario_path)
    sc = trajs[0].scenario
    model: POGSMDPModel = sc.model
    res = PeopleFit(document={})
    events: dict[str, Any] = {}
    ev_report: dict[str, Any] = {}
    rng = np.random.default_rng(seed)
    for ev in model.events:
        if ev.agent is None:
            continue
        reads = variables_of(ev.enabled)
        und = [model.variables[i].name for i in reads if trajs[0].states[0].get(model.variables[i].name) is None]
        if und:
            res.notes.append(f"event {ev.name}: reads undetermined variable(s) {', '.join(und)}: kept authored")
            ev_report[ev.name] = {"status": "authored", "reason": f"undetermined: {', '.join(und)}"}
            continue
        durs: list[float] = []
        obs: list[bool] = []
        for t in trajs:
            d, o = event_spells(t, model, ev)
            durs += d
            obs += o
        d_arr, o_arr = np.asarray(durs, dtype=np.float64), np.asarray(obs, dtype=bool)
        res.samples[ev.name] = (d_arr, o_arr)
        entry: dict[str, Any] = {"n": len(durs), "n_censored": int((~o_arr).sum()), "authored": _describe(ev.delay)}
        if len(durs) == 0:
            res.notes.append(f"event {ev.name}: never enabled in {len(trajs)} episode(s): kept the authored delay")
            ev_report[ev.name] = {**entry, "status": "authored", "reason": "never enabled"}
            continue
        try:
            fit = fit_delay(DelaySample(d_arr, o_arr), select=select, min_observed=min_observed, rng=rng)
        except InsufficientData as e:
            res.notes.append(f"event {ev.name}: {e}: kept the authored delay {_describe(ev.delay)}")
            ev_report[ev.name] = {**entry, "status": "authored", "reason": str(e)}
            continue
        except (ArithmeticError, ValueError) as e:  # the library could not fit this sample
            why = f"the fit failed ({type(e).__name__}: {e})"
            res.notes.append(f"event {ev.name}: {why}: kept the authored delay {_describe(ev.delay)}")
            ev_report[ev.name] = {**entry, "status": "authored", "reason": why}
            continue
        res.fits[ev.name] = fit
        events[ev.name] = fit.delay_spec()
        ev_report[ev.name] = {
            **fit.report(),
            "status": "fitted",
            "phases": _phases(ev, fit.delay(), model.step_seconds),
        }
    priors: dict[str, Any] = {}
    pr_report: dict[str, Any] = {}
    for v in model.variables:
        if v.hidden:
            priors[v.name], pr_report[v.name] = _prior(trajs, model, v.name)
    observations, ob_report = _confusions(trajs, model, min_observed, res.notes)
    pops = sorted({_population(t.header) for t in trajs})
    res.document = {
        "people_model": 1,
        "scenario": sc.name,
        "content_hash": sc.content_hash,
        "population": pops[0] if len(pops) == 1 else "+".join(pops),
        "events": events,
        "priors": {k: {val: round(p, 6) for val, p in d.items()} for k, d in priors.items()},
        "observations": observations,
        "fit": {
            "logs": len(trajs),
            "min_observed": min_observed,
            "select": select,
            "events": ev_report,
            "priors": pr_report,
            "observations": ob_report,
            "notes": list(res.notes),
        },
    }
    return res


def _population(header: Mapping[str, Any]) -> str:
    """Who the people of a log were: the arena's ``players``, ``people`` for seats played through a client."""
    players = (header.get("conditions") or {}).get("players")
    if players:
        return str(players)
    kinds = {(s or {}).get("kind") for s in (header.get("seats") or {}).values() if (s or {}).get("role") == "person"}
    return "people" if "human" in kinds else "unknown"


def _describe(delay: Any) -> str:
    return delay.describe() if hasattr(delay, "describe") else str(delay)


def fit_summary(doc: Mapping[str, Any]) -> str:
    """The fit report as text lines (what ``comity fit`` prints)."""
    fit = doc.get("fit") or {}
    lines = [f"{doc['scenario']}: {fit.get('logs')} episode(s), population {doc.get('population')}"]
    for name, e in (fit.get("events") or {}).items():
        if e.get("status") == "fitted":
            ci = e.get("mean_ci")
            ci_s = f" (95% {ci[0]:.2f}-{ci[1]:.2f} s)" if ci else " (no interval)"
            lines.append(
                f"  event {name}: n={e['n']} ({e['n_censored']} censored) -> {e['family']} mean {e['mean']:.2f} s"
                f"{ci_s}, KM distance {e['km_distance']:.3f}, {e.get('phases')} phase(s) in the compile; "
                f"spec {e['spec']}"
            )
        else:
            lines.append(
                f"  event {name}: kept the authored delay {e.get('authored', '')} "
                f"(n={e.get('n', 0)}, {e.get('n_censored', 0)} censored; {e.get('reason')})"
            )
    for var, p in (doc.get("priors") or {}).items():
        r = (fit.get("priors") or {}).get(var, {})
        lines.append(
            f"  prior {var}: {p} from {r.get('n')} episode(s) {r.get('counts')} (add-one smoothed; "
            f"95% Wilson intervals {r.get('interval_95')})"
        )
    for ch, o in (doc.get("observations") or {}).items():
        steps = ((fit.get("observations") or {}).get(ch) or {}).get("steps")
        lines.append(f"  observation {ch} given {o['given']}: {o['confusion']} (steps per value {steps})")
    for ch, r in (fit.get("observations") or {}).items():
        if ch not in (doc.get("observations") or {}):
            lines.append(f"  observation {ch}: kept the authored cue noise (steps per value {r.get('steps')})")
    return "\n".join(lines)
