"""The mosaic of a confocal scan, and its coverage and holes from where the probe really was.

The mosaic is what the clinician sees: every frame pasted where the *measured*
position (the ``confocal_position`` feature's dead reckoning) puts it, the
overlaps averaged. The coverage map is the truth: the discs of tissue the
probe really imaged, at its *true* positions. Both are drawn in the mosaic
frame (the desired image's axes, its centre the origin, x right and y down as
in the image), where the planned mosaic is the disc of ``mosaic_radius``.

- coverage: the fraction of the planned disc imaged;
- holes: the planned tissue not imaged inside the scan's envelope (the imaged
  set closed by a disc of the field of view's diameter: gaps narrower than a
  frame between imaged tissue), as a fraction of the planned disc. What is
  missed outside the envelope lowers the coverage only.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ...geometry import inverse

__all__ = ["Scan", "scan", "coverage_maps", "write_metrics", "plot_mosaic", "plot_paths"]

#: Cells of the coverage grid across the field of view's diameter (the closing's disc).
GRID_PER_FOV = 48


@dataclass
class Scan:
    """One run's scan in the mosaic frame (m): true and measured probe centres, the mosaic and its metrics.

    Attributes
    ----------
    t : ndarray, shape (k,)
    true, measured : ndarray, shape (k, 2)
        Probe centres (m), mosaic frame.
    fov, radius : float
        Field-of-view diameter and planned radius (m).
    mosaic : ndarray of float32, shape (h, w)
        Averaged intensities, NaN where nothing was pasted.
    extent : tuple
        ``(x0, x1, y1, y0)`` of the mosaic (m), for ``imshow``.
    coverage, hole_fraction : float
        See the module docstring.
    """

    t: np.ndarray
    true: np.ndarray
    measured: np.ndarray
    fov: float
    radius: float
    mosaic: np.ndarray
    extent: tuple
    coverage: float
    hole_fraction: float


def coverage_maps(true, fov, radius, half):
    """Imaged, planned and hole masks on a square grid of half side ``half`` (m) about the origin.

    Parameters
    ----------
    true : ndarray, shape (k, 2)
        True probe centres (m), mosaic frame.
    fov, radius, half : float
        Field-of-view diameter, planned radius, half side of the grid (m).

    Returns
    -------
    imaged, planned, holes : ndarray of bool, shape (n, n)
    coverage, hole_fraction : float

    Examples
    --------
    >>> x = np.linspace(-1e-3, 1e-3, 201)
    >>> rows = [np.c_[x, np.full_like(x, y)] for y in (-1e-3, -5e-4, 5e-4, 1e-3)]   # a gap at y = 0
    >>> *_, cov, holes = coverage_maps(np.vstack(rows), 5e-4, 1e-3, 1.5e-3)
    >>> bool(0.6 < cov < 0.9), bool(0.05 < holes < 0.3)
    (True, True)
    """
    import cv2

    g = fov / GRID_PER_FOV
    n = 2 * int(np.ceil(half / g)) + 1
    c = (n - 1) / 2.0
    imaged = np.zeros((n, n), np.uint8)
    r = int(round(fov / 2 / g))
    for x, y in np.round(true / g + c).astype(int):
        cv2.circle(imaged, (int(x), int(y)), r, 1, -1)
    yy, xx = np.mgrid[:n, :n]
    planned = (xx - c) ** 2 + (yy - c) ** 2 <= (radius / g) ** 2
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    envelope = cv2.morphologyEx(imaged, cv2.MORPH_CLOSE, disc).astype(bool)
    imaged = imaged.astype(bool)
    holes = envelope & ~imaged & planned
    area = planned.sum()
    return imaged, planned, holes, float((imaged & planned).sum() / area), float(holes.sum() / area)


def _mosaic(frames, measured, pixel, half):
    """Frames pasted at the measured centres (rounded to the pixel), overlaps averaged; NaN where none."""
    n = 2 * int(np.ceil(half / pixel)) + 1
    acc, weight = np.zeros((n, n), np.float32), np.zeros((n, n), np.float32)
    for (image, mask), p in zip(frames, measured):
        m = len(image)
        u0, v0 = np.round(p / pixel + (n - 1) / 2.0 - (m - 1) / 2.0).astype(int)
        if u0 < 0 or v0 < 0 or u0 + m > n or v0 + m > n:
            continue
        acc[v0:v0 + m, u0:u0 + m] += image * mask
        weight[v0:v0 + m, u0:u0 + m] += mask
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weight > 0, acc / weight, np.nan)


def scan(device, log, name, frame_star, frame_at, every=1):
    """The :class:`Scan` of a run of ``device`` (named ``name``), its frames acquired again by ``frame_at``.

    The measured centres are the ``confocal_x``, ``confocal_y`` rows of the log;
    the true ones come from the logged poses ``cTo``, brought into the mosaic
    frame by the desired pose (where ``s = 0``): ``Bᵀ (p − p*)``, ``B`` the desired
    probe axes in the tissue frame. ``every`` pastes one frame in so many.
    """
    k = log.n
    oTd = inverse(frame_star.cTo)
    i = log.labels.index("confocal_x")
    measured = log.s[:k, i:i + 2]
    oTc = np.array([inverse(T) for T in log.device_poses[name][:k]])
    true = (oTc[:, :2, 3] - oTd[:2, 3]) @ oTd[:2, :2]
    p = device.params
    reach = max(np.abs(true).max(), np.abs(measured).max(), p.mosaic_radius) + p.fov
    rows = range(0, k, every)
    frames = [(frame_at(j).image, device.mask) for j in rows]
    mosaic = _mosaic(frames, measured[::every], device.pixel_size, reach)
    *_, coverage, holes = coverage_maps(true, p.fov, p.mosaic_radius, reach)
    return Scan(log.t[:k], true, measured, p.fov, p.mosaic_radius, mosaic, (-reach, reach, reach, -reach),
                coverage, holes)


def write_metrics(sc, path):
    """``mosaic.json``: the scan's coverage and hole fraction (%), for the results folder."""
    path.write_text(json.dumps({"coverage_pct": 100 * sc.coverage, "hole_pct": 100 * sc.hole_fraction}, indent=1))
    return path


def plot_mosaic(scans, title, path):
    """Each scan's mosaic (measured positions) beside its true coverage map: imaged, holes, missed.

    ``scans`` is a list of ``(label, Scan)``, one row each.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Circle, Patch

    from ...figures.mpl import figure, save_figure

    fig = figure(figsize=(9.0, 4.3 * len(scans)))
    axes = fig.subplots(len(scans), 2, squeeze=False)
    colours = ListedColormap(["white", "#b8d8b0", "#d62728", "#ff9f1c"])
    handles = [Patch(color="#b8d8b0", label="imaged"), Patch(color="#d62728", label="hole (gap inside the scan)"),
               Patch(color="#ff9f1c", label="planned, missed"), Patch(fill=False, ec="C0", ls="--", label="planned")]
    for (label, sc), (a, b) in zip(scans, axes):
        mm = [1e3 * v for v in sc.extent]
        a.imshow(sc.mosaic, cmap="gray", extent=mm, vmin=0.0, vmax=1.0, interpolation="antialiased")
        a.set_facecolor("black")
        half = sc.extent[1]
        imaged, planned, holes, *_ = coverage_maps(sc.true, sc.fov, sc.radius, half)
        state = np.where(imaged, 1, 0)
        state[holes] = 2
        state[planned & ~imaged & ~holes] = 3
        b.imshow(state, cmap=colours, vmin=-0.5, vmax=3.5, extent=mm, interpolation="nearest")
        for ax in (a, b):
            ax.add_patch(Circle((0, 0), 1e3 * sc.radius, fill=False, ec="C0", lw=1.2, ls="--"))
            ax.set_xlabel("x (mm)")
            ax.set_ylabel("y (mm)")
        a.set_title(f"{label}: mosaic at the measured positions", fontsize=9)
        b.set_title(f"true coverage {100 * sc.coverage:.1f} %, holes {100 * sc.hole_fraction:.1f} %", fontsize=9)
        b.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.9)
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_paths(scans, title, path):
    """The probe's true and measured paths on the tissue (mosaic frame), and the dead-reckoning error in time.

    ``scans`` is a list of ``(label, Scan)``.
    """
    from ...figures.mpl import figure, save_figure

    fig = figure(figsize=(10.0, 4.4))
    a, b = fig.subplots(1, 2)
    for j, (label, sc) in enumerate(scans):
        a.plot(1e3 * sc.true[:, 0], 1e3 * sc.true[:, 1], color=f"C{j}", lw=1.2, label=f"{label}: true")
        a.plot(1e3 * sc.measured[:, 0], 1e3 * sc.measured[:, 1], color=f"C{j}", lw=0.8, ls=":",
               label=f"{label}: measured")
        b.plot(sc.t, 1e6 * np.linalg.norm(sc.measured - sc.true, axis=1), color=f"C{j}", lw=1.2, label=label)
    a.set_aspect("equal")
    a.invert_yaxis()   # y down, as in the image
    a.set_xlabel("x (mm)")
    a.set_ylabel("y (mm)")
    a.set_title("probe centre on the tissue", fontsize=9)
    a.legend(fontsize=7, loc="upper right")
    b.set_xlabel("t (s)")
    b.set_ylabel("|measured − true| (µm)")
    b.set_title("dead-reckoning error of the correlation", fontsize=9)
    b.legend(fontsize=7, loc="upper left")
    fig.suptitle(title)
    return save_figure(fig, path)
