"""Study plots (matplotlib, Agg backend): small PNGs for reports and docs.

- :func:`plot_outcomes`: success rate (Wilson 95% interval) and mean reward (t 95%
  interval) per condition.
- :func:`plot_belief`: the NPC's probability of the person's true intention over
  world time, one line per episode, coloured by condition.
- :func:`plot_heatmaps`: where the NPC and the people stood, one panel per condition,
  over the scenario's map (walls dark).
- :func:`plot_subscales`: questionnaire subscale means (95% interval) per condition.

Each returns the path written, or ``None`` when there is nothing to draw.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from game_server.analysis.metrics import EpisodeRecord, belief_on_truth
from game_server.analysis.report import Report
from game_server.session_log import SessionLogContents

__all__ = [
    "INSTALL_PLOTS",
    "PLOTS_EXTRA",
    "error_bar_lengths",
    "plots_unavailable",
    "pyplot",
    "plot_all",
    "plot_belief",
    "plot_heatmaps",
    "plot_outcomes",
    "plot_subscales",
]

_DPI = 80


def _group(rec: EpisodeRecord, by: str) -> str:
    return "/".join(str(getattr(rec, f.strip())) for f in by.split(",") if f.strip())


#: The extra that brings matplotlib, and how to install it.
PLOTS_EXTRA: Final = "plots"
INSTALL_PLOTS: Final = f"pip install 'comity[{PLOTS_EXTRA}]'"


def plots_unavailable() -> str | None:
    """Why plots cannot be drawn here (matplotlib missing, and which extra to install), or ``None``.

    Cheap (finds the module without importing it), so a command calls it before any work starts.
    """
    if importlib.util.find_spec("matplotlib") is None:
        return f"plots need matplotlib, which is not installed: {INSTALL_PLOTS}"
    return None


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (files only, no display).

    Raises:
        ModuleNotFoundError: if matplotlib is not installed; the message names the extra to install.
    """
    why = plots_unavailable()
    if why is not None:
        raise ModuleNotFoundError(why, name="matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def error_bar_lengths(rows: Any) -> np.ndarray:
    """Error-bar lengths for matplotlib's ``yerr``: never negative, 0 where unknown.

    A Wilson bound can sit a rounding error on the wrong side of its estimate (0.9999999
    under a rate of 1.0 when every episode succeeded), which matplotlib refuses.
    """
    return np.clip(np.nan_to_num(np.asarray(rows, dtype=np.float64)), 0.0, None)


def _err(d: dict[str, Any]) -> tuple[float, float]:
    low, high = error_bar_lengths([d["estimate"] - d["low"], d["high"] - d["estimate"]])
    return float(low), float(high)


def plot_outcomes(report: Report, path: str | Path) -> Path | None:
    """Success rate and reward by group, with 95% intervals.

    Args:
        report: the analysis.
        path: the PNG to write.
    """
    plt = pyplot()
    g = report.groups
    if not g:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(6.4, 2.8), dpi=_DPI)
    for ax, m, title in ((axes[0], "success", "NPC success rate"), (axes[1], "reward", "NPC reward")):
        xs, ys, errs = [], [], []
        for i, name in enumerate(g):
            d = report.objective[name].get(m)
            if d:
                xs.append(i)
                ys.append(d["estimate"])
                errs.append(_err(d))
        if xs:
            ax.bar(xs, ys, color="#8fb3d9", edgecolor="#33557a")
            ax.errorbar(xs, ys, yerr=np.array(errs).T, fmt="none", ecolor="black", capsize=4)
        ax.set_xticks(range(len(g)), g)
        ax.set_title(title, fontsize=10)
        if m == "success":
            ax.set_ylim(0, 1.05)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def plot_belief(
    records: Sequence[EpisodeRecord], contents: Sequence[SessionLogContents], path: str | Path, by: str = "condition"
) -> Path | None:
    """P(true intention) in the NPC's logged belief over world time, per episode.

    Args:
        records: the episodes.
        contents: their logs, in the same order.
        path: the PNG to write.
        by: the grouping (colours), as :func:`game_server.analysis.report.analyze`'s.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 2.8), dpi=_DPI)
    colours = {}
    drawn = False
    palette = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
    for rec, c in zip(records, contents, strict=True):
        header = c.header or {}
        roles = {a: (s or {}).get("role") for a, s in (header.get("seats") or {}).items()}
        npc = next((a for a, r in roles.items() if r == "npc"), None)
        person = next((a for a, r in roles.items() if r == "person"), None)
        series = belief_on_truth(c, npc, person, rec.true_intention) if npc else []
        if not series:
            continue
        group = _group(rec, by)
        colour = colours.setdefault(group, palette[len(colours) % len(palette)])
        hz = rec.ticks / rec.seconds if rec.seconds else 10.0
        t = [s[0] / hz for s in series]
        ax.plot(
            t,
            [s[1] for s in series],
            color=colour,
            alpha=0.6,
            lw=1.2,
            label=group if group not in ax.get_legend_handles_labels()[1] else None,
        )
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.axhline(0.5, color="grey", lw=0.6, ls=":")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("world time (s)")
    ax.set_ylabel("P(true intention)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def _map_of(contents: Sequence[SessionLogContents]) -> list[str]:
    for c in contents:
        m = (c.header or {}).get("map")
        if m:
            return list(m)
    return []


def plot_heatmaps(
    records: Sequence[EpisodeRecord], contents: Sequence[SessionLogContents], path: str | Path, by: str = "condition"
) -> Path | None:
    """Visit counts of the NPC (reds) and the people (blues) per group over the map.

    Args:
        records: the episodes.
        contents: their logs, in the same order.
        path: the PNG to write.
        by: the grouping (one panel each).
    """
    plt = pyplot()
    rows = _map_of(contents)
    if not rows:
        return None
    h, w = len(rows), max(len(r) for r in rows)
    walls = np.array([[1.0 if x < len(r) and r[x] == "#" else 0.0 for x in range(w)] for r in rows])
    groups = sorted({_group(r, by) for r in records})
    fig, axes = plt.subplots(1, len(groups), figsize=(2.6 * len(groups) + 0.4, 0.35 * h + 1.0), dpi=_DPI, squeeze=False)
    for ax, g in zip(axes[0], groups, strict=True):
        npc_n = np.zeros((h, w))
        per_n = np.zeros((h, w))
        for rec, c in zip(records, contents, strict=True):
            if _group(rec, by) != g:
                continue
            roles = {a: (s or {}).get("role") for a, s in ((c.header or {}).get("seats") or {}).items()}
            for t in c.ticks:
                for a, pos in (t.get("positions") or {}).items():
                    x, y = int(pos[0]), int(pos[1])
                    if 0 <= y < h and 0 <= x < w:
                        (npc_n if roles.get(a) == "npc" else per_n)[y, x] += 1
        img = np.ones((h, w, 3))
        img[walls > 0] = (0.25, 0.25, 0.25)
        for counts, chan in ((npc_n, (1.0, 0.2, 0.2)), (per_n, (0.2, 0.4, 1.0))):
            if counts.max() > 0:
                a = (np.log1p(counts) / np.log1p(counts.max()))[..., None]
                img = img * (1 - 0.8 * a) + 0.8 * a * np.array(chan)
        ax.imshow(img, interpolation="nearest")
        ax.set_title(g, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("where the NPC (red) and the people (blue) stood", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def plot_subscales(report: Report, path: str | Path) -> Path | None:
    """Questionnaire subscale means with 95% intervals, grouped bars per group.

    Args:
        report: the analysis.
        path: the PNG to write.
    """
    plt = pyplot()
    keys = sorted({k for g in report.groups for k in report.subjective[g]})
    if not keys:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 0.3 * len(keys) + 1.2), dpi=_DPI)
    n = len(report.groups)
    width = 0.8 / max(1, n)
    for j, g in enumerate(report.groups):
        ys, es, ps = [], [], []
        for i, k in enumerate(keys):
            d = report.subjective[g].get(k)
            if d:
                ys.append(d["estimate"])
                es.append(_err(d))
                ps.append(i + (j - (n - 1) / 2) * width)
        if ys:
            ax.barh(ps, ys, height=width, xerr=np.array(es).T, capsize=2, label=g)
    ax.set_yticks(range(len(keys)), [k.replace("godspeed.", "gs.") for k in keys], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("mean score")
    hi = max((d["high"] for g in report.groups for d in report.subjective[g].values()), default=1.0)
    ax.set_xlim(0, hi * 1.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def plot_all(report: Report, out_dir: str | Path) -> list[Path]:
    """Every plot into ``out_dir`` (created): outcomes, belief, heatmap, subscales PNGs."""
    contents = report.contents
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    recs = list(report.records)
    made = [
        plot_outcomes(report, d / "outcomes.png"),
        plot_belief(recs, contents, d / "belief.png", report.by),
        plot_heatmaps(recs, contents, d / "heatmap.png", report.by),
        plot_subscales(report, d / "subscales.png"),
    ]
    return [p for p in made if p is not None]
