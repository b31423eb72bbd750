"""θu feature: the rotation between the current and the desired camera frames."""
from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ...geometry import inverse, skew, thetau_from_rotation
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ..base import Feature, FeatureParams
from .pose_source import PoseSource, frame_pose, pose_field

__all__ = ["ThetaUFeature", "thetau_interaction"]


def thetau_interaction(tu):
    """``Lω`` of ``s = θu(c*Rc)``, so that ``ṡ = Lω ω`` (ω of the camera, camera frame).

    ``Lω = I + (θ/2)[u]× + (1 − sinc θ / sinc²(θ/2)) [u]×²`` (checked against
    finite differences in the tests; texts using θu of ``cRc*`` flip the signs).

    Parameters
    ----------
    tu : ndarray, shape (3,)
        θu of ``c*Rc`` (rad).

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> thetau_interaction(np.zeros(3))
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    theta = math.sqrt(tu @ tu)
    if theta < 1e-9:
        return np.eye(3)
    U = skew(tu / theta)
    sinc = math.sin(theta) / theta
    sinc_half = math.sin(theta / 2) / (theta / 2)
    return np.eye(3) + (theta / 2) * U + (1 - sinc / sinc_half**2) * (U @ U)


class ThetaUParams(FeatureParams):
    type: Literal["thetau"] = "thetau"
    pose: PoseSource = pose_field()


@register("feature", "thetau")
class ThetaUFeature(Feature):
    """Rotation θu of c*Rc (rad), from the current and desired poses; s* = 0.

    ``L = [0₃ | Lω]`` (:func:`thetau_interaction`). The desired pose comes from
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
