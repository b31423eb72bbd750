"""θu feature: the rotation between the current and the desired camera frames."""
from __future__ import annotations

from typing import Literal

import numpy as np

from ...geometry import inverse, thetau_from_rotation, thetau_interaction
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ..base import Feature, FeatureParams
from .pose_source import PoseSource, frame_pose, pose_field

__all__ = ["ThetaUFeature"]


class ThetaUParams(FeatureParams):
    type: Literal["thetau"] = "thetau"
    pose: PoseSource = pose_field()


@register("feature", "thetau")
class ThetaUFeature(Feature):
    """Rotation θu of c*Rc (rad), from the current and desired poses; s* = 0.

    ``L = [0₃ | Lω]`` (:func:`~medvs.geometry.transforms.thetau_interaction`). The desired pose comes from
    the desired frame (:meth:`set_desired`), estimated with the same method.
    """

    frame_type = CameraFrame

    Params = ThetaUParams
    dim = 3
    labels = ["tux", "tuy", "tuz"]
    units = ("rad", "rad", "rad")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.cdTo = None

    def set_desired(self, frame):
        """Record the desired pose ``c*To`` from the frame seen at the desired pose."""
        self.cdTo = frame_pose(frame, self.params.pose)

    def measure(self, frame):
        cdTc = self.cdTo @ inverse(frame_pose(frame, self.params.pose))
        tu = thetau_from_rotation(cdTc[:3, :3])
        return tu, tu

    def interaction(self, tu):
        L = np.zeros((3, 6))
        L[:, 3:] = thetau_interaction(tu)
        return L
