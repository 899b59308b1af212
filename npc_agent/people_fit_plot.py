"""The plot of ``comity fit --plot``: each event's Kaplan-Meier curve against its fitted survival."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["plot_fits"]


def plot_fits(fit: Any, path: str, *, title: str = "") -> None:
    """One panel per event with data: the Kaplan-Meier curve (steps), the fit (line), censored delays (ticks).

    Args:
        fit: a :class:`npc_agent.people_fit.PeopleFit`.
        path: the PNG to write.
        title: the figure's title.

    Raises:
        OSError: if the file cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.timing.survival import DelaySample, kaplan_meier

    names = [n for n, (d, _o) in fit.samples.items() if len(d)]
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(4.5 * max(1, len(names)), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names, strict=False):
        d, o = fit.samples[name]
        t, s = kaplan_meier(DelaySample(d, o))
        ax.step(np.concatenate([[0.0], t]), np.concatenate([[1.0], s]), where="post", label="Kaplan-Meier")
        cens = d[~o]
        if cens.size:
            ax.plot(cens, np.interp(cens, np.concatenate([[0.0], t]), np.concatenate([[1.0], s])), "|", ms=8,
                    label=f"censored ({cens.size})")  # fmt: skip
        f = fit.fits.get(name)
        if f is not None:
            grid = np.linspace(0.0, max(float(d.max()), 1e-6) * 1.1, 200)
            ax.plot(grid, f.sf(grid), label=f"{f.family} (KM dist {f.km_distance:.2f})")
        else:
            ax.set_title(f"{name}: authored delay kept", fontsize=9)
        ax.set_xlabel("seconds from enabled")
        ax.set_ylabel("P(not yet fired)")
        if f is not None:
            ax.set_title(f"{name} (n={d.size}, {int((~o).sum())} censored)", fontsize=9)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
