"""Pose of a fiducial frame of rods from one slice, as a PBVS feature (look-then-move, RCM-PAKY).

The slice (CT, MRI) measures where the rods cross it (``SliceFrame.rod_points``);
:mod:`medvs.sections.rods` turns the points into the pose ``cTo`` of the
fiducial (phantom) frame in the slice frame c, by least squares on all the
rods or by the N-localizer's distance ratios. The feature is then that of
PBVS with ``translation`` (camera_in_desired) and ``thetau``:
``s = (c*t_c, θu(c*R_c))`` with ``c*Tc = c*To · cTo⁻¹``, ``s* = 0``, and
``L = [[c*R_c, 0], [0, Lω(θu)]]`` (:func:`medvs.geometry.transforms.thetau_interaction`).
The desired pose c*To is estimated the same way from the desired frame.

Why a feature of its own rather than a third pose source of ``translation``
and ``thetau``: those read a camera frame's ``pose(method)`` (PnP on image
points); a slice frame has no camera, and the rods' model (their axes, from
the phantom's meshes) and the choice of method belong to this feature.

The rod points come from ``SliceFrame.rod_points`` without a tracker: the
blobs of each slice are labelled by the frame's pattern alone
(:meth:`~medvs.modality.slice.frame.SliceFrame.labelled`, no pose assumed), as
an operator labels the rods' blobs in each scan; in look-then-move the frame
moves by millimetres between looks, beyond a tracker's gate. The Gauss–Newton start is the linear one, or the previous
estimate when the linear start is singular.

A pose the rods cannot give (too few rods, parallel ones, a singular N) raises
FeatureLost with the rank: the run ends ``target_lost``, never with a wrong pose.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import ConfigError, FeatureLost
from ...geometry import inverse, thetau_from_rotation, thetau_interaction
from ...figures.views import Shape
from ...modality.slice.frame import SliceFrame
from ...registry import register
from ...sections.crossings import thin_axes
from ...sections.rods import pose_from_n_localizer, pose_from_rods
from ..base import Feature, MarkersParams

__all__ = ["RodPoseFeature", "n_ends"]


def n_ends(a, diag, b):
    """Ends ``(e0, e1)`` (2, 3) of an N's diagonal: its closest points to the axes of parallels a and b.

    Parameters
    ----------
    a, diag, b : tuple of ndarray
        ``(p0, d)`` of the first parallel rod, the diagonal and the second parallel (phantom frame, m).

    Examples
    --------
    >>> z = np.array([0.0, 0.0, 1.0])
    >>> e = n_ends((np.zeros(3), z), (np.array([0.025, 0, 0]), np.array([0.5, 0, 0.6])), (np.array([0.05, 0, 0]), z))
    >>> (e * 1e3).round(6).tolist()
    [[0.0, 0.0, -30.0], [50.0, 0.0, 30.0]]
    """
    p, u = diag[0], diag[1] / np.linalg.norm(diag[1])

    def foot(rod):
        # The point p + λu nearest the line q + μv: (I − vvᵀ)(p + λu − q) ⟂ u.
        q, v = rod[0], rod[1] / np.linalg.norm(rod[1])
        Pu = u - v * (v @ u)
        return p + u * (Pu @ (q - p)) / (Pu @ u)

    return np.array([foot(a), foot(b)])


class RodPoseParams(MarkersParams):
    type: Literal["rod_pose"] = "rod_pose"
    markers: list[str] = Field(min_length=2, max_length=32,
                               description="the rod meshes of the fiducial frame (their 'name' in the "
                                           "phantom's 'meshes'); for n_localizer, by N: first parallel, "
                                           "diagonal, second parallel; 2 … 32 rods")
    method: Literal["least_squares", "n_localizer"] = Field(
        "least_squares", description="least_squares: Gauss–Newton on the in-slice crossing residuals of all "
                                     "the rods (≥ 4); n_localizer: the Brown–Roberts–Wells distance ratios "
                                     "of each N and absolute orientation (≥ 3 N's)")
    source: Literal["ideal", "image"] = Field(
        "image", description="the rod points: 'ideal' (the centroid of each rod's section) or 'image' (the "
                             "blobs of the rendered slice)")


@register("feature", "rod_pose")
class RodPoseFeature(Feature):
    """``s = (c*t_c, θu(c*R_c))`` (m, rad) from the pose the slice's rod points give (module docstring).

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.modality.slice.scanner import Slice, SliceParams
    >>> from medvs.geometry import T_from_pose
    >>> ph = load_phantom("n_localizer")
    >>> rods = [f"n{i}{c}" for i in (1, 2, 3) for c in "adb"]
    >>> f = RodPoseFeature(RodPoseFeature.Params(markers=rods, source="ideal"), ph)
    >>> scanner = Slice(SliceParams(mode="ideal"), ph, np.random.default_rng(0))
    >>> f.set_desired(scanner.acquire(T_from_pose([0, 0, 0], [0, 0, 0]), 0.0))
    >>> cTo = T_from_pose([0.002, 0, 0.005], [0.05, 0, 0])
    >>> s, data = f.measure(scanner.acquire(cTo, 0.0))
    >>> bool(np.abs(s[:3] - inverse(cTo)[:3, 3]).max() < 1e-9), (np.round(s[3:], 9) + 0.0).tolist()
    (True, [-0.05, 0.0, 0.0])
    >>> f.interaction(data).shape
    (6, 6)
    """

    Params = RodPoseParams
    frame_type = SliceFrame
    dim = 6
    labels = ["tx", "ty", "tz", "tux", "tuy", "tuz"]
    units = ("m", "m", "m", "rad", "rad", "rad")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names(params.markers, [m.name for m in phantom.spec.meshes], "mesh")
        axes = [(p0, d) for p0, d, _r in thin_axes(phantom, params.markers, "a rod")]
        self.p0, self.d = np.array([a[0] for a in axes]), np.array([a[1] for a in axes])
        if params.method == "n_localizer":
            if len(axes) % 3 or len(axes) < 9:
                raise ConfigError(phantom.file, "markers", "the rods of ≥ 3 N's, by N: parallel, diagonal, "
                                  "parallel", f"{len(axes)} rods")
            self.ends = np.array([n_ends(*axes[i:i + 3]) for i in range(0, len(axes), 3)])
        self.cdTo = None
        self._last = None           # the last estimate: the next Gauss–Newton start

    def pose(self, frame):
        """The estimated ``cTo`` (4, 4) of ``frame``; FeatureLost (with the rank) when it is not estimable."""
        q = frame.rod_points(self.params.markers, self.params.source)
        if self.params.method == "n_localizer":
            r = pose_from_n_localizer(q.reshape(-1, 3, 2), self.ends)
        else:
            r = pose_from_rods(q, self.p0, self.d)
            if r.status == "no_start" and self._last is not None:
                r = pose_from_rods(q, self.p0, self.d, init=self._last)
        if r.sTf is None:
            raise FeatureLost("pose", f"not estimable: {r.status}, {r.detail}")
        self._last = r.sTf
        return r.sTf

    def set_desired(self, frame):
        """Record the desired pose ``c*To``, estimated from the frame seen at the desired pose."""
        self.cdTo = self.pose(frame)

    def measure(self, frame):
        cdTc = self.cdTo @ inverse(self.pose(frame))
        tu = thetau_from_rotation(cdTc[:3, :3])
        return np.concatenate([cdTc[:3, 3], tu]), (cdTc[:3, :3], tu)

    def interaction(self, data):
        R, tu = data
        L = np.zeros((6, 6))
        L[:3, :3] = R
        L[3:, 3:] = thetau_interaction(tu)
        return L

    def overlay(self, frame):
        """The measured rod points."""
        return [(Shape.POINTS, frame.to_pixels(frame.rod_points(self.params.markers, self.params.source)))]
