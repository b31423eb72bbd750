"""Shared piece of the pose-based features: where the pose ``cTo`` comes from."""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from ...errors import FeatureLost

__all__ = ["PoseSource", "GeometrySource", "frame_pose", "pose_field", "geometry_field", "geometry_pose"]

#: ``ideal``: the true pose; ``pnp``: cv2.solvePnP on the measured point markers;
#: ``homography``: the normalised DLT of the target plane's homography on the same points.
PoseSource = Literal["ideal", "pnp", "homography"]
#: Where the depth or plane in an interaction matrix comes from: the true pose, the
#: desired pose (a constant), or the pose estimated from the measured points (PnP or homography).
GeometrySource = Literal["ideal", "desired", "pnp", "homography"]


def pose_field():
    """The ``pose`` parameter of pose-based features (default ``pnp``)."""
    return Field("pnp", description="pose of the phantom: 'ideal' (true geometry), 'pnp' "
                                    "(cv2.solvePnP on the measured points, estimated intrinsics) or 'homography' "
                                    "(normalised DLT of the target plane z_o = 0 on the same points)")


def frame_pose(frame, method):
    """``cTo`` from ``frame`` by ``method``; FeatureLost, with the frame's reason, when it cannot be estimated."""
    cTo = frame.pose(method)
    if cTo is None:
        raise FeatureLost("pose", frame.pose_failure(method))
    return cTo


def geometry_field(what: str = "depth Z"):
    """The parameter choosing where a feature's depth or plane comes from (default ``ideal``)."""
    return Field("ideal", description=f"where the {what} in L comes from: 'ideal' (true geometry, truth the "
                                      "controller would not have), 'desired' (its value at the desired pose, "
                                      "constant), 'pnp' (the pose cv2.solvePnP estimates from the measured "
                                      "points with the believed intrinsics) or 'homography' (the pose of the "
                                      "target plane's homography, same points)")


def geometry_pose(source, frame, cTo_star):
    """The pose ``cTo`` a depth or plane is computed from, by ``source`` (see :data:`GeometrySource`).

    ``cTo_star`` is the pose at the desired frame (``Feature.set_desired``).

    Examples
    --------
    >>> import numpy as np
    >>> class F:  # a frame whose true pose is the identity
    ...     cTo = np.eye(4)
    >>> float(geometry_pose("desired", F(), 2 * np.eye(4))[0, 0])
    2.0
    """
    if source == "ideal":
        return frame.cTo
    if source == "desired":
        if cTo_star is None:
            raise RuntimeError("a 'desired' depth needs set_desired() with the desired frame")
        return cTo_star
    return frame_pose(frame, source)
