"""The surface profile of an OCT B-scan as three features: a crest's place in the scan and the surface's tilt.

``s = (x_a, y_a, θ)`` in the OCT frame (x lateral, y depth; :mod:`medvs.modality.oct.frame`):

- ``(x_a, y_a)`` (m): the profile's shallowest peak, where a ridge's crest (a convex
  edge of the mesh) crosses the B-scan plane. Its interaction is that of a line
  crossing a plane, :func:`~medvs.sections.crossings.crossing_interaction`, with the
  crest's direction ``d = n₁ × n₂`` from the normals of the two faces that meet there.
- ``θ`` (rad): the slope angle of the chord of the profile between the A-lines at
  ``x = ±span·half_width``, ``θ = atan2(y₊ − y₋, x₊ − x₋)``. Each end's depth moves as
  :func:`~medvs.sections.profile.depth_interaction` says, so
  ``L_θ = Δx (L_{y₊} − L_{y₋}) / (Δx² + Δy²)``.

The three move with the in-plane motion of the scan (vx, vy, ωz of the OCT frame);
the out-of-plane motion moves them only through a crest oblique to the plane or a
surface tilted across it (docs/devices.md, "OCT").

With an OCT in image mode the profile is the surface detected in the B-scan, A-line by
A-line (:meth:`~medvs.modality.oct.frame.OctFrame.surface`): the crest is where the lines
fitted to its two flanks meet, the chord's ends are interpolated between A-lines. One
B-scan cannot tell how the surface runs across its plane, so ``L̂`` takes the crest normal
to the plane (``d = e_z``) and the normals in it (from the profile's slope at the chord's
ends): the goal's geometry.
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...figures.views import Shape
from ...modality.oct.frame import OctFrame
from ...registry import register
from ...sections.crossings import crossing_interaction
from ...sections.profile import depth_interaction, profile_peaks
from ..base import Feature, FeatureParams

__all__ = ["OctProfile", "OctProfileParams", "MIN_SINE"]

#: Least sine of the angle between the crest and the plane, and between the surface and the A-lines.
MIN_SINE = 0.1


#: A-lines each side of the image profile's shallowest one fitted by each flank's line, and at a chord's end.
FIT_LINES = 20


class OctProfileParams(FeatureParams):
    type: Literal["oct_profile"] = "oct_profile"
    span: float = Field(0.9, gt=0.0, le=1.0, description="where the tilt's chord ends: at ±span × the scan's "
                                                         "half width (0 … 1); keep them off the crest")


def _line(x, y):
    """Least-squares ``y = a + b x`` through the points (m): ``(a, b)``."""
    b, a = np.polyfit(x, y, 1)
    return a, b


@register("feature", "oct_profile")
class OctProfile(Feature):
    """A crest's crossing ``(x_a, y_a)`` (m) and the surface tilt ``θ`` (rad) in an OCT B-scan.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import homogeneous
    >>> from medvs.modality.oct.oct import Oct, OctParams
    >>> ph = load_phantom("oct_ridge")
    >>> frame = Oct(OctParams(), ph, None).acquire(homogeneous(np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0.0]]),
    ...                                                         [0, 0.001, 0]), 0.0)
    >>> f = OctProfile(OctProfileParams(), ph)
    >>> s, data = f.measure(frame)
    >>> (np.round(s, 6) + 0.0).tolist()            # the crest 0.42 mm above the flat top, which is level
    [0.0, 0.000576, 0.0]
    >>> (np.round(f.interaction(data), 6) + 0.0).tolist()[2]   # θ turns against ωz
    [0.0, 0.0, 0.0, 0.0, 0.0, -1.0]
    """

    Params = OctProfileParams
    frame_type = OctFrame
    dim = 3
    labels = ["apex_x", "apex_y", "tilt"]
    units = ("m", "m", "rad")
    angular = (2,)

    def measure(self, frame):
        if frame.mode == "image":
            return self._measure_image(frame)
        peaks = profile_peaks(frame.sections, frame.half_width)
        if not peaks:
            raise FeatureLost("OCT crest", "no crest in the B-scan")
        apex, n1, n2 = peaks[0]
        d = np.cross(n1, n2)
        if not abs(d[2]) > MIN_SINE * np.linalg.norm(d):
            raise FeatureLost("OCT crest", "it runs nearly in the B-scan plane")
        xs = np.array([-1.0, 1.0]) * self.params.span * frame.half_width
        y, n = frame.profile(xs)
        if not np.all(np.abs(n[:, 1]) > MIN_SINE):            # NaN: no surface under an end
            raise FeatureLost("OCT tilt", "no surface under an end of its chord")
        return self._features(apex, d, xs, y, n)

    @staticmethod
    def _features(apex, d, xs, y, n):
        s = np.array([apex[0], apex[1], math.atan2(y[1] - y[0], xs[1] - xs[0])])
        return s, (s, d, xs, y, n)

    def _measure_image(self, frame):
        """The features from the surface detected in the B-scan (the module's docstring says how)."""
        Y, found = frame.surface()
        X = frame.a_lines()
        m = FIT_LINES
        j = int(np.argmin(np.where(found, Y, np.inf)))
        if not found[max(j - m, 0):j + m + 1].all() or not m <= j < len(X) - m:
            raise FeatureLost("OCT crest", "no crest inside the B-scan")
        aL, bL = _line(X[j - m:j + 1], Y[j - m:j + 1])
        aR, bR = _line(X[j:j + m + 1], Y[j:j + m + 1])
        if not bL < -MIN_SINE < MIN_SINE < bR:              # depth falls to the crest and rises after it
            raise FeatureLost("OCT crest", "the shallowest point of the profile is no crest")
        xa = (aR - aL) / (bL - bR)
        xs = np.array([-1.0, 1.0]) * self.params.span * frame.half_width
        ends = [np.abs(X - x).argmin() for x in xs]
        if not all(found[max(k - m, 0):k + m + 1].all() for k in ends):
            raise FeatureLost("OCT tilt", "no surface under an end of its chord")
        y, n = np.empty(2), np.zeros((2, 3))
        for i, (x, k) in enumerate(zip(xs, ends)):
            sl = slice(max(k - m, 0), k + m + 1)
            a, b = _line(X[sl], Y[sl])
            y[i], n[i] = a + b * x, (-b, 1.0, 0.0)            # the surface's normal, taken in the plane
        return self._features(np.array([xa, aL + bL * xa]), np.array([0.0, 0.0, 1.0]), xs, y, n)

    def interaction(self, data):
        s, d, xs, y, n = data
        dx, dy = xs[1] - xs[0], y[1] - y[0]
        L_tilt = dx * (depth_interaction(xs[1], y[1], n[1]) - depth_interaction(xs[0], y[0], n[0])) / (dx * dx + dy * dy)
        return np.vstack([crossing_interaction(s[0], s[1], d), L_tilt])

    def overlay(self, frame):
        """The crest's crossing, and the tilt's chord."""
        s, d, xs, y, n = self.measure(frame)[1]
        return [(Shape.POINTS, frame.to_pixels(s[None, :2])),
                (Shape.POLYLINE, frame.to_pixels(np.column_stack([xs, y])))]
