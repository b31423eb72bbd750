"""Reference tracking: the reference's velocity fed forward, PI on the error to it (Rosa et al. 2013).

Lecture 000 §4, confocal mosaicking: "feedforward for accurate reference motion
tracking; PI controller for rejecting quasi static probe and tissue deformations".
The reference is the scenario's moving ``s*(t)`` (``desired.trajectory``), so
that the run's error ``e = s − s*(t)`` is the tracking error.
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..registry import register
from ..scenario.base import NonNegFloat
from .pi import PIParams, ProportionalIntegral

__all__ = ["Tracking", "TrackingParams"]


class TrackingParams(PIParams):
    type: Literal["tracking"] = "tracking"
    lambda_: NonNegFloat = Field(2.0, alias="lambda", description="proportional gain λ (1/s) on e = s − s*(t); 0 "
                                                                  "with ki = 0: the reference fed forward alone, "
                                                                  "open loop")
    ki: NonNegFloat = Field(4.0, description="integral gain (1/s²): C(z) = λ + ki Te / (z − 1)")

    def reference_problems(self, trajectory):
        """The law feeds a moving reference forward: it needs ``desired.trajectory``.

        Examples
        --------
        >>> TrackingParams().reference_problems(None)[0][0]
        'type'
        """
        if trajectory is not None:
            return []
        return [("type", "a scenario with desired.trajectory, the moving s*(t) whose velocity 'tracking' feeds "
                         "forward (or the law 'pi' for a fixed s*)", "no desired.trajectory")]


@register("controller", "tracking")
class Tracking(ProportionalIntegral):
    """Reference tracking ``u = −Ĵ⁺ (C(z){e} − ṡ*)``: ṡ* fed forward, PI ``C(z)`` on ``e = s − s*(t)``.

    ``ṡ*`` is the velocity of the scenario's moving reference (``TaskState.s_star_dot``), which every
    feedback law feeds forward (:class:`~medvs.controller.feedback.FeedbackController`); this law is the
    PI of Rosa et al., whose gains may be 0 and which asks for the moving reference. With ``Ĵ`` exact the
    feedforward alone makes ``ṡ = ṡ*``: the robot follows the reference in its own frame, and any motion
    of the target (a drifting tissue) stays in the error; the PI removes it, a constant drift velocity
    without steady error (type 2 with the robot's integrator). ``λ = ki = 0`` is that open loop, the
    robot alone.

    Examples
    --------
    >>> import numpy as np
    >>> from medvs.controller.base import TaskState
    >>> c = Tracking(TrackingParams(**{"lambda": 0.0, "ki": 0.0}))
    >>> c.reset(0.1, 0, 2, 2)
    >>> J = np.array([[1.0, 0.0, 0, 0, 0, 0], [0.0, 1.0, 0, 0, 0, 0]])
    >>> task = TaskState(0.0, 0.1, np.zeros(2), J, J, np.eye(6)[:, :2], s_star_dot=np.array([1e-3, 0.0]))
    >>> (np.round(c.step(task) * 1e3, 9) + 0.0).tolist()   # the reference's velocity, 1 mm/s along +x
    [1.0, 0.0]
    """

    Params = TrackingParams
