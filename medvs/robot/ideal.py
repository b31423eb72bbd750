"""Ideal velocity-controlled 6-DOF carrier."""
from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field

from ..geometry import exp_twist, rotation_from_thetau
from ..registry import register
from ..scenario.base import ANGLE_BOUND, PositiveFloat, RotationVector, StrictModel
from .base import RobotParams
from .dynamics import DynamicsParams, VelocityRobot

__all__ = ["IdealRobot"]


def _linear_norm(u):
    return math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])


def _angular_norm(u):
    return math.sqrt(u[3] * u[3] + u[4] * u[4] + u[5] * u[5])


class KinematicError(StrictModel):
    """The robot's true motion differs from its model: ``u_real = (1 + scale) blockdiag(R, R) u``."""

    scale: float = Field(0.0, gt=-0.9, lt=1.0, description="relative gain error of the motion (0.1 = +10 %)")
    rotation: RotationVector = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                     description="θu (rad) of the rotation error applied to commanded twists, "
                                                 f"its angle {ANGLE_BOUND}")


class IdealRobotParams(RobotParams):
    type: Literal["ideal"] = "ideal"
    max_linear_velocity: Optional[PositiveFloat] = Field(None, description="saturation |v| (m/s)")
    max_angular_velocity: Optional[PositiveFloat] = Field(None, description="saturation |ω| (rad/s)")
    dynamics: DynamicsParams = Field(default_factory=DynamicsParams,
                                     description="velocity-loop dynamics (default: ideal)")
    kinematic_error: KinematicError = Field(default_factory=KinematicError)


@register("robot", "ideal")
class IdealRobot(VelocityRobot):
    """Ideal 6-DOF carrier: integrates the effector twist it is commanded.

    The command ``u = (v, ω)`` is the twist of the effector in the effector
    frame (m/s, rad/s). Saturation scales the whole twist (keeping its
    direction), the velocity loop follows :class:`VelocityDynamics`, and the
    kinematic error models a wrong robot model (what the look-then-move
    simulation of lecture part 2 perturbs).

    Parameters
    ----------
    params : IdealRobotParams
    wTe : ndarray, shape (4, 4)
        Initial effector pose in the world (base) frame.
    dt : float
        Integration step (s): the control period.

    Examples
    --------
    >>> r = IdealRobot(IdealRobotParams(), np.eye(4), 0.1)
    >>> r.command(np.array([0.1, 0, 0, 0, 0, 0])); r.advance(1.0)
    >>> r.wTe[:3, 3].tolist()
    [0.1, 0.0, 0.0]
    """

    Params = IdealRobotParams
    ndof = 6

    def __init__(self, params: IdealRobotParams, wTe, dt: float, rng=None):  # no noise: rng unused
        super().__init__(params, dt, ((params.max_linear_velocity, _linear_norm),
                                      (params.max_angular_velocity, _angular_norm)))
        self.wTe = np.array(wTe, dtype=float)
        ke = params.kinematic_error
        R = rotation_from_thetau(ke.rotation)
        self._E = None
        if ke.scale != 0.0 or np.any(np.asarray(ke.rotation) != 0.0):
            self._E = np.zeros((6, 6))
            self._E[:3, :3] = self._E[3:, 3:] = (1.0 + ke.scale) * R

    _J = np.eye(6)
    _J.flags.writeable = False

    @property
    def actuation(self):
        """``(1 + scale) blockdiag(R, R)`` of its kinematic error, which turns the command into the twist the
        velocity loop follows, shape (6, 6); None without a kinematic error."""
        return self._E

    def velocity_limits(self):
        """``(max_linear_velocity, max_angular_velocity)`` of its parameters (m/s, rad/s; None: unset)."""
        return self.params.max_linear_velocity, self.params.max_angular_velocity

    def jacobian(self) -> np.ndarray:
        """``eJe``: effector twist per unit command, identity for this carrier, shape (6, 6)."""
        return self._J

    def advance(self, dt: float):
        """Integrate over ``dt`` seconds (the step given at construction) with the exponential map."""
        target = self.u_cmd if self._E is None else self._E @ self.u_cmd
        self.u_real = self.dynamics.step(target)
        self.wTe = self.wTe @ exp_twist(self.u_real, dt)
