"""The centroid of the visible part of a patch, ``s = (x_g, y_g)``: a feature that survives a cut object."""
from __future__ import annotations

from typing import Literal

import numpy as np

from ...errors import FeatureLost
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ..base import Feature, MarkerParams
from .point import point_interaction

__all__ = ["VisibleCentroidFeature"]


class VisibleCentroidParams(MarkerParams):
    type: Literal["visible_centroid"] = "visible_centroid"


@register("feature", "visible_centroid")
class VisibleCentroidFeature(Feature):
    """Centroid (x_g, y_g) of the part of a patch inside the image, normalised by the believed intrinsics.

    The region is the patch's projection clipped to the image (ideal mode) or
    its pixels of its colour (image mode), cut by the border or not, as the
    first-order moments of paper 004's stage 1B (eqs. 22–24). Lost only when
    none of the patch is in view.

    ``L`` is that of an image point at the centroid, at the depth of the
    patch's plane along its line of sight (the true plane). This is exact for
    the rotation columns only while the region is not cut (a cut region's
    centroid is no material point: the border slides over the patch); stage
    1B uses only ω_x, ω_y.

    Where it fails (image mode): as the moment features (their Notes): a
    highlight's glow over the patch's edge removes that part of the region.
    """

    frame_type = CameraFrame
    Params = VisibleCentroidParams
    dim = 2
    units = ("", "")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names([params.marker], list(phantom.patches), "patch", field="marker")
        self.labels = [f"{params.marker}_vis_x", f"{params.marker}_vis_y"]
        V = phantom.patches[params.marker]
        self._P0, self._n = V.mean(axis=0), np.cross(V[1] - V[0], V[2] - V[0])

    def measure(self, frame):
        m = frame.visible_moments_px[self.params.marker]
        if m is None:
            raise FeatureLost(f"patch {self.params.marker}", "no part of it in the image")
        xy = frame.camera.normalize(np.array([[m[1, 0] / m[0, 0], m[0, 1] / m[0, 0]]]))[0]
        # The patch plane in the camera frame, cut by the line of sight (x, y, 1).
        R, t = frame.cTo[:3, :3], frame.cTo[:3, 3]
        n, P0 = R @ self._n, R @ self._P0 + t
        Z = float(n @ P0) / float(n @ np.array([xy[0], xy[1], 1.0]))
        if not Z > 0.0:
            raise FeatureLost(f"patch {self.params.marker}", "its plane is seen edge-on")
        return xy, (xy[:1], xy[1:], np.array([Z]))

    def interaction(self, data):
        return point_interaction(*data)
