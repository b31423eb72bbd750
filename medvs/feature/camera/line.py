"""2D straight-line features ``s = (ρ, θ)`` in normalised coordinates."""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ...scenario.base import MAX_MARKERS
from ..base import Feature, MarkersParams
from .pose_source import GeometrySource, geometry_field, geometry_pose

__all__ = ["LineFeature", "line_interaction", "plane_in_camera"]

#: Planes closer than this to the optical centre (m) are degenerate: the image
#: of a line (or patch) in such a plane no longer depends on depth.
MIN_PLANE_DISTANCE = 1e-6
#: why a line or a plane is lost (the batched engine says it in the same words)
LOST = "outside the image or not detected"
DEGENERATE = "its plane passes through the optical centre (degenerate)"


def plane_in_camera(cTo, normal, point, what):
    """A plane of the phantom frame expressed in the camera frame as ``n·X = d``.

    Parameters
    ----------
    cTo : ndarray, shape (4, 4)
        Pose of the phantom frame in the camera frame.
    normal : array_like, shape (3,)
        Plane normal in the phantom frame (any length, any sign).
    point : array_like, shape (3,)
        A point of the plane in the phantom frame (m).
    what : str
        Name of the marker, for the FeatureLost message.

    Returns
    -------
    n : ndarray, shape (3,)
        Unit normal in the camera frame.
    d : float
        Signed distance of the plane to the optical centre (m), ``n·X = d``.

    Raises
    ------
    FeatureLost
        When ``|d|`` < :data:`MIN_PLANE_DISTANCE` (plane through the optical centre).

    Examples
    --------
    >>> from medvs.geometry import T_from_pose
    >>> n, d = plane_in_camera(T_from_pose([0, 0, 0.3], [np.pi, 0, 0]), [0, 0, 1], [0, 0, 0], "L1")
    >>> np.round(n, 12), round(d, 12)
    (array([ 0., -0., -1.]), -0.3)
    """
    R, t = cTo[:3, :3], cTo[:3, 3]
    n = R @ np.asarray(normal, float)
    n /= np.linalg.norm(n)
    d = float(n @ (R @ np.asarray(point, float) + t))
    if abs(d) < MIN_PLANE_DISTANCE:
        raise FeatureLost(what, DEGENERATE)
    return n, d


def line_interaction(rho, theta, A, B, C, D, out=None):
    """Interaction matrix of image lines ``x cosθ + y sinθ = ρ`` (Espiau, Chaumette, Rives 1992).

    The 3D line lies in the plane ``A X + B Y + C Z + D = 0`` (camera frame,
    D ≠ 0). Rows interleaved (ρ1, θ1, ρ2, θ2, ...).

    Parameters
    ----------
    rho, theta : ndarray, shape (n,)
        Line parameters (ρ normalised, θ in rad).
    A, B, C : ndarray, shape (n,)
        Plane normal in the camera frame (no unit when D is in m: the plane
        equation is homogeneous, only the ratios to D matter).
    D : ndarray, shape (n,)
        Plane offset (m), non-zero.
    out : ndarray, shape (2n, 6), optional
        Filled in place when given.

    Returns
    -------
    ndarray, shape (2n, 6)
        Relates ``(ρ̇, θ̇)`` to the camera twist ``(v, ω)`` in the camera frame.

    Examples
    --------
    >>> line_interaction(np.array([0.1]), np.array([0.0]), np.array([0.0]),
    ...                  np.array([0.0]), np.array([-1.0]), np.array([0.5]))
    array([[-2.  , -0.  ,  0.2 ,  0.  , -1.01,  0.  ],
           [ 0.  ,  0.  , -0.  , -0.1 , -0.  , -1.  ]])
    """
    n = len(rho)
    L = np.empty((2 * n, 6)) if out is None else out
    c, s = np.cos(theta), np.sin(theta)
    lr = (A * rho * c + B * rho * s + C) / D
    lt = (A * s - B * c) / D
    r2 = 1.0 + rho * rho
    Lr, Lt = L[0::2], L[1::2]
    Lr[:, 0] = lr * c
    Lr[:, 1] = lr * s
    Lr[:, 2] = -lr * rho
    Lr[:, 3] = r2 * s
    Lr[:, 4] = -r2 * c
    Lr[:, 5] = 0.0
    Lt[:, 0] = lt * c
    Lt[:, 1] = lt * s
    Lt[:, 2] = -lt * rho
    Lt[:, 3] = -rho * c
    Lt[:, 4] = -rho * s
    Lt[:, 5] = -1.0
    return L


class LineParams(MarkersParams):
    type: Literal["line"] = "line"
    markers: list[str] = Field(min_length=1, max_length=MAX_MARKERS,
                               description=f"line markers of the phantom, in order; at most {MAX_MARKERS}")
    plane: GeometrySource = geometry_field("plane of each line")


@register("feature", "line")
class LineFeature(Feature):
    """Image lines ``(ρ, θ)`` with ``x cosθ + y sinθ = ρ`` in normalised coordinates.

    ``s = (ρ1, θ1, ..., ρn, θn)``: ρ has no unit, θ is in rad (wrapped in the
    error). The normal ``(cosθ, sinθ)`` is the image direction start → end
    rotated by +90°, so θ follows the marker's orientation continuously over
    the whole circle and ρ is signed. ``L`` is :func:`line_interaction` with the
    plane of the marker (its ``normal`` through its points) from the true pose.
    """

    frame_type = CameraFrame

    Params = LineParams
    units = ("", "rad")  # ρ in normalised image coordinates, θ

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names(params.markers, list(phantom.lines), "line")
        self.dim = 2 * len(params.markers)
        self.angular = tuple(range(1, self.dim, 2))
        self.labels = [f"{n}_{c}" for n in params.markers for c in ("rho", "theta")]
        self.cTo_star = None

    def set_desired(self, frame):
        """Keep the desired pose, for ``plane: desired``."""
        self.cTo_star = frame.cTo

    def measure(self, frame):
        s = np.empty(self.dim)
        planes = np.empty((len(self.params.markers), 4))
        cTo = geometry_pose(self.params.plane, frame, self.cTo_star)
        for k, name in enumerate(self.params.markers):
            px = frame.lines_px[name]
            if px is None:
                raise FeatureLost(f"line {name}", LOST)
            p0, p1 = frame.camera.normalize(px)
            dx, dy = p1 - p0
            theta = np.arctan2(dx, -dy)  # normal (−dy, dx): direction rotated by +90°
            s[2 * k] = p0[0] * np.cos(theta) + p0[1] * np.sin(theta)
            s[2 * k + 1] = theta
            start, _end, normal = self.phantom.lines[name]
            n, d = plane_in_camera(cTo, normal, start, f"line {name}")
            planes[k] = (*n, -d)
        return s, (s[0::2], s[1::2], planes)

    def interaction(self, data):
        rho, theta, planes = data
        return line_interaction(rho, theta, *planes.T)
