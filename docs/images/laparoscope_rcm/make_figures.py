"""Figures of docs/scenarios/laparoscope_rcm.md and laparoscope_rcm_instrument.md: the shaft pivoting
about its trocar, and the joints, from a run of each shipped scenario.

Run from the repository root:
    python docs/images/laparoscope_rcm/make_figures.py
"""
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from medvs.geometry import inverse
from medvs.robot.rcm import rcm_joints
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

IMAGES = Path(__file__).resolve().parents[1]
SHOWN = 12  # shaft positions drawn


def _run(name):
    path = Path("scenarios") / f"{name}.yaml"
    sim = build(load_scenario(path), path.parent, str(path))
    log = run(sim)
    robot = sim.robot
    wTe = log.robots_wTe[:, log.robots.index(sim.layout.robot)]
    return sim, log, robot.wTt, wTe


AXES = "xyz"


def figure(name, others, views, title):
    """The shaft at SHOWN ticks through the trocar, in two world-frame projections ``views`` (pairs of
    axis indices), the joints, and the distance from the trocar to the shaft's axis."""
    sim, log, wTt, wTe = _run(name)
    centre = wTt[:3, 3]
    q = np.array([rcm_joints(inverse(wTt) @ T)[0] for T in wTe])
    rcm_m = np.linalg.norm(np.cross(centre - wTe[:, :3, 3], wTe[:, :3, 2]), axis=1)
    fig = plt.figure(figsize=(13.5, 5.2))
    grid = fig.add_gridspec(2, 3, width_ratios=(1, 1, 1.3))
    ticks = np.linspace(0, log.n - 1, SHOWN).round().astype(int)
    colours = plt.cm.viridis(np.linspace(0, 1, SHOWN))
    outside = 0.06  # m of shaft drawn outside the body, beyond the trocar
    for col, (i, j) in enumerate(views):
        ax = fig.add_subplot(grid[:, col])
        for k, c in zip(ticks, colours):
            tip, z = wTe[k, :3, 3], wTe[k, :3, 2]
            a = centre - outside * z
            ax.plot([a[i] * 1e3, tip[i] * 1e3], [a[j] * 1e3, tip[j] * 1e3], color=c, lw=1.4)
        ax.plot(wTe[:, i, 3] * 1e3, wTe[:, j, 3] * 1e3, color="C3", lw=1.2, label="shaft tip path")
        ax.plot(centre[i] * 1e3, centre[j] * 1e3, "ko", ms=7, label="trocar (the RCM)")
        for label, P, marker in others(sim):
            P = np.atleast_2d(P)
            ax.plot(P[:, i] * 1e3, P[:, j] * 1e3, marker, color="0.3", ms=5, ls="none", label=label)
        drawn = np.vstack([centre - outside * wTe[:, :3, 2], wTe[:, :3, 3]])[:, [i, j]] * 1e3
        mid, half = 0.5 * (drawn.min(axis=0) + drawn.max(axis=0)), 0.55 * np.ptp(drawn, axis=0).max()
        ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half))  # square, to scale
        ax.set(xlabel=f"world {AXES[i]} (mm)", ylabel=f"world {AXES[j]} (mm)", aspect="equal",
               title=f"the shaft every {log.t[ticks[1]] - log.t[ticks[0]]:.1f} s, {AXES[i]}–{AXES[j]} view")
        ax.grid(alpha=0.3)
        if col == 0:
            ax.legend(fontsize=8, loc="upper left")
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(0, log.t[-1]))
    fig.colorbar(sm, ax=ax, shrink=0.8, label="time of the shaft drawn (s)")
    top = fig.add_subplot(grid[0, 2])
    for k, lab in ((0, "tilt (°)"), (1, "pan (°)"), (3, "roll (°)")):
        top.plot(log.t, np.degrees(q[:, k]), label=lab)
    top.plot(log.t, (q[:, 2] - q[-1, 2]) * 1e3, "k--", label="insertion − final (mm)")
    top.set(ylabel="joint", title=f"{title}: the four joints")
    top.legend(fontsize=8, ncol=2)
    top.grid(alpha=0.3)
    bottom = fig.add_subplot(grid[1, 2], sharex=top)
    bottom.plot(log.t, rcm_m * 1e3, color="C3", label=f"largest {rcm_m.max():.1g} m (rounding)")
    bottom.axhline(0.1, color="0.5", ls=":", lw=1, label="0.1 mm, what tests/test_rcm.py allows")
    bottom.set(xlabel="time (s)", ylabel="mm", ylim=(-0.01, 0.12),
               title="trocar to the shaft's axis (logged poses)")
    bottom.legend(fontsize=8, loc="center right")
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    out = IMAGES / name / "shaft.png"
    out.parent.mkdir(exist_ok=True)
    fig.savefig(out, dpi=100)
    z0, z1 = wTe[0, :3, 2], wTe[-1, :3, 2]
    print(f"{name}: {log.status}; shaft turned {math.degrees(math.acos(z0 @ z1)):.2f}°, insertion "
          f"{q[0, 2] * 1e3:.2f} → {q[-1, 2] * 1e3:.2f} mm; largest distance from the trocar to the shaft's "
          f"axis {rcm_m.max():.3g} m")


def _markers(sim):
    return [("liver fiducials F1–F4", sim.phantom.points[:4], "o")]


def _laparoscope(sim):
    return [("fixed laparoscope", sim.world.device_pose("lap")[:3, 3], "s")]


figure("laparoscope_rcm", _markers, ((0, 2), (1, 2)), "laparoscope_rcm")
figure("laparoscope_rcm_instrument", _laparoscope, ((0, 2), (0, 1)), "laparoscope_rcm_instrument")
