"""Scripted aperiodic motions: a constant-velocity drift and a step displacement.

Both are ``D(t) = displacement(g(t) v, g(t) w, center)`` for a fixed
translation ``v`` and rotation vector ``w``: ``g`` is the elapsed time since
the start for the drift (so ``v`` and ``w`` are velocities), and a unit step
for the step. They model what a repetitive controller cannot reject: slow
organ drift, patient motion, a bump of the table.
"""
from __future__ import annotations

from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..registry import register
from ..scenario.base import ANGLE_BOUND, RotationVector, Vec3
from .base import Motion, MotionParams, displacement

__all__ = ["DriftParams", "Drift", "StepParams", "Step"]


def _zero():
    return [0.0, 0.0, 0.0]


class _ScaledDisplacement(Motion):
    """``D(t) = displacement(g(t) translation, g(t) thetau, center)``, identity while ``g(t) = 0``."""

    def __init__(self, params, rng, translation, thetau, center):
        super().__init__(params, rng)
        self._translation = np.asarray(translation, dtype=float)
        self._thetau = np.asarray(thetau, dtype=float) if any(thetau) else None
        self._center = np.asarray(center, dtype=float)

    def gain(self, t):
        """The scalar ``g(t)``."""
        raise NotImplementedError

    def pose_at(self, t):
        g = self.gain(t)
        if g == 0.0:
            return np.eye(4)
        if self._thetau is None:
            return displacement(g * self._translation)
        return displacement(g * self._translation, g * self._thetau, self._center)


class DriftParams(MotionParams):
    type: Literal["drift"] = "drift"
    velocity: Vec3 = Field(default_factory=_zero, description="linear velocity (world frame, m/s)")
    angular_velocity: Vec3 = Field(default_factory=_zero, description="angular velocity ω (world frame, "
                                                                      "rad/s), rotation about center")
    center: Vec3 = Field(default_factory=_zero, description="point the rotation is about (world frame, m)")
    start_time: float = Field(0.0, description="time the drift starts (s); identity before")
    end_time: Optional[float] = Field(None, description="time the drift stops (s), after start_time; the "
                                                        "displacement reached then is kept (a conveyor that "
                                                        "stops); default: never")

    @model_validator(mode="after")
    def _ends_after_start(self):
        if self.end_time is not None and self.end_time <= self.start_time:
            raise ValueError(f"end_time {self.end_time} must come after start_time {self.start_time}")
        return self


@register("motion", "drift")
class Drift(_ScaledDisplacement):
    """Constant-velocity drift: translation v·(t − t0) and rotation ω·(t − t0) about a center, until an end time.

    Parameters
    ----------
    params : DriftParams
    rng : numpy.random.Generator
        Unused (the drift is deterministic).

    Examples
    --------
    >>> m = Drift(DriftParams(velocity=[0.001, 0, 0], start_time=1.0), None)
    >>> m.pose_at(0.5)[:3, 3].tolist(), m.pose_at(3.0)[:3, 3].tolist()
    ([0.0, 0.0, 0.0], [0.002, 0.0, 0.0])
    >>> belt = Drift(DriftParams(velocity=[0, 0.05, 0], start_time=1.0, end_time=3.0), None)
    >>> belt.pose_at(5.0)[:3, 3].round(9).tolist()          # carried 0.1 m, then at rest
    [0.0, 0.1, 0.0]
    """

    Params = DriftParams

    def __init__(self, params: DriftParams, rng):
        super().__init__(params, rng, params.velocity, params.angular_velocity, params.center)

    def gain(self, t):
        p = self.params
        return max(0.0, (t if p.end_time is None else min(t, p.end_time)) - p.start_time)


class StepParams(MotionParams):
    type: Literal["step"] = "step"
    translation: Vec3 = Field(default_factory=_zero, description="translation of the step (world frame, m)")
    thetau: RotationVector = Field(default_factory=_zero,
                                   description="rotation vector θu of the step (rad), about center; its "
                                               f"angle {ANGLE_BOUND}")
    center: Vec3 = Field(default_factory=_zero, description="point the rotation is about (world frame, m)")
    time: float = Field(0.0, description="time of the step (s); identity before, the displacement from then on")


@register("motion", "step")
class Step(_ScaledDisplacement):
    """Step: a fixed displacement applied from a given time on (identity before).

    Parameters
    ----------
    params : StepParams
    rng : numpy.random.Generator
        Unused (the step is deterministic).

    Examples
    --------
    >>> m = Step(StepParams(translation=[0, 0.005, 0], time=2.0), None)
    >>> m.pose_at(1.999)[:3, 3].tolist(), m.pose_at(2.0)[:3, 3].tolist()
    ([0.0, 0.0, 0.0], [0.0, 0.005, 0.0])
    """

    Params = StepParams

    def __init__(self, params: StepParams, rng):
        super().__init__(params, rng, params.translation, params.thetau, params.center)

    def gain(self, t):
        return 1.0 if t >= self.params.time else 0.0
