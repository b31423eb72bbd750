"""An ideal tip tracker: a sensor in the needle tip that reports the phantom (and so the target) in the tip frame.

It stands for what a tracked needle gives (an electromagnetic coil in the tip,
or the tip located in a 3D ultrasound volume): the pose of the phantom in the
tip frame, with an optional Gaussian position error of the tip. The device
frame is the tip frame of :class:`~medvs.robot.needle.Needle` when it rides
the needle with the identity pose (z along the shaft, the tip deflecting
towards −y).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field

from ...geometry import inverse
from ...registry import register
from ...scenario.base import NonNegFloat
from ..base import DeviceParams, Modality

__all__ = ["NeedleTipFrame", "NeedleTracker", "NeedleTrackerParams"]


@dataclass
class NeedleTipFrame:
    """One tip-tracker reading.

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom frame in the tip frame.
    offset : ndarray, shape (3,)
        Measurement error added to every point seen in the tip frame (m): minus the tip's
        position error.
    """

    t: float
    cTo: np.ndarray
    offset: np.ndarray


class NeedleTrackerParams(DeviceParams):
    type: Literal["needle_tracker"] = "needle_tracker"
    default_rate_hz = 100.0
    noise: NonNegFloat = Field(0.0, le=0.01, description="std of the tip position error on each axis (m; "
                                                         "noise_mm allowed), ≤ 10 mm; 0: ideal")


@register("modality", "needle_tracker")
class NeedleTracker(Modality):
    """Tip tracker: the phantom pose in the tip frame, with a seeded position error.

    Parameters
    ----------
    params : NeedleTrackerParams
    phantom : Phantom
    rng : numpy.random.Generator
        Source of the position error.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> d = NeedleTracker(NeedleTrackerParams(), load_phantom("needle_gel"), np.random.default_rng(0))
    >>> d.acquire(np.eye(4), 0.0).offset.tolist()
    [0.0, 0.0, 0.0]
    """

    Params = NeedleTrackerParams
    frame_type = NeedleTipFrame

    def acquire(self, cTo: np.ndarray, t: float, ideal: bool = False) -> NeedleTipFrame:
        """Read the phantom at pose ``cTo`` in the tip frame at time ``t`` (s); ``ideal``: no error."""
        noise = self.params.noise
        offset = self.rng.normal(0.0, noise, 3) if noise > 0 and not ideal else np.zeros(3)
        return NeedleTipFrame(t, cTo, offset)

    def log_columns(self, features) -> list[str]:
        """``lateral_mm`` (true distance of the first feature's target to the tip axis) and ``depth_mm``."""
        return ["lateral_mm", "depth_mm"] if features else []

    def log_values(self, frame, features, out) -> None:
        if features:
            X = features[0].true_target(frame)
            out[0], out[1] = float(np.hypot(X[0], X[1])) * 1e3, float(X[2]) * 1e3

    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """``needle<suffix>.png``: the tip path in two orthogonal world planes with the target (and
        the forbidden tissues, projected), the target's lateral distance and depth in the tip frame, and
        the bevel angle θ = ∫ω dt (the second command of the needle it rides).

        The target is the first feature's; when the tracker feeds no feature (the law reads the tip
        from a 3D probe) it is where ``desired.cMo`` puts the tip, with the radius of the point marker
        there. The log's poses must be this device's (it is ``start.device``).
        """
        target = self.plot_target(features, frame_star)
        if target is None:
            return []
        p, radius = target
        from matplotlib.patches import Circle, Polygon

        from ...figures.mpl import figure, save_figure

        k = log.n
        P = log.wTc[:k, :3, 3] * 1e3
        X = (log.cTo[:k, :3, :3] @ p + log.cTo[:k, :3, 3]) * 1e3  # the target in the tip frame (mm)
        target = (log.wTc[0] @ np.append(X[0] * 1e-3, 1.0))[:3] * 1e3
        wTo = log.wTc[0] @ log.cTo[0]
        # Forbidden tissues (obstacles) in the world at the start, as their outlines in each view.
        forbidden = [(tis.name, (m.vertices @ wTo[:3, :3].T + wTo[:3, 3]) * 1e3)
                     for m, tis in self.phantom.surfaces() if tis.forbidden]
        fig = figure(figsize=(10, 7.5))
        axes = fig.subplots(2, 2)
        for ax, (i, j) in zip(axes[0], ((0, 2), (1, 2))):
            ax.plot(P[:, i], P[:, j], lw=1.5, label="tip path")
            ax.add_patch(Circle((target[i], target[j]), radius * 1e3, color="C3", alpha=0.4, label="target"))
            ax.plot(target[i], target[j], "+", color="C3", ms=8)
            for tissue, V in forbidden:
                ax.add_patch(Polygon(_outline(V[:, [i, j]]), closed=True, color="0.25", alpha=0.35,
                                         label=f"forbidden: {tissue} (projected)"))
            ax.plot(P[0, i], P[0, j], "ko", ms=4, label="entry")
            ax.plot(P[-1, i], P[-1, j], "x", color="C0", ms=7, mew=1.5, label="tip at the end")  # not the target's +
            ax.set_xlabel(f"world {'xyz'[i]} (mm)")
            ax.set_ylabel(f"world {'xyz'[j]} (mm)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="best")
        t = log.t[:k]
        ax = axes[1, 0]
        h = ax.plot(t, np.hypot(X[:, 0], X[:, 1]), lw=1.3, label="lateral distance of the target to the tip axis (mm)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("lateral distance (mm)")
        ax2 = ax.twinx()
        h += ax2.plot(t, X[:, 2], color="C1", lw=1.0, label="target depth ahead of the tip (mm)")
        ax2.set_ylabel("depth (mm)")
        ax.legend(handles=h, fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
        if log.u.shape[1] == 2:  # on a needle, u = (v, ω): the spin pattern
            self._spin_plot(axes[1, 1], t, log.u[:k, 1])
        fig.suptitle(f"{title}: needle" + (f" [{name}]" if suffix else ""))
        return [save_figure(fig, folder / f"needle{suffix}.png")]

    def plot_target(self, features, frame_star):
        """``(p, radius)``: the target of the plot in the phantom frame (3,) m and its radius (m, 0 if unknown).

        The first feature's target; without features, where the desired pose (``frame_star``)
        puts the tip, with the radius of a point marker around it; None without either.
        """
        if features:
            return features[0].p, features[0].radius
        if frame_star is None:
            return None
        p = inverse(frame_star.cTo)[:3, 3]
        around = [m.radius for m, x in zip(self.phantom.spec.markers.points, self.phantom.points)
                  if np.linalg.norm(x - p) <= m.radius]
        return p, (around[0] if around else 0.0)

    @staticmethod
    def _spin_plot(ax, t, w):
        """Duty cycle and held bevel angle from the spin commands ``w`` (rad/s) at times ``t`` (s).

        A cycle runs from one spin onset to the next (a last, unfinished one is left out): DC is its fraction of spinning ticks, θ the bevel angle held after the spin (∫ω dt,
        wrapped to (−180°, 180°]).
        """
        dt = t[1] - t[0] if len(t) > 1 else 1.0
        spinning = w != 0.0
        theta = np.degrees(np.remainder(np.cumsum(w) * dt + np.pi, 2 * np.pi) - np.pi)
        onsets = np.flatnonzero(spinning & ~np.r_[False, spinning[:-1]])
        bounds = np.unique(np.r_[0, onsets, len(t)])
        if len(bounds) > 3 and bounds[-1] - bounds[-2] < bounds[-2] - bounds[-3]:
            bounds = bounds[:-1]  # the run stopped within the last cycle: its DC is not drawn
        dc = [spinning[a:b].mean() for a, b in zip(bounds[:-1], bounds[1:])]
        h = ax.step(np.r_[t[bounds[:-1]], t[bounds[-1] - 1]], np.r_[dc, dc[-1]], where="post", color="C0", lw=1.3,
                    label="duty cycle DC (per cycle)")
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("DC")
        ax.set_xlabel("t (s)")
        ax3 = ax.twinx()
        held = ~spinning
        h += ax3.plot(t[held], theta[held], ".", color="C3", ms=2, label="held bevel angle θ (deg)")
        ax3.set_ylim(-185, 185)
        ax3.set_ylabel("θ (deg)")
        ax.legend(handles=h, fontsize=8, loc="upper right", markerscale=4)   # θ's 2 px dots, seen in the key
        ax.grid(alpha=0.3)


def _outline(points):
    """The convex outline (k, 2) of 2D ``points`` (n, 2): a mesh's shadow in a view (exact for a convex mesh)."""
    import cv2

    return cv2.convexHull(np.asarray(points, np.float32)).reshape(-1, 2)
