"""Figure of docs/scenarios/arm_endoscope_ibvs_joint_limits.md: the run with and without the avoidance.

Run from the repository root:
    medvs run scenarios/arm_endoscope_ibvs_joint_limits.yaml --out results/arm_avoid
    medvs run scenarios/arm_endoscope_ibvs_joint_limits.yaml --set controller.secondary=null --out results/arm_plain
    python docs/images/arm_endoscope_ibvs_joint_limits/make_figures.py
"""
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

OUT = Path(__file__).parent
RES = Path("results")
JOINT, LIMIT, SPAN, MARGIN = 6, -175.0, 350.0, 1.0     # lbr_iiwa_joint_7: ±175°, limit_margin 1°
RHO, RHO1 = 0.1, 0.3                                    # the scenario's avoidance thresholds
runs = {}
for name, label, colour in (("arm_avoid", "with joint-limit avoidance", "tab:blue"),
                            ("arm_plain", "without (secondary: null)", "tab:red")):
    d = np.genfromtxt(RES / name / "timeseries.csv", delimiter=",", names=True)
    status = json.loads((RES / name / "metrics.json").read_text())["status"]
    runs[name] = (d, f"{label}: {status}", colour)

fig, axes = plt.subplots(1, 2, figsize=(10.0, 3.9))
ax = axes[0]
for d, label, colour in runs.values():
    ax.plot(d["t"], np.degrees(d[f"q_{JOINT}"]), color=colour, label=label)
    ax.plot(d["t"][-1], np.degrees(d[f"q_{JOINT}"][-1]), "o", color=colour)
ax.axhline(LIMIT, color="k", lw=1.2, label="URDF limit −175°")
ax.axhspan(LIMIT, LIMIT + MARGIN, color="k", alpha=0.25, lw=0, label="limit_margin: status joint_limit")
l0 = LIMIT + RHO * SPAN
ax.axhline(l0, color="tab:green", ls="--", lw=1, label=f"avoidance starts (ρ: {l0:.0f}°)")
ax.axhline(l0 - RHO * RHO1 * SPAN, color="tab:green", ls=":", lw=1,
           label=f"full push (ρ1: {l0 - RHO * RHO1 * SPAN:.1f}°)")
ax.set(xlabel="t (s)", ylabel="joint 7 (flange roll) q (°)", title="lbr_iiwa_joint_7 against its limit",
       ylim=(LIMIT - 3, -135))
ax.legend(fontsize=7, loc="upper right")
ax = axes[1]
for d, label, colour in runs.values():
    ax.semilogy(d["t"], d["e_norm"], color=colour, label=label)
    ax.plot(d["t"][-1], d["e_norm"][-1], "o", color=colour)
ax.axhline(1e-5, color="k", ls=":", lw=1, label="run.stop_error")
ax.set(xlabel="t (s)", ylabel="‖e‖ (normalised image coordinates)", title="IBVS error")
ax.legend(fontsize=7, loc="lower left")
fig.tight_layout()
fig.savefig(OUT / "joint_limit.png", dpi=110)
