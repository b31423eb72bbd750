"""Figures of docs/scenarios/us_instrument_guidance.md, from a run and two snapshots.

Run from the repository root:
    medvs run scenarios/us_instrument_guidance.yaml --out results/us_instrument_guidance
    medvs snapshot scenarios/us_instrument_guidance.yaml --out results/usig_start
    medvs snapshot scenarios/us_instrument_guidance.yaml --at desired --out results/usig_desired
    python docs/images/us_instrument_guidance/make_figures.py
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

OUT = Path(__file__).parent
RES = Path("results")
PX = 0.2  # mm, the probe's pixel
d = np.genfromtxt(RES / "us_instrument_guidance" / "timeseries.csv", delimiter=",", names=True)
jaws = ("jaw_a", "jaw_b")
s = {j: np.column_stack([d[f"s_probe_{j}_x"], d[f"s_probe_{j}_y"]]) * 1e3 for j in jaws}
s_star = {j: np.array([d[f"s_star_probe_{j}_x"][0], d[f"s_star_probe_{j}_y"][0]]) * 1e3 for j in jaws}

fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.9))
for ax, name, title in ((axes[0], "usig_start", "start: echoes (green), targets (red), paths"),
                        (axes[1], "usig_desired", "desired pose (the taught image)")):
    b = np.load(RES / name / "probe" / "bmode.npy")
    H, W = b.shape
    ax.imshow(b, cmap="gray", vmin=0, vmax=255, extent=[-W / 2 * PX, W / 2 * PX, H * PX, 0], interpolation="bilinear")
    for j, c in zip(jaws, ("tab:cyan", "tab:orange")):
        if name == "usig_start":
            ax.plot(*s[j].T, "-", color=c, lw=1.2, label=f"{j} path")
            ax.plot(*s[j][0], "o", mfc="none", mec="lime", ms=9, mew=1.5)
        ax.plot(*s_star[j], "+", color="red", ms=12, mew=1.8)
    ax.set(title=title, xlabel="x lateral (mm)", ylabel="y depth (mm)", xlim=(-16, 8), ylim=(36, 14))
    if name == "usig_start":
        ax.legend(loc="lower right", fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "bmode_points.png", dpi=110)

fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.4))
t = d["t"]
for j, c in zip(jaws, ("tab:cyan", "tab:orange")):
    axes[0].plot(t, d[f"e_probe_{j}_x"] * 1e3, "-", color=c, label=f"{j} x − x*")
    axes[0].plot(t, d[f"e_probe_{j}_y"] * 1e3, "--", color=c, label=f"{j} y − y*")
axes[0].set(xlabel="t (s)", ylabel="error (mm)", title="the four point errors")
axes[0].axhline(0, color="k", lw=0.5)
axes[0].legend(fontsize=8)
axes[1].semilogy(t, d["e_norm"] * 1e3, label="‖e‖ (image source)")
axes[1].semilogy(t, d["e_norm"][0] * 1e3 * np.exp(-2.0 * t), "k:", label="‖e₀‖ exp(−λt), λ = 2 /s")
axes[1].axhline(0.05, color="gray", lw=0.8, ls="--", label="stop_error 0.05 mm (¼ px)")
axes[1].set(xlabel="t (s)", ylabel="‖e‖ (mm)", title="decay of ‖e‖")
axes[1].legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "errors.png", dpi=110)
