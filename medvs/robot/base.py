"""The robot seam: a carrier that integrates the commands it is given.

A robot owns the pose ``wTe`` of its effector (the frame that carries a
device, a phantom or an instrument) in the world frame. The loop commands it
with ``u`` (its own units: an effector twist for a 6-DOF carrier, joint
velocities for a flexible tip), then advances it by one control period.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Optional

import numpy as np
from pydantic import Field

from ..scenario.base import Pose, StrictModel

__all__ = ["Robot", "RobotParams"]


class RobotParams(StrictModel):
    """What every robot entry has besides its own fields."""

    start: Optional[Pose] = Field(None, description="effector pose wTe (world frame) at t = 0 of a robot "
                                                    "that the start pose does not place (default: identity)")


class Robot(ABC):
    """Base class of robots.

    Subclasses define ``Params`` (a :class:`RobotParams` subclass with a
    ``type`` literal), :attr:`ndof`, :attr:`wTe`, :attr:`u_cmd`,
    :meth:`jacobian`, :meth:`command` and :meth:`advance`.

    Attributes
    ----------
    ndof : int
        Size of the command ``u``.
    wTe : ndarray, shape (4, 4)
        Effector pose in the world frame.
    u_cmd : ndarray, shape (ndof,)
        The last command, after saturation: what the robot was really asked.
    """

    ndof: int
    wTe: np.ndarray
    u_cmd: np.ndarray
    #: an insertion device: its effector is a tool tip driven to the target, and its final pose
    #: error (the tip to where ``desired`` puts it) is the run's ``targeting_error_mm``
    inserts: bool = False

    def info(self) -> dict:
        """Facts of the run the robot alone knows, for ``metrics.json``'s ``robot_info`` (default: none)."""
        return {}

    @abstractmethod
    def jacobian(self) -> np.ndarray:
        """``eJe``: effector twist (effector frame, m/s and rad/s) per unit command, shape (6, ndof)."""

    @abstractmethod
    def command(self, u) -> None:
        """Set the command ``u``, shape (ndof,), held until the next one."""

    @abstractmethod
    def advance(self, dt: float) -> None:
        """Integrate the held command over ``dt`` seconds."""
