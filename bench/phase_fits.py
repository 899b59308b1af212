"""Benchmark: phase-type fits of typical delays, phases versus accuracy.

    .venv/bin/python bench/phase_fits.py [--dt 0.25] [--json] [--no-ml] [--out out/phase_fits.png]

For a deterministic, a uniform, a log-normal and a Weibull delay, fits each with the
exact discrete chain (:func:`planner.timing.ph_fit.fit_dph`), reduced discrete chains of
2..32 phases (moment matching, and maximum likelihood unless ``--no-ml``), the
continuous 2- and 3-moment fits discretised at ``dt`` (:func:`fit_cph`) and the
memoryless geometric (:func:`memoryless`). Prints a markdown table of phases, mean and
variance error and the KS distance on the grid, and writes a plot of KS distance against
phases per delay (PNG) and, with ``--json``, the rows as JSON on stdout instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from planner.timing.delays import Delay, Deterministic, LogNormal, Uniform, Weibull
from planner.timing.ph_cph import fit_cph
from planner.timing.ph_fit import PhaseFit, fit_dph, memoryless

__all__ = ["DELAYS", "fits_for", "main"]

DELAYS: dict[str, Delay] = {
    "deterministic 5 s": Deterministic(5.0),
    "uniform 2-5 s": Uniform(2.0, 5.0),
    "lognormal mean 3 s cv 0.5": LogNormal.from_mean_cv(3.0, 0.5),
    "weibull k=2 scale 4 s": Weibull(2.0, 4.0),
}
PHASES = (2, 4, 8, 16, 32)


def fits_for(delay: Delay, dt: float, *, ml: bool = True) -> list[tuple[str, PhaseFit]]:
    """All the fits of one delay at step ``dt``, labelled."""
    out: list[tuple[str, PhaseFit]] = [("dph exact", fit_dph(delay, dt))]
    for k in PHASES:
        fit = fit_dph(delay, dt, max_phases=k)
        if fit.method != "dph-exact":
            out.append((f"dph moments <= {k}", fit))
            if ml:
                out.append((f"dph ML {k}", fit_dph(delay, dt, max_phases=k, refine=True)))
    out.append(("cph 2 moments", fit_cph(delay, 2, dt=dt)))
    out.append(("cph 3 moments (EC)", fit_cph(delay, 3, dt=dt)))
    out.append(("memoryless", memoryless(delay, dt)))
    return out


def _plot(rows: list[dict], dt: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["delay"] for r in rows))
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.8), sharey=True)
    styles = {
        "dph-moments": ("o-", "DPH moments"),
        "dph-ml": ("s-", "DPH max. likelihood"),
        "dph-exact": ("*", "DPH exact"),
        "cph": ("^", "CPH (2 / 3 moments)"),
        "memoryless": ("x", "memoryless"),
    }
    for ax, name in zip(axes, names, strict=True):
        sub = [r for r in rows if r["delay"] == name]
        for key, (marker, label) in styles.items():
            pts = sorted(
                (r["n_phases"], max(r["ks"], 1e-6)) for r in sub if r["method"].startswith(key) and r["ks"] is not None
            )
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.plot(xs, ys, marker, label=label, markersize=8 if marker == "*" else 5)
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("phases")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel(f"KS distance on the {dt:g} s grid")
    axes[0].legend(fontsize=8)
    fig.suptitle("Phase-type fits: phases versus accuracy (KS floor drawn at 1e-6)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dt", type=float, default=0.25, help="step in seconds (default 0.25)")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    ap.add_argument("--no-ml", action="store_true", help="skip the maximum-likelihood refinements")
    ap.add_argument("--out", type=Path, default=Path("out/phase_fits.png"), help="where to write the plot")
    args = ap.parse_args(argv)
    if not args.dt > 0:
        print(f"phase_fits: error: --dt must be > 0, got {args.dt}", file=sys.stderr)
        return 2
    rows: list[dict] = []
    t0 = time.perf_counter()
    for name, delay in DELAYS.items():
        print(f"fitting {name} ...", file=sys.stderr)
        for label, fit in fits_for(delay, args.dt, ml=not args.no_ml):
            rep = fit.report()
            rep.update(delay=name, fit=label)
            rows.append(rep)
    elapsed = time.perf_counter() - t0
    _plot(rows, args.dt, args.out)
    if args.json:
        json.dump({"dt": args.dt, "rows": rows, "seconds": elapsed}, sys.stdout, indent=1)
        print()
        return 0
    print(f"Phase-type fits at dt = {args.dt:g} s (mean and variance errors relative; KS on the grid)\n")
    print("| delay | fit | phases | mean err | var err | KS |")
    print("|---|---|---:|---:|---:|---:|")
    for r in rows:
        var = "n/a" if r["var_error"] is None else f"{r['var_error']:+.1%}"
        print(f"| {r['delay']} | {r['fit']} | {r['n_phases']} | {r['mean_error']:+.2%} | {var} | {r['ks']:.4f} |")
    print(f"\n{len(rows)} fits in {elapsed:.1f} s; plot: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
