"""Depth feature ``log(Z/Z*)`` of one point marker (2.5D visual servoing)."""
from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ..base import Feature, MarkerParams
from .pose_source import PoseSource, frame_pose, pose_field

__all__ = ["DepthFeature"]


class DepthParams(MarkerParams):
    type: Literal["depth"] = "depth"
    marker: str = Field(description="the point marker whose depth is regulated")
    pose: PoseSource = pose_field()


@register("feature", "depth")
class DepthFeature(Feature):
    """``s = log(Z/Z*)`` (no unit), s* = 0, ``L = [0, 0, −1/Z, −y, x, 0]`` (Malis et al. 1999).

    Z is the marker's depth in the current camera frame, Z* at the desired pose
    (:meth:`set_desired`), both from the pose given by ``pose``.
    """

    frame_type = CameraFrame

    Params = DepthParams
    dim = 1
    units = ("",)  # a log of a ratio

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names([params.marker], phantom.point_names, "point", field="marker")
        self.P = phantom.points[phantom.point_index(params.marker)]
        self.labels = [f"logZ_{params.marker}"]
        self.Z_star = None

    def _point(self, frame):
        cTo = frame_pose(frame, self.params.pose)
        return cTo[:3, :3] @ self.P + cTo[:3, 3]

    def set_desired(self, frame):
        """Record the desired depth Z* (m) from the frame seen at the desired pose."""
        self.Z_star = float(self._point(frame)[2])

    def measure(self, frame):
        X = self._point(frame)
        if X[2] <= 0:
            raise FeatureLost(f"point {self.params.marker}", "behind the camera")
        return np.array([math.log(X[2] / self.Z_star)]), X

    def interaction(self, X):
        x, y, Z = X[0] / X[2], X[1] / X[2], X[2]
        return np.array([[0.0, 0.0, -1.0 / Z, -y, x, 0.0]])
