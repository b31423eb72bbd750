"""Image-moment features of a planar patch (Chaumette 2004, T-RO 20(4); Tahri & Chaumette 2005).

Every feature is a function of the six moments ``m00, m10, m01, m20, m11, m02``
of the patch in normalised coordinates; its interaction matrix is the chain
rule ``L = (∂s/∂m) L_m`` on the rows of :func:`moment_interaction`.
"""
from __future__ import annotations

import functools

from typing import Literal, Optional

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...geometry.polygon import binomial_basis, newell_normal
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ...scenario.base import PositiveFloat
from ...sections.moments import centroid, orientation, unit_moment
from ..base import Feature, MarkerParams, wrap_angle
from .line import plane_in_camera
from .pose_source import GeometrySource, geometry_field, geometry_pose

__all__ = [
    "normalized_moments", "moment_interaction", "MomentAreaFeature", "MomentCentroidFeature",
    "MomentOrientationFeature", "MomentNormalizedFeature",
]

#: The moments (i, j) the features are built from: the rows of their interaction (:func:`interaction_tensors`).
ORDERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))
#: why a patch is lost (the batched engine says it in the same words)
LOST = "outside the image, behind the camera or not detected"


def normalized_moments(m_px, camera):
    """Moments in normalised coordinates from moments in pixels.

    With ``x = (u − cx)/fx`` and ``y = (v − cy)/fy``,
    ``m_ij = Σ_k Σ_l C(i,k) C(j,l) (−cx)^(i−k) (−cy)^(j−l) M_kl / (fx^(i+1) fy^(j+1))``
    (binomial expansion and the area Jacobian ``dx dy = du dv / (fx fy)``).
    Distortion is not undone: the result is exact for an undistorted camera.

    Parameters
    ----------
    m_px : ndarray, shape (k + 1, k + 1)
        Spatial moments ``M[p, q] = ∬ u^p v^q du dv`` (px^(p+q+2)), zero for p + q > k.
    camera : CameraModel
        Intrinsics used for the conversion (the estimated ones in a feature).

    Returns
    -------
    ndarray, shape (k + 1, k + 1)
        ``m[i, j] = ∬ x^i y^j dx dy`` (no unit), zero for i + j > k.

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> from medvs.geometry.polygon import polygon_moments
    >>> cam = CameraModel(100, 100, 50, 50, 100, 100)
    >>> m = normalized_moments(polygon_moments([[50, 50], [150, 50], [150, 150], [50, 150]]), cam)
    >>> np.round([m[0, 0], m[1, 0], m[0, 1], m[1, 1]], 12)    # the unit square [0, 1]²
    array([1.  , 0.5 , 0.5 , 0.25])
    """
    k = m_px.shape[0] - 1
    n = np.arange(k + 1)
    m = pixel_basis(camera.cx, camera.fx, k) @ m_px @ pixel_basis(camera.cy, camera.fy, k).T
    m[n[:, None] + n[None, :] > k] = 0.0  # truncated products beyond the known order
    return m


@functools.lru_cache(maxsize=64)
def pixel_basis(c, f, k):
    """``B[i, p] = C(i, p) (−c)^(i−p) / f^(i+1)``: x^i = Σ_p B[i, p] u^p, times the 1/f of the area.

    Cached: a run uses one camera model, and this is called every frame.

    Examples
    --------
    >>> pixel_basis(50.0, 100.0, 1).tolist()   # x = (u − 50)/100, and the 1/100 of dx
    [[0.01, 0.0], [-0.005, 0.0001]]
    """
    B = binomial_basis(-c, k)
    B /= f ** (np.arange(k + 1)[:, None] + 1.0)
    B.flags.writeable = False
    return B


def moment_interaction(m, i, j, A, B, C):
    """Interaction rows of the moments ``m_ij`` of a planar region (Chaumette 2004).

    The region lies on the plane ``1/Z = A x + B y + C`` in the camera frame.

    Parameters
    ----------
    m : ndarray, shape (k + 1, k + 1)
        Moments in normalised coordinates, with ``i + j + 1 ≤ k``.
    i, j : int or array of int, shape (r,)
        Orders of the moment(s).
    A, B, C : float
        Plane coefficients (1/m).

    Returns
    -------
    ndarray, shape (6,) or (r, 6)
        ``ṁ_ij = L v`` for the camera twist ``(v, ω)`` in the camera frame.

    Examples
    --------
    >>> m = np.zeros((4, 4)); m[0, 0] = 0.01       # a region centred on the optical axis
    >>> moment_interaction(m, 0, 0, 0.0, 0.0, 1 / 0.5)   # area grows as the camera approaches
    array([ 0.  ,  0.  ,  0.04,  0.  , -0.  ,  0.  ])
    """
    i, j = np.asarray(i), np.asarray(j)
    if np.max(i + j) + 1 > m.shape[0] - 1:
        raise ValueError(f"m_{i}{j} needs moments up to order {np.max(i + j) + 1}")
    # Zero-padded so that negative orders (which come with a zero factor) read 0.
    M = np.zeros((m.shape[0] + 1, m.shape[1] + 1))
    M[1:, 1:] = m

    def mm(p, q):
        return M[p + 1, q + 1]

    k3 = i + j + 3
    mij = mm(i, j)
    return np.stack([
        -i * (A * mij + B * mm(i - 1, j + 1) + C * mm(i - 1, j)) - A * mij,
        -j * (A * mm(i + 1, j - 1) + B * mij + C * mm(i, j - 1)) - B * mij,
        k3 * (A * mm(i + 1, j) + B * mm(i, j + 1) + C * mij) - C * mij,
        k3 * mm(i, j + 1) + j * mm(i, j - 1),
        -k3 * mm(i + 1, j) - i * mm(i - 1, j),
        i * mm(i - 1, j + 1) - j * mm(i + 1, j - 1),
    ], axis=-1)


_ROWS, _COLS = (np.array(c) for c in zip(*ORDERS))


@functools.lru_cache(maxsize=8)
def interaction_tensors(orders, k):
    """``(T0, TA, TB, TC)`` with ``L = (T0 + A TA + B TB + C TC) @ m.ravel()`` for ``orders``.

    The rows of :func:`moment_interaction` are linear in the moments and affine
    in the plane (A, B, C); evaluating that formula on unit moments once gives
    the tensors, shape (len(orders), 6, (k+1)²), so a frame costs one product.

    Examples
    --------
    >>> T0, TA, TB, TC = interaction_tensors(ORDERS, 3)
    >>> T0.shape
    (6, 6, 16)
    """
    i, j = (np.array(c) for c in zip(*orders))
    basis = np.eye((k + 1) ** 2).reshape(-1, k + 1, k + 1)
    planes = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
    T = [np.stack([moment_interaction(b, i, j, *pl) for b in basis], axis=-1) for pl in planes]
    return T[0], T[1] - T[0], T[2] - T[0], T[3] - T[0]


# -- features of the moments and their gradients ∂s/∂m, shape (dim, k + 1, k + 1) ---------

def _area(m):
    return np.array([m[0, 0]]), unit_moment(0, 0, m.shape[0] - 1)[None]


# -- the features ------------------------------------------------------------------

class PatchParams(MarkerParams):
    """What every patch-moment feature has: its patch, and where the patch's plane comes from."""

    marker: str = Field(description="the patch marker of the phantom")
    plane: GeometrySource = geometry_field("plane 1/Z = Ax + By + C of the patch")


class MomentAreaParams(PatchParams):
    type: Literal["moment_area"] = "moment_area"


class MomentCentroidParams(PatchParams):
    type: Literal["moment_centroid"] = "moment_centroid"


class MomentOrientationParams(PatchParams):
    type: Literal["moment_orientation"] = "moment_orientation"


class MomentNormalizedParams(PatchParams):
    type: Literal["moment_normalized"] = "moment_normalized"
    desired_depth: Optional[PositiveFloat] = Field(
        None, description="Z* (m); default: depth of the patch plane along the ray of its "
                          "image centroid, at the desired pose")
    desired_area: Optional[PositiveFloat] = Field(
        None, description="a*, patch area in normalised image units (m00); default: measured "
                          "at the desired pose")


class _MomentFeature(Feature):
    """Base of the patch-moment features: moments, plane and chain rule.

    Subclasses set ``Params``, ``dim``, ``suffixes`` and ``_features(m)``
    returning ``(s, ∂s/∂m)`` with ``∂s/∂m`` of shape (dim, k + 1, k + 1), nought but on :data:`ORDERS`.

    Where the image-mode moments fail (``device.extraction: robust``, docs/devices.md
    "Image processing under the tip light"): a highlight inside the patch costs
    nothing (the hole is filled; naive thresholding loses its area); a highlight's
    glow over the patch's edge whitens it as pale as the tissue around, and that
    part is lost: the wet stomach_wall lesion under the coaxial light keeps 64–70 %
    of its area and its centroid moves 5–8 px away from the highlight; a patch a few
    DN above black loses its noisy edge (planar_4dots' Q at 0.3 m: area −7 to −19 %).
    """

    frame_type = CameraFrame

    suffixes: tuple = ()

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names([params.marker], list(phantom.patches), "patch", field="marker")
        self.what = f"patch {params.marker}"
        V = phantom.patches[params.marker]
        self.normal = newell_normal(V)
        self.point = V.mean(axis=0)
        self.labels = [f"{params.marker}_{c}" for c in self.suffixes]
        self.cTo_star = None

    def set_desired(self, frame):
        """Keep the desired pose, for ``plane: desired``."""
        self.cTo_star = frame.cTo

    def _moments(self, frame):
        """Normalised moments and the plane ``(A, B, C)`` of ``1/Z = A x + B y + C`` (1/m)."""
        key = ("moments", self.params.marker, self.params.plane)
        if key not in frame.cache:  # shared by every moment feature of this patch
            m_px = frame.patch_moments_px[self.params.marker]
            if m_px is None:
                raise FeatureLost(self.what, LOST)
            m = normalized_moments(m_px, frame.camera)
            frame.cache[key] = m, self._plane(frame, m)
        return frame.cache[key]

    def _plane(self, frame, m):
        """``(A, B, C)`` of the patch's plane in the camera frame, from the pose ``params.plane`` names."""
        cTo = geometry_pose(self.params.plane, frame, self.cTo_star)
        n, d = plane_in_camera(cTo, self.normal, self.point, self.what)
        return n / d

    def _features(self, m):
        raise NotImplementedError

    def measure(self, frame):
        m, plane = self._moments(frame)
        s, G = self._features(m)
        return s, (G, m, plane)

    def interaction(self, data):
        G, m, plane = data
        T0, TA, TB, TC = interaction_tensors(ORDERS, m.shape[0] - 1)
        A, B, C = plane
        Lm = (T0 + A * TA + B * TB + C * TC) @ m.ravel()
        return G[:, _ROWS, _COLS] @ Lm


@register("feature", "moment_area")
class MomentAreaFeature(_MomentFeature):
    """Area ``a = m00`` of a patch in normalised image units (no unit)."""

    Params = MomentAreaParams
    dim = 1
    suffixes = ("a",)
    units = ("",)  # normalised image units

    def _features(self, m):
        return _area(m)


@register("feature", "moment_centroid")
class MomentCentroidFeature(_MomentFeature):
    """Centroid ``(xg, yg) = (m10, m01)/m00`` of a patch in normalised coordinates."""

    Params = MomentCentroidParams
    dim = 2
    suffixes = ("xg", "yg")
    units = ("", "")

    def _features(self, m):
        return centroid(m)


@register("feature", "moment_orientation")
class MomentOrientationFeature(_MomentFeature):
    """Orientation ``α = ½ atan2(2μ11, μ20 − μ02)`` (rad) of a patch's principal axis.

    α is defined modulo π (a principal axis has no direction): it lies in
    (−π/2, π/2] and the error is wrapped to that interval. With y pointing
    down, α grows clockwise on screen and ``∂α/∂ωz = −1`` for a patch
    parallel to the image.
    """

    Params = MomentOrientationParams
    dim = 1
    angular = (0,)
    suffixes = ("alpha",)
    units = ("rad",)

    def _features(self, m):
        return orientation(m, self.what)

    def error(self, s, s_star):
        return wrap_angle(2 * (s - s_star)) / 2


@register("feature", "moment_normalized")
class MomentNormalizedFeature(_MomentFeature):
    """Normalised area and centroid ``(xn, yn, an)`` (Tahri & Chaumette 2005), in m.

    ``an = Z* sqrt(a*/a)``, ``xn = an xg``, ``yn = an yg``. Only the product
    ``Z*² a*`` matters; by default both come from the desired frame
    (:meth:`set_desired`), so that ``an = Z*`` there. When the patch is parallel
    to the image at the desired pose, ``Z*² a*`` equals the patch's metric
    area and ``an`` is then the depth of the patch at *every* parallel pose:
    the translation block of ``L`` is ``−I₃`` (in general ``−(an/Z) I₃`` on
    parallel poses). ``desired_depth`` / ``desired_area`` override the values
    taken from the desired frame.
    """

    Params = MomentNormalizedParams
    dim = 3
    suffixes = ("xn", "yn", "an")
    units = ("m", "m", "m")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.Z_star, self.a_star = params.desired_depth, params.desired_area

    def set_desired(self, frame):
        """Fill Z* (m) and a* (normalised area) not given in the parameters from the desired frame."""
        super().set_desired(frame)
        m, (A, B, C) = self._moments(frame)
        if self.params.desired_area is None:
            self.a_star = m[0, 0]
        if self.params.desired_depth is None:
            (xg, yg), _ = centroid(m)
            self.Z_star = 1.0 / (A * xg + B * yg + C)

    def _features(self, m):
        if self.Z_star is None or self.a_star is None:
            raise RuntimeError("moment_normalized needs desired_depth and desired_area, "
                               "or set_desired() with the desired frame")
        (a,), ga = _area(m)
        c, gc = centroid(m)
        an = self.Z_star * np.sqrt(self.a_star / a)
        g_an = -an / (2 * a) * ga
        return np.append(an * c, an), np.concatenate([c[:, None, None] * g_an + an * gc, g_an])
