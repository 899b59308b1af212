"""Benchmark: fitting delays from right-censored samples, known truth against the fit.

    .venv/bin/python bench/survival_fits.py [--n 30 100 300 1000] [--censoring 0.2 0.5]
        [--select aic|heldout] [--seed 1] [--tick-hz HZ] [--json] [--out out/survival_fits.png]

For each true delay (exponential, lognormal, gamma, Weibull, an Erlang mixture), sample
size ``n`` and censored fraction (independent exponential censoring times whose mean is
set so that about that fraction of delays is censored), draws a seeded sample, fits it
with :func:`planner.timing.survival.fit_delay` over all families and prints a markdown
table: the true family and mean, the family chosen, the fitted mean with its 95 %
interval, the naive mean (every censored duration read as a delay), the KM distance
of the fit and the seconds the fit took. Writes a PNG of the Kaplan–Meier curves against
the fits (one panel per true delay at the largest ``n`` and censoring) and, with
``--json``, the rows as JSON on stdout instead of the table.

With ``--tick-hz HZ`` the delays are logged as the world logs them (an event fires on
tick ``max(1, ceil(x HZ))``, an episode ends on a whole tick) and fitted with
``DelaySample(resolution=1/HZ)``; the ``blind mean`` column is the same fit reading the
tick durations as exact times.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from planner.timing.delays import Delay, Exponential, Gamma, LogNormal, Weibull, erlang_mixture
from planner.timing.survival import DelayFit, DelaySample, fit_delay, kaplan_meier

__all__ = ["TRUTHS", "censor_mean_for", "draw", "main"]

TRUTHS: dict[str, Delay] = {
    "exponential": Exponential(4.0),
    "lognormal": LogNormal.from_mean_cv(5.0, 0.7),
    "gamma": Gamma(2.5, 2.0),
    "weibull": Weibull(3.0, 4.0),
    "phase_type": erlang_mixture([0.3, 0.7], [1, 4], [1.0, 6.0]),
}


def censor_mean_for(delay: Delay, fraction: float) -> float:
    """The mean of exponential censoring times that censors about ``fraction`` of ``delay``.

    ``P(C < X) = E[1 - exp(-X / m)]`` is estimated on a fixed draw of 20 000 delays and
    solved for ``m`` by bisection on ``log m``.
    """
    x = delay.sample(np.random.default_rng(0), 20_000)
    lo, hi = math.log(delay.mean()) - 8.0, math.log(delay.mean()) + 8.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        frac = float(np.mean(-np.expm1(-x / math.exp(mid))))
        lo, hi = (mid, hi) if frac > fraction else (lo, mid)
    return math.exp(0.5 * (lo + hi))


def draw(delay: Delay, n: int, censor_mean: float, rng: np.random.Generator, tick_hz: float = 0.0) -> DelaySample:
    """``n`` delays right-censored by exponential times of mean ``censor_mean`` (logged in ticks if ``tick_hz``)."""
    x = delay.sample(rng, n)
    c = rng.exponential(censor_mean, n)
    if tick_hz <= 0.0:
        return DelaySample(np.minimum(x, c), x <= c)
    fire = np.maximum(1.0, np.ceil(x * tick_hz - 1e-9))
    end = np.floor(c * tick_hz)
    observed = fire <= end
    return DelaySample(np.where(observed, fire, end) / tick_hz, observed, resolution=1.0 / tick_hz)


def _row(
    name: str, delay: Delay, sample: DelaySample, fit: DelayFit | None, naive: float, secs: float, err: str
) -> dict:
    return {
        "truth": name,
        "n": sample.n,
        "censored": sample.n_censored / sample.n,
        "true_mean": delay.mean(),
        "family": fit.family if fit else None,
        "fit_mean": fit.mean if fit else None,
        "mean_ci": list(fit.mean_ci) if fit and fit.mean_ci else None,
        "naive_mean": naive,
        "km_distance": fit.km_distance if fit else None,
        "seconds": secs,
        "error": err,
    }


def _write_plot(panels: list[tuple[str, Delay, DelaySample, DelayFit]], path: Path) -> None:
    """One panel per truth: its KM curve, the truth, the fit and the fit that ignores censoring."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(4.0 * len(panels), 3.6), sharey=True)
    for ax, (name, delay, sample, fit) in zip(np.atleast_1d(axes), panels, strict=True):
        times, surv = kaplan_meier(sample)
        top = float(np.quantile(sample.durations, 0.99))
        t = np.linspace(0.0, top, 300)
        ax.step(np.r_[0.0, times], np.r_[1.0, surv], where="post", color="black", lw=1.2, label="Kaplan-Meier")
        ax.plot(t, delay.sf(t), color="tab:green", ls="--", lw=1.2, label="truth")
        ax.plot(t, fit.sf(t), color="tab:blue", lw=1.4, label=f"fit: {fit.family}")
        naive = fit_delay(DelaySample(sample.durations, np.ones(sample.n, bool)), families=[fit.family])
        ax.plot(t, naive.sf(t), color="tab:red", ls=":", lw=1.2, label="fit ignoring censoring")
        ax.set_title(f"{name}: n={sample.n}, {sample.n_censored / sample.n:.0%} censored", fontsize=9)
        ax.set_xlabel("seconds")
        ax.set_xlim(0.0, top)
        ax.legend(fontsize=7)
    np.atleast_1d(axes)[0].set_ylabel("P(delay > t)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[30, 100, 300, 1000], help="sample sizes")
    ap.add_argument("--censoring", type=float, nargs="+", default=[0.2, 0.5], help="censored fractions")
    ap.add_argument("--select", choices=["aic", "heldout"], default="aic", help="model choice (default aic)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the samples and the held-out split")
    ap.add_argument("--tick-hz", type=float, default=0.0, help="log the delays in ticks of this rate (default: exact)")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    ap.add_argument("--out", type=Path, default=Path("out/survival_fits.png"), help="where to write the plot")
    args = ap.parse_args(argv)
    if any(n < 2 for n in args.n) or any(not 0.0 <= f < 0.95 for f in args.censoring) or args.tick_hz < 0:
        print("survival_fits: error: --n must be >= 2, --censoring in [0, 0.95) and --tick-hz >= 0", file=sys.stderr)
        return 2
    rng = np.random.default_rng(args.seed)
    rows: list[dict] = []
    panels = []
    t_all = time.perf_counter()
    for name, delay in TRUTHS.items():
        for frac in args.censoring:
            m = censor_mean_for(delay, frac) if frac > 0 else math.inf
            for n in args.n:
                sample = draw(delay, n, m, rng, args.tick_hz)
                naive = float(sample.durations.mean())
                t0 = time.perf_counter()
                fit, err = None, ""
                try:
                    fit = fit_delay(sample, select=args.select, rng=np.random.default_rng(args.seed))
                except ValueError as e:  # InsufficientData included
                    err = str(e)
                rows.append(_row(name, delay, sample, fit, naive, time.perf_counter() - t0, err))
                if fit is not None and args.tick_hz > 0:
                    blind = fit_delay(DelaySample(sample.durations, sample.observed), families=[fit.family])
                    rows[-1]["blind_mean"] = blind.mean
                if fit is not None and n == max(args.n) and frac == max(args.censoring):
                    panels.append((name, delay, sample, fit))
        print(f"fitted {name}", file=sys.stderr)
    elapsed = time.perf_counter() - t_all
    if panels:
        _write_plot(panels, args.out)
    if args.json:
        json.dump(rows, sys.stdout, indent=1)
        print()
        return 0
    ticks = f", logged at {args.tick_hz:g} Hz" if args.tick_hz > 0 else ""
    print(f"Delay fits from right-censored samples (select={args.select}, seed {args.seed}{ticks})\n")
    blind_head = " blind mean |" if args.tick_hz > 0 else ""
    print(f"| truth | n | censored | true mean | family | fit mean (95% CI) | naive mean |{blind_head} KM dist | s |")
    print("|---|---:|---:|---:|---|---|---:|" + ("---:|" if args.tick_hz > 0 else "") + "---:|---:|")
    for r in rows:
        if r["error"]:
            fit_col, fam, km = f"({r['error'][:40]}...)", "-", "-"
        else:
            ci = f" ({r['mean_ci'][0]:.2f}-{r['mean_ci'][1]:.2f})" if r["mean_ci"] else ""
            fit_col, fam, km = f"{r['fit_mean']:.2f}{ci}", r["family"], f"{r['km_distance']:.3f}"
        blind = ""
        if args.tick_hz > 0:
            blind = f" {r['blind_mean']:.2f} |" if "blind_mean" in r else " - |"
        print(
            f"| {r['truth']} | {r['n']} | {r['censored']:.0%} | {r['true_mean']:.2f} | {fam} | {fit_col} | "
            f"{r['naive_mean']:.2f} |{blind} {km} | {r['seconds']:.2f} |"
        )
    inside = [r for r in rows if r["mean_ci"] and r["mean_ci"][0] < r["true_mean"] < r["mean_ci"][1]]
    right = [r for r in rows if r["family"] == r["truth"]]
    with_ci = [r for r in rows if r["mean_ci"]]
    print(
        f"\n{len(rows)} fits in {elapsed:.1f} s; true mean inside the 95% interval in {len(inside)} of {len(with_ci)}; "
        f"true family chosen in {len(right)} of {len(rows)}; plot: {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
