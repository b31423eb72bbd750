"""The surface profile of a plane section seen from one side: depth along parallel lines, its peaks.

An OCT B-scan (or any depth scan along the device's y axis) sees, in the plane z = 0,
the first surface each A-line meets: along the line ``x = const`` of the plane, the
shallowest crossing of the section contours (:mod:`medvs.sections.cut`). The contour
edge it lies on holds one mesh face, so the surface normal there is that face's
(docs/devices.md, "OCT"). How that depth moves with the device's twist is
:func:`depth_interaction`.
"""
from __future__ import annotations

import numpy as np

__all__ = ["surface_profile", "profile_peaks", "depth_interaction"]


def _edges(sections):
    """Every contour edge of ``sections`` (list of Section): ends P, Q (m, 2) and face normals (m, 3)."""
    P = np.concatenate([s.xy for s in sections])
    Q = np.concatenate([np.roll(s.xy, -1, axis=0) for s in sections])
    return P, Q, np.concatenate([s.normals for s in sections])


def surface_profile(sections, x):
    """The first surface met along the lines ``x = x_j`` of the plane, going along +y.

    Parameters
    ----------
    sections : list of Section
        The contours of every mesh the plane cuts (device frame, m).
    x : array_like, shape (k,)
        Lateral positions of the lines (m).

    Returns
    -------
    y : ndarray, shape (k,)
        Depth (m) of the first crossing along each line; NaN where a line meets no contour.
    n : ndarray, shape (k, 3)
        Unit normal (device frame) of the face that crossing lies in; NaN where none.

    Examples
    --------
    >>> from medvs.sections.cut import Section
    >>> tri = Section(np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0]]), np.tile([0.0, 0.0, 1.0], (3, 1)))
    >>> surface_profile([tri], [-0.5, 0.0, 2.0])[0].tolist()     # the roof of a triangle, apex at y = -1
    [-0.5, -1.0, nan]
    """
    x = np.atleast_1d(np.asarray(x, float))
    y = np.full(x.shape, np.nan)
    n = np.full((x.size, 3), np.nan)
    if not sections:
        return y, n
    P, Q, N = _edges(sections)
    lo, hi = np.minimum(P[:, 0], Q[:, 0]), np.maximum(P[:, 0], Q[:, 0])
    dx = Q[:, 0] - P[:, 0]
    steep = dx != 0.0                                   # an edge along y is met at its ends by its neighbours
    P, Q, N, lo, hi, dx = P[steep], Q[steep], N[steep], lo[steep], hi[steep], dx[steep]
    X = x[:, None]
    on = (X >= lo) & (X <= hi)
    Y = np.where(on, P[:, 1] + (X - P[:, 0]) / dx * (Q[:, 1] - P[:, 1]), np.inf)
    j = np.argmin(Y, axis=1)
    hit = np.isfinite(Y[np.arange(x.size), j])
    y[hit] = Y[np.flatnonzero(hit), j[hit]]
    n[hit] = N[j[hit]]
    return y, n


def profile_peaks(sections, half_width, tol=1e-9):
    """The peaks of the profile: contour vertices shallower than both neighbours and seen first.

    A peak is where a convex edge of a mesh (a ridge's crest) crosses the plane. Only the
    vertices with ``|x| ≤ half_width`` that :func:`surface_profile` sees (no other surface
    above them) count.

    Parameters
    ----------
    sections : list of Section
    half_width : float
        Half the scan's width (m).
    tol : float
        How far (m) a vertex may lie below the profile and still be on it (rounding).

    Returns
    -------
    list of (xy, n_left, n_right)
        Each peak's (x, y) (m) and the normals of the faces on either side of it (the
        contour edges before and after it), shallowest first.

    Examples
    --------
    >>> from medvs.sections.cut import Section
    >>> s = np.sqrt(0.5)
    >>> roof = Section(np.array([[1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [0.0, 1.0]]),
    ...                np.array([[s, -s, 0.0], [-s, -s, 0.0], [-s, s, 0.0], [s, s, 0.0]]))
    >>> [(xy.tolist(), nl.round(3).tolist()) for xy, nl, _ in profile_peaks([roof], 2.0)]
    [([0.0, -1.0], [0.707, -0.707, 0.0])]
    """
    peaks = []
    for s in sections:
        y = s.xy[:, 1]
        k = np.flatnonzero((y < np.roll(y, 1)) & (y < np.roll(y, -1)) & (np.abs(s.xy[:, 0]) <= half_width))
        for i in k:
            peaks.append((s.xy[i], s.normals[i - 1], s.normals[i]))
    if not peaks:
        return []
    seen, _ = surface_profile(sections, [p[0][0] for p in peaks])
    peaks = [p for p, ys in zip(peaks, seen) if p[0][1] <= ys + tol]
    return sorted(peaks, key=lambda p: p[0][1])


def depth_interaction(x, y, n):
    """Interaction matrix (1, 6) of the profile's depth ``y`` at the fixed lateral position ``x``.

    The surface through ``P = (x, y, 0)`` with normal ``n`` is fixed in the phantom; a point
    of it moves in the device frame as ``Ṗ = −v − ω × P`` under the device twist
    ``(v, ω)``. The line ``x = const`` meets the moved surface where ``n·(ẏ e_y − Ṗ) = 0``:
    ``ẏ = (n·Ṗ) / n_y``, that is ``L = [−nᵀ, (n × P)ᵀ] / n_y``.

    Parameters
    ----------
    x, y : float
        The profile point (m, device frame).
    n : array_like, shape (3,)
        The surface normal there (any length, ``n_y ≠ 0``: the A-line is not along the surface).

    Examples
    --------
    A flat surface facing the device: moving along +y brings it 1:1 closer, turning about z
    tilts it by x.

    >>> (depth_interaction(0.002, 0.001, [0.0, -1.0, 0.0]) + 0.0).tolist()
    [[0.0, -1.0, 0.0, 0.0, 0.0, -0.002]]
    """
    n = np.asarray(n, float)
    P = np.array([x, y, 0.0])
    return (np.concatenate([-n, np.cross(n, P)]) / n[1])[None, :]
