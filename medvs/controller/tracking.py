"""Reference tracking: the reference's velocity fed forward, PI on the error to the reference (Rosa et al. 2013).

Lecture 000 §4, confocal mosaicking: "feedforward for accurate reference motion
tracking; PI controller for rejecting quasi static probe and tissue deformations".
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..registry import register
from ..scenario.base import NonNegFloat, StrictModel
from .pi import PIParams, ProportionalIntegral
from .trajectory import spiral, spiral_length

__all__ = ["Tracking", "TrackingParams", "SpiralReference"]


class SpiralReference(StrictModel):
    """An Archimedean spiral from ``s*``, at constant speed (:func:`~medvs.controller.trajectory.spiral`)."""

    type: Literal["spiral"] = Field("spiral", description="spiral: ρ = pitch θ / 2π from s*, at constant speed")
    pitch: float = Field(gt=0.0, le=1.0, description="distance between turns (feature units: m for a position)")
    speed: float = Field(gt=0.0, le=10.0, description="speed along the path (feature units/s)")
    radius: float = Field(gt=0.0, le=1.0, description="outer radius (feature units); the reference stops there")

    def at(self, t):
        """``(r, ṙ)``: the offset from ``s*`` and its velocity at time ``t`` (s)."""
        return spiral(t, self.pitch, self.speed, self.radius)


class TrackingParams(PIParams):
    type: Literal["tracking"] = "tracking"
    lambda_: NonNegFloat = Field(2.0, alias="lambda", description="proportional gain λ (1/s) on e − r(t); 0 with "
                                                                  "ki = 0: the reference fed forward alone, open loop")
    ki: NonNegFloat = Field(4.0, description="integral gain (1/s²): C(z) = λ + ki Te / (z − 1)")
    reference: SpiralReference = Field(description="the reference r(t) of s − s*, in feature units (2 rows)")

    def task_problems(self, dim):
        """The spiral is 2-D: a task of 2 rows (a position in a plane).

        Examples
        --------
        >>> TrackingParams(reference={"pitch": 1e-3, "speed": 1e-3, "radius": 1e-2}).task_problems(4)[0][1]
        "a task of 2 rows (the spiral's plane), as one 'confocal_position' gives"
        """
        if dim == 2:
            return []
        return [("reference", "a task of 2 rows (the spiral's plane), as one 'confocal_position' gives",
                 f"{dim} rows")]


@register("controller", "tracking")
class Tracking(ProportionalIntegral):
    """Reference tracking ``u = −Ĵ⁺ (C(z){e − r} − ṙ)``: ṙ fed forward, PI ``C(z)`` on the error to r.

    ``e = s − s*`` is the task error of a 2-row task; ``r(t)`` the reference's
    offset from ``s*`` (:class:`SpiralReference`). With ``Ĵ`` exact the
    feedforward alone makes ``ṡ = ṙ``: the robot follows the reference in its own
    frame, and any motion of the target (a drifting tissue) stays in the error;
    the PI removes it, a constant drift velocity without steady error (type 2 with
    the robot's integrator). ``λ = ki = 0`` is that open loop, the robot alone.

    Examples
    --------
    >>> import numpy as np
    >>> from medvs.controller.base import TaskState
    >>> c = Tracking(TrackingParams(**{"lambda": 0.0, "ki": 0.0, "reference":
    ...              {"pitch": 1e-3, "speed": 1e-3, "radius": 1e-2}}))
    >>> c.reset(0.1, 0, 2, 2)
    >>> J = np.array([[1.0, 0.0, 0, 0, 0, 0], [0.0, 1.0, 0, 0, 0, 0]])
    >>> task = TaskState(0.0, 0.1, np.zeros(2), J, J, np.eye(6)[:, :2])
    >>> (np.round(c.step(task) * 1e3, 9) + 0.0).tolist()   # the spiral's start velocity, 1 mm/s along +x
    [1.0, 0.0]
    """

    Params = TrackingParams

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._sq, self._max, self._n = 0.0, 0.0, 0

    def demand(self, task):
        r, r_dot = self.params.reference.at(task.t)
        e_r = task.e - r
        sq = float(e_r @ e_r)
        self._sq, self._max, self._n = self._sq + sq, max(self._max, sq), self._n + 1
        return self.demand_from(e_r) - r_dot

    def info(self) -> dict:
        """The reference's duration (s), when the spiral reaches its outer radius, and the RMS and largest
        *measured* tracking error ``‖e − r‖`` over the run (feature units: m for a position).

        The run's ``e = s − s*`` is the offset from the start, which the reference moves; this is the error
        the law acts on.
        """
        ref = self.params.reference
        n = max(self._n, 1)
        return {"reference_duration_s": spiral_length(ref.pitch, ref.radius) / ref.speed,
                "tracking_error_rms": (self._sq / n) ** 0.5, "tracking_error_max": self._max ** 0.5}
