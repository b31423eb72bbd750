"""A laser pointer rigidly mounted beside the endoscope camera (Xie et al. 2009, paper 004).

Geometry, in the camera frame (x right, y down, z along the optical axis): the
pointer sits at ``o = (σ d, 0, 0)``, a baseline ``d`` from the optical centre on
the side ``σ = ±1`` of x, and its beam leaves at the angle ``α`` from the
baseline, towards the optical axis, tilted ``τ`` out of the x–z plane (τ = 0: the
beam is coplanar with the optical axis, the paper's assumption):

    u = (−σ cos α, −sin α sin τ, sin α cos τ)

The spot ``P`` is the beam's first hit on the phantom (pybullet rays through the
shared scene). Seen from the camera at normalised ``x = X/Z``, the angle between
the optical axis and the line of sight is ``β = atan x`` (positive towards the
pointer: ``β = atan σx``). The triangle (camera centre, pointer, spot) gives the
paper's formula (6), which is the *range* ``|CP|``; the depth is its projection on
the axis:

    |CP| = d sin α / cos(α − β),    Z = |CP| cos β = d / (σ x + cot α)

The second form shows the image line the spot runs on: for τ = 0 every spot has
``y = 0`` whatever the surface, the epipolar line through the principal point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np
from pydantic import Field

from ...scenario.base import StrictModel

__all__ = ["LaserParams", "LaserBelief", "Laser", "LaserSpot", "draw_spot", "find_spot", "beam_line"]

#: Farthest the beam is followed (m): beyond, the spot is too faint to see.
MAX_RANGE = 2.0
#: Grey level from which a pixel counts as saturated by the laser (the flat-shaded phantom stays below).
SATURATED = 250
#: Half-width (px) of the band around the believed beam's image line where the spot is searched.
BAND_PX = 10.0


class LaserBelief(StrictModel):
    """What the user believes of the pointer's mounting; each field left out is the truth."""

    d: Optional[float] = Field(None, gt=0.0, le=0.5, description="believed baseline d (m)")
    alpha: Optional[float] = Field(None, gt=0.0, lt=np.pi, description="believed beam angle α from the "
                                                                        "baseline (rad)")
    tilt: Optional[float] = Field(None, ge=-0.5, le=0.5, description="believed out-of-plane tilt τ (rad)")
    # The side is not believed: a pointer on the wrong side is a wiring mistake, not a calibration error.


class LaserParams(StrictModel):
    """The laser pointer beside the camera: true mounting, believed mounting, the spot's look."""

    d: float = Field(0.008, gt=0.0, le=0.5, description="baseline d from the optical centre along x (m), "
                                                       "≤ 0.5; paper 004: 8 mm")
    alpha: float = Field(math.radians(72.0), gt=0.0, lt=np.pi,
                         description="beam angle α from the baseline, towards the optical axis (rad); "
                                     "paper 004: 72°")
    tilt: float = Field(0.0, ge=-0.5, le=0.5, description="out-of-plane tilt τ of the beam about the baseline "
                                                          "(rad); 0: coplanar with the optical axis")
    side: Literal[1, -1] = Field(1, description="which side of the camera's x axis the pointer sits on: "
                                                "+1 (o = (d, 0, 0), the spot left of the principal point "
                                                "beyond d tan α) or -1 (mirrored)")
    believed: LaserBelief = Field(default_factory=LaserBelief,
                                  description="the calibrated (believed) d, α, τ; default the truth")
    spot_radius_px: float = Field(2.0, ge=0.5, le=50.0, description="radius of the saturated spot core "
                                                                     "(px), image mode")
    blur_px: float = Field(1.0, ge=0.0, le=20.0, description="std of the Gaussian blur of the spot's "
                                                             "halo (px), image mode")

    def laser(self) -> "Laser":
        """The true pointer."""
        return Laser(self.d, self.alpha, self.tilt, self.side)

    def laser_hat(self) -> "Laser":
        """The pointer the user believes in (calibration errors live there)."""
        b = self.believed
        return Laser(self.d if b.d is None else b.d, self.alpha if b.alpha is None else b.alpha,
                     self.tilt if b.tilt is None else b.tilt, self.side)


@dataclass(frozen=True)
class Laser:
    """A pointer's beam in the camera frame: origin ``o = (σ d, 0, 0)`` and unit direction ``u``.

    Parameters
    ----------
    d : float
        Baseline (m).
    alpha : float
        Beam angle from the baseline (rad).
    tilt : float
        Out-of-plane tilt about the baseline (rad).
    side : {1, -1}
        The side σ of the camera's x axis the pointer is on.

    Examples
    --------
    >>> beam = Laser(0.008, np.radians(72), 0.0)
    >>> round(float(beam.depth(np.array([0.0]))[0]) * 1e3, 3)   # crosses the optical axis at d tan α
    24.621
    >>> Laser(0.008, np.radians(72), 0.0, -1).direction.round(3).tolist()   # mirrored: towards +x
    [0.309, -0.0, 0.951]
    """

    d: float
    alpha: float
    tilt: float = 0.0
    side: int = 1

    @property
    def origin(self) -> np.ndarray:
        """Origin ``o`` (m), camera frame, shape (3,)."""
        return np.array([self.side * self.d, 0.0, 0.0])

    @property
    def direction(self) -> np.ndarray:
        """Unit direction ``u``, camera frame, shape (3,)."""
        a, t = self.alpha, self.tilt
        return np.array([-self.side * np.cos(a), -np.sin(a) * np.sin(t), np.sin(a) * np.cos(t)])

    def depth(self, x: np.ndarray) -> np.ndarray:
        """Depth Z (m) of spots seen at normalised abscissae ``x``: the paper's formula (6) times cos β.

        ``β = atan σx``; (6) gives the range ``|CP| = d sin α / cos(α − β)``, and
        ``Z = |CP| cos β``. Exact for τ = 0; NaN where the line of sight does not
        meet the beam in front of the camera (``σx ≤ −cot α``).

        Parameters
        ----------
        x : ndarray, shape (n,)
            Normalised image abscissae of the spot (believed intrinsics).

        Returns
        -------
        ndarray, shape (n,)

        Examples
        --------
        >>> beam = Laser(0.008, np.radians(72))
        >>> x = 0.008 / 0.04 - 1 / np.tan(np.radians(72))        # the spot of a plane 40 mm away
        >>> round(float(beam.depth(np.array([x]))[0]) * 1e3, 9)
        40.0
        """
        beta = np.arctan(self.side * x)
        with np.errstate(divide="ignore", invalid="ignore"):
            Z = self.d * np.sin(self.alpha) / np.cos(self.alpha - beta) * np.cos(beta)
        return np.where(np.cos(self.alpha - beta) > 0.0, Z, np.nan)

    def hit(self, scene, cTo: np.ndarray):
        """The spot: the beam's first hit on the phantom, camera frame.

        Parameters
        ----------
        scene : PhantomScene
            The phantom's ray scene (phantom frame).
        cTo : ndarray, shape (4, 4)
            Pose of the phantom in the camera frame.

        Returns
        -------
        (ndarray (3,), ndarray (3,)) or None
            The spot ``P`` (m) and the unit surface normal there, camera frame;
            None when the beam meets nothing within :data:`MAX_RANGE`.

        Examples
        --------
        >>> from medvs.phantom import load_phantom
        >>> from medvs.scene.scene import PhantomScene
        >>> from medvs.geometry import T_from_pose
        >>> scene = PhantomScene(load_phantom("planar_4dots"))
        >>> P, n = Laser(0.008, np.radians(72)).hit(scene, T_from_pose([0, 0, 0.04], [np.pi, 0, 0]))
        >>> round(float(P[2]) * 1e3, 2), float(n[2])     # the pad's face, 40.05 mm away, facing the camera
        (40.05, -1.0)
        """
        R, t = cTo[:3, :3], cTo[:3, 3]
        o = R.T @ (self.origin - t)                     # phantom frame
        end = o + MAX_RANGE * (R.T @ self.direction)
        found = scene.ray_hit(o, end)
        if found is None:
            return None
        P, n = found
        return R @ P + t, R @ n


@dataclass(frozen=True)
class LaserSpot:
    """What a frame holds of the laser: the measured spot and the truth behind it.

    Attributes
    ----------
    px : ndarray, shape (2,), or None
        Measured pixel of the spot; None when it is not seen.
    lost : str
        Why it is not seen ("" when it is).
    P, normal : ndarray, shape (3,), or None
        True spot and surface normal, camera frame (m); None when the beam hits nothing.
    beam : Laser
        The pointer the user believes in, for triangulation.
    """

    px: Optional[np.ndarray]
    lost: str
    P: Optional[np.ndarray]
    normal: Optional[np.ndarray]
    beam: Laser


def draw_spot(image: np.ndarray, uv, radius: float, blur: float) -> None:
    """Draw a saturated laser spot centred at pixel ``uv`` into an RGB image, in place.

    A disc of ``radius`` px at full intensity (saturated on every channel, as a
    red laser on a CCD) with a Gaussian halo of std ``blur`` px added on top.

    Examples
    --------
    >>> im = np.zeros((20, 20, 3), np.uint8)
    >>> draw_spot(im, (10.0, 5.0), 2.0, 1.0)
    >>> int(im[5, 10, 0]), int(im[5, 17, 0])
    (255, 0)
    """
    import cv2

    h, w = image.shape[:2]
    k = int(np.ceil(radius + 3 * blur)) + 1
    u0, v0 = int(round(uv[0])), int(round(uv[1]))
    x0, x1, y0, y1 = max(u0 - k, 0), min(u0 + k + 1, w), max(v0 - k, 0), min(v0 + k + 1, h)
    if x0 >= x1 or y0 >= y1:
        return
    vv, uu = np.mgrid[y0:y1, x0:x1]
    # Supersampled disc coverage (4 × 4), so the core's centroid is sub-pixel.
    sub = (np.arange(4) + 0.5) / 4 - 0.5
    cover = np.zeros(uu.shape)
    for du in sub:
        for dv in sub:
            cover += (uu + du - uv[0]) ** 2 + (vv + dv - uv[1]) ** 2 <= radius * radius
    spot = cover / 16.0
    if blur > 0:
        spot = np.maximum(spot, cv2.GaussianBlur(spot, (0, 0), blur) * 0.8)
    patch = image[y0:y1, x0:x1].astype(float)
    image[y0:y1, x0:x1] = np.clip(patch + 255.0 * 2.0 * spot[..., None], 0, 255).astype(np.uint8)


def beam_line(beam: Laser, camera) -> np.ndarray:
    """The image line (px) the spot of ``beam`` runs on, ``(a, b, c)`` with ``a u + b v + c = 0``, a² + b² = 1.

    Through the projections of the beam's points 10 mm and 0.5 m deep (the epipolar line of the pointer;
    a straight line for an undistorted camera).

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> l = beam_line(Laser(0.008, np.radians(72)), CameraModel(300, 300, 160, 120, 320, 240))
    >>> np.round(l, 6).tolist()                   # τ = 0: the row through the principal point
    [0.0, -1.0, 120.0]
    """
    o, u = beam.origin, beam.direction
    ends = np.array([o + (Z - o[2]) / u[2] * u for Z in (0.01, 0.5)])
    (u0, v0), (u1, v1) = camera.project(ends)
    n = np.array([v0 - v1, u1 - u0])
    n /= np.linalg.norm(n)
    return np.array([n[0], n[1], -(n[0] * u0 + n[1] * v0)])


def find_spot(image: np.ndarray, line: Optional[np.ndarray] = None, band_px: float = BAND_PX
              ) -> Optional[np.ndarray]:
    """The laser spot in an RGB image: its largest saturated region, centred on its halo (OpenCV).

    The saturated cores are found with ``cv2.connectedComponentsWithStats``; with
    ``line`` (:func:`beam_line`) only those centred within ``band_px`` of it count,
    so a specular highlight of wet tissue (saturated too) elsewhere is not taken for
    the spot. The centre is the grey-weighted centroid of a window around the
    largest core, the background (the window's median) removed, so the halo gives a
    sub-pixel centre that the clipped core alone does not.

    Returns
    -------
    ndarray, shape (2,), or None
        The spot's pixel (u, v); None when no pixel is saturated (in the band).

    Examples
    --------
    >>> im = np.full((40, 40, 3), 120, np.uint8)
    >>> draw_spot(im, (12.3, 20.6), 2.5, 1.0)
    >>> find_spot(im).round(1).tolist()
    [12.3, 20.6]
    >>> im[2:8, 30:36] = 255                                  # a larger highlight off the line v = 20
    >>> find_spot(im, np.array([0.0, 1.0, -20.0])).round(1).tolist()
    [12.3, 20.6]
    """
    import cv2

    grey = image.min(axis=2)
    mask = (grey >= SATURATED).astype(np.uint8)
    n, _labels, stats, centres = cv2.connectedComponentsWithStats(mask)
    area = stats[1:, cv2.CC_STAT_AREA].astype(float)
    if line is not None:
        area[np.abs(centres[1:] @ line[:2] + line[2]) > band_px] = 0.0
    if n < 2 or not area.max() > 0:
        return None
    x, y, w, h = stats[1 + int(np.argmax(area)), :4]
    pad = max(w, h) // 2 + 3
    y0, x0 = max(y - pad, 0), max(x - pad, 0)
    win = grey[y0:y + h + pad, x0:x + w + pad].astype(float)
    m = cv2.moments(np.maximum(win - np.median(win), 0.0))
    return np.array([x0 + m["m10"] / m["m00"], y0 + m["m01"] / m["m00"]])
