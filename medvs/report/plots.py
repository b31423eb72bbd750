"""The PNG plots of a run: error, image-plane trajectories, velocity screw, 3D path."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .mpl import plain_log_ticks, save_figure

__all__ = ["write_plots", "MAX_PLOT_POINTS"]

_AXES = ("x", "y", "z")

#: points drawn per line at most: longer runs are thinned evenly (so is their memory)
MAX_PLOT_POINTS = 20_000


def _figure(*args, **kw):
    from .mpl import pyplot

    plt = pyplot()

    return plt, plt.figure(*args, **kw)


def plot_error(log, title, path):
    """Feature error components and norm against time (log scale for the norm)."""
    plt, fig = _figure(figsize=(8, 6))
    ax1 = fig.add_subplot(2, 1, 1)
    for j, lab in enumerate(log.labels[:16]):
        ax1.plot(log.t, log.e[:, j], lw=1, label=lab)
    ax1.axhline(0, color="k", lw=0.5)
    ax1.set_ylabel("e = s − s*  (feature units)")
    ax1.set_title(f"{title}: feature error")
    ax1.legend(fontsize=7, ncol=4, loc="upper right")
    ax1.grid(alpha=0.3)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    ax2.semilogy(log.t, np.maximum(log.enorm, 1e-12), color="k")
    plain_log_ticks(ax2.yaxis)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("‖e‖₂")
    ax2.grid(alpha=0.3, which="both")
    save_figure(fig, path)


def plot_velocity(log, title, path):
    """Commanded device twist: linear (mm/s) and angular (deg/s) components."""
    plt, fig = _figure(figsize=(8, 5.5))
    ax1 = fig.add_subplot(2, 1, 1)
    for j in range(3):
        ax1.plot(log.t, log.v[:, j] * 1e3, label=f"v{_AXES[j]}")
    ax1.set_ylabel("linear (mm/s)")
    ax1.set_title(f"{title}: commanded device twist Ŵu\n(device frame, as the controller models it)", fontsize=10)
    ax1.legend(fontsize=8, ncol=3)
    ax1.grid(alpha=0.3)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    for j in range(3):
        ax2.plot(log.t, np.degrees(log.v[:, 3 + j]), label=f"ω{_AXES[j]}")
    ax2.set_ylabel("angular (deg/s)")
    ax2.set_xlabel("time (s)")
    ax2.legend(fontsize=8, ncol=3)
    ax2.grid(alpha=0.3)
    save_figure(fig, path)


def _triad(ax, T, scale, alpha=1.0):
    for j, c in enumerate("rgb"):
        a = T[:3, 3]
        b = a + scale * T[:3, j]
        ax.plot(*np.column_stack([a, b]) * 1e3, color=c, lw=2, alpha=alpha)


def plot_trajectory_3d(log, sim, title, path):
    """Paths in the world frame: the reference device, every robot's effector, the phantom."""
    plt, fig = _figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    extent = []
    wTo = sim.wTo_start
    poses = [(wTo, 0.35)]
    carrier = sim.layout.phantom_at.on
    if carrier in log.robots:  # a carried phantom (an instrument): at the start, faded, and at the end
        poses = [(wTo, 0.12), (log.robots_wTe[-1, log.robots.index(carrier)] @ sim.world.phantom.T, 0.45)]
    for T, alpha in poses:
        for mesh, tissue in sim.phantom.meshes():
            m = mesh.copy().apply_transform(T)
            extent.append(m.bounds * 1e3)
            ax.plot_trisurf(*(m.vertices * 1e3).T, triangles=m.faces, color=np.array(tissue.color) / 255,
                            alpha=alpha, linewidth=0)
    P = (sim.phantom.points @ wTo[:3, :3].T + wTo[:3, 3]) * 1e3
    if len(P):
        ax.scatter(*P.T, color="k", s=12, label="markers (at start)")
    pos = log.wTc[:, :3, 3] * 1e3
    device = sim.layout.reference
    ax.plot(*pos.T, color="C0", lw=2, label=f"{device} path")
    ax.scatter(*pos[0], color="C0", marker="o", s=40, label="start")
    wTc_star = sim.wTc_star
    ax.scatter(*wTc_star[:3, 3] * 1e3, color="C3", marker="x", s=60, label="desired")
    ax.plot(*np.column_stack([pos[0], wTc_star[:3, 3] * 1e3]), color="0.5", ls="--", lw=1,
            label="straight line")
    scale = 0.25 * max(np.ptp(pos, axis=0).max(), 40.0) / 1e3
    _triad(ax, log.wTc[0], scale, 0.5)
    _triad(ax, wTc_star, scale)
    robot_paths = []
    if len(sim.world.robots) > 1:  # every arm, so that who moves is seen
        for j, name in enumerate(log.robots):
            rp = log.robots_wTe[:, j, :3, 3] * 1e3
            ax.plot(*rp.T, color=f"C{j + 4}", lw=1.5, ls=":", label=f"robot {name} effector")
            ax.scatter(*rp[-1], color=f"C{j + 4}", marker="s", s=25)
            _triad(ax, log.robots_wTe[-1, j], 0.6 * scale, 0.8)
            robot_paths.append(rp)
    pts = np.vstack([pos, P, wTc_star[:3, 3][None] * 1e3, *extent, *robot_paths])
    c, r = 0.5 * (pts.min(axis=0) + pts.max(axis=0)), 0.55 * np.ptp(pts, axis=0).max()
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    # Look across the path, not along it: the default view can line up with it.
    d = pos[-1] - pos[0]
    if np.hypot(d[0], d[1]) < 1e-6 and robot_paths:  # a fixed device: look across the moving arm
        arm = robot_paths[log.robots.index(sim.layout.robot)]  # the commanded one: the others may not move
        d = arm[-1] - arm[0]
    azim = np.degrees(np.arctan2(d[1], d[0])) + 90.0 if np.hypot(d[0], d[1]) > 1e-6 else -60.0
    ax.view_init(elev=25, azim=azim)
    ax.set_title(f"{title}: paths (world frame; axes x red, y green, z blue)")
    ax.legend(fontsize=8, loc="upper left")
    save_figure(fig, path)


def write_plots(log, sim, folder: Path, title=None):
    """Write the standard plots, then each device's own, into ``folder``; returns their paths.

    ``title`` (default: the scenario name) heads every plot; ``medvs run``
    appends its ``--set`` overrides so that variants are told apart.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    title = title or sim.scenario.name
    log = log.thinned(MAX_PLOT_POINTS)
    out = {"error": folder / "error_norm.png", "velocity": folder / "velocity.png",
           "trajectory": folder / "trajectory_3d.png"}
    plot_error(log, title, out["error"])
    plot_velocity(log, title, out["velocity"])
    plot_trajectory_3d(log, sim, title, out["trajectory"])
    several = len(sim.devices) > 1
    for name, d in sim.devices.items():
        paths = d.modality.plots(name, log, log.device_columns[name], d.stack.features, d.frame_star, title,
                                 folder, f"_{name}" if several else "")
        out.update({f"{name}:{p.stem}": p for p in paths})
    return out
