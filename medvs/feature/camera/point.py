"""2D image point features ``s = (x, y)`` in normalised coordinates."""
from __future__ import annotations

from typing import Literal, Union

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ...scenario.base import MAX_MARKERS
from ..base import Feature, MarkersParams
from .pose_source import GeometrySource, geometry_field, geometry_pose

__all__ = ["PointFeature", "point_interaction", "lost_point"]


def point_interaction(x, y, Z):
    """Interaction matrix of image points (Espiau, Chaumette, Rives 1992).

    ``L = [[-1/Z, 0, x/Z, x y, -(1+x²), y], [0, -1/Z, y/Z, 1+y², -x y, -x]]``
    per point, rows interleaved (x1, y1, x2, y2, ...).

    Parameters
    ----------
    x, y : ndarray, shape (n,)
        Normalised image coordinates (x = X/Z, y = Y/Z).
    Z : ndarray, shape (n,)
        Depths in the camera frame (m), > 0.

    Returns
    -------
    ndarray, shape (2n, 6)
        Relates ``(ẋ, ẏ)`` to the camera twist ``(v, ω)`` in the camera frame.

    Examples
    --------
    >>> point_interaction(np.array([0.0]), np.array([0.0]), np.array([0.5]))
    array([[-2.,  0.,  0.,  0., -1.,  0.],
           [ 0., -2.,  0.,  1., -0., -0.]])
    """
    # Built from Python floats: a handful of points is the common case, and one
    # array construction beats a dozen strided numpy assignments there.
    rows = []
    for xi, yi, zi in zip(x.tolist(), y.tolist(), Z.tolist()):
        iz = 1.0 / zi
        rows.append((-iz, 0.0, xi * iz, xi * yi, -(1.0 + xi * xi), yi))
        rows.append((0.0, -iz, yi * iz, 1.0 + yi * yi, -xi * yi, -xi))
    return np.array(rows)


class PointParams(MarkersParams):
    type: Literal["point"] = "point"
    markers: list[str] = Field(min_length=1, max_length=MAX_MARKERS,
                               description=f"point markers of the phantom, in order; at most {MAX_MARKERS}")
    depth: Union[GeometrySource, Literal["laser"]] = Field(
        "ideal", description=geometry_field("depth Z of each point").description
        + "; or 'laser': the laser spot's triangulated depth, for every point (an endoscope with a laser, paper 004)")


@register("feature", "point")
class PointFeature(Feature):
    """Image points (x, y) in normalised coordinates, with depth Z for the interaction matrix.

    ``s = (x1, y1, ..., xn, yn)``, no unit (normalised by the estimated focal
    length); ``L`` is :func:`point_interaction` evaluated at the measured
    ``(x, y)`` and the depth given by ``depth``.

    Notes
    -----
    Where it fails (image mode, ``device.extraction: robust``; measured in
    ``tests/test_robust_extraction.py``, docs/devices.md "Image processing under
    the tip light"): a saturated highlight that bites a dot's outline moves its
    centroid away from the highlight (a 4.5 px highlight on a 9 px dot: up to
    0.6 px; naive thresholding 2.2 px); a highlight covering the dot loses it; a
    dot of radius over ≈ 24 px (area over half the local-mean box, 0.5 · 61² px² at
    320 × 240) is taken for a shadow and lost; a dot under the sensor's black level + 3 DN (beyond the light's range) is not found; one touching
    the unlit background merges with it. In the lit image without highlights the
    dots are found within 0.1 px RMS.
    """

    frame_type = CameraFrame

    Params = PointParams
    units = ("", "")  # normalised image coordinates

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names(params.markers, phantom.point_names, "point")
        self.idx = np.array([phantom.point_index(n) for n in params.markers])
        # A run of consecutive markers (the usual order) reads the frame's arrays as views: no fancy-index copy.
        first = int(self.idx[0])
        consecutive = np.array_equal(self.idx, np.arange(first, first + len(self.idx)))
        self._take = slice(first, first + len(self.idx)) if consecutive else self.idx
        self.dim = 2 * len(self.idx)
        self.labels = [f"{n}_{c}" for n in params.markers for c in "xy"]
        self.cTo_star = None

    def measure(self, frame):
        idx = self._take
        vis = frame.points_visible[idx]
        if not vis.all():
            raise lost_point(self.params.markers, vis)
        xy = frame.camera.normalize(frame.points_px[idx])
        if self.params.depth == "ideal":
            Z = frame.points_depth[idx]
        elif self.params.depth == "laser":
            Zl = frame.laser_depth()
            if Zl is None:
                raise FeatureLost("laser depth", "the laser spot is not seen, or its line of sight misses the "
                                                  "believed beam")
            Z = np.full(len(self.idx), Zl)
        else:
            cTo = geometry_pose(self.params.depth, frame, self.cTo_star)
            Z = self.phantom.points[idx] @ cTo[2, :3] + cTo[2, 3]
        return xy.ravel(), (xy[:, 0], xy[:, 1], Z)

    def set_desired(self, frame):
        """Keep the desired pose, for ``depth: desired``."""
        self.cTo_star = frame.cTo

    def interaction(self, data):
        return point_interaction(*data)


def lost_point(markers, visible) -> FeatureLost:
    """The loss of the first of ``markers`` not ``visible`` (bool, one per marker).

    Examples
    --------
    >>> str(lost_point(["P1", "P2"], np.array([True, False])))
    'point P2: outside the image, occluded or not detected'
    """
    return FeatureLost(f"point {markers[int(np.argmin(visible))]}", "outside the image, occluded or not detected")
