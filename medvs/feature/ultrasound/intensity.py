"""Intensity-based ultrasound features: the grey levels of a region of interest (Nadeau & Krupa 2013).

``s`` holds the intensities ``I(x_k, y_k)`` of the (pre-smoothed) image at a
grid of sample points of a rectangle fixed in the probe frame (x lateral,
y axial, z elevation; the image plane is z = 0). No segmentation, no model of
the tissue: the whole region is the feature.

Interaction. The tissue is static and the probe moves with the twist
``(v, ω)`` expressed in the probe frame, so a tissue point at ``p`` (probe
frame) moves as ``ṗ = −v − ω × p``. The intensity is carried by the tissue,
``I(p + ṗ dt, t + dt) = I(p, t)``, so the image at a fixed sample point
changes as ``İ = −∇I · ṗ = ∇I · (v + ω × p)`` and, at ``p = (x, y, 0)``,
``∇I · (ω × p) = ω · (p × ∇I)``::

    L_k = [∇x, ∇y, ∇z, y ∇z, −x ∇z, x ∇y − y ∇x]

with the metric gradient ``∇I = (∇x, ∇y, ∇z)`` (intensity per metre) at the
sample. This is the row printed by Nadeau & Krupa (and lecture part 3), with
its plus sign in medvs's ``ṡ = +L v``: the minus of ``ṗ = −v − ω × p`` is
cancelled by the minus of the transport equation. Writing ``İ = ∇I · ṗ`` (the
intensity of a moving point, not of a fixed pixel) would flip every column;
tests/test_us_intensity.py checks the sign against an analytic volume and
against finite differences of the simulator's own images.

Gradients. ``∇x, ∇y``: :func:`cv2.Scharr` of the image smoothed by a Gaussian
of ``sigma``, divided by the pixel size. ``∇z``: a central difference of the
two parallel slices at ``±dz`` along the elevation axis,
:meth:`UsFrame.displaced`, which is what an elevation sweep or a 3D probe
gives (the paper estimates it the same way).

Smoothing. ``s`` is the smoothed image ``G_σ * I``, and its derivative for a
rotation is ``G_σ * (lever arm × ∇I)``, not ``lever arm × (G_σ * ∇I)``: the
product by x or y does not commute with the smoothing, and
``G_σ * (x g) = x (G_σ * g) + σ² ∂x(G_σ * g)``. The out-of-plane rotation
columns therefore carry ``+σ² ∂y∇z`` (ωx) and ``−σ² ∂x∇z`` (ωy), with ``∇z``
the smoothed one; the two terms of ωz cancel (``∂x∇y = ∂y∇x``) and the
translations need none. They matter where the lever arm is under a few σ (the
samples near the probe axis, for ωy).

``gradient: current`` computes
``L`` at every frame (three slices a frame); ``gradient: desired`` keeps the
``L`` of the desired frame (the paper's constant ``L``: one slice a frame),
and the controller's ``interaction`` choice then makes no difference.
"""
from __future__ import annotations

import math
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ...errors import FeatureLost
from ...figures.views import Shape
from ...modality.ultrasound.frame import UsFrame
from ...registry import register
from ...scenario.base import StrictModel
from ..base import Feature, FeatureParams
from .roi import Roi, default_roi

__all__ = ["UsIntensityFeature", "intensity_interaction", "elevation_shift"]

#: Most samples of one region: every one is a row of L and a column of the log.
MAX_SAMPLES = 16384
#: Gaussian support kept by the smoothing (σ) and the Scharr kernel's reach (px): the margin
#: between the samples and the image border.
_TRUNCATE = 3.0


def elevation_shift(dz: float) -> np.ndarray:
    """The probe pose translated by ``dz`` (m) along its elevation axis z, 4×4, in the probe frame.

    Examples
    --------
    >>> elevation_shift(0.001)[:3, 3].tolist()
    [0.0, 0.0, 0.001]
    """
    T = np.eye(4)
    T[2, 3] = dz
    return T


def intensity_interaction(x, y, gx, gy, gz, cx=0.0, cy=0.0):
    """Rows ``[∇x, ∇y, ∇z, y∇z + cy, −x∇z − cx, x∇y − y∇x]`` of the intensities, shape (n, 6).

    Parameters
    ----------
    x, y : ndarray, shape (n,)
        Sample positions in the probe frame (m).
    gx, gy, gz : ndarray, shape (n,)
        Intensity gradient there along the probe's x, y, z (intensity per m).
    cx, cy : ndarray, shape (n,), or 0
        Smoothing terms ``σ² ∂x∇z`` and ``σ² ∂y∇z`` (intensity per radian; see the module docstring).

    Examples
    --------
    A pixel 20 mm deep on the probe axis whose intensity grows along z: a rotation
    about x (ω_x > 0) brings the tissue beyond the plane (z > 0) to it.

    >>> intensity_interaction(np.array([0.0]), np.array([0.02]), np.zeros(1), np.zeros(1), np.ones(1)) + 0.0
    array([[0.  , 0.  , 1.  , 0.02, 0.  , 0.  ]])
    """
    return np.column_stack([gx, gy, gz, y * gz + cy, -x * gz - cx, x * gy - y * gx])


_Pair = Annotated[list[Annotated[float, Field(ge=-1e4, le=1e4)]], Field(min_length=2, max_length=2)]
_Size = Annotated[list[Annotated[float, Field(gt=0, le=1e4)]], Field(min_length=2, max_length=2)]


class RoiMetric(Roi):
    """A rectangle of the image plane in the probe frame (m; write ``center_mm`` …) and its sample spacing."""

    step: float = Field(0.0004, gt=0, le=0.05, description="spacing of the sample grid (m), ≤ 50 mm")


class RoiPixels(StrictModel):
    """A rectangle of the image in pixels (u to the right, v down, origin at the top-left pixel's centre)."""

    center: _Pair = Field(description="centre (u, v) (px)")
    size: _Size = Field(description="width along u and height along v (px)")
    step: float = Field(2.0, gt=0, le=500, description="spacing of the sample grid (px)")


class UsIntensityParams(FeatureParams):
    type: Literal["us_intensity"] = "us_intensity"
    roi: Optional[RoiMetric] = Field(None, description="region of interest in the probe frame (m); not "
                                                       "with roi_px. Neither: 20 × 20 mm centred 20 mm deep "
                                                       "on the probe axis, a sample every 0.4 mm")
    roi_px: Optional[RoiPixels] = Field(None, description="region of interest in pixels; not with roi")
    sigma: float = Field(0.0004, ge=0, le=0.01,
                         description="σ of the Gaussian pre-smoothing (m), ≤ 10 mm; 0: none. Half a speckle "
                                     "grain (lateral FWHM λ·F# = 0.88 mm at 3.5 MHz, F# 2), so that the "
                                     "gradient is the grain's, not a pixel's")
    dz: float = Field(0.00025, gt=0, le=0.005,
                      description="elevation step of the central difference ∇z (m), ≤ 5 mm: well under "
                                  "the elevation beam width, over which the speckle decorrelates")
    image: Literal["bmode", "envelope"] = Field(
        "bmode", description="bmode: the 8-bit log-compressed grey levels a scanner shows (the paper's); "
                             "envelope: the linear amplitude, whose bright speckle dominates the error")
    gradient: Literal["current", "desired"] = Field(
        "current", description="current: L from the gradients of each frame (two more slices a frame, "
                               "for ∇z); desired: the L of the desired frame, constant (one slice a frame)")

    @model_validator(mode="after")
    def _one_roi(self):
        if self.roi is not None and self.roi_px is not None:
            raise ValueError("give the region of interest as roi (m) or roi_px (pixels), not both")
        if self.roi is None and self.roi_px is None:
            self.roi = RoiMetric(**default_roi().model_dump())
        r = self.roi if self.roi is not None else self.roi_px
        n = _grid_size(r.size, r.step)
        if n[0] * n[1] > MAX_SAMPLES:
            raise ValueError(f"a region of at most {MAX_SAMPLES} samples, not {n[0]} × {n[1]}: "
                             f"a larger step or a smaller size")
        return self


def _grid_size(size, step):
    """Samples along each axis: ``round(size / step)``, at least one."""
    return tuple(max(1, int(round(s / step))) for s in size)


def _grid(center, size, step):
    """Sample coordinates (a, b), each of shape (nb, na): a regular grid centred on ``center``."""
    na, nb = _grid_size(size, step)
    a = center[0] + (np.arange(na) - (na - 1) / 2) * step
    b = center[1] + (np.arange(nb) - (nb - 1) / 2) * step
    return np.meshgrid(a, b)


@register("feature", "us_intensity")
class UsIntensityFeature(Feature):
    """Grey levels of a region of interest of a 2D ultrasound image (Nadeau & Krupa 2013).

    ``s`` is the smoothed image at the region's sample points, row by row
    (grey levels 0 … 255 for ``image: bmode``, linear amplitude for
    ``envelope``); ``L`` has the row ``[∇x, ∇y, ∇z, y∇z, −x∇z, x∇y − y∇x]``
    per sample (see the module docstring for the sign).

    Examples
    --------
    >>> from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> ph = load_phantom("gel_box")
    >>> probe = Us2d(Us2dParams(depth=0.02, width=0.02), ph, np.random.default_rng(0))
    >>> f = UsIntensityFeature(UsIntensityFeature.Params(roi={"center": [0, 0.01], "size": [0.004, 0.002],
    ...                                                       "step": 0.001}), ph)
    >>> f.dim
    8
    >>> s, data = f.measure(probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0))
    >>> s.shape, f.interaction(data).shape
    ((8,), (8, 6))
    """

    Params = UsIntensityParams
    frame_type = UsFrame
    units = ("grey level",)

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        r = params.roi if params.roi is not None else params.roi_px
        self.grid = _grid(r.center, r.size, r.step)
        nb, na = self.grid[0].shape
        self.dim = na * nb
        self.labels = [f"I_{j}_{i}" for j in range(nb) for i in range(na)]
        if params.image == "envelope":
            self.units = ("",)  # a linear amplitude
        self.L_star = None

    def _grid_pixels(self, frame):
        """Sample positions in pixels (u, v), each (nb, na)."""
        a, b = self.grid
        if self.params.roi is not None:
            return a / frame.pixel_size + frame.cu, b / frame.pixel_size
        return a, b

    def _samples(self, frame):
        """Sample positions: pixels (u, v) as float32 maps (nb, na), metric (x, y) flattened (n,)."""
        ps, cu = frame.pixel_size, frame.cu
        u, v = self._grid_pixels(frame)
        x, y = (u - cu) * ps, v * ps
        margin = math.ceil(_TRUNCATE * self.params.sigma / ps) + 1
        H, W = frame.shape
        if u.min() < margin or v.min() < margin or u.max() > W - 1 - margin or v.max() > H - 1 - margin:
            raise FeatureLost("region of interest", f"outside the image, or within {margin} px of its border "
                                                    f"({W} × {H} px)")
        return u.astype(np.float32), v.astype(np.float32), x.ravel(), y.ravel()

    def _smoothed(self, frame):
        """The frame's image as float32, smoothed by σ (cached in the frame per image and σ)."""
        import cv2

        key = ("us_intensity", self.params.image, self.params.sigma)
        if key not in frame.cache:
            img = frame.image(self.params.image).astype(np.float32)
            sp = self.params.sigma / frame.pixel_size
            if sp > 0:
                img = cv2.GaussianBlur(img, (0, 0), sp, borderType=cv2.BORDER_REPLICATE)
            frame.cache[key] = img
        return frame.cache[key]

    @staticmethod
    def _sample(img, u, v):
        import cv2

        return cv2.remap(img, u, v, cv2.INTER_LINEAR).ravel().astype(float)

    def gradients(self, frame):
        """Metric gradients at the samples, each of shape (dim,): ``(∇x, ∇y, ∇z, σ² ∂x∇z, σ² ∂y∇z)``.

        ``∇x, ∇y`` (intensity per m) by Scharr on the smoothed image; ``∇z`` by the central
        difference of the smoothed slices displaced by ``±dz`` along z; the last two are the
        smoothing terms of the rotation columns (zero without smoothing).
        """
        import cv2

        u, v, _, _ = self._samples(frame)
        img = self._smoothed(frame)
        # Scharr's 3 × 3 kernel sums 32 × the central difference over one pixel.
        scale = 1.0 / (32.0 * frame.pixel_size)

        def d(a, axis):
            return cv2.Scharr(a, cv2.CV_32F, 1 - axis, axis, scale=scale)

        dz = self.params.dz
        up, down = (self._smoothed(frame.displaced(elevation_shift(h))) for h in (dz, -dz))
        gz = (up - down) * np.float32(0.5 / dz)
        out = [self._sample(d(img, 0), u, v), self._sample(d(img, 1), u, v), self._sample(gz, u, v)]
        s2 = self.params.sigma ** 2
        if s2 == 0.0:
            return (*out, 0.0, 0.0)
        return (*out, s2 * self._sample(d(gz, 0), u, v), s2 * self._sample(d(gz, 1), u, v))

    def set_desired(self, frame) -> None:
        """With ``gradient: desired``, keep the desired frame's ``L``."""
        if self.params.gradient == "desired":
            self.L_star = None
            _, data = self.measure(frame)
            self.L_star = self.interaction(data)

    def overlay(self, frame):
        """The region of interest: the box of its samples."""
        u, v = self._grid_pixels(frame)
        return [(Shape.BOX, np.array([[u.min(), v.min()], [u.max(), v.max()]]))]

    def measure(self, frame):
        u, v, x, y = self._samples(frame)
        s = self._sample(self._smoothed(frame), u, v)
        if self.params.gradient == "desired" and self.L_star is not None:
            return s, None
        return s, (x, y) + self.gradients(frame)

    def interaction(self, data) -> np.ndarray:
        if data is None:
            return self.L_star
        return intensity_interaction(*data)
