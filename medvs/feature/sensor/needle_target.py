"""The target seen from the needle tip: its coordinates in the tip frame."""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...geometry import skew
from ...modality.sensor.needle_tracker import NeedleTipFrame
from ...registry import register
from ..base import Feature, MarkerParams

__all__ = ["NeedleTargetFeature"]


class NeedleTargetParams(MarkerParams):
    type: Literal["needle_target"] = "needle_target"
    marker: str = Field(description="the point marker of the phantom at the target's centre")


@register("feature", "needle_target")
class NeedleTargetFeature(Feature):
    """``s = (x, y, z)`` (m): the target in the tip frame, ``L = [−I₃ | [s]×]``.

    x and y are the target's normal distances to the needle axis in the tip's
    two orthogonal planes (x–z and y–z), z its depth ahead of the tip. For a
    target fixed in the tissue ``ṡ = −v − ω × s``, ``(v, ω)`` the tip twist in
    the tip frame. The scenario's desired pose puts the target at the tip, so
    that ``s* = 0`` and ``e = s``: what :mod:`medvs.controller.needle_steering` reads.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> f = NeedleTargetFeature(NeedleTargetFeature.Params(marker="target"), load_phantom("needle_gel"))
    >>> cTo = T_from_pose([0, 0, 0], [np.pi, 0, 0])  # tip at the surface, pointing down into the gel
    >>> s, X = f.measure(NeedleTipFrame(0.0, cTo, np.zeros(3)))
    >>> np.round(s * 1e3, 9).tolist()
    [12.0, 9.0, 80.0]
    """

    Params = NeedleTargetParams
    frame_type = NeedleTipFrame
    dim = 3
    units = ("m", "m", "m")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names([params.marker], phantom.point_names, "point", "marker")
        i = phantom.point_index(params.marker)
        self.p = phantom.points[i]
        #: the target's radius (m), for plots
        self.radius = phantom.spec.markers.points[i].radius
        self.labels = [f"{params.marker}_{c}" for c in ("x", "y", "z")]

    def true_target_in(self, cTo) -> np.ndarray:
        """The target in the frame where the phantom is at ``cTo``, shape (3,) (m)."""
        return cTo[:3, :3] @ self.p + cTo[:3, 3]

    def true_target(self, frame) -> np.ndarray:
        """The target in the tip frame, without the tracker's error, shape (3,) (m)."""
        return self.true_target_in(frame.cTo)

    def measure(self, frame):
        X = self.true_target_in(frame.cTo) + frame.offset
        return X, X

    def interaction(self, X):
        L = np.zeros((3, 6))
        L[:, :3] = -np.eye(3)
        L[:, 3:] = skew(X)
        return L
