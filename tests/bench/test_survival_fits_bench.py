"""The survival-fit benchmark runs end to end: a row per truth, the plot written."""

from __future__ import annotations

import json

import numpy as np

from bench.survival_fits import TRUTHS, censor_mean_for, main


def test_censor_mean_for_gives_the_asked_censored_fraction():
    delay = TRUTHS["weibull"]
    m = censor_mean_for(delay, 0.4)
    rng = np.random.default_rng(5)
    x, c = delay.sample(rng, 20_000), rng.exponential(m, 20_000)
    assert abs(float(np.mean(c < x)) - 0.4) < 0.02


def test_the_bench_prints_one_row_per_truth_and_writes_the_plot(tmp_path, capsys):
    png = tmp_path / "fits.png"
    assert main(["--n", "60", "--censoring", "0.3", "--json", "--out", str(png)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["truth"] for r in rows] == list(TRUTHS)
    for r in rows:
        assert r["n"] == 60 and r["error"] == ""
        assert r["family"] is not None and 0.0 <= r["km_distance"] <= 1.0
        assert r["naive_mean"] < r["fit_mean"] * 1.5
    assert png.stat().st_size > 10_000


def test_the_bench_logs_delays_in_ticks_when_asked(capsys, tmp_path):
    assert main(["--n", "60", "--censoring", "0.3", "--tick-hz", "2", "--out", str(tmp_path / "t.png")]) == 0
    out = capsys.readouterr().out
    assert "logged at 2 Hz" in out and "blind mean" in out
    assert out.count("\n| ") == 1 + len(TRUTHS)  # the header and a row per truth
