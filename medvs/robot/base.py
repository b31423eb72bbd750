"""The robot seam: a carrier that integrates the commands it is given.

A robot owns the pose ``wTe`` of its effector (the frame that carries a
device, a phantom or an instrument) in the world frame. The loop commands it
with ``u`` (its own units: an effector twist for a 6-DOF carrier, joint
velocities for a flexible tip), then advances it by one control period.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Optional

import numpy as np
from pydantic import Field

from ..phantom.phantom import Tissue
from ..scenario.base import Pose, StrictModel

__all__ = ["Instrument", "JointState", "Robot", "RobotParams", "STEEL", "Unreachable"]

#: A steel instrument's acoustics (as the needle of phantoms/us3d_needle.yaml): bright, shadowing.
STEEL = Tissue(name="steel", color=[180, 180, 190], echogenicity=4.0, attenuation=20.0, impedance=45.0)


@dataclass
class Instrument:
    """The geometry of an instrument a robot carries, as the devices may see it.

    Attributes
    ----------
    points : ndarray, shape (n, 3)
        The shaft's centre line, from its entry to its tip (m), n ≥ 2.
    radius : float
        Shaft radius (m).
    tissue : Tissue
        Its material (acoustics for ultrasound).
    tip : ndarray, shape (4, 4)
        The tip frame (the robot's effector): its roll about the shaft is what the
        insertion device knows (its encoder), not what an image shows.

    The frame of ``points`` and ``tip`` is the world's from :meth:`Robot.shape`, a device's
    from :meth:`~medvs.sim.world.World.instruments`.

    Examples
    --------
    >>> i = Instrument(np.array([[0.0, 0, 0], [0, 0, -0.01]]), 0.0005, STEEL, np.eye(4))
    >>> i.moved(np.diag([1.0, 1.0, -1.0, 1.0])).points[:, 2].tolist()
    [0.0, 0.01]
    """

    points: np.ndarray
    radius: float
    tissue: Tissue
    tip: np.ndarray

    def moved(self, aTb: np.ndarray) -> "Instrument":
        """The same instrument with its geometry given in frame b expressed in frame a (``aTb``, 4×4)."""
        R, t = aTb[:3, :3], aTb[:3, 3]
        return Instrument(self.points @ R.T + t, self.radius, self.tissue, aTb @ self.tip)


@dataclass(frozen=True)
class JointState:
    """A jointed robot's configuration and its limits, all shape (n,), radians (or metres for a prismatic joint).

    Examples
    --------
    >>> j = JointState(np.array([0.5]), np.array([-1.0]), np.array([1.0]))
    >>> float(j.q[0] - j.q_min[0])
    1.5
    """

    q: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray


class Unreachable(ValueError):
    """A robot asked to start at a pose its joints cannot give: the build names the pose that asked.

    Parameters
    ----------
    expected : str
        What the robot needs, in words (the error's "expected …").
    found : str
        What the pose asked for gives instead (the error's "found …").
    nearest : ndarray, shape (4, 4), or None
        The reachable effector pose (world frame) nearest to the one asked, if there is one: what the
        build offers as the pose to write.

    Examples
    --------
    >>> str(Unreachable("an effector z axis through the trocar", "12 mm from it"))
    'expected an effector z axis through the trocar, found 12 mm from it'
    """

    def __init__(self, expected: str, found: str, nearest=None):
        super().__init__(f"expected {expected}, found {found}")
        self.expected, self.found, self.nearest = expected, found, nearest


class RobotParams(StrictModel):
    """What every robot entry has besides its own fields."""

    start: Optional[Pose] = Field(None, description="effector pose wTe (world frame) at t = 0 of a robot "
                                                    "that the start pose does not place (default: identity, or "
                                                    "a jointed robot's own start joints)")

    def relative_to(self, folder) -> "RobotParams":
        """The same entry with the files it names found from ``folder``, the scenario's (default: none to find).

        Examples
        --------
        >>> r = RobotParams(); r.relative_to("/data") is r
        True
        """
        return self


class Robot(ABC):
    """Base class of robots.

    Subclasses define ``Params`` (a :class:`RobotParams` subclass with a
    ``type`` literal), :attr:`ndof`, :attr:`wTe`, :attr:`u_cmd`,
    :meth:`jacobian`, :meth:`command` and :meth:`advance`. They are built as
    ``cls(params, wTe, dt, rng)``: the effector's start pose in the world, the
    control period (s) and the robot's stream of the scenario's seed (a
    ``numpy.random.Generator``, for the noise of a robot that has some).
    A robot that :attr:`places_itself` is given ``wTe`` None when no pose
    places it (a robot that is not commanded and has no ``start``).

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
    #: The velocity-loop dynamics (:class:`~medvs.robot.dynamics.DynamicsParams`) of a robot that has
    #: one, None for one that realises its command at once: what a controller's model defaults to.
    velocity_loop = None
    wTe: np.ndarray
    u_cmd: np.ndarray
    #: a jointed robot that starts at its own joints when no pose places it (built with wTe None then)
    places_itself: bool = False
    #: an insertion device: its effector is a tool tip driven to the target, and its final pose
    #: error (the tip to where ``desired`` puts it) is the run's ``targeting_error_mm``
    inserts: bool = False

    def shape(self) -> Optional[Instrument]:
        """The instrument it carries, in the world frame now, for the devices that see instruments
        (default: None, nothing to see)."""
        return None

    def joints(self) -> Optional[JointState]:
        """Its joint positions and limits now, for a jointed robot (default: None, a free carrier)."""
        return None

    def info(self) -> dict:
        """Facts of the run the robot alone knows, for ``metrics.json``'s ``robot_info`` (default: none)."""
        return {}

    def velocity_limits(self) -> tuple:
        """The saturations of a 6-DOF command's norms, ``(|v| m/s, |ω| rad/s)``, None where unset
        (default: none), which the velocity plot draws.

        Examples
        --------
        >>> from medvs.robot.ideal import IdealRobot, IdealRobotParams
        >>> IdealRobot(IdealRobotParams(max_linear_velocity=0.05), np.eye(4), 0.01).velocity_limits()
        (0.05, None)
        """
        return None, None

    def metrics(self, cTo: np.ndarray, cdTo: np.ndarray) -> dict:
        """The run's metrics the robot's own task defines, for ``metrics.json`` (default: none).

        Parameters
        ----------
        cTo : ndarray, shape (4, 4)
            The phantom's true pose in the reference device's frame at the last tick.
        cdTo : ndarray, shape (4, 4)
            The same at the desired pose (``desired.cMo``).

        Returns
        -------
        dict
            Keys documented in docs/results.md; none for a carrier, whose final
            pose error is the run's.

        Examples
        --------
        >>> from medvs.robot.ideal import IdealRobot, IdealRobotParams
        >>> IdealRobot(IdealRobotParams(), np.eye(4), 0.01).metrics(np.eye(4), np.eye(4))
        {}
        """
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
