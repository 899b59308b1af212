"""Plots of arena runs (matplotlib, Agg backend; PNG files).

* :func:`plot_summary` — per controller: mean reward by the people's true intentions
  and combined (the seed's Fig. 10 layout) with 95% intervals, and the success rates.
* :func:`plot_tracking` — the posterior on the true goal over time (mean over
  episodes), for the goal tracker and the model's marginals, with the median
  convergence point marked.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from game_server.analysis.plots import error_bar_lengths, pyplot

__all__ = ["plot_summary", "plot_tracking", "tracking_curves"]


def plot_summary(summary: Mapping[str, Any], path: str, title: str = "") -> None:
    """Write a PNG: reward by intention profile (and combined), and success rates, per controller.

    Raises:
        OSError: if the file cannot be written.
    """
    plt = pyplot()
    ctl = summary["controllers"]
    kinds = list(ctl)
    profiles = sorted({p for row in ctl.values() for p in row["by_profile"]})
    groups = profiles + ["combined"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    w = 0.8 / max(1, len(kinds))
    for j, k in enumerate(kinds):
        row = ctl[k]
        stats = [row["by_profile"].get(p, {"mean": np.nan, "lo": np.nan, "hi": np.nan}) for p in profiles]
        stats.append(row["team_reward"])
        m = np.array([s["mean"] for s in stats])
        err = error_bar_lengths([[s["mean"] - s["lo"] for s in stats], [s["hi"] - s["mean"] for s in stats]])
        ax1.bar(np.arange(len(groups)) + j * w, m, w, yerr=err, label=k, capsize=2)
    ax1.set_xticks(np.arange(len(groups)) + w * (len(kinds) - 1) / 2, groups, rotation=20)
    ax1.set_ylabel("average global reward")
    ax1.axhline(0, color="k", lw=0.5)
    ax1.legend(fontsize=8)
    ax1.set_title(title or "reward by the people's intention")
    metrics = [
        ("success", "NPC"),
        ("person_success", "people"),
        ("joint_success", "joint"),
        ("deadlock", "deadlock"),
    ]
    for j, k in enumerate(kinds):
        row = ctl[k]
        m = np.array([row[f]["mean"] * 100 for f, _ in metrics])
        err = error_bar_lengths(
            [[(row[f]["mean"] - row[f]["lo"]) * 100 for f, _ in metrics],
             [(row[f]["hi"] - row[f]["mean"]) * 100 for f, _ in metrics]]
        )  # fmt: skip
        ax2.bar(np.arange(len(metrics)) + j * w, m, w, yerr=err, label=k, capsize=2)
    ax2.set_xticks(np.arange(len(metrics)) + w * (len(kinds) - 1) / 2, [n for _, n in metrics])
    ax2.set_ylabel("% of episodes")
    ax2.set_ylim(0, 105)
    ax2.set_title("success")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tracking_curves(records: Sequence[Mapping[str, Any]], source: str = "goal_tracker") -> dict[str, Any]:
    """Mean posterior on the true goal per step, over every tracked person of every episode.

    Args:
        records: arena records run with ``keep_series=True``.
        source: ``goal_tracker`` (one step a tick) or ``model`` (one step a decision).

    Returns:
        ``{mean: [...], n: [...], convergence: [...], first_accuracy: mean}`` (empty lists without data).
    """
    series = []
    conv = []
    acc = []
    for r in records:
        for t in r["tracking"].values():
            s = t.get(source)
            if not s or "p_true" not in s:
                continue
            series.append(np.asarray(s["p_true"], dtype=np.float64))
            c = s.get("convergence_tick", s.get("convergence_decision"))
            conv.append(np.nan if c is None else float(c))
            acc.append(s["first_accuracy"])
    if not series:
        return {"mean": [], "n": [], "convergence": [], "first_accuracy": float("nan")}
    L = max(len(s) for s in series)
    tot = np.zeros(L)
    cnt = np.zeros(L)
    for s in series:  # an episode that ended holds its last value
        full = np.concatenate([s, np.full(L - len(s), s[-1] if len(s) else np.nan)])
        ok = np.isfinite(full)
        tot[ok] += full[ok]
        cnt[ok] += 1
    mean = np.divide(tot, cnt, out=np.full(L, np.nan), where=cnt > 0)
    return {"mean": mean.tolist(), "n": cnt.tolist(), "convergence": conv, "first_accuracy": float(np.mean(acc))}


def plot_tracking(runs: Mapping[str, Sequence[Mapping[str, Any]]], path: str, tick_hz: Mapping[str, float]) -> None:
    """Write a PNG: per scenario, the mean posterior on the true goal over time (seconds).

    Args:
        runs: scenario name -> its arena records (``keep_series=True``).
        path: the PNG to write.
        tick_hz: scenario name -> world ticks a second (the model's decisions are
            placed at their decision times using each record's ``decisions`` count).
    """
    plt = pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 3.6), squeeze=False)
    for ax, (name, recs) in zip(axes[0], runs.items(), strict=True):
        hz = float(tick_hz[name])
        g = tracking_curves(recs, "goal_tracker")
        if g["mean"]:
            t = np.arange(len(g["mean"])) / hz
            ax.plot(t, g["mean"], label=f"goal tracker (first {g['first_accuracy']:.0%})")
            c = np.nanmedian(g["convergence"]) if np.isfinite(g["convergence"]).any() else np.nan
            if np.isfinite(c):
                ax.axvline(c / hz, ls="--", color="C0", lw=1)
                ax.annotate(f"converged {c / hz:.1f} s", (c / hz, 0.05), color="C0", fontsize=8)
        m = tracking_curves(recs, "model")
        if m["mean"]:
            dec = [r["decisions"] for r in recs if r["decisions"]]
            ep = [r["seconds"] for r in recs if r["decisions"]]
            step = float(np.median(np.array(ep) / np.array(dec))) if dec else 1.0
            t = np.arange(len(m["mean"])) * step
            ax.plot(t, m["mean"], label=f"model marginal (first {m['first_accuracy']:.0%})", marker=".")
            c = np.nanmedian(m["convergence"]) if np.isfinite(m["convergence"]).any() else np.nan
            if np.isfinite(c):
                ax.axvline(c * step, ls=":", color="C1", lw=1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("seconds")
        ax.set_ylabel("P(true goal)")
        ax.set_title(name)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
