"""The target in the needle's tip frame, measured in a 3D ultrasound volume (Chatelain 2015's servo input).

The probe sees the robot-inserted needle (:meth:`~medvs.robot.needle.Needle.shape`, drawn by
:class:`~medvs.modality.ultrasound.us3d.Us3d` as a steel tube) and the target. In the probe frame
(x lateral, y depth, z elevation, metres):

- the tip ``p`` and the shaft axis ``d`` (towards the tip): the RANSAC line of
  :class:`~medvs.feature.ultrasound.volume.Us3dNeedleFeature` on the bright B-mode voxels (or the
  needle's label);
- the target ``c``: the centroid of its mesh's region
  (:class:`~medvs.feature.ultrasound.volume.Us3dTargetFeature`, labels or B-mode);
- the roll of the tip frame about the shaft, which no image of a round shaft shows: the tip
  frame's x axis as the insertion device knows it (its spin encoder, a torsionally stiff
  shaft: :attr:`~medvs.robot.base.Instrument.tip`), made normal to the measured ``d``.

Tip frame ``R = [x, d × x, d]``: ``s = Rᵀ (c − p)``, the target's coordinates in the tip frame
as :class:`~medvs.feature.sensor.needle_target.NeedleTargetFeature` gives them ideally, so that
:mod:`medvs.controller.needle_steering` runs unchanged on ``e = s`` (``s* = 0``: the desired
pose puts the target at the tip). ``L = [−I₃ | [s]×]``: per unit twist of the tip (tip frame),
the target fixed in the tissue (the steering law reads only ``e``).
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...figures.views import Shape
from ...modality.ultrasound.frame3d import Us3dFrame
from ...modality.ultrasound.us3d import echo_radius
from ...registry import register
from ...scenario.base import Vec3
from ..base import Feature, FeatureParams
from .volume import Us3dNeedleFeature, Us3dTargetFeature, _mesh_label, _point_L

__all__ = ["NeedleUs3dFeature"]


class NeedleUs3dParams(FeatureParams):
    type: Literal["needle_us3d"] = "needle_us3d"
    target: str = Field(description="the target's mesh (its 'name' in the phantom's 'meshes')")
    target_source: Literal["labels", "image"] = Field(
        "labels", description="the target's voxels: 'labels' (its label, a segmented lesion) or 'image' "
                              "(the B-mode, as us3d_target)")
    target_polarity: Literal["dark", "bright"] = Field("dark", description="image: a hypoechoic (dark) or "
                                                                           "hyperechoic (bright) target")
    target_threshold: int = Field(110, ge=1, le=254, description="image: grey level of the smoothed B-mode "
                                                                 "that separates the target")
    source: Literal["image", "labels"] = Field(
        "image", description="the needle's voxels: 'image': B-mode voxels of grey level ≥ `threshold`; "
                             "'labels': the needle's label (ideal segmentation)")
    threshold: int = Field(230, ge=1, le=255, description="image: grey level of a needle voxel (as "
                                                          "us3d_needle)")
    inlier_tol: float = Field(0.0008, gt=0.0, le=0.01, description="RANSAC inlier distance to the line "
                                                                   "(m, `inlier_tol_mm` allowed)")
    iterations: int = Field(200, ge=10, le=5000, description="RANSAC hypotheses")
    entry: Vec3 = Field([0.0, -1.0, 0.0], description="probe-frame direction from which the needle enters: "
                                                      "the tip is the line's end the farthest along −entry")
    fit_length: float = Field(0.03, ge=0.002, le=0.2, description="length of shaft (m, `fit_length_mm` "
                                                                   "allowed) around the tip fitted by the "
                                                                   "line: a shaft of radius of curvature R "
                                                                   "bends L²/8R from its chord over L")


@register("feature", "needle_us3d")
class NeedleUs3dFeature(Us3dNeedleFeature):
    """``s = (x, y, z)`` (m): the target in the tip frame, tip and axis from the volume; ``L = [−I₃ | [s]×]``.

    The module docstring gives the frames. It fits the line of the probe's first instrument
    (``frame.instruments``); a frame made without them (the desired view) gives ``s* = 0``.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> f = NeedleUs3dFeature(NeedleUs3dFeature.Params(target="target"), load_phantom("needle_gel"))
    >>> f.labels, f.dim
    (['target_x', 'target_y', 'target_z'], 3)
    """

    Params = NeedleUs3dParams
    frame_type = Us3dFrame
    dim = 3
    units = ("m", "m", "m")

    def __init__(self, params, phantom):
        Feature.__init__(self, params, phantom)
        _mesh_label(self, params.target)  # the target's mesh must exist: a ConfigError otherwise
        self.target = Us3dTargetFeature(Us3dTargetFeature.Params(
            marker=params.target, source=params.target_source, polarity=params.target_polarity,
            threshold=params.target_threshold), phantom)
        self.labels = [f"{params.target}_{c}" for c in "xyz"]

    def needle(self, frame):
        """``(tip (3,), axis (3,), R (3, 3))`` in the probe frame: R's columns the tip frame's axes."""
        if not frame.instruments:
            raise FeatureLost("needle", "occluded or not detected")
        ins = frame.instruments[0]
        mask = frame.image("labels") == frame.instrument_label if self.params.source == "labels" else None
        s, _ = self.fit(frame, mask, echo_radius(ins.radius, frame.voxel_size), "needle", self.params.fit_length)
        p, d = s[:3], s[3:]
        x = ins.tip[:3, 0] - (ins.tip[:3, 0] @ d) * d       # the encoder's roll, normal to the seen axis
        n = np.linalg.norm(x)
        if n < 1e-6:
            raise FeatureLost("needle", "pose not estimable")
        x /= n
        return p, d, np.column_stack([x, np.cross(d, x), d])

    def measure(self, frame):
        """``s`` = the target in the tip frame (3,) m; zeros on a frame without instruments (the desired view)."""
        if frame.instruments is None:
            s = np.zeros(3)
            return s, s
        p, _, R = self.needle(frame)
        c, _ = self.target.measure(frame)
        s = R.T @ (c - p)
        return s, s

    def interaction(self, s):
        return _point_L(s)

    def overlay(self, frame):
        """The tip (a cross) and 20 mm of the fitted axis behind it, and the target as a ``Shape.TARGET`` ring of
        the radius of its region's volume: the place the tip is steered to, not a second tip."""
        if frame.instruments is None:
            raise FeatureLost("needle", "occluded or not detected")
        p, d, _ = self.needle(frame)
        c, r = self.target.sphere(frame)
        return [(Shape.POINTS, frame.to_voxels(p[None])),
                (Shape.POLYLINE, frame.to_voxels(np.array([p - 0.02 * d, p]))),
                (Shape.TARGET, frame.to_voxels(np.array([c, c + [r, 0.0, 0.0]])))]
