"""Summaries and paired tests of arena records.

Per controller and metric: the mean with a 95% interval — Wilson's score interval for
success rates (``success``, ``person_success``, ``joint_success``, ``deadlock``),
Student's t for the others. Episodes are paired (the same seeds for every
controller), so controllers are compared pair by pair:

* success: McNemar's exact test — a two-sided binomial test on the discordant pairs
  (one controller succeeded where the other failed), ``p = 1`` when there are none;
* team reward (``team_reward``: every agent's return summed, the name ``comity analyze``
  gives it too) and the modelled return (``modelled_return``: the scenario's own
  discounted return along the episode read through its abstraction,
  :mod:`game_server.model_trajectory`): Wilcoxon's signed-rank test on the paired
  differences (``p = 1`` when every difference is zero).

:func:`summarize` also splits the team reward by the people's true intentions (the seed's
Fig. 10: exit / stay / combined).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["ARENA_ONLY", "BINARY", "METRICS", "format_table", "mean_ci", "paired_tests", "summarize", "wilson"]

#: Metrics summarised per controller (record field names), named as ``comity analyze``
#: names the same measure from the session logs (``game_server.analysis.metrics``).
METRICS = (
    "success",
    "person_success",
    "joint_success",
    "team_reward",
    "modelled_return",
    "seconds",
    "time_to_goal_s",
    "npc_ticks_blocking",
    "npc_ticks_blocked",
    "deadlock",
    "npc_bumps",
    "choke_ticks",
    "resyncs",
)
#: Metrics only the arena measures (from its own run, not from what a session log holds):
#: ``comity analyze`` reports every other metric under the same name.
ARENA_ONLY = frozenset({"npc_bumps", "choke_ticks", "resyncs"})
#: The 0/1 metrics (Wilson intervals).
BINARY = frozenset({"success", "person_success", "joint_success", "deadlock"})


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson's score interval for a proportion (``(nan, nan)`` for ``n == 0``)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def mean_ci(values: Sequence[float], binary: bool = False) -> dict[str, float | int]:
    """Mean and 95% interval of the finite values.

    Returns:
        ``{mean, lo, hi, n}`` (``nan`` when there are no values).
    """
    x = np.asarray([v for v in values if v is not None], dtype=np.float64)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "n": 0}
    m = float(x.mean())
    if binary:
        lo, hi = wilson(int(round(x.sum())), n)
    elif n > 1 and x.std() > 0:
        h = float(stats.t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n))
        lo, hi = m - h, m + h
    else:
        lo = hi = m
    return {"mean": m, "lo": lo, "hi": hi, "n": n}


def _by_kind(records: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        out.setdefault(r["kind"], []).append(r)
    for v in out.values():
        v.sort(key=lambda r: r["index"])
    return out


def _field(r: dict[str, Any], key: str | tuple[str, ...]) -> float:
    if isinstance(key, str):
        return float(r[key])
    v: Any = r
    for k in key:
        v = v[k]
    return float(v)


def _wilcoxon(ra: dict, rb: dict, common: Sequence[int], key: str | tuple[str, ...]) -> tuple[float, float]:
    """Mean paired difference ``a - b`` of a record field and Wilcoxon's p (1 when every difference is 0)."""
    xa = np.array([_field(ra[i], key) for i in common], dtype=np.float64)
    xb = np.array([_field(rb[i], key) for i in common], dtype=np.float64)
    diff = xa - xb
    if diff.size == 0 or not np.any(diff != 0):
        return (float(diff.mean()) if diff.size else math.nan), 1.0
    return float(diff.mean()), float(stats.wilcoxon(xa, xb, zero_method="wilcox").pvalue)


def paired_tests(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """McNemar (exact) on joint and NPC success and Wilcoxon on team_reward and modelled return, for every pair.

    Returns:
        One dict a pair: ``{a, b, n, reward_diff, wilcoxon_p, joint_success: {a_only, b_only, p},
        success: {...}, person_success: {...}}`` (``reward_diff``: mean ``team_reward`` of
        a - b), and where the records carry the
        modelled return ``modelled_diff``, ``modelled_p`` and per agent
        ``modelled_agents: {agent: {diff, p}}``.
    """
    groups = _by_kind(records)
    out = []
    for a, b in combinations(groups, 2):
        ra = {r["index"]: r for r in groups[a]}
        rb = {r["index"]: r for r in groups[b]}
        common = sorted(set(ra) & set(rb))
        diff, wp = _wilcoxon(ra, rb, common, "team_reward")
        entry: dict[str, Any] = {"a": a, "b": b, "n": len(common), "reward_diff": diff, "wilcoxon_p": wp}
        both = [
            i for i in common if ra[i].get("modelled_return") is not None and rb[i].get("modelled_return") is not None
        ]
        if both:
            entry["modelled_diff"], entry["modelled_p"] = _wilcoxon(ra, rb, both, "modelled_return")
            agents = sorted(set((ra[both[0]].get("modelled") or {}).get("agents", {})))
            entry["modelled_agents"] = {
                ag: dict(zip(("diff", "p"), _wilcoxon(ra, rb, both, ("modelled", "agents", ag)), strict=True))
                for ag in agents
            }
        for field in ("joint_success", "success", "person_success"):
            a_only = sum(1 for i in common if ra[i][field] and not rb[i][field])
            b_only = sum(1 for i in common if rb[i][field] and not ra[i][field])
            m = a_only + b_only
            p = 1.0 if m == 0 else float(stats.binomtest(min(a_only, b_only), m, 0.5).pvalue)
            entry[field] = {"a_only": a_only, "b_only": b_only, "p": p}
        out.append(entry)
    return out


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per controller: every metric's mean and interval, and the reward by intention profile.

    Returns:
        ``{controllers: {kind: {metric: {mean, lo, hi, n}, "by_profile": {profile: {...}}}},
        tests: paired_tests(records)}``; the metrics include ``resyncs``, the NPC's belief
        resyncs per episode (observations its model ruled out; 0 for ``reactive``).
    """
    groups = _by_kind(records)
    ctl: dict[str, Any] = {}
    for kind, recs in groups.items():
        row: dict[str, Any] = {m: mean_ci([r.get(m) for r in recs], m in BINARY) for m in METRICS}
        agents = sorted({ag for r in recs for ag in (r.get("modelled") or {}).get("agents", {})})
        row["modelled_agents"] = {
            ag: mean_ci([(r.get("modelled") or {}).get("agents", {}).get(ag) for r in recs]) for ag in agents
        }
        prof: dict[str, list[float]] = {}
        for r in recs:
            prof.setdefault(r["profile"], []).append(r["team_reward"])
        row["by_profile"] = {p: mean_ci(v) for p, v in sorted(prof.items())}
        acc = [t["goal_tracker"]["first_accuracy"] for r in recs for t in r["tracking"].values() if "goal_tracker" in t]
        row["tracker_first_accuracy"] = mean_ci(acc)
        macc = [t["model"]["first_accuracy"] for r in recs for t in r["tracking"].values() if "model" in t]
        row["model_first_accuracy"] = mean_ci(macc)
        conv = [
            t["goal_tracker"]["convergence_tick"] for r in recs for t in r["tracking"].values() if "goal_tracker" in t
        ]
        row["tracker_converged"] = mean_ci([c is not None for c in conv], True)
        row["tracker_convergence_tick"] = mean_ci([c for c in conv if c is not None])
        mconv = [t["model"]["convergence_decision"] for r in recs for t in r["tracking"].values() if "model" in t]
        row["model_converged"] = mean_ci([c is not None for c in mconv], True)
        row["model_convergence_decision"] = mean_ci([c for c in mconv if c is not None])
        row["resyncs"] = mean_ci([r["resyncs"] for r in recs if "resyncs" in r])  # per episode (policy NPCs)
        ctl[kind] = row
    return {"controllers": ctl, "tests": paired_tests(records)}


def _cell(s: dict[str, Any], digits: int = 1, pct: bool = False) -> str:
    if s["n"] == 0 or not math.isfinite(s["mean"]):
        return "-"
    k = 100.0 if pct else 1.0
    return f"{s['mean'] * k:.{digits}f} [{s['lo'] * k:.{digits}f},{s['hi'] * k:.{digits}f}]"


def format_table(summary: dict[str, Any]) -> str:
    """The summary as a plain-text table (controllers as rows), then the paired tests."""
    cols = [
        ("npc ok %", "success", 0, True),
        ("people ok %", "person_success", 0, True),
        ("joint %", "joint_success", 0, True),
        ("team_reward", "team_reward", 1, False),
        ("modelled", "modelled_return", 1, False),
        ("time s", "seconds", 1, False),
        ("blocking", "npc_ticks_blocking", 1, False),
        ("blocked", "npc_ticks_blocked", 1, False),
        ("deadlock %", "deadlock", 0, True),
        ("bumps", "npc_bumps", 2, False),
        ("choke", "choke_ticks", 2, False),
        ("resyncs", "resyncs", 2, False),
    ]
    ctl = summary["controllers"]
    profiles = sorted({p for row in ctl.values() for p in row["by_profile"]})
    head = ["controller"] + [c[0] for c in cols] + [f"team_reward|{p}" for p in profiles]
    rows = [head]
    for kind, row in ctl.items():
        cells = [kind] + [_cell(row[m], d, pct) for _, m, d, pct in cols]
        cells += [_cell(row["by_profile"][p]) if p in row["by_profile"] else "-" for p in profiles]
        rows.append(cells)
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.append("")
    lines.append(
        "paired tests (a vs b): team_reward a-b, Wilcoxon p; modelled return a-b, Wilcoxon p (per agent); "
        "joint success a-only/b-only, McNemar p"
    )
    for t in summary["tests"]:
        j = t["joint_success"]
        mod = ""
        if "modelled_diff" in t:
            per = ", ".join(f"{ag} {v['diff']:+.1f}" for ag, v in t["modelled_agents"].items())
            mod = f"modelled {t['modelled_diff']:+.1f} (p={t['modelled_p']:.3g}; {per}); "
        lines.append(
            f"  {t['a']} vs {t['b']}: team_reward {t['reward_diff']:+.1f} (p={t['wilcoxon_p']:.3g}); "
            f"{mod}joint {j['a_only']}/{j['b_only']} (p={j['p']:.3g})"
        )
    return "\n".join(lines)
