"""Figures of docs/scenarios/partitioned_camera_oct.md: the pose error per DOF of the three runs, and the B-scan.

Run from the repository root:
    python docs/images/partitioned_camera_oct/make_figures.py
It runs scenarios/partitioned_camera_oct.yaml three times (the partition, the OCT task alone, the
camera task alone: each a --set of controller.tasks) and draws the sample's pose error in its
desired frame, the frame where the selections act.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from medvs.geometry import inverse, pose_from_T
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

OUT = Path(__file__).parent
SCENARIO = "scenarios/partitioned_camera_oct.yaml"
OCT = "{features: [0], selection: [0, 1, 1, 1, 0, 0], lambda: 1.5}"
CAM = "{features: [1], selection: [1, 0, 0, 0, 1, 1], lambda: 1.5}"
RUNS = (("partition: S_OCT for (vy, vz, ωx), S_cam for (vx, ωy, ωz)", [OCT, CAM], "k", "-"),
        ("OCT task alone (S_OCT)", [OCT], "tab:blue", "--"),
        ("camera task alone (S_cam)", [CAM], "tab:red", ":"))
DOF = (("x", "mm", 0), ("y", "mm", 1), ("z", "mm", 2), ("θx", "°", 3), ("θy", "°", 4), ("θz", "°", 5))

fig, axes = plt.subplots(2, 3, figsize=(11.0, 5.6), sharex=True)
for label, tasks, colour, style in RUNS:
    scn = load_scenario(SCENARIO, [f"controller.tasks=[{', '.join(tasks)}]"])
    sim = build(scn)
    log = run(sim)
    cdTo = scn.desired.cMo.T()                        # the sample at its goal, in the camera frame
    err = np.array([pose_from_T(inverse(cdTo) @ T) for T in log.cTo[: log.n]])
    err = np.column_stack([err[:, :3] * 1e3, np.degrees(err[:, 3:])])
    for ax, (name, unit, k) in zip(axes.flat, DOF):
        ax.plot(log.t[: log.n], err[:, k], color=colour, ls=style, lw=1.6, label=f"{label}: {log.status}")
        ax.set_title(f"{name} ({'OCT' if k in (1, 2, 3) else 'camera'} DOF)", fontsize=9)
        ax.set_ylabel(f"{name} error ({unit})", fontsize=8)
        ax.axhline(0.0, color="0.7", lw=0.8)
for ax in axes[1]:
    ax.set_xlabel("t (s)", fontsize=8)
fig.suptitle("partitioned_camera_oct: the sample's pose error (translation, θu) in its desired frame, per DOF",
             fontsize=10)
handles, labels = axes[0, 0].get_legend_handles_labels()
fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
fig.tight_layout(rect=(0, 0.06, 1, 0.96))
fig.savefig(OUT / "pose_error.png", dpi=110)
