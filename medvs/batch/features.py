"""The batched engine's features: each one-by-one camera feature of :mod:`medvs.feature.camera` with a run axis.

A batched feature is built from the one-by-one :class:`~medvs.feature.base.Feature` it mirrors (its markers,
depth or plane source, desired pose) and computes, for N runs at one tick, what that feature's
``measure`` and ``interaction`` compute on each run's frame, operation for operation: ``s`` (N, dim),
``L`` (N, dim, 6) and which runs lost it (FeatureLost one by one). :class:`BatchFeatures` stacks them in the
:class:`~medvs.feature.base.FeatureStack`'s order and acquires once a tick what they share, as the ideal
endoscope does (:meth:`medvs.modality.camera.endoscope.Endoscope.acquire`): the point markers' pixels
with their noise and occlusion.
What is covered is what :func:`features_reason` accepts.
"""
from __future__ import annotations

import numpy as np

from ..feature.base import wrap_angle
from ..feature.camera.point import PointFeature

__all__ = ["BatchFeatures", "features_reason", "point_interactions"]


def features_reason(features):
    """The first feature entry (scenario models, in order) the batched features do not cover, or None.

    Covered: ``point`` with the true depth, not ``optional``.

    Examples
    --------
    >>> from medvs.feature.camera.point import PointParams
    >>> features_reason([PointParams(markers=["P1"])]) is None
    True
    >>> features_reason([PointParams(markers=["P1"], depth="desired")])
    "point depth 'desired': only the true depth"
    """
    for f in features:
        if f.optional:
            return f"an optional {f.type} feature (its rows switch per run between measured and not)"
        if f.type != "point":
            return f"a {f.type} feature (batched: point)"
        if f.depth != "ideal":
            return f"point depth '{f.depth}': only the true depth"
    return None


def point_interactions(x, y, Z):
    """:func:`medvs.feature.camera.point.point_interaction` of N runs, shape (N, P) each → (N, 2P, 6).

    Examples
    --------
    >>> from medvs.feature.camera.point import point_interaction
    >>> x, y, Z = np.array([[0.1, -0.2]]), np.array([[0.05, 0.3]]), np.array([[0.4, 0.5]])
    >>> bool(np.array_equal(point_interactions(x, y, Z)[0], point_interaction(x[0], y[0], Z[0])))
    True
    """
    iz = 1.0 / Z
    L = np.zeros(x.shape + (2, 6))
    L[..., 0, 0], L[..., 0, 2], L[..., 0, 3], L[..., 0, 4], L[..., 0, 5] = -iz, x * iz, x * y, -(1.0 + x * x), y
    L[..., 1, 1], L[..., 1, 2], L[..., 1, 3], L[..., 1, 4], L[..., 1, 5] = -iz, y * iz, 1.0 + y * y, -x * y, -x
    return L.reshape(x.shape[0], -1, 6)


class _Tick:
    """What one tick's acquisition gives the features of N runs, each part computed once, on first use."""

    def __init__(self, stack, cTo, p, noise):
        self.stack, self.cTo, self.p, self.noise = stack, cTo, p, noise
        self.R, self.t = cTo[:, :3, :3], cTo[:, :3, 3]
        self._points = None

    def camera_frame(self, X):
        """Phantom-frame points X (K, 3) in each run's camera frame, shape (N, K, 3)."""
        return X @ np.swapaxes(self.R, 1, 2) + self.t[:, None, :]

    def points(self):
        """``(uv, visible, Z)`` of every point marker: measured pixels (N, M, 2), visible (N, M), depths (N, M)."""
        if self._points is None:
            st = self.stack
            Xc = self.camera_frame(st.points)
            Z = Xc[..., 2]
            front = Z > st.near_clip
            uv = Xc[..., :2] / Xc[..., 2:3] * st.f + st.c
            uv[~front] = np.nan
            visible = front & ((uv >= 0) & (uv <= st.hi)).all(axis=-1)
            if self.noise is not None:
                uv = uv + self.noise[:, :len(st.points)]
            if st.check_occlusion:
                # Only a camera at or below the meshes' top may see a mesh in front of a marker.
                low = visible.any(axis=1) & ((self.p[:, 2] <= st.z_top) | (not st.markers_above))
                for i in np.flatnonzero(low):
                    visible[i] &= ~st.modality.scene().occluded(self.cTo[i], Xc[i], visible[i])
            self._points = uv, visible, Z
        return self._points

class _Batched:
    """Base of the batched features: the one-by-one feature ``f`` they mirror, and its error."""

    def __init__(self, f):
        self.f, self.dim = f, f.dim
        self.angular = list(f.angular)

    def error(self, s, s_star):
        """:meth:`Feature.error <medvs.feature.base.Feature.error>` of N runs, (N, dim)."""
        e = s - s_star
        if self.angular:
            e[:, self.angular] = wrap_angle(e[:, self.angular])
        return e


class _Points(_Batched):
    """:class:`~medvs.feature.camera.point.PointFeature`."""

    def measure(self, tick):
        uv, visible, Z = tick.points()
        idx, st = self.f.idx, tick.stack
        xy = (uv[:, idx] - st.c_hat) / st.f_hat
        return (xy.reshape(len(xy), -1), point_interactions(xy[..., 0], xy[..., 1], Z[:, idx]),
                visible[:, idx].all(axis=1))


_BATCHED = {PointFeature: _Points}


class BatchFeatures:
    """The device's :class:`~medvs.feature.base.FeatureStack` with a run axis: ``s``, ``L`` and the lost runs of a
    tick, and the stacked error.

    Parameters
    ----------
    device : the built simulation's device
        Its modality (an ideal endoscope) and its feature stack, whose features
        :func:`features_reason` accepts (``set_desired`` already called, as the build does).

    Attributes
    ----------
    noise_pairs : int
        Pixel-noise draws (u, v) a tick's acquisition makes: the point markers'.

    Examples
    --------
    >>> import medvs
    >>> sim = medvs.load("scenarios/ibvs_4points.yaml").build()
    >>> (d,) = sim.devices.values()
    >>> bf = BatchFeatures(d)
    >>> s, L, lost = bf.measure(np.stack([d.frame_star.cTo] * 2), np.zeros((2, 3)), None)
    >>> bool(np.allclose(s, sim.s_star, rtol=0, atol=1e-15)), L.shape, lost.tolist()
    (True, (2, 8, 6), [False, False])
    """

    def __init__(self, device):
        mod = device.modality
        p, cam, hat = mod.params, mod.camera, mod.camera_hat
        self.modality, self.near_clip, self.check_occlusion = mod, p.near_clip, p.check_occlusion
        self.f, self.c = np.array([cam.fx, cam.fy]), np.array([cam.cx, cam.cy])
        self.hi = np.array([cam.width - 1, cam.height - 1])
        self.f_hat, self.c_hat = np.array([hat.fx, hat.fy]), np.array([hat.cx, hat.cy])
        self.points = mod.phantom.points
        stack = device.stack
        self.items = [_BATCHED[type(f)](f) for f in stack.features]
        self.slices, self.dim = stack.slices, stack.dim
        self.noise_pairs = len(self.points)
        surfaces = mod.phantom.surfaces()
        # Above every mesh, a segment from the camera to a marker (both over the meshes' top) hits none.
        self.z_top = max((m.bounds[1, 2] for m, _ in surfaces), default=-np.inf)
        self.markers_above = bool(len(self.points)) and self.points[:, 2].min() > self.z_top

    def measure(self, cTo, p, noise):
        """``(s, L, lost)`` of N runs at one tick.

        Parameters
        ----------
        cTo : ndarray, shape (N, 4, 4)
            The true pose of the phantom in each run's camera frame.
        p : ndarray, shape (N, 3)
            Each camera centre in the phantom frame (m): whether a mesh may occlude a marker.
        noise : ndarray, shape (N, noise_pairs, 2), or None
            The tick's pixel noise of each run (px).

        Returns
        -------
        s : ndarray, shape (N, dim)
        L : ndarray, shape (N, dim, 6)
        lost : ndarray of bool, shape (N,)
            The runs where a feature could not be measured (their rows of s and L are meaningless).
        """
        tick = _Tick(self, cTo, p, noise)
        parts = [item.measure(tick) for item in self.items]
        if len(parts) == 1:
            s, L, ok = parts[0]
            return s, L, ~ok
        s = np.concatenate([q[0] for q in parts], axis=1)
        L = np.concatenate([q[1] for q in parts], axis=1)
        return s, L, ~np.logical_and.reduce([q[2] for q in parts])

    def error(self, s, s_star):
        """Stacked ``e`` of N runs, (N, dim): each feature's own error, as :meth:`FeatureStack.error`."""
        if len(self.items) == 1:
            return self.items[0].error(s, s_star)
        e = np.empty_like(s)
        for item, sl in zip(self.items, self.slices):
            e[:, sl] = item.error(s[:, sl], s_star[sl])
        return e

