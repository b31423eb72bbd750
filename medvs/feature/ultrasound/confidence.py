"""Ultrasound image quality: a ray-wise confidence map and its barycentre (Chatelain, Krupa & Navab 2017).

**The confidence map.** Along each scan line, the normalised energy still to
come, ``c(r) = 1 − ∫ I² (from r₀ to r) / ∫ I² (from r₀ to the line's end)``
(``I`` the envelope): 1 at the top of the line, 0 at the bottom of the image,
and a drop to ≈ 0 just after a strong reflector or a strongly attenuating
structure that takes the energy of the line (a rib, a calcification): its
acoustic shadow. A convex probe's image is cut at ``y = 0``, so the lines of
the fan's flanks enter the image deeper: every line starts at the same depth
``r₀ = radius (1/cos(fov/2) − 1)``, a ring about the array's centre.
Why not the random-walk confidence of Karamalis et al. (2012), the paper's:
it solves a sparse linear system over all pixels (seconds a frame in Python),
while this map is one cumulative sum per line (≈ 1.5 ms at 213 × 150,
remapping to the fan included); it keeps what the feature needs, a per-line
measure of how much of the line is worth reading, and it is ray-wise like the
simulator's own shadowing (``medvs/modality/ultrasound/speckle.py``), which the
interaction below relies on.

**The feature.** Each scan line ``i`` gets the weight ``w_i = Σ_r c(r)``; the
confidence barycentre is ``θq = Σ θ_i w_i / Σ w_i`` (trapezoidal rule), ``θ_i``
the line's angle (convex probe, rad, counted from the probe axis +y towards
+x, as the scan lines of ``us_speckle``) or its lateral position ``x_i``
(linear probe, m). The feature is ``s = θt − θq`` (``s* = 0``): ``θt`` is
where the confidence should be centred, a constant (``target``, 0: on the
probe axis) or the angle of a target's section measured in every frame
(``target_marker``, the :class:`UsTargetAngleFeature` of the paper's
``s_qual = θt − θqual``; then ``L = L_θt − L_θq``).

**Its interaction.** Suppose the weight pattern ``w(θ)`` moves as a pattern
fixed in the tissue at a distance ρ from the convex array's centre (at
``y = −radius``): a tissue point there moves in angle at
``θ̇ = g(θ)·(v, ω)`` with, for the probe twist at the probe origin (the apex of
the array, the contact point),

``g_vx = −cos θ / ρ``,  ``g_vy = sin θ / ρ``,  ``g_ωz = 1 − radius · cos θ / ρ``,

and ``w`` follows, ``ẇ = −θ̇ ∂w/∂θ``. Differentiating the barycentre over the
fan ``[−a, a]`` and integrating by parts (no derivative of the noisy ``w``):

``L_k(θq) = (∫ (g_k + (θ − θq) g_k') w dθ − [(θ − θq) g_k w]₋ₐᵃ) / ∫ w dθ``.

The bracket is what enters and leaves the fan at its edges: a uniform map gives
``L = 0`` (the barycentre stays on the axis however the probe turns), and a
small shadow, rotated with the tissue by δ, moves the barycentre by
``−δ S / (2a − S)`` (S its deficit): the *opposite* way, since the barycentre
is that of the bright part. (So a rotation does not move θq by ``−ωz``, nor
by ``+ωz``, the tissue's own angular rate in these axes: the gain is set by
the map, and is 0 for a uniform one.) The feature's row is ``−L(θq)``.

What is exact and what is approximated:

- a rotation about the array's centre, twist ``ωz (−radius, 0, 0, 0, 0, 1)``
  at the probe origin, turns the scan lines onto themselves: a ray-wise map
  turns rigidly with the tissue, ``g ≡ 1`` whatever ρ, and the formula is the
  derivative of the continuous barycentre. tests/test_us_confidence.py checks
  it against finite differences of the simulator's images (within 7 % where
  no shadow edge crosses an edge of the fan; the label map's pixels make the
  rest). Where a shadow's edge crosses an edge of the fan, θq has a kink;
- the translations move the rays through the tissue, so the map is not carried
  rigidly: each line's confidence depends on where along it the energy is
  lost. The pattern is taken to sit at one effective radius
  ``ρ = radius + r_s``, ``r_s`` the depth at which the lines lose half their
  energy, weighted by ``|∂w/∂θ|`` (the shadow edges). Measured on
  ``scan_soft``: ``L_vx`` is 20–25 % short, and ``L_ωz`` (about the contact
  point, the difference of the exact rotation and ``radius · L_vx``) is
  0.25 in magnitude where the images give 0.12–0.14. The radial motion of a shadow's start
  (with vy) is left out: the vy column is the least reliable;
- the out-of-plane columns (vz, ωx, ωy) are zero: the map of the next slice is
  not known from this one.

A linear probe has parallel lines at ``x_i``: ``g_vx = −1`` (exact, a lateral
slide carries a ray-wise map rigidly), ``g_vy = 0`` and ``g_ωz = y_s`` (the
effective depth; the lines' direction in the tissue also turns, which is left
out); ``g' = 0``.

The map needs the scan lines, hence the probe's geometry: the feature's
``geometry``, ``radius`` and ``fov`` must be the device's (a frame whose width
does not match them stops the run with status ``error``).
"""
from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ...errors import FeatureLost, StopRun
from ...figures.views import Shape
from ...modality.ultrasound.frame import UsFrame
from ...registry import register
from ...sections.moments import centroid
from ..base import Feature, FeatureParams
from .moments import UsSectionParams, _UsMomentFeature

__all__ = ["confidence_map", "barycentre_interaction", "UsConfidenceFeature", "UsTargetAngleFeature"]

#: Fewest samples of a scan line inside the image for the line to count.
MIN_SAMPLES = 4
#: Share of the lines averaged for the weight at each edge of the fan (4 of 213 here): a line's weight
#: carries ±10 % of speckle, and more lines would blur a shadow edge near the fan's edge.
EDGE_SHARE = 0.02


def confidence_map(env: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Ray-wise confidence ``c = 1 − ∫₀ʳ I² / ∫₀ᴿ I²`` on a scan grid (rows along the lines).

    Parameters
    ----------
    env : ndarray, shape (n_samples, n_lines)
        Envelope (linear amplitude), sample 0 at the probe.
    valid : ndarray of bool, same shape, optional
        Samples inside the image; the others carry no energy and get confidence 0.

    Returns
    -------
    ndarray, shape (n_samples, n_lines), float64
        In [0, 1], non-increasing along each line; 0 on a line with no echo.

    Examples
    --------
    A line with a uniform echo loses its energy linearly; one whose echo stops
    at a reflector (a shadow below) loses it all there.

    >>> env = np.ones((4, 2)); env[2:, 1] = 0.0
    >>> confidence_map(env).round(3).T.tolist()
    [[0.75, 0.5, 0.25, 0.0], [0.5, 0.0, 0.0, 0.0]]
    """
    e2 = np.square(env, dtype=np.float64)
    if valid is not None:
        e2 = e2 * valid
    cum = np.cumsum(e2, axis=0)
    total = cum[-1]
    c = np.zeros_like(cum)
    lit = total > 0
    c[:, lit] = 1.0 - cum[:, lit] / total[lit]
    if valid is not None:
        c *= valid
    return c


def barycentre_interaction(theta, w, g, dg, edge_lines=1):
    """Barycentre ``θq = Σ θ w / Σ w`` of per-line weights and its rows ``∂θq/∂(v, ω)``.

    The weights move as ``ẇ = −(g · twist) ∂w/∂θ`` (a pattern carried in θ at
    the rate ``g(θ)`` per unit twist component); the rows are
    ``(∫ (g + (θ − θq) g') w dθ − [(θ − θq) g w]_edges) / ∫ w dθ``.
    The edge term nearly cancels the first one when the map is uniform, so
    the noise of one line's weight (speckle) would dominate the difference:
    the weight at each edge is the mean over the ``edge_lines`` outermost lines.

    Parameters
    ----------
    theta : ndarray, shape (n,)
        Line coordinates, evenly spaced and increasing (rad or m).
    w : ndarray, shape (n,)
        Non-negative weights, not all zero.
    g, dg : ndarray, shape (n, 6)
        ``g_k(θ)`` and ``∂g_k/∂θ`` for the six twist components.
    edge_lines : int
        Lines averaged for the weight at each edge.

    Returns
    -------
    (float, ndarray of shape (6,))

    Examples
    --------
    A uniform pattern shifted rigidly (``g = 1`` for component 5) keeps its
    barycentre at 0; a dip at θ > 0 puts it at θq < 0, and shifting the dip
    moves θq the other way, by ``−S / (2a − S)``:

    >>> th = np.linspace(-0.5, 0.5, 1001)
    >>> g = np.zeros((1001, 6)); g[:, 5] = 1.0
    >>> q, L = barycentre_interaction(th, np.ones(1001), g, 0 * g); round(q, 9), round(float(L[5]), 6)
    (0.0, 0.0)
    >>> w = np.where(np.abs(th - 0.2) < 0.05, 0.0, 1.0)    # a dip of S ≈ 0.1 in a 1-rad fan
    >>> S = float(1.0 - w.mean())
    >>> q, L = barycentre_interaction(th, w, g, 0 * g)
    >>> round(q / (-0.2 * S / (1 - S)), 2), round(float(L[5]) / (-S / (1 - S)), 2)
    (1.0, 1.0)
    """
    tw = w * (theta[1] - theta[0])          # trapezoidal rule over the fan
    tw[[0, -1]] *= 0.5
    m0 = tw.sum()
    q = float(np.dot(theta, tw) / m0)
    rel = theta - q
    inner = ((g + rel[:, None] * dg) * tw[:, None]).sum(0)
    k = max(1, int(edge_lines))
    edges = rel[-1] * g[-1] * w[-k:].mean() - rel[0] * g[0] * w[:k].mean()
    return q, (inner - edges) / m0


class UsConfidenceParams(FeatureParams):
    type: Literal["us_confidence"] = "us_confidence"
    target: float = Field(0.0, ge=-math.pi / 2, le=math.pi / 2,
                          description="θt, where the confidence barycentre should be: angle from the probe "
                                      "axis (rad, `target_deg` allowed) for a convex probe, lateral position (m) "
                                      "for a linear one; 0: on the axis")
    target_marker: Optional[str] = Field(
        None, description="or: a mesh whose section's angular position (us_target_angle) is θt, measured "
                          "in every frame (Chatelain 2017: the barycentre on the target's direction); "
                          "convex probe only")

    @model_validator(mode="after")
    def _one_target(self):
        if self.target_marker is not None and self.target != 0.0:
            raise ValueError("give θt as 'target' or measure it with 'target_marker', not both")
        return self


@register("feature", "us_confidence")
class UsConfidenceFeature(Feature):
    """``s = θt − θq``: the confidence barycentre brought to θt (Chatelain et al. 2017's image-quality task).

    See the module docstring for the map, the barycentre and ``L``. ``s* = 0``
    whatever the desired slice shows. :meth:`scan` gives the map itself.

    Examples
    --------
    A gel box seen by a convex probe: the barycentre is near the axis.

    >>> from medvs.phantom import load_phantom
    >>> from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
    >>> from medvs.geometry import T_from_pose
    >>> p = dict(geometry="convex", radius=0.02, fov=1.0, depth=0.03, pixel_size=0.0005)
    >>> probe = Us2d(Us2dParams(**p), load_phantom("gel_box"), np.random.default_rng(0))
    >>> f = UsConfidenceFeature(UsConfidenceFeature.Params(), load_phantom("gel_box"))
    >>> s, data = f.measure(probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0))
    >>> abs(float(s[0])) < 0.05, f.interaction(data).shape
    (True, (1, 6))
    """

    Params = UsConfidenceParams
    frame_type = UsFrame
    pins_place = False  # s* = 0 wherever the probe is
    dim = 1
    units = ("rad",)

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.labels = ["qual"]
        self._desired_frame = None
        self._grids = {}
        self._target = None if params.target_marker is None else UsTargetAngleFeature(
            UsTargetAngleParams(marker=params.target_marker), phantom)

    def markers(self) -> list:
        """The target mesh, when θt is measured."""
        return [] if self._target is None else [self.params.target_marker]

    def set_desired(self, frame):
        """Remember the desired frame: its ``s`` is 0 (the barycentre at θt)."""
        self._desired_frame = frame
        if self._target is not None:
            self._target.set_desired(frame)

    def _grid(self, frame):
        """Line coordinates, the cv2.remap tables image → fan (convex), the samples used, the depths."""
        key = (frame.shape, frame.pixel_size, frame.cu, frame.geometry, frame.radius, frame.fov)
        if key not in self._grids:
            (H, W), px = frame.shape, frame.pixel_size
            R, fov = frame.radius, frame.fov
            r = np.arange(H) * px                                   # depth along a line
            if frame.geometry == "linear":
                theta = (np.arange(W) - frame.cu) * px
                self._grids[key] = (theta, None, None, np.ones((H, W), bool), r)
                return self._grids[key]
            theta = np.linspace(-fov / 2, fov / 2, W)
            rr = R + r[:, None]
            mx = rr * np.sin(theta) / px + frame.cu
            my = (rr * np.cos(theta) - R) / px
            # The image is cut at y = 0, so the lines of the fan's flanks enter it deeper: keep the
            # depths every line has, a ring about the array's centre that turns onto itself.
            valid = (mx >= 0) & (mx <= W - 1) & (my >= 0) & (my <= H - 1) \
                & (r[:, None] >= R * (1.0 / math.cos(fov / 2) - 1.0) - 1e-12)
            self._grids[key] = (theta, mx.astype(np.float32), my.astype(np.float32), valid, r)
        return self._grids[key]

    def scan(self, frame):
        """The confidence on the scan grid and what the feature derives from it (cached in the frame).

        Returns
        -------
        dict
            ``theta`` (n_lines,), ``c`` (n_samples, n_lines) the map (sample k at
            depth k · pixel_size along its line), ``w`` the line weights, ``r_s``
            the effective shadow depth (m) and ``valid`` (the samples used).
        """
        key = "us_confidence"                                     # shared by the features of one frame
        if key in frame.cache:
            return frame.cache[key]
        import cv2

        theta, mx, my, valid, r = self._grid(frame)
        env = frame.image("envelope").astype(np.float32)
        if mx is not None:
            env = cv2.remap(env, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        c = confidence_map(env, valid)
        w = c.sum(0)
        # Where each line has lost half its energy, weighted by |∂w/∂θ|: the motion of the pattern
        # matters where w changes across the lines, at the edges of the shadows.
        half = r[np.argmax((c <= 0.5) & valid, axis=0)]
        slope = np.abs(np.gradient(np.convolve(w, np.ones(5) / 5, "same")))
        slope[:5] = slope[-5:] = 0.0                       # the averaging's own edges
        r_s = float(np.dot(slope, half) / slope.sum()) if slope.sum() > 0 else float(r[-1] / 2)
        out = dict(theta=theta, c=c, w=w, r_s=r_s, valid=valid)
        frame.cache[key] = out
        return out

    def measure(self, frame):
        sc = self.scan(frame)
        theta, w = sc["theta"], sc["w"]
        if np.count_nonzero(sc["valid"].sum(0) >= MIN_SAMPLES) < 3 or not w.sum() > 0:
            raise FeatureLost("confidence", "no echo in the image")
        n = len(theta)
        g, dg = np.zeros((n, 6)), np.zeros((n, 6))
        if frame.geometry == "convex":
            R = frame.radius
            rho = R + sc["r_s"]
            cos, sin = np.cos(theta), np.sin(theta)
            g[:, 0], g[:, 1], g[:, 5] = -cos / rho, sin / rho, 1.0 - R * cos / rho
            dg[:, 0], dg[:, 1], dg[:, 5] = sin / rho, cos / rho, R * sin / rho
        else:
            g[:, 0], g[:, 5] = -1.0, sc["r_s"]
        q, L = barycentre_interaction(theta, w, g, dg, round(EDGE_SHARE * n))
        L = -L
        if self._target is None:
            s = self.params.target - q
        else:
            t, data = self._target.measure(frame)
            s = float(t[0]) - q
            L = L + self._target.interaction(data)[0]
        return np.array([0.0 if frame is self._desired_frame else s]), L

    def overlay(self, frame):
        """The scan line through the confidence barycentre θq."""
        sc = self.scan(frame)
        q = float(np.dot(sc["theta"], sc["w"]) / sc["w"].sum())
        r = np.linspace(0.0, frame.shape[0] * frame.pixel_size, 50)
        if frame.geometry == "convex":
            xy = np.column_stack([(frame.radius + r) * np.sin(q), (frame.radius + r) * np.cos(q) - frame.radius])
        else:
            xy = np.column_stack([np.full_like(r, q), r])
        return [(Shape.POLYLINE, frame.to_pixels(xy[xy[:, 1] >= 0]))]

    def interaction(self, L):
        return L[None, :]


class UsTargetAngleParams(UsSectionParams):
    type: Literal["us_target_angle"] = "us_target_angle"


@register("feature", "us_target_angle")
class UsTargetAngleFeature(_UsMomentFeature):
    """``θt = atan2(xg, yg + radius)`` (rad): the scan line through a section's centroid, convex probe.

    The angle from the probe axis, seen from the array's centre (at
    ``y = −radius``), of the centroid ``(xg, yg)`` of a mesh's cross-section;
    ``L`` is the chain rule ``((yg + radius) L_xg − xg L_yg) / ρ²`` on the
    centroid's rows (:mod:`medvs.feature.ultrasound.moments`). One row where
    ``us_centroid`` has two: the lateral centring of Chatelain et al. 2017's
    priority task (``θt → 0`` is ``xg → 0``) without a depth row, which the
    contact force holds.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
    >>> from medvs.geometry import T_from_pose
    >>> ph = load_phantom("gel_box")        # a sphere at x = −12 mm, 22 mm deep
    >>> probe = Us2d(Us2dParams(geometry="convex", radius=0.03, depth=0.04, pixel_size=0.0005), ph,
    ...              np.random.default_rng(0))
    >>> f = UsTargetAngleFeature(UsTargetAngleFeature.Params(marker="sphere"), ph)
    >>> s, data = f.measure(probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0))
    >>> round(float(np.degrees(s[0])), 1)   # atan2(−12, 22 − 2 + 30)
    -13.5
    """

    Params = UsTargetAngleParams
    pins_place = False  # a vessel centred on the axis anywhere along it
    dim = 1
    suffixes = ("theta",)
    units = ("rad",)

    def measure(self, frame):
        if frame.geometry != "convex":
            raise StopRun("error", f"us_target_angle ({self.params.marker}) is the angle of a convex probe's "
                                   f"scan line; this probe is {frame.geometry}: use us_centroid")
        self._radius = frame.radius
        return super().measure(frame)

    def _features(self, m):
        (xg, yg), (gx, gy) = centroid(m)
        Y = yg + self._radius
        rho2 = xg * xg + Y * Y
        return np.array([math.atan2(xg, Y)]), ((Y * gx - xg * gy) / rho2)[None]
