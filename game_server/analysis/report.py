"""Study reports: per-condition summaries, comparisons with the test the design calls for.

:func:`analyze` reads logs into :class:`~game_server.analysis.metrics.EpisodeRecord`
rows, groups them (by condition by default), and builds a :class:`Report`:

- objective measures per group with 95% intervals (Wilson for rates, Student-t for
  means), over complete episodes only (incomplete logs are counted and listed);
- subjective scores per group: each instrument subscale (the instruments are
  recognised from the answered item ids), with Cronbach's alpha computed on one row
  per respondent (see :func:`reliability`);
- comparisons between groups. The design decides the test: when the same units (the
  participants; for logs without participants, the seeds, when every seed was played
  in every group) appear in every group the data are *paired*: Wilcoxon signed-rank
  for measures (per-unit means) and exact McNemar for success (pairs matched by unit
  and repeat); otherwise *independent*: Mann-Whitney U and Fisher's exact test, and
  Kruskal-Wallis for more than two groups.

With more than two groups each measure gets the omnibus test (Friedman when paired,
Cochran's Q for paired success-type measures, Kruskal-Wallis otherwise) and, under
``pairwise``, every pair of groups compared with the two-group test (Wilcoxon /
McNemar paired, Mann-Whitney / Fisher independent), its effect sizes, and
Holm-adjusted p-values (``p_holm``; the family is that measure's
pairs). The pairwise tests are reported whatever the omnibus result.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from game_server.analysis import stats
from game_server.analysis.metrics import EpisodeRecord, read_records
from game_server.questionnaires import BUILTIN, Instrument, item_values, load_instrument, score
from game_server.session_log import SessionLogContents

__all__ = [
    "MEASURES",
    "RATES",
    "Report",
    "analyze",
    "format_table",
    "reliability",
    "to_csv",
    "to_summary_csv",
]

#: Success-type measures (rates with Wilson intervals; McNemar / Fisher).
RATES: Final[tuple[str, ...]] = ("success", "person_success", "joint_success", "deadlock")
#: Continuous measures (means with t intervals; Wilcoxon / Mann-Whitney / Kruskal-Wallis).
MEASURES: Final[tuple[str, ...]] = (
    "seconds",
    "time_to_goal_s",
    "reward",
    "person_reward",
    "team_reward",
    "modelled_return",
    "modelled_npc_return",
    "modelled_person_return",
    "npc_ticks_blocking",
    "npc_ticks_blocked",
    "person_ticks_blocked",
    "recognition_accuracy",
    "final_p_true",
)


@dataclass(frozen=True, slots=True)
class Report:
    """The analysis of a set of logs.

    Attributes:
        by: the grouping field.
        groups: group names in order.
        records: every episode.
        objective: group -> measure -> interval dict (``estimate, low, high, n``).
        subjective: group -> ``instrument.subscale`` -> interval dict.
        reliability: ``instrument.subscale`` -> ``{"alpha", "n_respondents",
            "n_administrations", "items", "by_group"}`` (see :func:`reliability`).
        design: ``paired by participant``, ``paired by seed`` or ``independent``.
        comparisons: one dict per measure compared (test, statistic, p, effect sizes);
            with more than two groups also ``pairwise``: one dict per pair of groups
            (``a``, ``b``, test, statistic, p, ``p_holm``, n, effect, or ``skipped``).
        notes: remarks (incomplete logs, skipped tests).
        contents: the logs as read (for plots), in the order of ``records``.
    """

    by: str
    groups: tuple[str, ...]
    records: tuple[EpisodeRecord, ...]
    objective: dict[str, dict[str, dict[str, Any]]]
    subjective: dict[str, dict[str, dict[str, Any]]]
    reliability: dict[str, dict[str, Any]]
    design: str
    comparisons: tuple[dict[str, Any], ...]
    notes: tuple[str, ...] = field(default=())
    contents: tuple[SessionLogContents, ...] = field(default=(), repr=False)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (episodes as rows)."""
        return {
            "by": self.by,
            "groups": list(self.groups),
            "design": self.design,
            "objective": self.objective,
            "subjective": self.subjective,
            "reliability": self.reliability,
            "comparisons": list(self.comparisons),
            "notes": list(self.notes),
            "episodes": [r.row() for r in self.records],
        }


def _iv(i: stats.Interval) -> dict[str, Any]:
    return {"estimate": i.estimate, "low": i.low, "high": i.high, "n": i.n}


def _instruments_for(records: Sequence[EpisodeRecord]) -> list[Instrument]:
    answered = {k for r in records for k in r.answers}
    out = []
    for name in BUILTIN:
        ins = load_instrument(name)
        if answered & {it.id for it in ins.items}:
            out.append(ins)
    return out


def _scores(r: EpisodeRecord, instruments: Sequence[Instrument]) -> dict[str, float]:
    out = {}
    for ins in instruments:
        for k, v in score(ins, r.answers).items():
            if v is not None:
                out[f"{ins.name}.{k}"] = v
    return out


def _num(v: Any) -> float | None:
    if v is None or isinstance(v, str):
        return None
    f = float(v)
    return None if math.isnan(f) else f


def _design(
    records: Sequence[EpisodeRecord], group_of: Callable[[EpisodeRecord], str], groups: Sequence[str]
) -> tuple[str, Callable[[EpisodeRecord], Any] | None]:
    for name, key in (("participant", lambda r: r.participant), ("seed", lambda r: r.seed)):
        per: dict[str, set[Any]] = {g: set() for g in groups}
        for r in records:
            if key(r) is not None:
                per[group_of(r)].add(key(r))
        sets = list(per.values())
        if len(groups) >= 2 and all(sets) and all(s == sets[0] for s in sets) and len(sets[0]) >= 2:
            if name == "seed" and any(r.participant for r in records):
                continue
            return f"paired by {name}", key
    return "independent", None


def _compare(
    name: str,
    kind: str,
    groups: Sequence[str],
    values: Mapping[str, list[tuple[Any, Any, float]]],
    paired: bool,
) -> dict[str, Any] | None:
    """``values[group] = [(unit, repeat, value), ...]``."""
    out: dict[str, Any] = {"measure": name, "groups": list(groups)}
    if len(groups) > 2:
        out["pairwise"] = _pairwise(kind, groups, values, paired)
    try:
        if len(groups) == 2:
            res = _two(kind, values[groups[0]], values[groups[1]], paired)
        elif paired and kind != "rate":
            from scipy.stats import friedmanchisquare

            means = [_unit_means(values[g]) for g in groups]
            units = sorted(set.intersection(*(set(m) for m in means)), key=repr)
            if len({m[u] for m in means for u in units}) <= 1:
                raise ValueError("friedman: every value is the same")
            res0 = friedmanchisquare(*[[m[u] for u in units] for m in means])
            w = float(res0.statistic) / (len(units) * (len(groups) - 1)) if units else float("nan")
            res = stats.TestResult("friedman", float(res0.statistic), float(res0.pvalue), len(units), {"kendall_w": w})
        elif paired:  # a success-type measure: Cochran's Q on the units (and repeats) in every group
            cells = [{(u, k): v for u, k, v in values[g]} for g in groups]
            keys = sorted(set.intersection(*(set(c) for c in cells)), key=repr)
            res = stats.cochran_q(*[[bool(c[key]) for key in keys] for c in cells])
        else:
            res = stats.kruskal(*[[float(v) for _u, _k, v in values[g]] for g in groups])
    except ValueError as exc:
        out["skipped"] = str(exc)
        return out
    out.update(test=res.test, statistic=res.statistic, p=res.p, n=res.n, effect=res.effect)
    return out


def _two(
    kind: str, va: Sequence[tuple[Any, Any, float]], vb: Sequence[tuple[Any, Any, float]], paired: bool
) -> stats.TestResult:
    """The two-group test: McNemar / Wilcoxon when paired, Fisher / Mann-Whitney otherwise."""
    if paired:
        if kind == "rate":
            a = {(u, k): v for u, k, v in va}
            b = {(u, k): v for u, k, v in vb}
            keys = sorted(set(a) & set(b), key=repr)
            return stats.mcnemar([bool(a[k]) for k in keys], [bool(b[k]) for k in keys])
        am, bm = _unit_means(va), _unit_means(vb)
        units = sorted(set(am) & set(bm), key=repr)
        return stats.wilcoxon([am[u] for u in units], [bm[u] for u in units])
    xa = [v for _u, _k, v in va]
    xb = [v for _u, _k, v in vb]
    if kind == "rate":
        return stats.fisher([bool(v) for v in xa], [bool(v) for v in xb])
    return stats.mann_whitney(xa, xb)


def _pairwise(
    kind: str, groups: Sequence[str], values: Mapping[str, list[tuple[Any, Any, float]]], paired: bool
) -> list[dict[str, Any]]:
    """Every pair of groups with the two-group test and Holm-adjusted p-values."""
    rows: list[dict[str, Any]] = []
    for i, a in enumerate(groups):
        for b in groups[i + 1 :]:
            row: dict[str, Any] = {"a": a, "b": b}
            try:
                res = _two(kind, values[a], values[b], paired)
            except ValueError as exc:
                row["skipped"] = str(exc)
            else:
                row.update(test=res.test, statistic=res.statistic, p=res.p, n=res.n, effect=res.effect)
            rows.append(row)
    tested = [r for r in rows if "p" in r and not math.isnan(r["p"])]
    for r, adj in zip(tested, stats.holm([r["p"] for r in tested]), strict=True):
        r["p_holm"] = adj
    return rows


def _alpha(rows: Sequence[Sequence[float]]) -> float | None:
    if len(rows) < 2 or len(rows[0]) < 2:
        return None
    a = stats.cronbach_alpha(rows)
    return None if math.isnan(a) else a


def reliability(
    records: Sequence[EpisodeRecord],
    instruments: Sequence[Instrument],
    group_of: Callable[[EpisodeRecord], str],
) -> dict[str, dict[str, Any]]:
    """Cronbach's alpha of each subscale, on one row per respondent.

    An *administration* is one log's answers to a subscale (every item answered); a
    *respondent* is a participant (a log without one is its own respondent). Repeated
    administrations are not independent respondents, so they are averaged first:

    - per group (``by_group``): one row per participant, the item-wise mean of their
      administrations in that group (condition);
    - overall (``alpha``): one row per participant, the item-wise mean of their
      per-group rows (each condition they played weighted equally). In a between design
      this is the per-group rows pooled.

    Args:
        records: the episodes.
        instruments: the instruments to check.
        group_of: the record's group.

    Returns:
        ``instrument.subscale`` -> ``{"alpha", "n_respondents", "n_administrations",
        "items", "by_group": {group: {"alpha", "n_respondents", "n_administrations"}}}``;
        ``alpha`` is ``None`` with fewer than two respondents or items, or no variance.
    """
    out: dict[str, dict[str, Any]] = {}
    for ins in instruments:
        for s in ins.subscales:
            cells: dict[tuple[str, Any], list[list[float]]] = defaultdict(list)
            for r in records:
                row = item_values(ins, s.name, r.answers)
                if row is not None:
                    cells[(group_of(r), r.participant or r.log)].append(row)
            per_cell = {k: [sum(col) / len(col) for col in zip(*v, strict=True)] for k, v in cells.items()}
            by_group: dict[str, dict[str, Any]] = {}
            for g in sorted({g for g, _u in cells}):
                keys = [k for k in cells if k[0] == g]
                by_group[g] = {
                    "alpha": _alpha([per_cell[k] for k in keys]),
                    "n_respondents": len(keys),
                    "n_administrations": sum(len(cells[k]) for k in keys),
                }
            per_unit: dict[Any, list[list[float]]] = defaultdict(list)
            for (_g, u), row in per_cell.items():
                per_unit[u].append(row)
            rows = [[sum(col) / len(col) for col in zip(*v, strict=True)] for v in per_unit.values()]
            out[f"{ins.name}.{s.name}"] = {
                "alpha": _alpha(rows) if len(s.items) >= 2 else None,
                "n_respondents": len(rows),
                "n_administrations": sum(len(v) for v in cells.values()),
                "items": len(s.items),
                "by_group": by_group,
            }
    return out


def _unit_means(vals: Sequence[tuple[Any, Any, float]]) -> dict[Any, float]:
    acc: dict[Any, list[float]] = defaultdict(list)
    for u, _k, v in vals:
        acc[u].append(float(v))
    return {u: sum(v) / len(v) for u, v in acc.items()}


def analyze(paths: Sequence[str | Path], *, by: str = "condition", verify: bool = True) -> Report:
    """Analyse session logs.

    Args:
        paths: ``.jsonl`` logs.
        verify: re-simulate each log and check its hash chain; the notes name every
            log that did not verify (:mod:`game_server.analysis.integrity`).
        by: the record field(s) to group by (``condition``, ``npc_kind``, ``scenario`` ...);
            several joined by commas give one group per combination
            (``condition,true_intention`` -> ``pogsmdp/exit``, as the seed's Fig. 10 splits
            reward by the passenger's intention). Logs of more than one scenario are
            always grouped by scenario first (``scenario`` is put in front of ``by``, with a note).

    Returns:
        The report.

    Raises:
        ValueError: if ``by`` is not a record field or no logs are given.
        LogError: if a log has a broken line other than a cut last line.
        OSError: if a file cannot be read.
    """
    if not paths:
        raise ValueError("no logs to analyse")
    records, contents = read_records(paths)
    fields = [f.strip() for f in by.split(",") if f.strip()]
    bad = [f for f in fields if f not in EpisodeRecord.__dataclass_fields__ or f == "answers"]
    if not fields or bad:
        raise ValueError(
            f"--by {by!r}: {', '.join(bad) or 'nothing'} is not an episode field "
            "(try condition, npc_kind, scenario, participant, true_intention)"
        )

    notes: list[str] = []
    scenarios = sorted({str(r.scenario) for r in records})
    if len(scenarios) > 1 and "scenario" not in fields:
        # episodes of different scenarios are never one group: their measures do not mean the same
        fields.insert(0, "scenario")
        by = ",".join(fields)
        notes.append(f"the logs come from {len(scenarios)} scenarios ({', '.join(scenarios)}): grouped by {by}")

    def group_of(r: EpisodeRecord) -> str:
        return "/".join(str(getattr(r, f)) for f in fields)

    groups = tuple(sorted({group_of(r) for r in records}))
    if verify:
        from game_server.analysis.integrity import unverified_logs, unverified_note

        if (note := unverified_note(unverified_logs(paths), len(paths))) is not None:
            notes.append(note)
    incomplete = [r for r in records if not r.complete]
    if incomplete:
        notes.append(
            f"{len(incomplete)} of {len(records)} logs are incomplete (no footer"
            + (", last line cut" if any(r.truncated for r in incomplete) else "")
            + "); their footer-only measures are left out: "
            + ", ".join(Path(r.log).name for r in incomplete)
        )
    complete = [r for r in records if r.complete]
    instruments = _instruments_for(records)
    scored = {id(r): _scores(r, instruments) for r in records}
    objective: dict[str, dict[str, dict[str, Any]]] = {}
    subjective: dict[str, dict[str, dict[str, Any]]] = {}
    for g in groups:
        rs = [r for r in complete if group_of(r) == g]
        obj: dict[str, dict[str, Any]] = {"episodes": {"estimate": len(rs), "low": None, "high": None, "n": len(rs)}}
        for m in RATES:
            vals = [getattr(r, m) for r in rs if getattr(r, m) is not None]
            if vals:
                obj[m] = _iv(stats.proportion_ci(sum(bool(v) for v in vals), len(vals)))
        for m in MEASURES:
            vals = [_num(getattr(r, m)) for r in rs]
            vals2 = [v for v in vals if v is not None]
            if vals2:
                obj[m] = _iv(stats.mean_ci(vals2))
        objective[g] = obj
        sub: dict[str, dict[str, Any]] = {}
        for key in sorted({k for r in records for k in scored[id(r)]}):
            vals = [scored[id(r)][key] for r in records if group_of(r) == g and key in scored[id(r)]]
            if vals:
                sub[key] = _iv(stats.mean_ci(vals))
        subjective[g] = sub
    rel = reliability(records, instruments, group_of)
    design, unit = _design(complete, group_of, groups)
    paired = unit is not None
    comparisons: list[dict[str, Any]] = []
    if len(groups) >= 2:
        for m in (*RATES, *MEASURES):
            kind = "rate" if m in RATES else "measure"
            values = {
                g: [
                    (unit(r) if unit else r.log, r.repeat if r.repeat is not None else r.seed, _num(getattr(r, m)))
                    for r in complete
                    if group_of(r) == g and _num(getattr(r, m)) is not None
                ]
                for g in groups
            }
            if all(values[g] for g in groups):
                c = _compare(m, kind, groups, values, paired)
                if c is not None:
                    comparisons.append(c)
        for key in sorted({k for r in records for k in scored[id(r)]}):
            values = {
                g: [
                    (unit(r) if unit else r.log, r.repeat, scored[id(r)][key])
                    for r in records
                    if group_of(r) == g and key in scored[id(r)]
                ]
                for g in groups
            }
            if all(values[g] for g in groups):
                c = _compare(key, "measure", groups, values, paired)
                if c is not None:
                    comparisons.append(c)
    return Report(
        by,
        groups,
        tuple(records),
        objective,
        subjective,
        rel,
        design,
        tuple(comparisons),
        tuple(notes),
        tuple(contents),
    )


def to_csv(report: Report) -> str:
    """One row per episode (all measures, answers as ``q_<item>``, subscale scores as ``s_<instrument.subscale>``)."""
    instruments = _instruments_for(report.records)
    rows = []
    for r in report.records:
        row = r.row()
        for k, v in _scores(r, instruments).items():
            row[f"s_{k}"] = v
        rows.append(row)
    cols: list[str] = []
    for row in rows:
        for k in row:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in cols})
    return buf.getvalue()


def _fmt(d: Mapping[str, Any] | None, rate: bool = False) -> str:
    if not d:
        return "-"
    e, lo, hi = d["estimate"], d.get("low"), d.get("high")
    if lo is None:
        return f"{e:g}"
    if rate:
        return f"{100 * e:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{e:.2f} [{lo:.2f}, {hi:.2f}]"


def _eff(c: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in c["effect"].items())


def to_summary_csv(report: Report) -> str:
    """One row per test: every comparison's omnibus (or two-group) test and its pairwise tests.

    Columns: ``measure, comparison`` (``omnibus``, ``two_groups`` or ``pairwise``),
    ``a, b`` (the pair, for pairwise rows), ``test, statistic, p, p_holm, n, skipped``,
    then one ``effect_<name>`` column per effect size reported anywhere.
    """
    rows: list[dict[str, Any]] = []
    for c in report.comparisons:
        kind = "omnibus" if len(c["groups"]) > 2 else "two_groups"
        a, b = c["groups"] if kind == "two_groups" else ("", "")
        for t, where, pa, pb in [(c, kind, a, b)] + [
            (pc, "pairwise", pc["a"], pc["b"]) for pc in c.get("pairwise", ())
        ]:
            row = {"measure": c["measure"], "comparison": where, "a": pa, "b": pb}
            for k in ("test", "statistic", "p", "p_holm", "n", "skipped"):
                row[k] = t.get(k)
            for k, v in (t.get("effect") or {}).items():
                row[f"effect_{k}"] = v
            rows.append(row)
    cols = ["measure", "comparison", "a", "b", "test", "statistic", "p", "p_holm", "n", "skipped"]
    for row in rows:
        cols += [k for k in row if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in cols})
    return buf.getvalue()


def format_table(report: Report) -> str:
    """The report as Markdown tables (objective, subjective, reliability, comparisons)."""
    g = report.groups
    lines = [f"Design: {report.design}; groups by {report.by}: {', '.join(g)}", ""]
    lines.append("| measure | " + " | ".join(g) + " |")
    lines.append("| --- |" + " --- |" * len(g))
    lines.append("| episodes (complete) | " + " | ".join(str(report.objective[x]["episodes"]["n"]) for x in g) + " |")
    for m in (*RATES, *MEASURES):
        if any(m in report.objective[x] for x in g):
            lines.append(f"| {m} | " + " | ".join(_fmt(report.objective[x].get(m), m in RATES) for x in g) + " |")
    keys = sorted({k for x in g for k in report.subjective[x]})
    if keys:
        lines += [
            "",
            "| subscale (mean [95% CI]) | " + " | ".join(g) + " | alpha (per group; respondents/administrations) |",
            "| --- |" + " --- |" * (len(g) + 1),
        ]
        for k in keys:
            rel = report.reliability.get(k, {})
            a = rel.get("alpha")
            per = [f"{x} {v['alpha']:.2f}" for x, v in rel.get("by_group", {}).items() if v["alpha"] is not None]
            counts = f"{rel.get('n_respondents', 0)}/{rel.get('n_administrations', 0)}"
            detail = f" ({', '.join(per)}; {counts})" if len(g) > 1 and per else f" ({counts})"
            lines.append(
                f"| {k} | "
                + " | ".join(_fmt(report.subjective[x].get(k)) for x in g)
                + f" | {'-' if a is None else f'{a:.2f}'}{detail} |"
            )
    if report.comparisons:
        lines += [
            "",
            "| comparison | test | statistic | p | n | effect sizes |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for c in report.comparisons:
            if "skipped" in c:
                lines.append(f"| {c['measure']} | - | - | - | - | skipped: {c['skipped']} |")
                continue
            lines.append(
                f"| {c['measure']} | {c['test']} | {c['statistic']:.3g} | {c['p']:.3g} | {c['n']} | {_eff(c)} |"
            )
            for pc in c.get("pairwise", ()):
                what = f"{c['measure']}: {pc['a']} vs {pc['b']}"
                if "p" not in pc:
                    lines.append(f"| {what} | - | - | - | - | skipped: {pc.get('skipped', '')} |")
                    continue
                holm = pc.get("p_holm")
                ps = f"{pc['p']:.3g}" + ("" if holm is None else f" (Holm {holm:.3g})")
                lines.append(f"| {what} | {pc['test']} | {pc['statistic']:.3g} | {ps} | {pc['n']} | {_eff(pc)} |")
    for n in report.notes:
        lines += ["", f"Note: {n}"]
    return "\n".join(lines)
