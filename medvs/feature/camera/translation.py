"""Translation feature for PBVS: where the camera is, seen from the desired camera frame."""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...geometry import inverse, skew
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ..base import Feature, FeatureParams
from .pose_source import PoseSource, frame_pose, pose_field

__all__ = ["TranslationFeature"]


class TranslationParams(FeatureParams):
    type: Literal["translation"] = "translation"
    of: Literal["camera_in_desired", "object_in_camera"] = Field(
        "camera_in_desired",
        description="camera_in_desired: s = c*t_c, s* = 0 (straight camera path with θu); "
                    "object_in_camera: s = ct_o, s* = c*t_o (straight path of the target)")
    pose: PoseSource = pose_field()


@register("feature", "translation")
class TranslationFeature(Feature):
    """3D translation (m): ``c*t_c`` with ``L = [c*Rc | 0]``, or ``ct_o`` with ``L = [−I | [ct_o]×]``."""

    frame_type = CameraFrame

    Params = TranslationParams
    dim = 3
    labels = ["tx", "ty", "tz"]
    units = ("m", "m", "m")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.cdTo = np.eye(4)

    def set_desired(self, frame):
        """Record the desired pose ``c*To`` from the frame seen at the desired pose."""
        self.cdTo = frame_pose(frame, self.params.pose)

    def measure(self, frame):
        cTo = frame_pose(frame, self.params.pose)
        if self.params.of == "object_in_camera":
            t = cTo[:3, 3].copy()
            return t, t
        cdTc = self.cdTo @ inverse(cTo)
        return cdTc[:3, 3].copy(), cdTc[:3, :3]

    def interaction(self, data):
        L = np.zeros((3, 6))
        if self.params.of == "object_in_camera":
            L[:, :3] = -np.eye(3)
            L[:, 3:] = skew(data)
        else:
            L[:, :3] = data
        return L
