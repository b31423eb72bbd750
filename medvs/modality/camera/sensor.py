"""The endoscope's colour sensor: vignetting, exposure, Poisson–Gaussian noise, gain, saturation, Bayer, AE.

Per pixel, with ``L`` the scene radiance in the pixel's colour (an RGGB Bayer
mosaic) and ``V`` the vignetting::

    λ = κ t L V                           expected photo-electrons (κ: aperture, QE, pixel area)
    n_e = min(λ + √(λ + σ_r²) N(0, 1), full well)      shot and read noise (Gaussian limit)
    DN = clip(round(g G n_e + b), 0, 255)              8 bits
    ⇒ E[DN] = g G λ + b,   Var[DN] = g G (E[DN] − b) + (g G σ_r)²     (the photon-transfer line)

then OpenCV's demosaic gives RGB. ``V = cos⁴θ`` (natural vignetting, ``cos θ =
1/√(1 + x² + y²)``) times an optional mechanical roll-off ``1/(1 + (r/r_v)⁴)``.
Auto-exposure (one frame late, like a real camera) scales the exposure value
``t G``: ``EV_{k+1} = EV_k (D*/D̄_k)^γ``, ``D̄_k`` the mean of ``DN − b`` over the
unsaturated pixels of the central quarter of frame k; the exposure time takes
it up to its maximum, then the analog gain ``G``. The noise of a frame is
seeded by the scenario's seed and the frame time: same seed, same image.
"""
from __future__ import annotations

from typing import Optional

import numpy as np
from pydantic import Field, model_validator

from ...scenario.base import StrictModel

__all__ = ["SensorParams", "AutoExposure", "Vignetting", "Sensor", "bayer_sites", "DN_MAX"]

#: Largest 8-bit value.
DN_MAX = 255
#: Dead-beat auto-exposure steps that settle the first frame (saturated pixels make one step fall short).
SETTLE_ITERATIONS = 4


class SensorParams(StrictModel):
    """The camera chip: how radiance becomes electrons, then digital numbers."""

    responsivity: float = Field(1.5, gt=0.0, le=1e6,
                                description="κ: photo-electrons per ms of exposure per unit radiance (lumps the "
                                            "aperture, quantum efficiency and pixel area), ≤ 10⁶")
    full_well_e: float = Field(5000.0, ge=10.0, le=1e6,
                               description="electrons a pixel holds before it saturates (small endoscope "
                                           "pixels: 3000–10000), 10 … 10⁶")
    read_noise_e: float = Field(5.0, ge=0.0, le=1000.0, description="std of the read noise (e⁻), ≤ 1000")
    gain: float = Field(0.051, gt=0.0, le=100.0,
                        description="conversion gain g (DN/e⁻); 255/full well maps the full well to 255, ≤ 100")
    offset_dn: float = Field(4.0, ge=0.0, le=128.0, description="black level b (DN), 0 … 128")
    noise: bool = Field(True, description="shot and read noise on (off: the expected values, for tests)")


class AutoExposure(StrictModel):
    """Auto-exposure: ``true``/``false`` or its settings."""

    enabled: bool = Field(True, description="adjust the exposure value every frame (off: exposure_ms, gain 1)")
    target: float = Field(0.4, gt=0.0, lt=1.0, description="target mean of the central quarter, as a fraction "
                                                           "of 255 above the black level, 0 … 1")
    gamma: float = Field(0.5, gt=0.0, le=1.0, description="fraction of the log error corrected a frame "
                                                          "(1: dead-beat), 0 … 1")
    max_exposure_ms: float = Field(33.0, gt=0.0, le=1000.0, description="longest exposure (ms), ≤ 1000")
    max_gain: float = Field(8.0, ge=1.0, le=64.0, description="largest analog gain G once the exposure is "
                                                              "at its longest, 1 … 64")
    settled_start: bool = Field(True, description="the first frame is exposed as if the loop had converged "
                                                  "on it (the camera was on before the run); false: it starts "
                                                  "at exposure_ms")

    @model_validator(mode="before")
    @classmethod
    def _flag(cls, data):
        return {"enabled": data} if isinstance(data, bool) else data


class Vignetting(StrictModel):
    """Darkening towards the image corners."""

    natural: bool = Field(True, description="cos⁴θ of the pixel's ray (off: none)")
    mechanical_radius_px: Optional[float] = Field(
        None, gt=0.0, le=1e5, description="radius r_v (px from the principal point) of a mechanical roll-off "
                                          "1/(1 + (r/r_v)⁴); none: no mechanical vignetting")


def bayer_sites(height, width):
    """The colour (0 R, 1 G, 2 B) each pixel of an RGGB mosaic records, uint8 (height, width).

    Examples
    --------
    >>> bayer_sites(2, 4).tolist()
    [[0, 1, 0, 1], [1, 2, 1, 2]]
    """
    sites = np.ones((height, width), np.uint8)
    sites[0::2, 0::2] = 0
    sites[1::2, 1::2] = 2
    return sites


def _vignetting(camera, params):
    """V (h, w) float32 on the (possibly distorted) ``camera``'s pixels."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=float), np.arange(camera.height, dtype=float))
    V = np.ones(u.shape)
    if params.natural:
        xy = camera.normalize(np.column_stack([u.ravel(), v.ravel()])).reshape(*u.shape, 2)
        V = 1.0 / (1.0 + (xy ** 2).sum(-1)) ** 2
    if params.mechanical_radius_px is not None:
        r = np.hypot(u - camera.cx, v - camera.cy)
        V = V / (1.0 + (r / params.mechanical_radius_px) ** 4)
    return V.astype(np.float32)


def _line_kernel(shift):
    """Normalised kernel of a uniform smear along the image motion ``shift`` (px, (2,)) during the exposure:
    the segment sampled 8 times a pixel, each sample splatted bilinearly (variance ℓ²/12 + 1/6 along it)."""
    half = int(np.ceil(np.abs(shift).max() / 2)) + 1
    k = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
    n = int(np.ceil(8 * np.hypot(*shift))) + 1
    p = half + (np.arange(n)[:, None] + 0.5) / n * shift - shift / 2      # (u, v) of the samples
    i0 = np.floor(p).astype(int)
    f = p - i0
    for du in (0, 1):
        for dv in (0, 1):
            w = (f[:, 0] if du else 1 - f[:, 0]) * (f[:, 1] if dv else 1 - f[:, 1])
            np.add.at(k, (i0[:, 1] + dv, i0[:, 0] + du), w)
    return k / k.sum()


class Sensor:
    """The endoscope's Bayer sensor with its exposure state (:mod:`medvs.modality.camera.sensor`).

    Parameters
    ----------
    appearance : Appearance
        ``sensor``, ``exposure_ms``, ``auto_exposure``, ``vignetting``.
    camera : CameraModel
        The true camera (its pixel grid, for the vignetting).
    seed : int
        Base seed of the noise (each frame adds its time).

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> from medvs.modality.camera.render import Appearance
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> s = Sensor(Appearance(model="lit", auto_exposure=False, sensor={"noise": False}), cam, 0)
    >>> rgb = s.capture(np.full((240, 320), 120.0, np.float32), 0.0)
    >>> rgb.shape, int(rgb[120, 160, 0])       # g κ t L V + b = 0.051 · 1.5 · 10 · 120 · 1 + 4 = 95.8
    ((240, 320, 3), 96)
    """

    def __init__(self, appearance, camera, seed):
        self.params = appearance.sensor
        self.ae = appearance.auto_exposure
        self.exposure_ms = appearance.exposure_ms
        self.analog_gain = 1.0
        self.seed = seed
        self.V = _vignetting(camera, appearance.vignetting)
        self.sites = bayer_sites(camera.height, camera.width)
        self._noise = np.empty(self.V.shape, np.float32)
        self._started = False

    def expose(self, radiance, t, shift=None):
        """Digital numbers before quantisation, float32 (h, w), of the per-site ``radiance`` at time ``t`` (s).

        ``shift``: the image motion (px, (2,)) during the exposure, for motion blur; None for none.
        """
        import cv2

        p = self.params
        lam = radiance * self.V
        lam *= np.float32(p.responsivity * self.exposure_ms)
        if shift is not None and np.abs(shift).max() >= 1.0:
            shift = np.asarray(shift, float)
            longest = max(lam.shape)          # a longer smear is a uniform image anyway: bound the kernel
            shift = shift * min(1.0, longest / np.hypot(*shift))
            lam = cv2.filter2D(lam, -1, _line_kernel(shift), borderType=cv2.BORDER_REPLICATE)
        if p.noise:
            cv2.setRNGSeed(int(np.random.SeedSequence([self.seed, int(round(t * 1e6))]).generate_state(1)[0] >> 1))
            cv2.randn(self._noise, 0.0, 1.0)
            lam = lam + cv2.sqrt(lam + np.float32(p.read_noise_e ** 2)) * self._noise
        np.minimum(lam, np.float32(p.full_well_e), out=lam)
        return lam * np.float32(p.gain * self.analog_gain) + np.float32(p.offset_dn)

    def capture(self, radiance, t, shift=None):
        """The demosaiced RGB image (h, w, 3) uint8; updates the auto-exposure for the next frame."""
        import cv2

        if self.ae.enabled and self.ae.settled_start and not self._started:
            self._settle(radiance)
        self._started = True
        raw = np.clip(np.rint(self.expose(radiance, t, shift)), 0, DN_MAX).astype(np.uint8)
        if self.ae.enabled:
            self._auto_expose(raw)
        # OpenCV names a mosaic by its second row's first two sites: our RGGB is its "BG".
        return cv2.cvtColor(raw, cv2.COLOR_BayerBG2RGB)

    def _settle(self, radiance):
        """Iterate the dead-beat law (γ = 1) on this frame's expected image: where the loop would settle."""
        noise, gamma = self.params.noise, self.ae.gamma
        self.params = self.params.model_copy(update={"noise": False})
        self.ae = self.ae.model_copy(update={"gamma": 1.0})
        try:
            for _ in range(SETTLE_ITERATIONS):
                self._auto_expose(np.clip(np.rint(self.expose(radiance, 0.0)), 0, DN_MAX).astype(np.uint8))
        finally:
            self.params = self.params.model_copy(update={"noise": noise})
            self.ae = self.ae.model_copy(update={"gamma": gamma})

    def _auto_expose(self, raw):
        h, w = raw.shape
        roi = raw[h // 4: h - h // 4, w // 4: w - w // 4]
        ok = roi < DN_MAX
        ev = self.exposure_ms * self.analog_gain
        if ok.any():
            mean = max(float(roi[ok].mean()) - self.params.offset_dn, 0.5)
            ev *= (self.ae.target * (DN_MAX - self.params.offset_dn) / mean) ** self.ae.gamma
        else:
            ev *= 0.5
        self.exposure_ms = float(np.clip(ev, 1e-3, self.ae.max_exposure_ms))
        self.analog_gain = float(np.clip(ev / self.exposure_ms, 1.0, self.ae.max_gain))
