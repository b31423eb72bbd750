"""Speckle tracking in 2D ultrasound: in-plane rigid motion from patch correlation, elevation from decorrelation.

The speckle belongs to the tissue (scatterers fixed in it, :mod:`medvs.modality.ultrasound.speckle`):
a patch of the reference slice reappears, shifted, where the same tissue is in
a later slice, as long as the tissue stays within the beam's elevation
thickness (Chanel et al. 2015, HIFU motion compensation; lecture part 3,
"visual servoing through tracking"). Out of plane the speckle decorrelates
gradually with the elevation distance, ``ρ(d) ≈ exp(−d²/2σ²)`` for the
two-way elevation profile of standard deviation σ (Krupa, Fichtinger & Hager 2009).

**Patches.** At :meth:`~SpeckleInPlaneFeature.set_desired` the reference image
(B-mode or envelope) and a ``grid`` of square patches of ``patch`` px, spread
evenly over the region of interest ``roi`` (a :class:`~medvs.feature.ultrasound.roi.Roi`:
centre and size in the probe frame, m), are kept. Patches without speckle (anechoic lumen,
shadow: B-mode standard deviation below ``min_std`` grey levels) are dropped
there. In every later frame each patch is searched by normalised
cross-correlation (``cv2.matchTemplate``, ``TM_CCOEFF_NORMED``) within
±``search`` px of where the previous estimate puts it; the peak is refined to
sub-pixel by a parabola through the 3×3 around the maximum (one per axis).
Patches whose peak is below ``min_score`` (decorrelated) or on the window's
edge (moved too far) are lost.

**In-plane rigid motion** (``us_speckle_inplane``). The patch centres ``p_i``
(reference) and their matches ``q_i`` (current frame), in metres in the probe
frame, are fitted by least squares with ``q = c + t + R(θ)(p − c)`` (closed-form
2D Procrustes, no scale; OpenCV's ``estimateAffinePartial2D`` fits a scale
too), ``c`` the centre of the ROI. After the fit, matches farther than
``max_residual`` px from it are dropped and the fit repeated once.
``s = (tx, ty, θ)``: the displacement of the ROI's tissue relative to the probe
since the reference slice, in the probe frame (m), and its rotation (rad) about
the probe's +z axis through the ROI centre (from +x towards +y: clockwise on
screen, the depth axis pointing down). ``s* = 0`` at the reference. For a
static tissue a point ``p`` of it moves as ``ṗ = −v − ω × p`` in the probe
frame; its in-plane part, ``ṗ_xy = −v_xy − ω_z J p`` with ``J = [[0, −1], [1, 0]]``,
does not involve ``v_z, ω_x, ω_y`` (they move the tissue across the plane),
and with ``q = c + t + R(θ)(p − c)`` it gives, at any ``s``,

``L = [[−1, 0, 0, 0, 0, c_y + t_y], [0, −1, 0, 0, 0, −(c_x + t_x)], [0, 0, 0, 0, 0, −1]]``:

the rows of the point ``c + t`` (the ROI centre's tissue now) and ``θ̇ = −ω_z``.
It is exact for in-plane probe motions; out-of-plane ones leave ``s`` alone at
first order but decorrelate the speckle (the patches are lost beyond about 2 σ).

**Elevation distance** (``us_speckle_elevation``). At ``set_desired`` the
feature calibrates its own decorrelation curve on the probe model: the
reference frame's displaced slices (:meth:`UsFrame.displaced`) at elevation
offsets ``d_k`` (``calibration_steps`` from 0 to ``calibration_range``) give the
mean over the patches of the correlation peak, ``ρ̄(d_k)`` (the same estimator
as at run time, so that its upward bias for decorrelated patches, the maximum
of a noisy correlation map, cancels). At run time ``s = |d|`` is ``ρ̄⁻¹`` of the
mean peak correlation of the patches, clipped to the calibrated range, which ends
where ``ρ̄`` stops falling (the level of uncorrelated speckle, about 1.5 σ).
The sign of ``d`` is not observable from decorrelation (the profile is
symmetric), and ``|d|`` has no derivative at ``d = 0``: ``L`` assumes the side
``sign`` (+1: the reference tissue lies at +z of the probe),
``L = sign · [0, 0, −1, −y_c, x_c, 0]`` (``ḋ = −v_z − ω_x y_c + ω_y x_c`` at the ROI
centre ``(x_c, y_c)``). Use it as a monitor (its ``s_*`` and ``e_*`` columns in
``timeseries.csv``) or, with a sign known from the last motion, in a law.
"""
from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...figures.views import Shape
from ...modality.ultrasound.frame import UsFrame
from ...registry import register
from ..base import Feature, FeatureParams, parabola_peak
from .roi import Roi, default_roi

__all__ = ["SpeckleInPlaneFeature", "SpeckleElevationFeature", "rigid_fit"]



def rigid_fit(p, q, c):
    """Least-squares rigid motion ``q ≈ c + t + R(θ)(p − c)`` of 2D points (closed-form Procrustes).

    Parameters
    ----------
    p, q : ndarray, shape (n, 2)
        Reference and moved points, n ≥ 2, not all equal.
    c : ndarray, shape (2,)
        Rotation centre.

    Returns
    -------
    t : ndarray, shape (2,)
        Displacement of ``c``.
    theta : float
        Rotation (rad), counter-clockwise from the first axis towards the second.

    Examples
    --------
    >>> p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> R = np.array([[0.0, -1.0], [1.0, 0.0]])           # 90°
    >>> t, th = rigid_fit(p, (p - 1.0) @ R.T + 1.0 + [0.5, 0.0], np.array([1.0, 1.0]))
    >>> np.round(t, 12).tolist(), round(float(np.degrees(th)), 9)
    ([0.5, 0.0], 90.0)
    """
    pm, qm = p.mean(0), q.mean(0)
    a, b = p - pm, q - qm
    theta = float(np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a * b)))
    return qm - c - _rot(theta) @ (pm - c), theta


def _rot(theta):
    ct, st = np.cos(theta), np.sin(theta)
    return np.array([[ct, -st], [st, ct]])


class SpeckleParams(FeatureParams):
    """The patches: where, how many, how big, how far they are searched and when they are lost."""

    roi: Roi = Field(default_factory=default_roi,
                     description="region of interest in the probe frame (m): default 20 × 20 mm centred on the "
                                 "probe axis, 20 mm deep")
    grid: list[Annotated[int, Field(ge=1, le=32)]] = Field([4, 4], min_length=2, max_length=2,
                                                           description="patches along x and along y, 1 … 32 each")
    patch: int = Field(16, ge=5, le=128, description="patch side (px), 5 … 128")
    search: int = Field(8, ge=1, le=100, description="search margin around the predicted position (px)")
    min_std: float = Field(8.0, ge=0.0, le=128.0,
                           description="lowest B-mode standard deviation (grey levels) of a reference patch: "
                                       "fully developed speckle has 5.6 dB, 24 grey levels at 60 dB; an anechoic "
                                       "lumen or a shadow is black")
    min_patches: int = Field(3, ge=2, le=1024, description="fewest patches for a fit")
    image: Literal["bmode", "envelope"] = Field("bmode", description="image correlated: B-mode (log) or "
                                                                     "envelope (linear)")


class _Patches:
    """The reference patches of a speckle feature and their correlation search (see the module docstring)."""

    def __init__(self, params, what):
        self.params, self.what = params, what

    def reference(self, frame):
        """Keep the reference patches of ``frame`` (FeatureLost when the ROI leaves the image or has no speckle)."""
        p = self.params
        P, (nx, ny) = p.patch, p.grid
        (u0, v0), (u1, v1) = frame.to_pixels(p.roi.corners())
        H, W = frame.shape
        if u0 < 0 or v0 < 0 or u1 > W - 1 or v1 > H - 1:
            raise FeatureLost(self.what, "region of interest outside the image")
        if u1 - u0 < P or v1 - v0 < P:
            raise FeatureLost(self.what, f"region of interest smaller than a patch ({P} px)")
        # Top-left corners of a grid spanning the ROI.
        us = np.round(np.linspace(u0, u1 - P, nx)).astype(int)
        vs = np.round(np.linspace(v0, v1 - P, ny)).astype(int)
        corners = np.array([(u, v) for v in vs for u in us])
        img = frame.image(p.image).astype(np.float32)
        bmode = frame.image("bmode")
        keep = [i for i, (u, v) in enumerate(corners) if bmode[v:v + P, u:u + P].std() >= p.min_std]
        if len(keep) < p.min_patches:
            raise FeatureLost(self.what, f"{len(keep)} textured patches in the region of interest "
                                         f"(< min_patches = {p.min_patches})")
        self.corners = corners[keep]
        self.templates = [img[v:v + P, u:u + P].copy() for u, v in self.corners]
        self.p = frame.to_metric(self.corners + (P - 1) / 2.0)      # patch centres (m)
        self.c = np.asarray(p.roi.center, float)                   # rotation centre (m)

    def match(self, frame, t, theta):
        """Peak positions (m, NaN where lost) and peak correlations of every patch, predicted at ``(t, θ)``.

        Returns
        -------
        q : ndarray, shape (n, 2)
        score : ndarray, shape (n,)
            −1 where the search window leaves the image.
        """
        import cv2

        p = self.params
        P, m = p.patch, p.search
        img = frame.image(p.image).astype(np.float32)
        H, W = img.shape
        pred = frame.to_pixels(self.c + t + (self.p - self.c) @ _rot(theta).T) - (P - 1) / 2.0
        q = np.full((len(self.templates), 2), np.nan)
        score = np.full(len(self.templates), -1.0)
        for k, (tpl, (u, v)) in enumerate(zip(self.templates, np.round(pred).astype(int))):
            if u - m < 0 or v - m < 0 or u + P + m > W or v + P + m > H:
                continue
            r = cv2.matchTemplate(img[v - m:v + P + m, u - m:u + P + m], tpl, cv2.TM_CCOEFF_NORMED)
            j, i = np.unravel_index(int(np.argmax(r)), r.shape)
            score[k] = r[j, i]
            if 0 < i < 2 * m and 0 < j < 2 * m:      # a 3×3 around the peak, inside the window
                q[k] = (u - m + i + parabola_peak(*r[j, i - 1:i + 2].tolist()),
                        v - m + j + parabola_peak(*r[j - 1:j + 2, i].tolist()))
        ok = np.isfinite(q[:, 0])
        q[ok] = frame.to_metric(q[ok] + (P - 1) / 2.0)
        return q, score


class _SpeckleFeature(Feature):
    """What the speckle features share: ultrasound frames, and their region of interest drawn as a box."""

    frame_type = UsFrame

    def overlay(self, frame):
        return [(Shape.BOX, frame.to_pixels(self.params.roi.corners()))]


class SpeckleInPlaneParams(SpeckleParams):
    type: Literal["us_speckle_inplane"] = "us_speckle_inplane"
    min_score: float = Field(0.5, ge=-1.0, lt=1.0, description="lowest peak correlation of a tracked patch")
    max_residual: float = Field(2.0, gt=0.0, le=100.0,
                                description="matches farther than this from the rigid fit are dropped (px)")


@register("feature", "us_speckle_inplane")
class SpeckleInPlaneFeature(_SpeckleFeature):
    """In-plane rigid motion ``s = (tx, ty, θ)`` (m, m, rad) of a speckle region, tracked by patch correlation.

    See the module docstring for the patches, the fit, the frames and ``L``.
    The search is centred where the previous estimate puts each patch, so the
    motion between two frames may reach ``search`` px; the reference patches
    are never updated (no drift).

    Raises :class:`FeatureLost` when fewer than ``min_patches`` patches are
    textured at the reference, or matched (score ≥ ``min_score``, within
    ``max_residual`` of the fit) in a frame.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
    >>> ph = load_phantom("gel_box")
    >>> probe = Us2d(Us2dParams(depth=0.02, width=0.02), ph, np.random.default_rng(0))
    >>> roi = {"center": [0.0, 0.009], "size": [0.012, 0.01]}
    >>> f = SpeckleInPlaneFeature(SpeckleInPlaneFeature.Params(roi=roi), ph)
    >>> cTo = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
    >>> f.set_desired(probe.acquire(cTo, 0.0))
    >>> s, _ = f.measure(probe.acquire(T_from_pose([0.0005, 0, 0], [0, 0, 0]) @ cTo, 0.1))  # tissue 0.5 mm to +x
    >>> bool(abs(s[0] - 0.0005) < 1e-4), bool(abs(s[1]) < 1e-4)
    (True, True)
    """

    Params = SpeckleInPlaneParams
    dim = 3
    angular = (2,)
    labels = ["speckle_tx", "speckle_ty", "speckle_theta"]
    units = ("m", "m", "rad")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.patches = _Patches(params, "speckle region")
        self.last = (np.zeros(2), 0.0)

    def set_desired(self, frame):
        self.patches.reference(frame)
        self.last = (np.zeros(2), 0.0)

    def measure(self, frame):
        pt, p = self.patches, self.params
        q, score = pt.match(frame, *self.last)
        ok = np.isfinite(q[:, 0]) & (score >= p.min_score)
        t, theta = self._fit(q, ok)
        # Drop the matches the rigid motion does not explain (another structure, a false peak), fit again.
        fit = pt.c + t + (pt.p - pt.c) @ _rot(theta).T
        res = np.hypot(*(np.where(ok[:, None], q, fit) - fit).T) / frame.pixel_size
        if np.any(ok & (res > p.max_residual)):
            ok &= res <= p.max_residual
            t, theta = self._fit(q, ok)
        self.last = (t, theta)
        return np.array([t[0], t[1], theta]), (pt.c + t, q, ok)

    def _fit(self, q, ok):
        pt, n = self.patches, int(ok.sum())
        if n < self.params.min_patches:
            raise FeatureLost(pt.what, f"{n} patches matched (< min_patches = {self.params.min_patches})")
        return rigid_fit(pt.p[ok], q[ok], pt.c)

    def interaction(self, data):
        (x, y), _q, _ok = data
        L = np.zeros((3, 6))
        L[0, 0] = L[1, 1] = L[2, 5] = -1.0
        L[0, 5], L[1, 5] = y, -x
        return L


class SpeckleElevationParams(SpeckleParams):
    type: Literal["us_speckle_elevation"] = "us_speckle_elevation"
    search: int = Field(2, ge=1, le=100, description="search margin around the reference position (px): "
                                                      "small, so that uncorrelated speckle peaks low")
    calibration_range: float = Field(0.002, gt=0.0, le=0.02,
                                     description="largest elevation offset of the calibration (m, "
                                                 "`calibration_range_mm` allowed); ≈ 2 σ of the beam profile")
    calibration_steps: int = Field(9, ge=3, le=50, description="offsets of the calibration, 0 … calibration_range")
    sign: Literal[-1, 1] = Field(1, description="side of the reference slice assumed for L (+1: the reference "
                                                "tissue at +z of the probe); decorrelation does not tell")


@register("feature", "us_speckle_elevation")
class SpeckleElevationFeature(_SpeckleFeature):
    """Elevation distance ``s = |d|`` (m) to the reference slice, from the speckle decorrelation.

    See the module docstring for the calibration, the inversion and the
    sign convention of ``L``. ``curve`` holds the calibration after
    :meth:`set_desired`: offsets ``d`` (m), the mean peak correlation ``rho``
    and its standard deviation over the patches ``rho_std``, shape (K,) each.
    The patches are searched where they were (no in-plane tracking): pair it
    with ``us_speckle_inplane`` in a loop that holds the in-plane motion.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
    >>> ph = load_phantom("gel_box")
    >>> probe = Us2d(Us2dParams(depth=0.02, width=0.02), ph, np.random.default_rng(0))
    >>> roi = {"center": [0.0, 0.009], "size": [0.012, 0.01]}
    >>> f = SpeckleElevationFeature(SpeckleElevationFeature.Params(roi=roi), ph)
    >>> cTo = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
    >>> f.set_desired(probe.acquire(cTo, 0.0))
    >>> bool(np.all(np.diff(f.curve["rho"]) < 0))
    True
    """

    Params = SpeckleElevationParams
    dim = 1
    labels = ["speckle_elevation"]
    units = ("m",)

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.patches = _Patches(params, "speckle region")
        self.curve = None

    def _scores(self, frame):
        return self.patches.match(frame, np.zeros(2), 0.0)[1]

    def set_desired(self, frame):
        p = self.params
        self.patches.reference(frame)
        d = np.linspace(0.0, p.calibration_range, p.calibration_steps)
        shift = np.eye(4)
        rho = []
        for dk in d:
            shift[2, 3] = dk
            rho.append(self._scores(frame.displaced(shift)))
        rho = np.array(rho)
        mean = rho.mean(1)
        # Beyond the first offset where the mean stops falling the patches are uncorrelated: the curve
        # ends there, and farther distances read as its end.
        rises = np.flatnonzero(np.diff(mean) >= 0)
        k = rises[0] + 1 if rises.size else len(d)
        if k < 3:
            raise FeatureLost(self.patches.what, "decorrelation curve flat after two offsets: shorten "
                                                 "calibration_range")
        self.curve = {"d": d[:k], "rho": mean[:k], "rho_std": rho.std(1)[:k]}

    def invert(self, rho):
        """``|d|`` (m) of a mean peak correlation, by linear interpolation of the calibrated curve (clipped).

        Examples
        --------
        >>> f = SpeckleElevationFeature.__new__(SpeckleElevationFeature)
        >>> f.curve = {"d": np.array([0.0, 1e-3, 2e-3]), "rho": np.array([1.0, 0.6, 0.4])}
        >>> round(f.invert(0.8) * 1e3, 9), f.invert(0.1) * 1e3
        (0.5, 2.0)
        """
        return float(np.interp(rho, self.curve["rho"][::-1], self.curve["d"][::-1]))

    def measure(self, frame):
        score = self._scores(frame)
        if not np.any(score > -1.0):
            raise FeatureLost(self.patches.what, "every patch's search window outside the image")
        return np.array([self.invert(score[score > -1.0].mean())]), self.patches.c

    def interaction(self, data):
        x, y = data
        return self.params.sign * np.array([[0.0, 0.0, -1.0, -y, x, 0.0]])
