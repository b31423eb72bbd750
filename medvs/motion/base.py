"""The motion seam: a rigid 6-DOF displacement of the phantom as a function of time.

A motion gives ``D(t)``, a displacement expressed in the world frame, applied
to the phantom's rest pose: ``wTo(t) = D(t) @ wTo(0)``. A scenario's
``motion:`` is a list; the displacements of its entries compose (translations
add), so breathing plus heartbeat is two entries.
"""
from __future__ import annotations

import numpy as np

from ..scenario.base import StrictModel

__all__ = ["Motion", "MotionParams", "compose", "displacement"]


class MotionParams(StrictModel):
    """What every motion entry has besides its own fields."""

    def relative_to(self, folder) -> "MotionParams":
        """These parameters with their files found from ``folder`` (the scenario's): none here.

        Examples
        --------
        >>> p = MotionParams()
        >>> p.relative_to("scenarios") is p
        True
        """
        return self



def displacement(translation, thetau=None, center=None):
    """World-frame displacement: rotation θu about ``center``, then translation.

    Parameters
    ----------
    translation : array_like, shape (3,)
        m.
    thetau : array_like, shape (3,), optional
        Rotation vector (rad).
    center : array_like, shape (3,), optional
        Point (world frame, m) the rotation is about; the origin by default.

    Returns
    -------
    ndarray, shape (4, 4)

    Examples
    --------
    >>> displacement([0, 0, 0.01])[:3, 3].tolist()
    [0.0, 0.0, 0.01]
    """
    from ..geometry import rotation_from_thetau

    D = np.eye(4)
    t = np.asarray(translation, dtype=float)
    if thetau is not None:
        R = rotation_from_thetau(thetau)
        D[:3, :3] = R
        if center is not None:
            c = np.asarray(center, dtype=float)
            t = t + c - R @ c
    D[:3, 3] = t
    return D


def compose(motions, t):
    """``D(t)`` of a list of motions: the product of their displacements (identity if empty)."""
    D = np.eye(4)
    for m in motions:
        D = m.pose_at(t) @ D
    return D


class Motion:
    """Base class of motions.

    Subclasses define ``Params`` (pydantic, with a ``type`` literal) and
    :meth:`pose_at`; :meth:`harmonics_hz` tells ``medvs analyze`` which
    frequencies to mark.

    Parameters
    ----------
    params : pydantic model
    rng : numpy.random.Generator
        The motion's own stream (cycle-to-cycle variability), seeded by the run.
    """

    def __init__(self, params, rng):
        self.params = params
        self.rng = rng

    def pose_at(self, t: float) -> np.ndarray:
        """Displacement ``D(t)`` (4×4, world frame) at time ``t`` (s)."""
        raise NotImplementedError

    def harmonics_hz(self) -> list:
        """Main frequencies of the motion (Hz), empty for aperiodic motions."""
        return []
