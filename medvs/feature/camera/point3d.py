"""3D point feature: a marker's coordinates in the camera frame."""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...geometry import skew
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ...scenario.base import MAX_MARKERS
from ..base import Feature, MarkersParams
from .pose_source import PoseSource, frame_pose, pose_field

__all__ = ["Point3DFeature"]


class Point3DParams(MarkersParams):
    type: Literal["point3d"] = "point3d"
    markers: list[str] = Field(min_length=1, max_length=MAX_MARKERS,
                               description=f"point markers of the phantom; at most {MAX_MARKERS}")
    pose: PoseSource = pose_field()


@register("feature", "point3d")
class Point3DFeature(Feature):
    """3D points ``cX`` (m) in the camera frame, ``L = [−I₃ | [cX]×]`` per point.

    From ``Ẋ = −v − ω × X`` for a static point.
    """

    frame_type = CameraFrame

    Params = Point3DParams
    units = ("m",)

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names(params.markers, phantom.point_names, "point")
        self.idx = np.array([phantom.point_index(n) for n in params.markers])
        self.dim = 3 * len(self.idx)
        self.labels = [f"{n}_{c}" for n in params.markers for c in "XYZ"]

    def measure(self, frame):
        cTo = frame_pose(frame, self.params.pose)
        X = self.phantom.points[self.idx] @ cTo[:3, :3].T + cTo[:3, 3]
        return X.ravel(), X

    def interaction(self, X):
        L = np.zeros((self.dim, 6))
        for k, Xk in enumerate(X):
            L[3 * k:3 * k + 3, :3] = -np.eye(3)
            L[3 * k:3 * k + 3, 3:] = skew(Xk)
        return L
