"""The PNG plots of a run: error, image-plane trajectories, velocity screw, 3D path."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..figures.mpl import figure, limit_lines, plain_log_ticks, save_figure

__all__ = ["write_plots", "unit_groups", "norm_label", "MAX_PLOT_POINTS"]

_AXES = ("x", "y", "z")

#: points drawn per line at most: longer runs are thinned evenly (so is their memory)
MAX_PLOT_POINTS = 20_000




#: how a feature unit is drawn: its label and the factor from SI (millimetres and degrees read best)
_SHOWN = {"m": ("mm", 1e3), "rad": ("deg", 180.0 / np.pi), "": ("no unit", 1.0)}
#: curves drawn per panel at most (an intensity feature has hundreds of components)
_MAX_CURVES = 16


def unit_groups(units) -> list:
    """The task components grouped by unit, in order of first appearance.

    Parameters
    ----------
    units : list of str
        The SI unit of each component (``""`` for none).

    Returns
    -------
    list of (str, float, list of int)
        ``(label, factor, indices)``: the unit as drawn, the factor from SI to it, the components.

    Examples
    --------
    >>> unit_groups(["N", "rad", "", "rad"])
    [('N', 1.0, [0]), ('deg', 57.29577951308232, [1, 3]), ('no unit', 1.0, [2])]
    """
    groups = {}
    for j, u in enumerate(units):
        groups.setdefault(u, []).append(j)
    return [(*_SHOWN.get(u, (u, 1.0)), idx) for u, idx in groups.items()]


def norm_label(units) -> tuple:
    """The axis label of ‖e‖₂ over components of ``units`` (SI) and the factor from SI to it.

    One unit: ‖e‖₂ in it (as :func:`unit_groups` draws it). Mixed units: the SI values summed as
    they are (what the stop test reads), said so, since newtons plus radians have no unit.

    Examples
    --------
    >>> norm_label(["m", "m", "m"])
    ('‖e‖₂ (mm)', 1000.0)
    >>> norm_label(["N", "rad", "rad"])
    ('‖e‖₂ mixing N, rad (SI values, no unit)', 1.0)
    """
    groups = unit_groups(units)
    if len(groups) == 1:
        return f"‖e‖₂ ({groups[0][0]})", groups[0][1]
    return f"‖e‖₂ mixing {', '.join(dict.fromkeys(u or 'unitless' for u in units))} (SI values, no unit)", 1.0


def positive(x):
    """``x`` with its zeros (an exact match) as NaN, for a log axis that would otherwise plunge to 1e-300.

    Examples
    --------
    >>> positive(np.array([1e-3, 0.0]))
    array([0.001,   nan])
    """
    return np.where(x > 0, x, np.nan)


def plot_error(log, title, path, stop_error=None):
    """The feature error against time: one panel per unit, then its norm on a log scale.

    A norm over components of different units means nothing, so with several
    units the last panel draws each unit's ‖e‖₂ over its own largest value;
    with one unit it draws ‖e‖₂ in that unit and the ``stop_error`` (the
    convergence threshold) as a line, unless it is 0 (a tracking run).
    """
    groups = unit_groups(log.units)
    fig = figure(figsize=(8, 2.1 * len(groups) + 2.6))
    axes = fig.subplots(len(groups) + 1, 1, sharex=True, height_ratios=[1.0] * len(groups) + [1.3])
    # A row not measured (an optional feature out of view) is a gap, not an error of 0.
    e = log.e if log.measured.all() else np.where(log.measured, log.e, np.nan)
    for ax, (unit, k, idx) in zip(axes, groups):
        for j in idx[:_MAX_CURVES]:
            ax.plot(log.t, e[:, j] * k, lw=1, label=log.labels[j])
        ax.axhline(0, color="k", lw=0.5, zorder=1)  # under the curves: one may lie on it
        ax.set_ylabel(f"e ({unit})")
        shown = f"first {_MAX_CURVES} of {len(idx)}" if len(idx) > _MAX_CURVES else ""
        ax.legend(fontsize=7, ncol=1 + (min(len(idx), _MAX_CURVES) - 1) // 6, loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), title=shown or None, title_fontsize=7)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{title}: feature error e = s − s*, one panel per unit")
    ax = axes[-1]
    if len(groups) == 1:
        label, k = norm_label(log.units)
        ax.semilogy(log.t, positive(log.enorm * k), color="k", label="‖e‖₂")
        if stop_error:  # 0: a tracking run that never stops on ‖e‖, no line on a log scale
            ax.axhline(stop_error * k, color="C3", ls="--", lw=1, label="stop_error")
        ax.set_ylabel(label)
    else:
        for unit, k, idx in groups:
            n = np.linalg.norm(log.e[:, idx], axis=1)
            top = np.nanmax(n) if len(n) else 0.0
            if top > 0:
                ax.semilogy(log.t, positive(n / top), label=f"‖e‖ in {unit}")
        ax.set_ylabel("‖e‖₂ / its largest")
        ax.set_title("each unit's norm over its own largest value (the stop test's ‖e‖₂ adds them as they are)",
                     fontsize=8)
    plain_log_ticks(ax.yaxis)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3, which="both")
    save_figure(fig, path)


def plot_velocity(log, title, path, limits=(None, None)):
    """Commanded device twist: linear (mm/s) and angular (deg/s) components; and, under a robot's
    velocity limits, the speeds they cap.

    The limits (a 6-DOF robot's ``max_linear_velocity``, ``max_angular_velocity``) cap the norms of the
    effector command ``u``, not the device twist ``Ŵu`` above (a device off the effector's origin moves
    at another speed): each set limit gets a panel of that norm with the limit drawn as a line.

    Parameters
    ----------
    limits : (float or None, float or None)
        The commanded robot's |v| limit (m/s) and |ω| limit (rad/s).
    """
    capped = [(j, lim) for j, lim in enumerate(limits) if lim is not None] if log.u.shape[1] == 6 else []
    fig = figure(figsize=(8, 5.5 + 2.0 * len(capped)))
    axes = fig.subplots(2 + len(capped), 1, sharex=True)
    ax1, ax2 = axes[:2]
    for j in range(3):
        ax1.plot(log.t, log.v[:, j] * 1e3, label=f"v{_AXES[j]}")
    ax1.set_ylabel("linear (mm/s)")
    ax1.set_title(f"{title}: commanded device twist Ŵu\n(device frame, as the controller models it)", fontsize=10)
    ax1.legend(fontsize=8, ncol=3)
    ax1.grid(alpha=0.3)
    for j in range(3):
        ax2.plot(log.t, np.degrees(log.v[:, 3 + j]), label=f"ω{_AXES[j]}")
    ax2.set_ylabel("angular (deg/s)")
    ax2.legend(fontsize=8, ncol=3)
    ax2.grid(alpha=0.3)
    for ax, (j, lim) in zip(axes[2:], capped):
        unit, k, name = (("mm/s", 1e3, "max_linear_velocity"), ("deg/s", 180.0 / np.pi, "max_angular_velocity"))[j]
        speed = np.linalg.norm(log.u[:, 3 * j:3 * j + 3], axis=1) * k
        ax.plot(log.t, speed, color="k", lw=1.0, label=f"effector {'|v|' if j == 0 else '|ω|'}")
        limit_lines(ax, speed, [(lim * k, name)], unit)
        ax.set_ylabel(f"{'|v|' if j == 0 else '|ω|'} ({unit})")
        ax.set_title("the effector command u, whose norm the robot's limit caps", fontsize=9)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    save_figure(fig, path)


def _triad(ax, T, scale, alpha=1.0):
    for j, c in enumerate("rgb"):
        a = T[:3, 3]
        b = a + scale * T[:3, j]
        ax.plot(*np.column_stack([a, b]) * 1e3, color=c, lw=2, alpha=alpha)


def plot_trajectory_3d(log, phantom, mount, wTo_start, wTc_star, robot, title, path):
    """Paths in the world frame: the reference device, every robot's effector, the phantom.

    Parameters
    ----------
    log : Log
    phantom : Phantom
        Its meshes and markers, drawn at ``wTo_start``.
    mount : Mount
        Where the phantom is: ``on`` a robot (then drawn at the end too, at ``T`` on its effector)
        or the world.
    wTo_start, wTc_star : ndarray, shape (4, 4)
        The phantom at t = 0 and the reference device at the desired pose, in the world.
    robot : str
        The commanded robot.
    """
    fig = figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    extent = []
    wTo = wTo_start
    poses = [(wTo, 0.35)]
    if mount.on in log.robots:  # a carried phantom (an instrument): at the start, faded, and at the end
        poses = [(wTo, 0.12), (log.robots_wTe[-1, log.robots.index(mount.on)] @ mount.T, 0.45)]
    for T, alpha in poses:
        for mesh, tissue in phantom.surfaces():
            V = (mesh.vertices @ T[:3, :3].T + T[:3, 3]) * 1e3
            extent.append(np.array([V.min(axis=0), V.max(axis=0)]))
            ax.plot_trisurf(*V.T, triangles=mesh.faces, color=np.array(tissue.color) / 255,
                            alpha=alpha, linewidth=0)
    P = (phantom.points @ wTo[:3, :3].T + wTo[:3, 3]) * 1e3
    if len(P):
        ax.scatter(*P.T, color="k", s=12, label="markers (at start)")
    pos = log.wTc[:, :3, 3] * 1e3
    ax.plot(*pos.T, color="C0", lw=2, label=f"{log.reference} path")
    ax.scatter(*pos[0], color="C0", marker="o", s=40, label="start")
    ax.scatter(*wTc_star[:3, 3] * 1e3, color="C3", marker="x", s=60, label="desired")
    ax.plot(*np.column_stack([pos[0], wTc_star[:3, 3] * 1e3]), color="0.5", ls="--", lw=1,
            label="straight line")
    scale = 0.25 * max(np.ptp(pos, axis=0).max(), 40.0) / 1e3
    _triad(ax, log.wTc[0], scale, 0.5)
    _triad(ax, wTc_star, scale)
    robot_paths = []
    if len(log.robots) > 1:  # every arm, so that who moves is seen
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
        arm = robot_paths[log.robots.index(robot)]  # the commanded one: the others may not move
        d = arm[-1] - arm[0]
    azim = np.degrees(np.arctan2(d[1], d[0])) + 90.0 if np.hypot(d[0], d[1]) > 1e-6 else -60.0
    ax.view_init(elev=25, azim=azim)
    ax.set_title(f"{title}: paths (world frame; axes x red, y green, z blue)")
    ax.legend(fontsize=8, loc="upper left")
    save_figure(fig, path)


def write_plots(log, folder: Path, *, title, stop_error, devices, phantom, mount, wTo_start, wTc_star, robot,
                velocity_limits=(None, None)):
    """Write the standard plots, then each device's own, into ``folder``; returns their paths.

    Parameters
    ----------
    log : Log
        The finished run; drawn thinned to :data:`MAX_PLOT_POINTS` rows.
    folder : Path
    title : str
        Heads every plot: ``medvs run`` gives the scenario name and its ``--set`` overrides, so
        that variants are told apart.
    stop_error : float
        The convergence threshold (``run.stop_error``), drawn on ‖e‖.
    devices : dict
        Device name → :class:`~medvs.sim.build.DeviceRun`: each modality draws its own plots of
        its features.
    phantom, mount, wTo_start, wTc_star, robot
        As :func:`plot_trajectory_3d` reads them.
    velocity_limits : (float or None, float or None)
        The commanded robot's (:meth:`~medvs.robot.base.Robot.velocity_limits`).

    Returns
    -------
    dict
        Plot name → path; a device's are ``"<device>:<stem>"``.
    """
    from functools import partial

    from .video import video_frame   # a device draws the frames the run's one acquisition path gives

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    log = log.thinned(MAX_PLOT_POINTS)
    out = {"error": folder / "error_norm.png", "velocity": folder / "velocity.png",
           "trajectory": folder / "trajectory_3d.png"}
    plot_error(log, title, out["error"], stop_error)
    plot_velocity(log, title, out["velocity"], velocity_limits)
    plot_trajectory_3d(log, phantom, mount, wTo_start, wTc_star, robot, title, out["trajectory"])
    several = len(devices) > 1
    for name, d in devices.items():
        paths = d.modality.plots(name, log, log.device_columns[name], d.stack.features, d.frame_star, title,
                                 folder, f"_{name}" if several else "", frame_at=partial(video_frame, log, d))
        out.update({f"{name}:{p.stem}": p for p in paths})
    return out
