"""The batched engine's features: each one-by-one camera feature of :mod:`medvs.feature.camera` with a run axis.

A batched feature is built from the one-by-one :class:`~medvs.feature.base.Feature` it mirrors (its markers,
depth or plane source, desired pose) and computes, for N runs at one tick, what that feature's
``measure`` and ``interaction`` compute on each run's frame, operation for operation: ``s`` (N, dim),
``L`` (N, dim, 6) and its checks: for each thing that can be lost, in the order the one-by-one feature
tests it, which runs still have it and the :class:`~medvs.errors.FeatureLost` it raises on a run that does not. :class:`BatchFeatures` stacks them in the
:class:`~medvs.feature.base.FeatureStack`'s order and acquires once a tick what they share, as the ideal
endoscope does (:meth:`medvs.modality.camera.endoscope.Endoscope.acquire`): the point markers' pixels
with their noise and occlusion, each patch's contour moments with their vertices' noise.
What is covered is what :func:`features_reason` accepts.
"""
from __future__ import annotations

import numpy as np

from ..feature.base import wrap_angle
from ..errors import FeatureLost
from ..feature.camera import line, moments
from ..feature.camera.line import MIN_PLANE_DISTANCE, LineFeature, line_interaction
from ..feature.camera.moments import (ORDERS, MomentAreaFeature, MomentCentroidFeature, MomentNormalizedFeature,
                                      MomentOrientationFeature, pixel_basis, interaction_tensors)
from ..feature.camera.point import PointFeature, lost_point
from ..feature.camera.thetau import ThetaUFeature
from ..feature.camera.translation import TranslationFeature
from ..geometry import inverse, thetau_from_rotation
from ..geometry.polygon import moment_terms
from ..sections.moments import ISOTROPIC

__all__ = ["BatchFeatures", "features_reason", "point_interactions", "polygon_moments_batch",
           "thetau_batch", "thetau_interactions"]

MOMENTS = ("moment_area", "moment_centroid", "moment_orientation", "moment_normalized")


def features_reason(features):
    """The first feature entry (scenario models, in order) the batched features do not cover, or None.

    Covered: ``point`` (depth ``ideal`` or ``desired``), ``line`` and the four patch moments (plane ``ideal``
    or ``desired``), ``thetau`` and ``translation`` (pose ``ideal``); none ``optional``.

    Examples
    --------
    >>> from medvs.feature.camera.thetau import ThetaUParams
    >>> features_reason([ThetaUParams(pose="ideal")]) is None
    True
    >>> features_reason([ThetaUParams()])
    "thetau pose 'pnp': only the true pose (an estimated pose is solved per run by OpenCV)"
    """
    for f in features:
        if f.optional:
            return f"an optional {f.type} feature (its rows switch per run between measured and not)"
        if f.type == "point":
            if f.depth not in ("ideal", "desired"):
                return f"point depth '{f.depth}': only the true or the desired depth"
        elif f.type == "line" or f.type in MOMENTS:
            if f.plane not in ("ideal", "desired"):
                return f"{f.type} plane '{f.plane}': only the true or the desired plane"
        elif f.type in ("thetau", "translation"):
            if f.pose != "ideal":
                return f"{f.type} pose '{f.pose}': only the true pose (an estimated pose is solved per run by OpenCV)"
        else:
            return f"a {f.type} feature (batched: point, line, moment_*, thetau, translation)"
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


def polygon_moments_batch(xy, order=3):
    """:func:`medvs.geometry.polygon.polygon_moments` of N polygons, shape (N, V, 2) → (N, order + 1, order + 1).

    Examples
    --------
    >>> from medvs.geometry.polygon import polygon_moments
    >>> sq = np.array([[[0, 0], [2, 0], [2, 1], [0, 1]], [[0, 0], [0, 1], [3, 0], [0, 0.5]]], float)
    >>> bool(np.allclose(polygon_moments_batch(sq)[1], polygon_moments(sq[1]), rtol=1e-15, atol=0))
    True
    """
    x0, y0 = xy[..., 0], xy[..., 1]
    x1, y1 = np.roll(x0, -1, axis=1), np.roll(y0, -1, axis=1)  # next vertex
    cross = x0 * y1 - x1 * y0
    P, Q, I, J, coef = moment_terms(order)
    pw = np.arange(order + 1)[:, None]
    px0, px1, py0, py1 = (a[:, None, :] ** pw for a in (x0, x1, y0, y1))
    terms = ((coef[:, None] * px0[:, I] * px1[:, P - I] * py0[:, J] * py1[:, Q - J]) @ cross[..., None])[..., 0]
    m = np.zeros((len(xy), (order + 1) ** 2))
    np.add.at(m, (slice(None), P * (order + 1) + Q), terms)
    m = m.reshape(-1, order + 1, order + 1)
    return np.where(m[:, :1, :1] >= 0, m, -m)


def thetau_batch(R):
    """:func:`medvs.geometry.thetau_from_rotation` of N rotations, shape (N, 3, 3) → (N, 3).

    The rotations within 1e-4 rad of π (their axis from the symmetric part) go one by one.

    Examples
    --------
    >>> from medvs.geometry import rotation_from_thetau
    >>> tu = np.array([[0.1, -0.2, 0.3], [0, 0, 0], [0, np.pi - 1e-6, 0]])
    >>> bool(np.allclose(thetau_batch(np.stack([rotation_from_thetau(t) for t in tu])), tu, rtol=0, atol=1e-9))
    True
    """
    c = np.clip(0.5 * (R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0), -1.0, 1.0)
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    theta = np.arctan2(0.5 * np.sqrt(np.einsum("ni,ni->n", w, w)), c)
    with np.errstate(divide="ignore", invalid="ignore"):
        tu = np.where(theta < 1e-8, 0.5, theta / (2.0 * np.sin(theta)))[:, None] * w
    for i in np.flatnonzero(theta >= np.pi - 1e-4):
        tu[i] = thetau_from_rotation(R[i])
    return tu


def thetau_interactions(tu):
    """:func:`medvs.geometry.thetau_interaction` of N θu, shape (N, 3) → (N, 3, 3).

    Examples
    --------
    >>> from medvs.geometry import thetau_interaction
    >>> tu = np.array([[0.1, -0.2, 0.3], [0.0, 0.0, 0.0]])
    >>> bool(np.allclose(thetau_interactions(tu)[0], thetau_interaction(tu[0]), rtol=0, atol=1e-15))
    True
    """
    theta = np.sqrt(np.einsum("ni,ni->n", tu, tu))
    small = theta < 1e-9
    th = np.where(small, 1.0, theta)
    ux, uy, uz = (tu / th[:, None]).T
    U = np.zeros((len(tu), 3, 3))
    U[:, 0, 1], U[:, 0, 2], U[:, 1, 2] = -uz, uy, -ux
    U[:, 1, 0], U[:, 2, 0], U[:, 2, 1] = uz, -uy, ux
    sinc, sinc_half = np.sin(th) / th, np.sin(th / 2) / (th / 2)
    L = np.eye(3) + (th / 2)[:, None, None] * U + (1 - sinc / sinc_half**2)[:, None, None] * (U @ U)
    L[small] = np.eye(3)
    return L


class _Tick:
    """What one tick's acquisition gives the features of N runs, each part computed once, on first use."""

    def __init__(self, stack, cTo, p, noise):
        self.stack, self.cTo, self.p, self.noise = stack, cTo, p, noise
        self.R, self.t = cTo[:, :3, :3], cTo[:, :3, 3]
        self._points = None
        self.patches = {}

    def camera_frame(self, X):
        """Phantom-frame points X (K, 3) in each run's camera frame, shape (N, K, 3)."""
        return X @ np.swapaxes(self.R, 1, 2) + self.t[:, None, :]

    def in_view(self, Vc):
        """Each run's pixels of camera-frame points (N, K, 3) and whether all are in front and in the image (N,)."""
        st = self.stack
        uv = Vc[..., :2] / Vc[..., 2:3] * st.f + st.c
        return uv, ((Vc[..., 2] > st.near_clip) & ((uv >= 0) & (uv <= st.hi)).all(axis=-1)).all(axis=1)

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

    def patch(self, name):
        """``(m, ok)``: normalised moments (N, 4, 4) of patch ``name``'s noisy contour, and whether it is in view."""
        if name not in self.patches:
            st = self.stack
            px, ok = self.in_view(self.camera_frame(st.modality.phantom.patches[name]))
            if self.noise is not None:
                px = px + self.noise[:, st.patch_noise[name]]
            m = st.B_u @ polygon_moments_batch(px, order=3) @ st.B_v.T
            m[:, st.beyond] = 0.0  # truncated products beyond the known order
            self.patches[name] = m, ok
        return self.patches[name]


def _poses(source, tick, cTo_star):
    """The poses (N, 4, 4) a depth or plane is computed from: :func:`~medvs.feature.camera.pose_source.geometry_pose`
    for the sources :func:`features_reason` accepts."""
    return tick.cTo if source == "ideal" else np.broadcast_to(cTo_star, tick.cTo.shape)


def _planes(cTo, normal, point):
    """:func:`~medvs.feature.camera.line.plane_in_camera` of N poses: unit normals (N, 3), distances (N,), and
    whether each plane is clear of the optical centre (N,)."""
    R = cTo[:, :3, :3]
    n = R @ np.asarray(normal, float)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = np.einsum("ni,ni->n", n, R @ np.asarray(point, float) + cTo[:, :3, 3])
    return n, d, np.abs(d) >= MIN_PLANE_DISTANCE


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
        if self.f.params.depth == "desired":
            cTo = self.f.cTo_star
            Z = np.broadcast_to(self.f.phantom.points[idx] @ cTo[2, :3] + cTo[2, 3], xy.shape[:2])
        else:
            Z = Z[:, idx]
        seen = visible[:, idx]
        lost = (seen.all(axis=1), lambda i: lost_point(self.f.params.markers, seen[i]))
        return xy.reshape(len(xy), -1), point_interactions(xy[..., 0], xy[..., 1], Z), [lost]


class _Lines(_Batched):
    """:class:`~medvs.feature.camera.line.LineFeature`."""

    def __init__(self, f):
        super().__init__(f)
        self.ends = np.array([np.vstack(f.phantom.lines[n][:2]) for n in f.params.markers])  # (lines, 2, 3)
        self.normals = [f.phantom.lines[n][2] for n in f.params.markers]

    def measure(self, tick):
        st, N, nl = tick.stack, len(tick.cTo), len(self.ends)
        px, ok = tick.in_view(tick.camera_frame(self.ends.reshape(-1, 3)).reshape(N * nl, 2, 3))
        xy = (px - st.c_hat) / st.f_hat
        p0, (dx, dy) = xy[:, 0], (xy[:, 1] - xy[:, 0]).T
        theta = np.arctan2(dx, -dy)  # normal (−dy, dx): the direction rotated by +90°
        rho = p0[:, 0] * np.cos(theta) + p0[:, 1] * np.sin(theta)
        cTo = _poses(self.f.params.plane, tick, self.f.cTo_star)
        planes = np.empty((N, nl, 4))
        ok = ok.reshape(N, nl)
        checks = []  # line by line, its endpoints in view and then its plane, as LineFeature.measure
        for k, (ends, normal, name) in enumerate(zip(self.ends, self.normals, self.f.params.markers)):
            n, d, clear = _planes(cTo, normal, ends[0])
            planes[:, k, :3], planes[:, k, 3] = n, -d
            what = f"line {name}"
            checks += [(ok[:, k], lambda i, what=what: FeatureLost(what, line.LOST)),
                       (clear, lambda i, what=what: FeatureLost(what, line.DEGENERATE))]
        s = np.stack([rho, theta], axis=1).reshape(N, -1)
        return s, line_interaction(rho, theta, *planes.reshape(-1, 4).T).reshape(N, -1, 6), checks


#: The moments' interaction tensors T0, TA, TB, TC (:func:`~medvs.feature.camera.moments.interaction_tensors`)
#: side by side, shape (16, 4 × orders × 6): a product by the N runs' moments (N, 16) gives all four at once.
_TENSORS = np.concatenate([T.reshape(-1, 16) for T in interaction_tensors(ORDERS, 3)]).T
#: ∂m_o/∂m of the moments of ORDERS (m00, m10, m01, m20, m11, m02), in that order
E00, E10, E01, E20, E11, E02 = np.eye(6)


class _Moments(_Batched):
    """The patch-moment features (:mod:`medvs.feature.camera.moments`): their ``_features`` of N runs, with the
    gradients ∂s/∂m on the moments of :data:`ORDERS`, shape (N, dim, 6), and the chain rule of their interaction."""

    def __init__(self, f):
        super().__init__(f)
        self.kind = f.params.type

    def measure(self, tick):
        m, ok = tick.patch(self.f.params.marker)
        n, d, clear = _planes(_poses(self.f.params.plane, tick, self.f.cTo_star), self.f.normal, self.f.point)
        A, B, C = (n / d[:, None]).T
        s, G, fine = self._features(m)
        L0, LA, LB, LC = (m.reshape(len(m), -1) @ _TENSORS).reshape(len(m), 4, len(ORDERS), 6).transpose(1, 0, 2, 3)
        A, B, C = (x[:, None, None] for x in (A, B, C))
        what = self.f.what
        checks = [(ok, lambda i: FeatureLost(what, moments.LOST)), (clear, lambda i: FeatureLost(what, line.DEGENERATE)),
                  (fine, lambda i: FeatureLost(what, ISOTROPIC))]
        return s, G @ (L0 + A * LA + B * LB + C * LC), checks

    def _features(self, m):
        a = m[:, 0, 0]
        ga = np.broadcast_to(E00, (len(m), 6))
        xg, yg = m[:, 1, 0] / a, m[:, 0, 1] / a
        c = lambda v: v[:, None]  # noqa: E731 (a run's scalar against its gradient row)
        gx, gy = (E10 - c(xg) * E00) / c(a), (E01 - c(yg) * E00) / c(a)
        fine = np.ones(len(m), bool)
        if self.kind == "moment_area":
            return a[:, None], ga[:, None], fine
        if self.kind == "moment_centroid":
            return np.stack([xg, yg], axis=1), np.stack([gx, gy], axis=1), fine
        if self.kind == "moment_normalized":
            an = self.f.Z_star * np.sqrt(self.f.a_star / a)
            g_an = -c(an / (2 * a)) * ga
            G = np.stack([c(xg) * g_an + c(an) * gx, c(yg) * g_an + c(an) * gy, g_an], axis=1)
            return np.stack([an * xg, an * yg, an], axis=1), G, fine
        # moment_orientation: the central moments of order ≤ 2 (binomial shifts −xg, −yg) and their gradients
        mu10, mu01 = m[:, 1, 0] - xg * a, m[:, 0, 1] - yg * a
        mu20 = xg * xg * a - 2 * xg * m[:, 1, 0] + m[:, 2, 0]
        mu02 = yg * yg * a - 2 * yg * m[:, 0, 1] + m[:, 0, 2]
        mu11 = xg * yg * a - yg * m[:, 1, 0] - xg * m[:, 0, 1] + m[:, 1, 1]
        G20 = c(xg * xg) * E00 - c(2 * xg) * E10 + E20 - c(2 * mu10) * gx
        G02 = c(yg * yg) * E00 - c(2 * yg) * E01 + E02 - c(2 * mu01) * gy
        G11 = c(xg * yg) * E00 - c(yg) * E10 - c(xg) * E01 + E11 - c(mu01) * gx - c(mu10) * gy
        P, Q = 2 * mu11, mu20 - mu02
        r2 = P * P + Q * Q
        fine = ~(r2 < 1e-12 * (mu20 + mu02) ** 2)
        g = (c(Q) * 2 * G11 - c(P) * (G20 - G02)) / c(2 * r2)
        return 0.5 * np.arctan2(P, Q)[:, None], g[:, None], fine

    def error(self, s, s_star):
        if self.kind == "moment_orientation":
            return wrap_angle(2 * (s - s_star)) / 2
        return super().error(s, s_star)


class _ThetaU(_Batched):
    """:class:`~medvs.feature.camera.thetau.ThetaUFeature` with the true pose."""

    def measure(self, tick):
        tu = thetau_batch((self.f.cdTo @ inverse(tick.cTo))[:, :3, :3])
        L = np.zeros((len(tu), 3, 6))
        L[:, :, 3:] = thetau_interactions(tu)
        return tu, L, []  # the true pose is always there


class _Translation(_Batched):
    """:class:`~medvs.feature.camera.translation.TranslationFeature` with the true pose."""

    def measure(self, tick):
        N = len(tick.cTo)
        L = np.zeros((N, 3, 6))
        if self.f.params.of == "object_in_camera":
            t = tick.t.copy()
            L[:, :, :3] = -np.eye(3)
            L[:, 0, 4], L[:, 0, 5], L[:, 1, 5] = -t[:, 2], t[:, 1], -t[:, 0]  # [ct_o]×
            L[:, 1, 3], L[:, 2, 3], L[:, 2, 4] = t[:, 2], -t[:, 1], t[:, 0]
            return t, L, []
        cdTc = self.f.cdTo @ inverse(tick.cTo)
        L[:, :, :3] = cdTc[:, :3, :3]
        return cdTc[:, :3, 3].copy(), L, []


_BATCHED = {PointFeature: _Points, LineFeature: _Lines, MomentAreaFeature: _Moments,
            MomentCentroidFeature: _Moments, MomentOrientationFeature: _Moments,
            MomentNormalizedFeature: _Moments, ThetaUFeature: _ThetaU, TranslationFeature: _Translation}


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
        Pixel-noise draws (u, v) a tick's acquisition makes, in their order: the point markers', then
        the vertices of each patch a moment feature reads, in the order the features first read it.

    Examples
    --------
    >>> import medvs
    >>> sim = medvs.load("scenarios/ibvs_4points.yaml").build()
    >>> (d,) = sim.devices.values()
    >>> bf = BatchFeatures(d)
    >>> cTo = np.stack([d.frame_star.cTo, d.frame_star.cTo @ np.diag([1.0, 1.0, 1.0, 1.0])])
    >>> cTo[1, 0, 3] += 1.0  # a metre aside: out of the image
    >>> s, L, lost, why = bf.measure(cTo, np.zeros((2, 3)), None)
    >>> bool(np.allclose(s[0], sim.s_star, rtol=0, atol=1e-15)), L.shape, lost.tolist()
    (True, (2, 8, 6), [False, True])
    >>> why(1)
    'point P1: outside the image, occluded or not detected'

    """

    def __init__(self, device):
        mod = device.modality
        p, cam, hat = mod.params, mod.camera, mod.camera_hat
        self.modality, self.near_clip, self.check_occlusion = mod, p.near_clip, p.check_occlusion
        self.f, self.c = np.array([cam.fx, cam.fy]), np.array([cam.cx, cam.cy])
        self.hi = np.array([cam.width - 1, cam.height - 1])
        self.f_hat, self.c_hat = np.array([hat.fx, hat.fy]), np.array([hat.cx, hat.cy])
        self.B_u, self.B_v = pixel_basis(hat.cx, hat.fx, 3), pixel_basis(hat.cy, hat.fy, 3)
        k = np.arange(4)
        self.beyond = k[:, None] + k[None, :] > 3
        self.points = mod.phantom.points
        stack = device.stack
        self.items = [_BATCHED[type(f)](f) for f in stack.features]
        self.slices, self.dim = stack.slices, stack.dim
        self.patch_noise, n = {}, len(self.points)
        for item in self.items:
            name = item.f.params.marker if isinstance(item, _Moments) else None
            if name is not None and name not in self.patch_noise:
                V = len(mod.phantom.patches[name])
                self.patch_noise[name], n = slice(n, n + V), n + V
        self.noise_pairs = n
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
        why : callable(i) -> str
            Why run ``i`` (a lost one) is lost: the FeatureLost the one-by-one stack raises first, in words.
        """
        tick = _Tick(self, cTo, p, noise)
        parts = [item.measure(tick) for item in self.items]
        checks = [c for q in parts for c in q[2]]
        lost = ~np.logical_and.reduce([ok for ok, _ in checks]) if checks else np.zeros(len(cTo), bool)

        def why(i):
            return str(next(fail(i) for ok, fail in checks if not ok[i]))

        if len(parts) == 1:
            return parts[0][0], parts[0][1], lost, why
        s = np.concatenate([q[0] for q in parts], axis=1)
        L = np.concatenate([q[1] for q in parts], axis=1)
        return s, L, lost, why

    def error(self, s, s_star):
        """Stacked ``e`` of N runs, (N, dim): each feature's own error, as :meth:`FeatureStack.error`."""
        if len(self.items) == 1:
            return self.items[0].error(s, s_star)
        e = np.empty_like(s)
        for item, sl in zip(self.items, self.slices):
            e[:, sl] = item.error(s[:, sl], s_star[sl])
        return e

