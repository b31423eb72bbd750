"""The laser pointer's spot as an image feature, ``s = (x, y)``, its depth from triangulation (paper 004)."""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...modality.camera.frame import CameraFrame
from ...registry import register
from ..base import Feature, FeatureParams
from .point import point_interaction

__all__ = ["LaserSpotFeature", "spot_interaction"]

#: Smallest |cos| between the beam and the surface normal: at grazing incidence the spot runs off.
GRAZING = 1e-3


def spot_interaction(x, y, Z, u, n):
    """Interaction matrix of a laser spot that slides on the surface as the camera moves.

    The beam ``o + t u`` is fixed in the camera frame; the spot ``P = Z (x, y, 1)``
    is where it meets the tangent plane ``n·X = n·P``. For a static surface,
    ``ṫ = (−n·v + (n × P)·ω) / (n·u)``, and the spot's image moves along its
    epipolar line ``(u_x − x u_z, u_y − y u_z)``:

    ``L = [u_x − x u_z; u_y − y u_z] [−nᵀ, (n × P)ᵀ] / (Z n·u)`` (rank 1).

    A fixed surface point would have :func:`~medvs.feature.camera.point.point_interaction`.

    Parameters
    ----------
    x, y : float
        Normalised image coordinates of the spot.
    Z : float
        Its depth (m), > 0.
    u : ndarray, shape (3,)
        Unit beam direction, camera frame.
    n : ndarray, shape (3,)
        Surface normal at the spot, camera frame (either sign).

    Returns
    -------
    ndarray, shape (2, 6)
        ``(ẋ, ẏ)`` per camera twist ``(v, ω)`` in the camera frame.

    Examples
    --------
    >>> u = np.array([-np.cos(1.2), 0.0, np.sin(1.2)])
    >>> L = spot_interaction(0.0, 0.0, 0.05, u, np.array([0.0, 0.0, 1.0]))
    >>> (np.round(L[:, :3], 4) + 0.0).tolist()   # v_x, v_y slide the plane in itself: the spot stays
    [[0.0, 0.0, 7.7756], [0.0, 0.0, 0.0]]
    """
    P = Z * np.array([x, y, 1.0])
    nu = float(n @ u)
    epi = np.array([u[0] - x * u[2], u[1] - y * u[2]])
    return np.outer(epi, np.concatenate([-n, np.cross(n, P)])) / (Z * nu)


class LaserSpotParams(FeatureParams):
    type: Literal["laser_spot"] = "laser_spot"
    interaction: Literal["sliding", "fixed_point"] = Field(
        "sliding", description="sliding: the spot's true L (it slides on the surface, along its epipolar line); "
                               "fixed_point: a surface point's L at the laser depth, as paper 004's (28)")
    normal: Literal["frontal", "ideal"] = Field(
        "frontal", description="the surface normal in the sliding L: frontal (a plane facing the camera, what "
                               "the laser alone tells) or ideal (the true normal at the spot)")


@register("feature", "laser_spot")
class LaserSpotFeature(Feature):
    """The laser spot (x, y), normalised by the believed intrinsics, with its triangulated depth.

    ``s = (x, y)``; the depth is :meth:`CameraFrame.laser_depth` (paper 004's formula (6),
    with the believed pointer and intrinsics). The endoscope needs a ``laser``. Lost
    when the beam hits nothing, the spot is out of view or hidden, or not found in the image.
    """

    frame_type = CameraFrame
    Params = LaserSpotParams
    dim = 2
    labels = ["spot_x", "spot_y"]
    units = ("", "")

    def measure(self, frame):
        spot = frame.laser
        if spot is None:
            raise RuntimeError("the laser_spot feature needs an endoscope with a 'laser'")
        if spot.px is None:
            raise FeatureLost("laser spot", spot.lost)
        Z = frame.laser_depth()
        if Z is None:
            raise FeatureLost("laser spot", "its line of sight misses the believed beam: no depth")
        x, y = frame.camera.normalize(spot.px[None])[0]
        n = spot.normal if self.params.normal == "ideal" else np.array([0.0, 0.0, 1.0])
        if abs(n @ spot.beam.direction) < GRAZING:
            raise FeatureLost("laser spot", "the beam grazes the surface")
        return np.array([x, y]), (x, y, Z, n, spot.beam.direction)

    def interaction(self, data):
        x, y, Z, n, u = data
        if self.params.interaction == "fixed_point":
            return point_interaction(np.array([x]), np.array([y]), np.array([Z]))
        return spot_interaction(x, y, Z, u, n)
