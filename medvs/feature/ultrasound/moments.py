"""Section-moment features of a 2D ultrasound slice (Mebarki, Krupa & Chaumette 2010, T-RO 26(2)).

The image plane (z = 0 of the probe frame) cuts a closed organ, lesion or
inclusion; the features are functions of the moments ``m_ij = ∬ x^i y^j dx dy``
(i + j ≤ 3, metres) of the cross-section, in the probe frame (x lateral,
y axial, z elevation).

Interaction of a moment, for the probe twist ``(v, ω)`` in the probe frame and
a static tissue: the in-plane terms are those of a planar rigid motion,
``m_vx = −i m_{i−1,j}``, ``m_vy = −j m_{i,j−1}``,
``m_ωz = i m_{i−1,j+1} − j m_{i+1,j−1}``; the out-of-plane terms are contour
integrals along the section's boundary C, with the outward surface normal n
there and ``K = −n_z / sqrt(n_x² + n_y²)``:
``m_vz = ∮ x^i y^j K dl``, ``m_ωx = ∮ x^i y^(j+1) K dl``,
``m_ωy = −∮ x^(i+1) y^j K dl``. (A boundary point moves in the plane, along
its in-plane outward normal, at ``K u_z`` for the tissue velocity
``u_z = −v_z − ω_x y + ω_y x`` across the plane.) A feature's ``L`` is the
chain rule ``(∂s/∂m) L_m``. For a sphere of radius R centred at (xc, yc, zc)
in the probe frame this gives ``a = π(R² − zc²)`` and
``L_a = [0, 0, 2π zc, 2π zc yc, −2π zc xc, 0]`` with the printed signs (the
area grows as the probe moves towards the centre), and nothing out of plane at
the equatorial section zc = 0: tests/test_us_moments.py checks both, and every
L against finite differences of the simulator's sections.

With ``normals: mesh`` the normals come from the mesh: the section of
:func:`~medvs.sections.cut.plane_sections` gives, for every contour edge, the outward normal of the
mesh face it lies in, so K is constant along each edge and the contour
integrals are exact (per-edge Gauss–Legendre): ``L`` is then the exact
derivative of the polygonal section the simulator itself produces. That is
truth a controller would not have on real tissue (also with ``source: image``,
whose region and contour come from the image).

With ``normals: estimated`` the feature estimates K along the contour online,
as the paper does, from the successive slices it measures and the probe's
motion between them (:class:`NormalEstimator`): each contour point, indexed by
its polar angle around the section's centroid, traces a curve on the surface
across the slices, and the out-of-plane slope K of that curve is fitted by
least squares over a window of past slices. Only the relative probe poses
between slices are used, ``c_k T c_j = cTo_k (cTo_j)⁻¹``: for a static tissue
these are the robot's own odometry (the effector increments through the known
hand–probe mount), so the estimate uses nothing the robot would not know; with
tissue motion (breathing) they would not be, and the estimate would be biased.
Before the probe has moved out of plane by about ``prior_weight``, K falls back
on the prior ``prior_K`` (0: normals in the image plane); afterwards the prior
is the previous estimate, so that K is held when the motion stops.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...geometry.polygon import binomial_basis
from ...modality.ultrasound.frame import UsFrame
from ...registry import register
from ...scenario.base import PositiveFloat
from ...sections.moments import central_moments, centroid, orientation, section_moments, signed_area, unit_moment
from ..base import Feature, MarkerParams, wrap_angle

__all__ = [
    "contour_integrals", "section_moment_interaction", "NormalEstimator",
    "UsCentroidFeature", "UsOrientationFeature", "UsAreaFeature", "UsInvariantsFeature",
    "UsMomentsFeature",
]

#: Highest order of the moments the features use.
ORDER = 3
#: Gauss–Legendre nodes and weights on [0, 1]: exact for polynomials of degree ≤ 5 along an edge.
_GL_T = 0.5 + 0.5 * np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GL_W = np.array([5.0, 8.0, 5.0]) / 18.0
#: Length (chain points) of the moving average that smooths an image contour.
SMOOTH_PX = 9
#: K is clipped to this magnitude where the surface is (nearly) tangent to the plane.
K_MAX = 1e3


def contour_integrals(xy, normals, order=ORDER + 1):
    """``c[p, q] = ∮ x^p y^q K dl`` along a closed polygon, K constant on each edge.

    Parameters
    ----------
    xy : ndarray, shape (n, 2)
        Vertices (m); edge k runs from vertex k to vertex k + 1 (cyclically).
        The orientation does not matter (dl is a length).
    normals : ndarray, shape (n, 3)
        Outward surface normal along edge k (probe frame).
    order : int
        Highest total order p + q.

    Returns
    -------
    ndarray, shape (order + 1, order + 1)
        Zero for p + q > order.

    Examples
    --------
    Sphere of radius 1 centred at z = 0.6 above the plane: the section is the
    circle of radius 0.8, where ``K = 0.6 / 0.8``; ``∮ K dl = 2π · 0.6``.

    >>> th = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    >>> xy = 0.8 * np.column_stack([np.cos(th), np.sin(th)])
    >>> n = np.column_stack([xy, np.full(len(th), -0.6)])
    >>> round(float(contour_integrals(xy, n)[0, 0]) / (2 * np.pi), 5)
    0.6
    """
    xy = np.asarray(xy, float)
    normals = np.asarray(normals, float)
    d = np.roll(xy, -1, axis=0) - xy
    length = np.hypot(d[:, 0], d[:, 1])
    nxy = np.hypot(normals[:, 0], normals[:, 1])
    K = np.clip(-normals[:, 2] / np.maximum(nxy, 1e-300), -K_MAX, K_MAX)
    X = xy[:, :1] + _GL_T * d[:, :1]                 # (n, 3) quadrature points
    Y = xy[:, 1:] + _GL_T * d[:, 1:]
    W = (K * length)[:, None] * _GL_W                # (n, 3)
    pw = np.arange(order + 1)[:, None, None]
    c = np.einsum("pnk,qnk,nk->pq", X ** pw, Y ** pw, W)
    n = np.arange(order + 1)
    c[n[:, None] + n[None, :] > order] = 0.0
    return c


def section_moment_interaction(m, c):
    """Interaction rows of the section moments, shape (k + 1, k + 1, 6).

    Parameters
    ----------
    m : ndarray, shape (k + 1, k + 1)
        Moments up to order k.
    c : ndarray, shape (k + 2, k + 2)
        Contour integrals ``∮ x^p y^q K dl`` up to order k + 1.

    Returns
    -------
    ndarray
        ``L[i, j]`` is the row of ``m_ij`` (zero for i + j > k).

    Examples
    --------
    A region of area 2 centred on (0.5, 0), no out-of-plane term: ``ṁ10 = −m00 vx + m01 ωz``.

    >>> m = np.zeros((2, 2)); m[0, 0], m[1, 0] = 2.0, 1.0
    >>> section_moment_interaction(m, np.zeros((3, 3)))[1, 0] + 0.0
    array([-2.,  0.,  0.,  0.,  0.,  0.])
    """
    k = m.shape[0] - 1
    M = np.zeros((k + 3, k + 3))
    M[1:k + 2, 1:k + 2] = m          # M[p + 1, q + 1] = m[p, q]; zero for negative orders
    L = np.zeros((k + 1, k + 1, 6))
    for i in range(k + 1):
        for j in range(k + 1 - i):
            L[i, j] = (-i * M[i, j + 1], -j * M[i + 1, j], c[i, j], c[i, j + 1], -c[i + 1, j],
                       i * M[i, j + 2] - j * M[i + 2, j])
    return L


# -- features of the moments and their gradients ∂s/∂m, shape (dim, k + 1, k + 1) ------

def _sqrt_area(m):
    r = np.sqrt(m[0, 0])
    return np.array([r]), (unit_moment(0, 0, ORDER) / (2 * r))[None]


def _invariants(m):
    """φ1 (second order, elongation) and φ2 (third order, asymmetry); see :class:`UsInvariantsFeature`."""
    a = m[0, 0]
    mu, G = central_moments(m)
    Q, P, S = mu[2, 0] - mu[0, 2], 2 * mu[1, 1], mu[2, 0] + mu[0, 2]
    dQ, dP, dS = G[2, 0] - G[0, 2], 2 * G[1, 1], G[2, 0] + G[0, 2]
    phi1 = (Q * Q + P * P) / (S * S)
    g1 = 2 * (Q * dQ + P * dP) / (S * S) - 2 * phi1 / S * dS
    U, W = mu[3, 0] - 3 * mu[1, 2], 3 * mu[2, 1] - mu[0, 3]
    dU, dW = G[3, 0] - 3 * G[1, 2], 3 * G[2, 1] - G[0, 3]
    phi2 = (U * U + W * W) / a ** 5
    g2 = 2 * (U * dU + W * dW) / a ** 5 - 5 * phi2 / a * unit_moment(0, 0, ORDER)
    return np.array([phi1, phi2]), np.stack([g1, g2])


# -- online estimation of the normals (Mebarki 2010) --------------------------------------

#: Polar-angle bins along the contour where the normal estimator tracks the surface.
BINS = 90


def _polar_resample(xy, g, angles):
    """Points of a closed contour at the given polar angles around ``g`` (piecewise linear, (len(angles), 2)).

    The contour is taken star-shaped around ``g`` (every ray from ``g`` crosses it
    once), which is what indexing its points by polar angle assumes.
    """
    d = xy - g
    th = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
    o = np.argsort(th)
    return np.column_stack([np.interp(angles, th[o], xy[o, i], period=2 * np.pi) for i in range(2)])


class NormalEstimator:
    """Online least-squares estimate of ``K = −n_z / |n_xy|`` along a section contour.

    Each contour point is indexed by its polar angle around the section's
    centroid (:data:`BINS` angles). Across successive slices, the points of one
    angle trace a curve on the surface; expressed in the current probe frame, a
    past point lies at ``δ = (δx, δy, δz)`` from the current one, and, with ν the
    contour's in-plane outward normal there, the surface through the current
    point gives ``ν·δxy = K δz + q δz²`` (its tangent plane, and the curvature
    of the curve across the slices, which would otherwise bias K by about
    half the curvature times the elevation spread). K and q are fitted per
    angle by weighted least squares over the last ``window`` slices (weights
    ``forgetting^age``), with a ridge that pulls K towards the previous
    estimate (the prior ``prior_K`` at first) with the weight of an elevation
    spread ``prior_weight``: without out-of-plane motion, δz = 0 and K keeps its
    prior; with a spread ≫ ``prior_weight`` the slices decide.

    Parameters
    ----------
    window : int
        Slices kept (the current one included).
    forgetting : float
        Weight ratio between a slice and the next, in (0, 1].
    prior_K : float
        K before any out-of-plane motion (0: the surface crosses the plane at right angles).
    prior_weight : float
        Elevation spread (m) at which the data and the prior weigh the same.

    Examples
    --------
    A cone ``r = a + b z`` (K = b everywhere), the probe stepping along its axis:

    >>> from medvs.geometry import T_from_pose
    >>> est = NormalEstimator(window=5, forgetting=1.0, prior_K=0.0, prior_weight=1e-4)
    >>> th = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    >>> for z in np.arange(0.0, 0.004, 0.001):
    ...     cTo = T_from_pose([0, 0, -z], [0, 0, 0])        # the plane at z in the cone's frame
    ...     xy = (0.01 + 0.5 * z) * np.column_stack([np.cos(th), np.sin(th)])
    ...     n = est.normals(xy, np.zeros(2), cTo, record=True)
    >>> K = -n[:, 2] / np.hypot(n[:, 0], n[:, 1])
    >>> bool(np.allclose(K, 0.5, atol=0.01))
    True
    """

    def __init__(self, window, forgetting, prior_K, prior_weight):
        self.window, self.forgetting = window, forgetting
        self.prior_weight = prior_weight
        self.angles = np.arange(BINS) * (2 * np.pi / BINS)
        self.K = np.full(BINS, float(prior_K))
        self.past = []          # per past slice: its points at self.angles, phantom frame, (BINS, 3)

    def normals(self, xy, g, cTo, record):
        """Outward unit normals (n, 3), probe frame, of the edges of a contour, from the estimated K.

        Parameters
        ----------
        xy : ndarray, shape (n, 2)
            The contour (m), either orientation; edge k from vertex k to k + 1.
        g : ndarray, shape (2,)
            The section's centroid (m), the origin of the polar angles.
        cTo : ndarray, shape (4, 4)
            Phantom pose in the probe frame. Only its ratios between slices
            enter (the probe's motion), never the pose itself.
        record : bool
            Take this slice as the next one of the sequence: add it to the
            window and update K. False for a slice off the sequence (the
            desired one): K is used as it stands.
        """
        p = _polar_resample(xy, g, self.angles)      # counter-clockwise, whatever the orientation of xy
        if record:
            self._update(p, cTo)
        d = (np.roll(xy, -1, axis=0) - xy) * np.sign(signed_area(xy))     # counter-clockwise edges
        c = 0.5 * (xy + np.roll(xy, -1, axis=0)) - g
        K = np.interp(np.mod(np.arctan2(c[:, 1], c[:, 0]), 2 * np.pi), self.angles, self.K, period=2 * np.pi)
        out = np.column_stack([d[:, 1], -d[:, 0]]) / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]
        return np.column_stack([out, -K]) / np.sqrt(1.0 + K * K)[:, None]

    def _update(self, p, cTo):
        oTc = np.linalg.inv(cTo)
        self.past = (self.past + [p @ oTc[:3, :2].T + oTc[:3, 3]])[-self.window:]
        if len(self.past) < 2:
            return
        t = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)          # counter-clockwise tangent
        nu = np.column_stack([t[:, 1], -t[:, 0]]) / np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-300)[:, None]
        P = np.stack(self.past[:-1])                                # (W, BINS, 3), phantom frame
        Q = P @ cTo[:3, :3].T + cTo[:3, 3]                          # the same points, current probe frame
        z = Q[..., 2]
        r = np.einsum("wbk,bk->wb", Q[..., :2] - p, nu)
        w = self.forgetting ** np.arange(len(P), 0, -1.0)[:, None]
        rho2 = self.prior_weight ** 2
        # Normal equations of min Σ w (r − K z − q z²)² + ρ² (K − K_prev)² + ρ⁴ q², per angle.
        a11 = (w * z * z).sum(0) + rho2
        a12 = (w * z ** 3).sum(0)
        a22 = (w * z ** 4).sum(0) + rho2 * rho2
        b1 = (w * z * r).sum(0) + rho2 * self.K
        b2 = (w * z * z * r).sum(0)
        self.K = np.clip((b1 * a22 - b2 * a12) / (a11 * a22 - a12 * a12), -K_MAX, K_MAX)


# -- measuring the section ------------------------------------------------------------

class UsSectionParams(MarkerParams):
    """What every section-moment feature has: the mesh it measures, where its section and its normals come from."""

    marker: str = Field(description="the mesh whose cross-section is measured (its 'name' in the phantom's "
                                    "'meshes')")
    source: Literal["ideal", "image"] = Field(
        "ideal", description="'ideal': the exact section polygons of the frame (the whole cut, also beyond "
                             "the field of view); 'image': the pixels of the mesh's label in the label map, "
                             "each weighted by the fraction of its area the section covers (lost when they "
                             "touch the image border; a mesh inside it, e.g. a lesion in an organ, is a hole "
                             "there), and their contour (cv2.findContours)")
    normals: Literal["mesh", "estimated"] = Field(
        "mesh", description="the surface normals along the contour, for the out-of-plane terms of L: "
                            "'mesh': the mesh's (truth); 'estimated': fitted online from the successive "
                            "slices and the probe's motion between them (Mebarki 2010; one contour, "
                            "star-shaped around its centroid)")
    window: int = Field(10, ge=2, le=1000, description="normals: estimated: slices in the least-squares "
                                                       "window, the current one included")
    forgetting: float = Field(1.0, gt=0.0, le=1.0, description="normals: estimated: weight ratio between a "
                                                               "slice and the next one in the window")
    prior_K: float = Field(0.0, ge=-K_MAX, le=K_MAX, description="normals: estimated: the slope "
                           "K = −n_z/|n_xy| assumed before any out-of-plane motion (0: normals in the "
                           "image plane, which leaves the out-of-plane columns of L zero)")
    prior_weight: PositiveFloat = Field(5e-4, le=0.1, description="normals: estimated: elevation spread of "
                                        "the window (m, `prior_weight_mm` allowed) at which the slices "
                                        "and the prior weigh the same")


def _smooth_chain(p, hole):
    """A pixel chain of cv2.findContours made a boundary polygon (pixels, (n, 2)).

    The chain joins the centres of the region's boundary pixels: its staircase is
    ≈ 5 % longer than the boundary, and it runs half a pixel inside the region
    (outside the loop of an outer contour, inside the loop of a hole). A circular
    moving average over :data:`SMOOTH_PX` chain points removes the staircase, and
    the points are pushed out by half a pixel along the local normal; the contour
    integrals then agree with the exact section's to ~0.2 % at 0.2 mm pixels.
    """
    w = min(SMOOTH_PX, len(p))
    k = np.ones(w) / w
    ext = np.concatenate([p[-w:], p, p[:w]])
    q = np.column_stack([np.convolve(ext[:, i], k, "same")[w:-w] for i in range(2)])
    t = np.roll(q, -1, axis=0) - np.roll(q, 1, axis=0)
    area = 0.5 * (np.dot(q[:, 0], np.roll(q[:, 1], -1)) - np.dot(np.roll(q[:, 0], -1), q[:, 1]))
    out = np.column_stack([t[:, 1], -t[:, 0]]) / np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-12)[:, None]
    return q + (-0.5 if hole else 0.5) * np.sign(area) * out    # sign(area) · out: out of the loop


def _image_region(frame, label, what):
    """Moments (metres) of the region labelled ``label``, each pixel weighted by its covered fraction,
    and the region's contours (metres, outer ones counter-clockwise) from its label-map pixels.

    The moments of the pixels whose centre is labelled change by steps of a pixel
    as the boundary crosses pixel centres (at 0.2 mm pixels, ~1e-3 rad on the
    orientation of a 20 mm lesion): the loop cannot regulate them below that,
    and dithers until the pixels match those of the desired pose. The covered
    fractions (the partial-area label map) vary continuously with the pose.
    """
    import cv2

    mask = (frame.image("labels") == label).astype(np.uint8)
    if not mask.any():
        raise FeatureLost(what, "not in the image")
    if mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
        raise FeatureLost(what, "partly outside the image")
    mo = cv2.moments(frame.image("coverage")[label - 1])
    M = np.zeros((ORDER + 1, ORDER + 1))
    for (p, q) in [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)]:
        M[p, q] = mo[f"m{p}{q}"]
    # cv2 sums pixel centres; integrate each pixel as a uniformly weighted unit square instead.
    M[2, 0] += M[0, 0] / 12
    M[0, 2] += M[0, 0] / 12
    M[3, 0] += M[1, 0] / 4
    M[0, 3] += M[0, 1] / 4
    M[2, 1] += M[0, 1] / 12
    M[1, 2] += M[1, 0] / 12
    ps = frame.pixel_size
    Bx = binomial_basis(-frame.cu, ORDER) * ps ** np.arange(ORDER + 1)[:, None]
    By = np.diag(ps ** np.arange(ORDER + 1))
    m = ps * ps * (Bx @ M @ By.T)
    n = np.arange(ORDER + 1)
    m[n[:, None] + n[None, :] > ORDER] = 0.0
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    loops = [frame.to_metric(_smooth_chain(cnt[:, 0, :].astype(float), hole=parent >= 0))
             for cnt, (_next, _prev, _child, parent) in zip(contours, hierarchy[0]) if len(cnt) >= 3]
    return m, loops


def _mesh_normals(sections, loops):
    """Per edge of each loop, the normal of the ideal section edge whose midpoint is the closest."""
    from scipy.spatial import cKDTree

    mids = cKDTree(np.concatenate([0.5 * (s.xy + np.roll(s.xy, -1, axis=0)) for s in sections]))
    normals = np.concatenate([s.normals for s in sections])
    return [normals[mids.query(0.5 * (xy + np.roll(xy, -1, axis=0)))[1]] for xy in loops]


class _UsMomentFeature(Feature):
    """Base of the section-moment features: the section's moments, contour integrals and chain rule.

    Subclasses set ``Params``, ``dim``, ``suffixes`` and ``_features(m)``
    returning ``(s, ∂s/∂m)``, ``∂s/∂m`` of shape (dim, 4, 4).
    """

    frame_type = UsFrame
    suffixes: tuple = ()

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        names = [m.name for m in phantom.spec.meshes]
        self._check_names([params.marker], names, "mesh", field="marker")
        self.label = names.index(params.marker) + 1      # its value in the label map
        self.what = f"mesh {params.marker}"
        self.labels = [f"{params.marker}_{c}" for c in self.suffixes]
        p = params
        self.estimator = NormalEstimator(p.window, p.forgetting, p.prior_K, p.prior_weight) \
            if p.normals == "estimated" else None
        self._star, self._t_last = None, -np.inf

    def set_desired(self, frame):
        """Remember the desired frame: it is not one of the sequence the normal estimator follows."""
        self._star = frame

    def _section(self, frame):
        """``(m, c)``: moments up to order 3 and contour integrals up to order 4.

        The section (moments and contour loops) is shared per frame; with
        estimated normals, each measured frame later than the last one (in
        time order, the desired frame excepted) updates the estimate.
        """
        key = ("us_moments", self.params.marker, self.params.source)
        if key not in frame.cache:
            sections = frame.sections.get(self.params.marker)
            if not sections:
                raise FeatureLost(self.what, "not cut by the image plane")
            if self.params.source == "ideal":
                m, loops = section_moments(sections), [s.xy for s in sections]
            else:
                m, loops = _image_region(frame, self.label, self.what)
            if m[0, 0] <= 0:
                raise FeatureLost(self.what, "empty section")
            frame.cache[key] = (m, loops, sections, {})
        m, loops, sections, shared = frame.cache[key]
        if self.estimator is None:
            # The mesh normals of the contour, computed once for the features of this section.
            if "normals" not in shared:
                shared["normals"] = [s.normals for s in sections] if self.params.source == "ideal" \
                    else _mesh_normals(sections, loops)
            normals = shared["normals"]
        else:
            if len(loops) != 1:
                raise FeatureLost(self.what, f"{len(loops)} contours: estimated normals follow one")
            record = frame is not self._star and frame.t > self._t_last
            if record:
                self._t_last = frame.t
            normals = [self.estimator.normals(loops[0], m[[1, 0], [0, 1]] / m[0, 0], frame.cTo, record)]
        return m, sum(contour_integrals(xy, n) for xy, n in zip(loops, normals))

    def _features(self, m):
        raise NotImplementedError

    def measure(self, frame):
        m, c = self._section(frame)
        s, G = self._features(m)
        return s, (G, m, c)

    def interaction(self, data):
        G, m, c = data
        Lm = section_moment_interaction(m, c)
        return G.reshape(len(G), -1) @ Lm.reshape(-1, 6)


class UsCentroidParams(UsSectionParams):
    type: Literal["us_centroid"] = "us_centroid"


class UsOrientationParams(UsSectionParams):
    type: Literal["us_orientation"] = "us_orientation"


class UsAreaParams(UsSectionParams):
    type: Literal["us_area"] = "us_area"


class UsInvariantsParams(UsSectionParams):
    type: Literal["us_invariants"] = "us_invariants"


class UsMomentsParams(UsSectionParams):
    type: Literal["us_moments"] = "us_moments"


@register("feature", "us_centroid")
class UsCentroidFeature(_UsMomentFeature):
    """Centroid ``(xg, yg) = (m10, m01)/m00`` (m) of a mesh's cross-section in the probe frame."""

    Params = UsCentroidParams
    dim = 2
    suffixes = ("xg", "yg")
    units = ("m", "m")

    def _features(self, m):
        return centroid(m)


@register("feature", "us_orientation")
class UsOrientationFeature(_UsMomentFeature):
    """Orientation ``α = ½ atan2(2μ11, μ20 − μ02)`` (rad) of a cross-section's principal axis.

    Modulo π, in (−π/2, π/2], error wrapped to that interval. With y (depth)
    pointing down the image, α grows clockwise on screen, and a probe rotation
    about its elevation axis gives ``∂α/∂ωz = −1``.
    """

    Params = UsOrientationParams
    dim = 1
    angular = (0,)
    suffixes = ("alpha",)
    units = ("rad",)

    def _features(self, m):
        return orientation(m, self.what)

    def error(self, s, s_star):
        return wrap_angle(2 * (s - s_star)) / 2


@register("feature", "us_area")
class UsAreaFeature(_UsMomentFeature):
    """Square root of the area, ``√m00`` (m), of a mesh's cross-section."""

    Params = UsAreaParams
    dim = 1
    suffixes = ("sqrt_a",)
    units = ("m",)

    def _features(self, m):
        return _sqrt_area(m)


@register("feature", "us_invariants")
class UsInvariantsFeature(_UsMomentFeature):
    """Two moment invariants (no unit) of a cross-section, for the out-of-plane motion.

    Both are invariant to in-plane translation, rotation and scale, so that
    in-plane motions leave them alone and they carry the out-of-plane motion
    (their ``vx, vy, ωz`` columns are zero):

    - ``φ1 = ((μ20 − μ02)² + 4 μ11²) / (μ20 + μ02)²``, the elongation of the
      section (0 for a disc, → 1 for a segment): Hu's second invariant over the
      square of his first;
    - ``φ2 = ((μ30 − 3μ12)² + (3μ21 − μ03)²) / m00⁵``, Hu's third invariant in
      the normalised central moments ``η_pq = μ_pq / m00^(1 + (p+q)/2)``; it
      measures the asymmetry of the section (0 for any centrally symmetric one).

    The paper uses two invariants of this family (invariant to translation,
    rotation and scale, built from normalised central moments); which two it
    picks could not be checked against the paper here, so these are this
    simulator's choice. Every planar section of an ellipsoid is an ellipse, for
    which φ2 ≡ 0: an ellipsoid leaves only 5 independent features. An egg of
    revolution is not enough either (its sections leave the rotation about its
    axis unobservable, to the mesh's faceting: cond(L) of 1e7 to 4e17 at poses
    on the ``gel_box`` egg); full 6-DOF guidance needs an object
    with no symmetry plane or axis, such as the lesion of the ``lesion_gel``
    phantom (scenarios/us_lesion_positioning.yaml).
    """

    Params = UsInvariantsParams
    dim = 2
    suffixes = ("phi1", "phi2")
    units = ("", "")

    def _features(self, m):
        return _invariants(m)


@register("feature", "us_moments")
class UsMomentsFeature(_UsMomentFeature):
    """The six section-moment features of Mebarki 2010: ``xg, yg, α, √a, φ1, φ2``.

    The same quantities as ``us_centroid``, ``us_orientation``, ``us_area`` and
    ``us_invariants`` (see those), in one entry.
    """

    Params = UsMomentsParams
    dim = 6
    angular = (2,)
    suffixes = ("xg", "yg", "alpha", "sqrt_a", "phi1", "phi2")
    units = ("m", "m", "rad", "m", "", "")

    def _features(self, m):
        parts = [centroid(m), orientation(m, self.what), _sqrt_area(m), _invariants(m)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def error(self, s, s_star):
        e = s - s_star
        e[2] = wrap_angle(2 * e[2]) / 2
        return e
