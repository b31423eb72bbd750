"""The figures of docs/scenarios/us_force_scanning*.md: ``python docs/images/us_force_scanning/make_figures.py``.

Run from the repository root. ``bmode_confidence.png``: what the probe sees at three instants of
us_force_scanning, the confidence map over the B-mode and each line's weight; ``tasks.png``: the
three tasks and the probe's turn; ``force_soft_stiff.png``: the force on soft tissue, on stiff
tissue with the same gain, and on stiff tissue believing its stiffness.
"""
import math
from pathlib import Path

import cv2
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from medvs.scenario.load import load_scenario  # noqa: E402
from medvs.sim.build import build  # noqa: E402
from medvs.sim.loop import run  # noqa: E402

OUT = Path(__file__).resolve().parent
SCENARIOS = OUT.parents[2] / "scenarios"


def simulate(name, *overrides):
    path = SCENARIOS / f"{name}.yaml"
    sim = build(load_scenario(path, overrides), path.parent, str(path))
    return sim, run(sim)


def probe_turn_deg(log):
    """The probe's rotation about its elevation axis since the start (deg), from cTo."""
    n = log.n
    return np.degrees(np.arctan2(log.cTo[:n, 1, 0], log.cTo[:n, 0, 0]))


def slice_panel(ax, axw, sim, log, k):
    """The B-mode at tick k, the confidence over it, the vessel, the axis and the barycentre."""
    probe = sim.devices["probe"].modality
    conf = sim.stack.features[2]
    R, fov = probe.params.radius, probe.params.fov
    t, cTo = log.t[k], log.cTo[k]
    frame = probe.acquire(cTo, t)
    bmode, sc = frame.image("bmode"), conf.scan(frame)
    H, W = bmode.shape
    px = frame.pixel_size
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    x, y = (u - frame.cu) * px, v * px
    # Each pixel's scan line and depth: the map back from the scan grid to the image.
    col = ((np.arctan2(x, y + R) + fov / 2) / (fov / (len(sc["theta"]) - 1))).astype(np.float32)
    row = ((np.hypot(x, y + R) - R) / px).astype(np.float32)
    c = cv2.remap(sc["c"].astype(np.float32), col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                  borderValue=np.nan)
    shown = np.isfinite(c) & (bmode > 0)
    ext = [-frame.cu * px * 1e3, (W - 1 - frame.cu) * px * 1e3, (H - 1) * px * 1e3, 0]
    ax.imshow(bmode, cmap="gray", extent=ext, vmin=0, vmax=255)
    ax.imshow(np.ma.masked_where(~shown, c), cmap="inferno", alpha=0.35, extent=ext, vmin=0, vmax=1)
    ax.contour(x * 1e3, y * 1e3, np.where(shown, c, 0.0), levels=[0.1, 0.5], colors=["#4fc3f7", "#b3e5fc"],
               linewidths=0.8)
    q = conf.params.target - float(conf.measure(frame)[0][0])          # θq, from s = θt − θq
    rr = np.array([0.0, R + frame.shape[0] * px])
    for ang, colour, ls, label in [(0.0, "white", "--", "probe axis"), (q, "yellow", "-", "confidence barycentre θq")]:
        ax.plot(1e3 * rr * np.sin(ang), 1e3 * (rr * np.cos(ang) - R), color=colour, ls=ls, lw=1.2, label=label)
    for sec in frame.sections.get("vessel", []):
        xy = np.vstack([sec.xy, sec.xy[:1]]) * 1e3
        ax.plot(xy[:, 0], xy[:, 1], color="#66bb6a", lw=1.2)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], -1)
    ax.set_title(f"t = {t:.1f} s: F = {log.s[k, 0]:.2f} N, θq = {math.degrees(q):+.1f}°\n"
                 f"probe turned {probe_turn_deg(log)[k]:+.1f}°, tissue slid {4 * t:.0f} mm", fontsize=9)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("depth y (mm)")
    axw.plot(np.degrees(sc["theta"]), sc["w"] / sc["w"].max(), color="0.2", lw=1)
    axw.axvline(0, color="0.5", ls="--", lw=1)
    axw.axvline(math.degrees(q), color="goldenrod", lw=1.5)
    axw.set_xlabel("scan line angle θ (deg)")
    axw.set_ylabel("line weight w (norm.)")
    axw.set_ylim(0, 1.05)


def main():
    sim, log = simulate("us_force_scanning")
    fig, axs = plt.subplots(2, 3, figsize=(12, 6.8), gridspec_kw={"height_ratios": [3, 1]})
    for j, k in enumerate([0, int(round(1.2 / log.t[1])), log.n - 1]):
        slice_panel(axs[0, j], axs[1, j], sim, log, k)
    axs[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("us_force_scanning: B-mode, confidence map (colour; contours c = 0.1, 0.5), vessel (green), "
                 "probe axis (dashed), confidence barycentre (yellow)", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(OUT / "bmode_confidence.png", dpi=100)
    plt.close(fig)

    n, t = log.n, log.t[:log.n]
    fig, ax = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(t, log.s[:n, 0], lw=1.2)
    ax[0].axhline(2.0, color="C3", ls="--", lw=1, label="F* = 2 N")
    ax[0].set_ylabel("force F (N)")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, np.degrees(log.s[:n, 1]), lw=1.2)
    ax[1].set_ylabel("vessel θt (deg)")
    ax[2].plot(t, np.degrees(-log.s[:n, 2]), lw=1.2)
    ax[2].set_ylabel("confidence θq (deg)")
    for a in ax[1:3]:
        a.axhline(0, color="C3", ls="--", lw=1)
    ax[3].plot(t, probe_turn_deg(log), lw=1.2)
    ax[3].set_ylabel("probe turned (deg)")
    ax[3].set_xlabel("t (s)")
    ax[0].set_title("priority: force and vessel centring; secondary: confidence barycentre (soft tissue)",
                    fontsize=10)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "tasks.png", dpi=100)
    plt.close(fig)

    _, stiff = simulate("us_force_scanning_stiff")
    _, ideal = simulate("us_force_scanning_stiff", "features.0.stiffness=ideal")
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for a, lg, title in [
            (ax[0], log, "soft tissue, k = 1000 N/m, $\\hat{k}$ = 1000 N/m\npole $1 - \\lambda_1 T_e k/\\hat{k}$ = 0.8"),
            (ax[1], stiff, "stiff tissue, k = 12000 N/m, $\\hat{k}$ = 1000 N/m\npole $1 - 2.4$ = −1.4"),
            (ax[2], ideal, "stiff tissue, $\\hat{k}$ = k (stiffness: ideal)\npole 0.8 again")]:
        m = lg.n
        sel = lg.t[:m] <= 0.5
        a.plot(lg.t[:m][sel], lg.s[:m, 0][sel], "o-", ms=3, lw=1, label="measured F")
        a.axhline(2.0, color="C3", ls="--", lw=1, label="F* = 2 N")
        ended = lg.status != "completed"
        a.set_title(title + (f": {lg.status} at t = {lg.status_detail.rsplit('at t = ', 1)[-1]}" if ended else ""),
                    fontsize=9)
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
        a.set_xlim(-0.01, 0.1 if ended else 0.5)
    ax[0].set_ylabel("force along the probe axis (N)")
    ax[0].legend(fontsize=8, loc="lower right")
    ax[0].set_ylim(-0.2, 5)
    fig.tight_layout()
    fig.savefig(OUT / "force_soft_stiff.png", dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
