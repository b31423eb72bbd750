"""Points where thin objects cross a 2D ultrasound plane (Vitrani et al. 2005, 2007: two forceps jaws).

A thin straight object (a rod, a string, a needle shaft, one jaw of a forceps)
crosses the image plane z = 0 of the probe frame in one small section; the
feature is the crossing point ``(x, y)`` of its axis, in metres in the probe
frame (x lateral, y axial, docs/ultrasound.md), one pair per object.

Interaction. In the probe frame the axis is the line through the crossing
point ``P = (x, y, 0)`` with unit direction ``d``. For the probe twist
``(v, ω)`` and a static tissue, a tissue point moves as ``Ṗ = −v − ω × P`` and
the crossing slides along the axis to stay in the plane:
``ṗ = Ṗ − (Ṗ_z / d_z) d``. With ``a = d_x / d_z`` and ``b = d_y / d_z``::

    L_x = [−1,  0,  a,  a y,  −a x,   y]
    L_y = [ 0, −1,  b,  b y,  −b x,  −x]

The in-plane columns (vx, vy, ωz) are those of a point of a planar rigid
motion; the out-of-plane ones (vz, ωx, ωy) move the point along the axis's
projection ``(a, b)`` by the tissue's velocity across the plane,
``u_z = −v_z − ω_x y + ω_y x``. A rod in the plane (``d_z → 0``) has no
crossing: the feature is lost below :data:`MIN_DZ`. The axis comes from the
mesh (its principal axis of inertia, its centre of mass, and for a cylinder
its radius from the inertia about that axis), moved by the frame's ``cTo``:
the instrument's model, as Vitrani's controller knows the forceps.

Sources:

- ``ideal``: the centroid of the object's section (``frame.sections``). The
  plane section of a prism is an affine image of its cross-section, so the
  centroid of the cut of a cylinder mesh *is* its axis crossing, exactly.
- ``image``: the echo in the envelope image. A steel jaw reflects from its near
  wall and shadows the rest (docs/ultrasound.md: specular boundary sources and
  the loss ``1 − R²``), so the echo marks the top of the section's ellipse, not
  its centre; the crossing is the echo minus the model offset of that top
  point (:func:`top_offset`). The echo is the −6 dB blob (``cv2.connectedComponents``)
  around the brightest pixel of a window, its envelope-weighted centroid. The
  window is centred on the object's previous detection, as a tracker's:
  only the first frame of a run (and the desired frame) centres it where the
  instrument model puts the echo, standing for the operator's click of
  Vitrani's experiments. The feature is lost when the peak does not stand
  ``contrast_db`` above the window's median (as when the echo moved more than
  ``window`` between two frames).
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...modality.ultrasound.frame import UsFrame
from ...registry import register
from ...scenario.base import PositiveFloat
from ...sections.moments import section_moments
from ..base import MarkersParams
from ..crossings import CrossingPoints

__all__ = ["top_offset", "UsCrossingPointsFeature"]

#: Smallest |d_z| (the sine of the axis's angle to the plane) for which a crossing is measured.
MIN_DZ = 0.1
def top_offset(d, radius):
    """Offset (m) from the centre of a cylinder's section to its point nearest the probe (least y).

    The plane z = 0 cuts the cylinder of radius r and unit direction d in the
    ellipse ``qᵀ M q = r²``, ``M = I − d_xy d_xyᵀ``, whose inverse is
    ``I + d_xy d_xyᵀ / d_z²``; its lowest-y point is ``−r M⁻¹ e_y / sqrt(M⁻¹_yy)``.

    Examples
    --------
    A rod across the plane, tilted in depth by 45°: the section is 1.41 r tall above the axis.

    >>> (np.round(top_offset(np.array([0, 1, 1]) / np.sqrt(2), 1.0), 4) + 0.0).tolist()
    [0.0, -1.4142]
    """
    Minv_xy, Minv_yy = d[0] * d[1] / d[2] ** 2, 1.0 + d[1] ** 2 / d[2] ** 2
    h = radius * np.sqrt(Minv_yy)
    return np.array([-radius * radius * Minv_xy / h, -h])


class UsCrossingPointsParams(MarkersParams):
    type: Literal["us_crossing_points"] = "us_crossing_points"
    markers: list[str] = Field(min_length=1, max_length=16,
                               description="the thin meshes (rods, strings, jaws, a needle shaft; their "
                                           "'name' in the phantom's 'meshes'), one point (x, y) each, ≤ 16")
    source: Literal["ideal", "image"] = Field(
        "ideal", description="'ideal': the centroid of the mesh's section (its axis crossing); 'image': the "
                             "echo in the envelope image, in a window around the model's prediction, minus "
                             "the model offset from the section's top to its centre")
    window: PositiveFloat = Field(0.002, le=0.02, description="image source: half side of the search window "
                                                               "(m, `window_mm` allowed), ≤ 20 mm")
    contrast_db: float = Field(10.0, ge=0.0, le=60.0, description="image source: least peak over the window's "
                                                                   "median envelope (dB) for an echo")


@register("feature", "us_crossing_points")
class UsCrossingPointsFeature(CrossingPoints):
    """Crossing points ``(x1, y1, x2, y2, …)`` (m, probe frame) of thin objects' axes with the image plane.

    See the module docstring for ``L`` and the two sources.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
    >>> from medvs.geometry import T_from_pose
    >>> ph = load_phantom("us_instrument")
    >>> f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["jaw_a", "jaw_b"]), ph)
    >>> probe = Us2d(Us2dParams(depth=0.04, width=0.04), ph, np.random.default_rng(0))
    >>> s, data = f.measure(probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0))
    >>> np.round(s * 1e3, 2).tolist(), f.interaction(data).shape
    ([-4.69, 23.77, 1.77, 25.92], (4, 6))
    """

    Params = UsCrossingPointsParams
    frame_type = UsFrame

    def _model(self, frame, i):
        """The model crossing (2,) and direction (3,) of object i in the probe frame (FeatureLost if parallel)."""
        p0, d, _ = self.axes[i]
        R, t = frame.cTo[:3, :3], frame.cTo[:3, 3]
        p, d = R @ p0 + t, R @ d
        if abs(d[2]) < MIN_DZ:
            raise FeatureLost(f"mesh {self.params.markers[i]}", "its axis lies (nearly) in the image plane")
        return p[:2] - p[2] / d[2] * d[:2], d

    def _echo(self, frame, predicted, what):
        """Envelope-weighted centroid (pixels, (2,)) of the −6 dB blob of the brightest echo near ``predicted``."""
        import cv2

        env = frame.image("envelope")
        H, W = env.shape
        u, v = frame.to_pixels(predicted[None])[0]
        if not (0 <= u <= W - 1 and 0 <= v <= H - 1):
            raise FeatureLost(what, "outside the image")
        r = self.params.window / frame.pixel_size
        u0, u1 = max(int(np.floor(u - r)), 0), min(int(np.ceil(u + r)), W - 1) + 1
        v0, v1 = max(int(np.floor(v - r)), 0), min(int(np.ceil(v + r)), H - 1) + 1
        w = np.asarray(env[v0:v1, u0:u1], np.float64)
        k = int(np.argmax(w))
        peak = w.flat[k]
        if not peak > 10 ** (self.params.contrast_db / 20) * np.median(w):
            raise FeatureLost(what, "occluded or not detected")
        _, lab = cv2.connectedComponents((w >= 0.5 * peak).astype(np.uint8), connectivity=8)
        blob = np.where(lab == lab.flat[k], w, 0.0)
        vv, uu = np.indices(w.shape)
        return np.array([(blob * uu).sum() + u0 * blob.sum(), (blob * vv).sum() + v0 * blob.sum()]) / blob.sum()

    def measure(self, frame):
        s = np.empty(self.dim)
        dirs = []
        # The run's next frame continues the track; the desired frame and frames seen again
        # (a video, a plot) are searched where the model puts the echoes.
        ahead = self.continues(frame)
        track = self._track if ahead else None
        echoes = np.empty((len(self.params.markers), 2))
        for i, name in enumerate(self.params.markers):
            what = f"mesh {name}"
            xy, d = self._model(frame, i)
            if self.params.source == "ideal":
                sections = frame.sections.get(name)
                if not sections:
                    raise FeatureLost(what, "not cut by the image plane")
                m = section_moments(sections, order=1)
                xy = np.array([m[1, 0], m[0, 1]]) / m[0, 0]
            else:
                top = top_offset(d / np.linalg.norm(d), self.axes[i][2])
                echoes[i] = frame.to_metric(self._echo(frame, xy + top if track is None else track[1][i],
                                                       what)[None])[0]
                xy = echoes[i] - top
            s[2 * i:2 * i + 2] = xy
            dirs.append(d)
        if self.params.source == "image" and ahead:
            self._track = (frame.t, echoes)
        return s, (s.copy(), dirs)
