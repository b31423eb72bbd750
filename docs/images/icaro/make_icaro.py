"""Figures of docs/icaro.md: the paper's figures 3, 8–9, 10 and 11, made by medvs.

Run from the repository root (about 40 s):
    python docs/images/icaro/make_icaro.py
It runs the three ICaRo scenarios with both laws through the Python API (the
robot keeps the planned and measured positions of every control period) and
the Table 1 experiment (medvs.analysis.pose_spread), and prints the numbers
docs/icaro.md quotes.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from medvs.analysis.pose_spread import PAPER_TABLE1, table1
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

OUT = Path(__file__).parent
# Run on to the end of the duration (a tolerance never met): the settled accuracy, and the paper's
# figures' whole time span.
SETTLED = ("controller.arrive_tolerance=1e-9",)
LAWS = {"PBVS": SETTLED, "IBVS": SETTLED + ("controller.space=image", "controller.feature=1")}


def simulate(name, law):
    path = Path("scenarios") / f"{name}.yaml"
    sim = build(load_scenario(path, LAWS[law]), path.parent, str(path))
    log = run(sim)
    t, plan, meas = (np.array(a) for a in zip(*sim.robot.trace))
    return log, t, plan, meas, sim.robot.metrics(None, None)


def image_error_px(log):
    """Final error of the annulus centre and of the four circles' centroid (px)."""
    e = log.e[-1]
    names = log.labels
    annulus = float(np.hypot(e[names.index("annulus_u")], e[names.index("annulus_v")]))
    return annulus


runs = {(n, law): simulate(n, law) for n in ("icaro_pbvs_vs_ibvs", "icaro_pbvs_vs_ibvs_fast",
                                              "icaro_pbvs_vs_ibvs_moving_target") for law in LAWS}
for (n, law), (log, t, plan, meas, m) in runs.items():
    err = np.linalg.norm(log.cTo[-1][:3, 3] - np.array([0.0, 0.0, 0.15])) * 1e3
    print(f"{n:34s} {law}: annulus centre error {image_error_px(log):.4f} px, position error {err:.4f} mm, "
          f"plan error max {m['plan_error_max_mm']:.3f} mm rms {m['plan_error_rms_mm']:.3f} mm, "
          f"time to 1 mm {t[np.argmax(np.linalg.norm(meas - meas[-1], axis=1) < 1e-3)]:.2f} s")

# Figures 8 and 9: position and velocity, measured (lines) and planned (markers), PBVS left, IBVS right.
for name, tag in (("icaro_pbvs_vs_ibvs", "slow"), ("icaro_pbvs_vs_ibvs_fast", "fast")):
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharex=True)
    for col, law in enumerate(LAWS):
        log, t, plan, meas, _ = runs[(name, law)]
        vel_m, vel_p = np.gradient(meas, t, axis=0), np.gradient(plan, t, axis=0)
        for i, c in enumerate("xyz"):
            axes[0, col].plot(t, meas[:, i] * 1e3, color=f"C{i}", label=f"{c} measured")
            axes[0, col].plot(t[::8], plan[::8, i] * 1e3, "o", ms=3, mfc="none", color=f"C{i}")
            axes[1, col].plot(t, vel_m[:, i] * 1e3, color=f"C{i}", label=f"{c} measured")
            axes[1, col].plot(t[::8], vel_p[::8, i] * 1e3, "o", ms=3, mfc="none", color=f"C{i}")
        axes[0, col].set(title=f"{law}", ylabel="effector position (mm)")
        axes[1, col].set(xlabel="time (s)", ylabel="effector velocity (mm/s)")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle(f"{name}: measured (lines) and planned (circles), world frame")
    fig.tight_layout()
    fig.savefig(OUT / f"motion_{tag}.png", dpi=100)
    plt.close(fig)

# Figure 10: planned − measured, every control period.
fig, axes = plt.subplots(2, 2, figsize=(10, 5.6), sharey=True)
for row, (name, tag) in enumerate((("icaro_pbvs_vs_ibvs", "slow, vmax 0.1 m/s"),
                                   ("icaro_pbvs_vs_ibvs_fast", "fast, vmax 0.2 m/s"))):
    for col, law in enumerate(LAWS):
        _, t, plan, meas, _ = runs[(name, law)]
        for i, c in enumerate("xyz"):
            axes[row, col].plot(t, (plan[:, i] - meas[:, i]) * 1e3, color=f"C{i}", label=c)
        axes[row, col].set(title=f"{law}, {tag}", xlabel="time (s)", ylabel="planned − measured (mm)")
        axes[row, col].grid(alpha=0.3)
axes[0, 0].legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "plan_error.png", dpi=100)
plt.close(fig)

# Figure 11: paths towards the target on the conveyor, top and side views.
fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
for law, style in zip(LAWS, ("-", "--")):
    _, _, _, meas, _ = runs[("icaro_pbvs_vs_ibvs_moving_target", law)]
    fixed = runs[("icaro_pbvs_vs_ibvs_fast", law)][3]
    axes[0].plot(meas[:, 0] * 1e3, meas[:, 1] * 1e3, style, color="C0" if law == "PBVS" else "C1",
                 label=f"{law}, moving target")
    axes[0].plot(fixed[:, 0] * 1e3, fixed[:, 1] * 1e3, style, color="0.6", lw=1, label=f"{law}, fixed target")
    axes[1].plot(meas[:, 1] * 1e3, meas[:, 2] * 1e3, style, color="C0" if law == "PBVS" else "C1", label=law)
    axes[1].plot(fixed[:, 1] * 1e3, fixed[:, 2] * 1e3, style, color="0.6", lw=1)
axes[0].plot([0, 0], [0, 100], "k-", lw=3, alpha=0.3, label="target on the belt")
axes[0].set(xlabel="x (mm)", ylabel="y (mm)", title="top view (camera path)", aspect="equal")
axes[1].set(xlabel="y (mm)", ylabel="z (mm)", title="side view", aspect="equal")
for ax in axes:
    ax.grid(alpha=0.3)
axes[0].legend(fontsize=7, loc="center right")
fig.tight_layout()
fig.savefig(OUT / "moving_target.png", dpi=100)
plt.close(fig)

# Figure 3 and Table 1.
t1 = table1()
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for ax, depth in zip(axes, (500, 150)):
    r = t1[depth]
    for i, c in enumerate("xyz"):
        ax.plot(r["samples_mm"][:, i], ".", ms=4, color=f"C{i}", label=c)
    ax.set(title=f"camera–target {depth} mm", xlabel="image", ylabel="measured step (mm)")
    ax.grid(alpha=0.3)
    paper = PAPER_TABLE1[depth]
    print(f"Table 1 at {depth} mm: medvs mean {np.round(r['mean_mm'], 3)} std {np.round(r['std_mm'], 4)}; "
          f"paper mean {paper['mean']} std {paper['std']}")
axes[0].legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "table1.png", dpi=100)
plt.close(fig)
