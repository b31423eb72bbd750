"""Points where fiducial rods cross a CT/MRI slice (N-localizer, Z-frame): IBVS on the slice.

The feature is ``s = (x1, y1, x2, y2, …)``, the crossing of each rod's axis
with the slice plane z = 0, in metres in the slice frame
(:mod:`medvs.modality.slice.frame`: x along the columns, y along the rows).
Its interaction matrix is that of a thin straight object crossing a plane,
:func:`medvs.sections.crossings.crossing_interaction`: the crossing slides along
the rod to stay in the plane, ``L_x = [−1, 0, a, a y, −a x, y]``,
``L_y = [0, −1, b, b y, −b x, −x]`` with ``(a, b) = d_xy / d_z`` from the
rod's direction ``d`` in the slice frame. ``L`` is for the twist of the
scanner relative to the rods; with the scanner fixed and the rods on the robot
(eye-to-hand, RCM-PAKY), the core maps it through the pose of the scanner
(docs/devices.md). The direction ``d`` comes from the rod's model axis moved by
the frame's ``cTo``, as Vitrani's controller knows its forceps.

Sources: ``ideal``, the centroid of the rod's section by the mid-plane (its
exact axis crossing); ``image``, the blobs of the rendered slice
(:meth:`~medvs.modality.slice.frame.SliceFrame.rod_points`): on the run's first
frame and the desired frame labelled by the frame's pattern alone (no pose
assumed), then each rod tracked from its previous detection.
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from ...modality.slice.frame import SliceFrame
from ...registry import register
from ..base import MarkersParams
from ..crossings import CrossingPoints

__all__ = ["RodPointsFeature"]


class RodPointsParams(MarkersParams):
    type: Literal["rod_points"] = "rod_points"
    markers: list[str] = Field(min_length=1, max_length=32,
                               description="the rods (thin meshes: their 'name' in the phantom's 'meshes'), "
                                           "one point (x, y) each, ≤ 32")
    source: Literal["ideal", "image"] = Field(
        "image", description="'ideal': the centroid of the rod's section by the slice plane; 'image': the "
                             "centroid of its blob in the rendered slice (threshold and gate of the device)")


@register("feature", "rod_points")
class RodPointsFeature(CrossingPoints):
    """Crossing points ``(x1, y1, x2, y2, …)`` (m, slice frame) of fiducial rods with a slice.

    See the module docstring for ``L`` and the two sources.

    Examples
    --------
    >>> import numpy as np
    >>> from medvs.phantom import load_phantom
    >>> from medvs.modality.slice.scanner import Slice, SliceParams
    >>> from medvs.geometry import T_from_pose
    >>> ph = load_phantom("z_frame")
    >>> f = RodPointsFeature(RodPointsFeature.Params(markers=["z1", "z2", "z3"], source="ideal"), ph)
    >>> scanner = Slice(SliceParams(), ph, np.random.default_rng(0))

    The slice 10 mm up the frame (phantom z = 10 mm): the diagonal z2 crosses it at y = 10 mm, and
    sliding the frame along the slice normal slides that point along y (a = 0, b = 1):

    >>> s, data = f.measure(scanner.acquire(T_from_pose([0, 0, -0.01], [0, 0, 0]), 0.0))
    >>> np.round(s * 1e3, 6).tolist(), (np.round(f.interaction(data)[3], 6) + 0.0).tolist()
    ([-30.0, -30.0, -30.0, 10.0, -30.0, 30.0], [0.0, -1.0, 1.0, 0.01, 0.03, 0.03])
    """

    thin_kind = "a rod"

    Params = RodPointsParams
    frame_type = SliceFrame

    def measure(self, frame):
        names = self.params.markers
        _xy, dirs = frame.model_points(names)     # FeatureLost for a rod (nearly) in the plane
        # The run's next frame continues the track; the desired frame and frames seen again
        # (a video, a plot) are labelled afresh by the frame's pattern.
        ahead = self.continues(frame)
        previous = self._track[1] if ahead and self._track is not None else None
        pts = frame.rod_points(names, self.params.source, previous)
        if ahead and self.params.source == "image":
            self._track = (frame.t, pts)
        s = pts.ravel()
        return s, (s.copy(), dirs)
