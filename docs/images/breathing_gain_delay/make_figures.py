"""The delay margin of docs/studies/breathing_gain_delay.md: the sweep's stable and failed gains against the
linear analysis.

Run from the repository root, after the study:
    medvs sweep studies/breathing_gain_delay.yaml --out results/breathing_gain_delay
    python docs/images/breathing_gain_delay/make_figures.py
For each latency D of the grid, ``medvs.analyze`` gives each law's gain margin at the scenario's λ = 4;
the law scaled by that margin is on the stability boundary, so λ_max ≈ 4 · 10^(GM/20) (exact for P, whose
law is λ alone; for the others the margin scales the whole law, learning gain and all). For P the closed
form λ Te < 2 sin(π / (2(2D + 1))) is drawn too.
"""
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.ticker import NullFormatter

import medvs
from medvs.figures.mpl import figure, save_figure
from medvs.status import FAILED

OUT = Path(__file__).parent
runs = pd.read_parquet("results/breathing_gain_delay/runs.parquet")
delays = sorted(runs["timing.delay_frames"].unique())
controllers = list(dict.fromkeys(runs["controller"]))
base = medvs.load("scenarios/endoscope_breathing.yaml")
Te = 1.0 / base.model.device.rate_hz
lam0 = base.model.controller.lambda_
margin = {c: [] for c in controllers}
for d in delays:
    rows = {r["controller"]: r for r in medvs.analyze(base.with_set({"timing.delay_frames": int(d)}), controllers).rows}
    for c in controllers:
        margin[c].append(lam0 * 10 ** (rows[c]["gain_margin_db"] / 20))

fig = figure(figsize=(13, 7.5))
axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
fig.subplots_adjust(wspace=0.9)
dd = np.linspace(0, max(delays), 200)
for ax, c in zip(axes, controllers):
    mine = runs[runs["controller"] == c]
    cells = mine.groupby(["timing.delay_frames", "controller.lambda"])["status"].agg(lambda s: s.isin(FAILED).mean())
    ok = [(d, lam) for (d, lam), f in cells.items() if f == 0]
    some = [(d, lam) for (d, lam), f in cells.items() if 0 < f < 1]
    bad = [(d, lam) for (d, lam), f in cells.items() if f == 1]
    for pts, style, label in ((ok, dict(marker="o", color="C2"), "every run stable"),
                              (some, dict(marker="D", color="C1"), "some runs failed"),
                              (bad, dict(marker="x", color="C3", ms=9, mew=2), "every run failed")):
        if pts:
            ax.plot(*zip(*pts), ls="none", label=f"sweep: {label}", **style)
    ax.plot(delays, margin[c], "k-s", ms=4, lw=1.2, label="medvs analyze: λ · 10^(GM/20)")
    if c == "p":
        ax.plot(dd, 2 * np.sin(np.pi / (2 * (2 * dd + 1))) / Te, "C0--", lw=1.2,
                label="closed form 2 sin(π/(2(2D+1))) / Te")
    ax.set_yscale("log")
    ax.set_yticks([2, 4, 8, 16, 32, 64], ["2", "4", "8", "16", "32", "64"])
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_title(c)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
for ax in axes[2:]:
    ax.set_xlabel("latency D = timing.delay_frames (frames of 33.3 ms)")
for ax in axes[::2]:
    ax.set_ylabel("gain controller.lambda (1/s)")
fig.suptitle("breathing_gain_delay: where the loop stays stable, the sweep against the linear analysis\n"
             "(above the black line the linear loop is unstable)", fontsize=10)
save_figure(fig, OUT / "delay_margin.png")
