"""The force loop and the image features of docs/studies/us_scanning_stiffness.md, cell by cell.

Run from the repository root, after the study:
    medvs sweep studies/us_scanning_stiffness.yaml --out results/us_scanning_stiffness
    python docs/images/us_scanning_stiffness/make_figures.py
The sweep keeps metrics, not time series: each cell that kept the contact is run again (the same
scenario and overrides, hence the same run) for its force error and its two image angles. The closed
form of the force loop, |e₀| |1 − a|ⁿ with a = λ1 Te k / k̂, is drawn dashed in each cell's colour.
"""
from pathlib import Path

import numpy as np
import pandas as pd

import medvs
from medvs.figures.mpl import figure, plain_log_ticks, save_figure

OUT = Path(__file__).parent
K = {"scan_soft": 1000.0, "scan_stiff": 12000.0}  # the phantoms' skin stiffness (N/m)
runs = pd.read_parquet("results/us_scanning_stiffness/runs.parquet")
base = medvs.load("scenarios/us_force_scanning.yaml")
Te, lam = 1.0 / base.model.devices["force"].rate_hz, base.model.controller.lambda_1
params = [c for c in runs.columns if c in ("features.0.stiffness", "phantom", "start.cMo.t_mm.1", "run.duration")]

fig = figure(figsize=(13, 8))
(ax_soft, ax_stiff), (ax_floor, ax_img) = fig.subplots(2, 2)
floors = {ph: [] for ph in K}
for ph, ax in (("scan_soft", ax_soft), ("scan_stiff", ax_stiff)):
    kept = runs[(runs["phantom"] == ph) & (runs["status"] == "completed")].sort_values("features.0.stiffness")
    for i, r in enumerate(kept.to_dict("records")):
        log = medvs.load("scenarios/us_force_scanning.yaml", set={p: r[p] for p in params}).run().log
        kh, eF = r["features.0.stiffness"], log.e[:, 0]
        a = lam * Te * K[ph] / kh
        ax.semilogy(log.t, np.abs(eF), color=f"C{i}", lw=1.1, label=f"believed {kh:g} N/m (a = {a:.3g})")
        n = np.arange(len(log.t))
        ax.semilogy(log.t, np.abs(eF[0]) * np.abs(1 - a) ** n, color=f"C{i}", ls="--", lw=0.9)
        if a > 0.05:  # settled by t = 1 s (a time constant ≤ 20 ticks)
            floors[ph].append((kh, float(np.abs(eF[log.t >= 1.0]).max())))
        first = i == 0
        ax_img.plot(log.t, np.degrees(log.e[:, 2]), color="C0" if ph == "scan_soft" else "C3", lw=0.8, alpha=0.7,
                    label=f"θt − θq (confidence), {ph}, every k̂" if first else None)
        ax_img.plot(log.t, np.degrees(log.e[:, 1]), color="0.3", lw=0.8,
                    label="θt (vessel), every cell" if first and ph == "scan_soft" else None)
    ax.axhline(0.02 * float(kept["initial_feature_error"].iloc[0]), color="k", lw=0.8, ls="-.",
               label="2 % of ‖e₀‖: settling_time_s")
    ax.set_ylim(1e-5, 5)
    plain_log_ticks(ax.yaxis)
    ax.set_title(f"{ph} (k = {K[ph]:g} N/m): |F − F*| measured (solid),\n"
                 "the closed form |e₀| |1 − a|ⁿ (dashed)", fontsize=9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|F − F*| (N)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper right")
for ph, marker in (("scan_soft", "o"), ("scan_stiff", "s")):
    kh, f = np.array(floors[ph]).T
    ax_floor.loglog(kh, f, marker, ls="none", label=f"{ph} (k = {K[ph]:g} N/m)")
every = np.array([x for ph in floors for x in floors[ph]])
c = np.median(every[:, 1] / every[:, 0])
kk = np.geomspace(100, 20000, 50)
ax_floor.loglog(kk, c * kk, "k--", lw=0.9, label=f"k̂ r / λ1 with r / λ1 = {c * 1e6:.1f} µm (median)")
plain_log_ticks(ax_floor.xaxis)
plain_log_ticks(ax_floor.yaxis)
ax_floor.set_xlabel("believed stiffness k̂ = features.0.stiffness (N/m)")
ax_floor.set_ylabel("max |F − F*| over t ≥ 1 s (N)")
ax_floor.set_title("the floor the probe's rolling leaves: ∝ k̂, whatever the tissue\n"
                   "(the cells with a = λ1 Te k / k̂ > 0.05, settled by 1 s)", fontsize=9)
ax_floor.grid(alpha=0.3, which="both")
ax_floor.legend(fontsize=7)
ax_img.set_xlabel("time (s)")
ax_img.set_ylabel("image angle (deg)")
ax_img.set_title("the image features meanwhile: the same course whatever k̂ (the paths part by ≤ 0.7° as they fall)", fontsize=9)
ax_img.grid(alpha=0.3)
ax_img.legend(fontsize=7)
fig.suptitle("us_scanning_stiffness: the force loop of the scanning task over the believed stiffness k̂, "
             "in the cells that keep the contact", fontsize=10)
fig.tight_layout()
save_figure(fig, OUT / "force_and_image.png")
