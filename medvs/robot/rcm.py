"""Laparoscope or instrument holder about a trocar: a 4-DOF remote centre of motion (RCM).

The trocar frame ``t`` is fixed in the world (``wTt``): its origin is the incision point, the
remote centre of motion; its z axis the entry direction, into the body. The shaft pivots about
that point and slides through it. The joints ``q = (tilt, pan, insertion, roll)`` (rad, rad, m,
rad) place the effector, the shaft tip, at

    ``tTe(q) = [R, R e_z d]``,  ``R = Rx(tilt) Ry(pan) Rz(roll)``,  ``d = insertion``:

tilt turns the shaft about the trocar's x axis, pan about the tilted y axis (a gimbal, as the two
rotary joints of an RCM mechanism), the tip is ``d`` along the shaft (the effector's z axis) from
the trocar, and roll turns it about the shaft. For every ``q`` the effector's z axis passes
through the trocar: the RCM is a property of the kinematics, and the joints are what the robot
integrates. The shaft's angle from the entry direction (the tilt cone) is
``acos(cos tilt · cos pan)``.

Its body Jacobian ``eJe`` (6×4, rows ``(v, ω)`` in the effector frame) follows from
``ω_e = Rᵀ Ṙ`` and ``v_e = Rᵀ d/dt (R e_z d) = d ω_e × e_z + ḋ e_z``: a rotation joint of body
axis ``a`` gives the column ``(d a × e_z, a)``, with ``a_tilt = Rz(roll)ᵀ Ry(pan)ᵀ e_x =
(cos pan cos roll, −cos pan sin roll, sin pan)``, ``a_pan = Rz(roll)ᵀ e_y = (sin roll, cos roll, 0)``
and ``a_roll = e_z``; insertion gives ``(e_z, 0)``. The gimbal is singular at ``pan = ±90°``
(tilt and roll turn about one axis), outside every tilt cone it accepts.

A 6-DOF pose reaches the robot only if its z axis passes through the trocar: four joints give
a 4-dimensional set of poses, and :func:`rcm_joints` says how far a pose is from it.
"""
from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..errors import StopRun
from ..geometry import inverse, skew, thetau_from_rotation
from ..registry import register
from ..scenario.base import Pose, PositiveFloat, StrictModel
from .base import JointState, RobotParams, Unreachable
from .dynamics import DynamicsParams, VelocityRobot

__all__ = ["RcmHolder", "RcmParams", "RcmJoints", "rcm_pose", "rcm_jacobian", "rcm_joints", "cone_angle",
           "REACH_TOLERANCE"]

#: Largest distance (m) from the trocar to the effector's z axis of a pose that the robot is placed at:
#: a pose written with four decimals of millimetres and degrees is within it.
REACH_TOLERANCE = 1e-6
#: Largest rotation (rad) between a given start pose and the pose of the given start joints.
ANGLE_TOLERANCE = 1e-5
JOINT_NAMES = ("tilt", "pan", "insertion", "roll")


def _rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def rcm_pose(q):
    """``tTe``: the shaft tip in the trocar frame at the joints ``q``.

    Parameters
    ----------
    q : array_like, shape (4,)
        ``(tilt, pan, insertion, roll)``: rad, rad, m, rad.

    Returns
    -------
    ndarray, shape (4, 4)
        ``[R, R e_z insertion]`` with ``R = Rx(tilt) Ry(pan) Rz(roll)``.

    Examples
    --------
    >>> np.round(rcm_pose([0.0, np.pi / 6, 0.1, 0.0])[:3, 3], 12).tolist()   # panned 30° towards +x
    [0.05, 0.0, 0.086602540378]
    >>> T = rcm_pose([0.3, -0.2, 0.05, 1.0])
    >>> round(float(T[:3, 3] @ T[:3, 2]), 12)   # the tip 50 mm along its own z axis from the trocar
    0.05
    """
    tilt, pan, d, roll = (float(v) for v in q)
    R = _rot(0, tilt) @ _rot(1, pan) @ _rot(2, roll)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = R[:, 2] * d
    return T


def rcm_jacobian(q):
    """``eJe``: the tip's twist in its own frame per unit joint velocity, shape (6, 4).

    Parameters
    ----------
    q : array_like, shape (4,)
        The joints, as :func:`rcm_pose` takes them.

    Returns
    -------
    ndarray, shape (6, 4)
        Rows ``(v, ω)`` (m/s, rad/s) of the tip in its frame; columns ``tilt˙, pan˙`` (rad/s),
        ``insertion˙`` (m/s), ``roll˙`` (rad/s): the module docstring derives them.

    Examples
    --------
    >>> rcm_jacobian([0.0, 0.0, 0.1, 0.0]) + 0.0   # (no −0) a tilt about +x moves the tip towards −y, 0.1 m per rad
    array([[ 0. ,  0.1,  0. ,  0. ],
           [-0.1,  0. ,  0. ,  0. ],
           [ 0. ,  0. ,  1. ,  0. ],
           [ 1. ,  0. ,  0. ,  0. ],
           [ 0. ,  1. ,  0. ,  0. ],
           [ 0. ,  0. ,  0. ,  1. ]])
    """
    _, pan, d, roll = (float(v) for v in q)
    cp, sp, cr, sr = math.cos(pan), math.sin(pan), math.cos(roll), math.sin(roll)
    a_tilt, a_pan = (cp * cr, -cp * sr, sp), (sr, cr, 0.0)
    J = np.zeros((6, 4))
    for k, a in enumerate((a_tilt, a_pan)):
        J[:3, k] = d * a[1], -d * a[0], 0.0   # d a × e_z
        J[3:, k] = a
    J[2, 2] = 1.0
    J[5, 3] = 1.0
    return J


def cone_angle(q) -> float:
    """The shaft's angle (rad) from the trocar's entry direction: ``acos(cos tilt · cos pan)``.

    Examples
    --------
    >>> round(math.degrees(cone_angle([math.radians(30), 0.0, 0.1, 2.0])), 9)
    30.0
    """
    return math.acos(max(-1.0, min(1.0, math.cos(q[0]) * math.cos(q[1]))))


def rcm_joints(tTe, tolerance: float = REACH_TOLERANCE):
    """The joints that put the tip at ``tTe`` (trocar frame), and the nearest reachable pose.

    Parameters
    ----------
    tTe : ndarray, shape (4, 4)
        A wanted tip pose in the trocar frame.
    tolerance : float
        Largest distance (m) from the trocar to the pose's z axis that counts as reachable.

    Returns
    -------
    q : ndarray, shape (4,)
        ``(tilt, pan, insertion, roll)`` of the pose (of the nearest reachable one if ``tTe`` is not).
    distance : float
        From the trocar to the pose's z axis (m): 0 for a reachable pose, beyond ``tolerance`` the
        caller should refuse it.
    nearest : ndarray, shape (4, 4)
        ``rcm_pose(q)``: the tip where ``tTe`` asks, its shaft turned (least) to pass through the trocar.

    Raises
    ------
    Unreachable
        A tip at the trocar itself with a z axis that leaves the body (no insertion), or a shaft
        panned by 90° (the gimbal's singularity).

    Examples
    --------
    >>> q, dist, _ = rcm_joints(rcm_pose([0.2, -0.1, 0.08, 0.5]))
    >>> np.round(q, 12).tolist(), dist < 1e-15
    ([0.2, -0.1, 0.08, 0.5], True)
    >>> T = rcm_pose([0.0, 0.0, 0.08, 0.0]); T[0, 3] = 0.01   # the tip 10 mm off the shaft line
    >>> round(rcm_joints(T)[1], 12)
    0.01
    """
    R, p = tTe[:3, :3], tTe[:3, 3]
    z = R[:, 2]
    distance = float(np.linalg.norm(p - (p @ z) * z))
    if distance > tolerance:
        # Keep the tip where it is asked, and turn the frame (least) so that its z points from the trocar.
        n = float(np.linalg.norm(p))
        if n <= tolerance:
            raise Unreachable("a tip inside the body", "a tip at the trocar")
        z_new = p / n
        axis = np.cross(z, z_new)
        s, c = float(np.linalg.norm(axis)), float(z @ z_new)
        if s > 1e-12:  # Rodrigues with the unnormalised axis z × z_new (|axis| = sin of the turn)
            K = skew(axis)
            R = (np.eye(3) + K + K @ K * ((1.0 - c) / (s * s))) @ R
    if math.hypot(R[1, 2], R[2, 2]) < 1e-9:
        raise Unreachable("a shaft within 90° of the entry direction", "a shaft panned by 90° (the gimbal's "
                          "singularity)")
    tilt = math.atan2(-R[1, 2], R[2, 2])
    pan = math.atan2(R[0, 2], math.hypot(R[1, 2], R[2, 2]))
    roll = math.atan2(-R[0, 1], R[0, 0])
    q = np.array([tilt, pan, float(p @ R[:, 2]), roll])
    return q, distance, rcm_pose(q)


class RcmJoints(StrictModel):
    """A configuration of the RCM holder."""

    tilt: float = Field(0.0, ge=-math.pi / 2, le=math.pi / 2,
                        description="rotation of the shaft about the trocar's x axis (rad)")
    pan: float = Field(0.0, ge=-math.pi / 2, le=math.pi / 2,
                       description="rotation of the shaft about the tilted y axis (rad)")
    insertion: float = Field(description="distance of the tip from the trocar along the shaft (m)")
    roll: float = Field(0.0, ge=-math.pi, le=math.pi, description="rotation about the shaft (rad)")

    def vector(self) -> np.ndarray:
        """``q = (tilt, pan, insertion, roll)``, shape (4,)."""
        return np.array([self.tilt, self.pan, self.insertion, self.roll])


class RcmParams(RobotParams):
    type: Literal["rcm"] = "rcm"
    trocar: Pose = Field(description="the trocar frame in the world (wTt): its origin the incision point "
                                     "(the RCM), its z axis the entry direction into the body, its x axis "
                                     "the tilt axis")
    q0: Optional[RcmJoints] = Field(None, description="start joints; null: the joints of the pose start.cMo "
                                                      "places the effector at (its z axis through the trocar)")
    max_cone: float = Field(math.radians(60.0), gt=0, lt=math.radians(89.0),
                            description="tilt cone: largest angle of the shaft from the entry direction (rad), "
                                        "< 89°")
    insertion_min: float = Field(0.01, ge=0, le=1.0, description="shallowest insertion of the tip (m)")
    insertion_max: float = Field(0.3, gt=0, le=1.0, description="deepest insertion of the tip (m), ≤ 1 m")
    max_roll: float = Field(math.pi, gt=0, le=math.pi, description="|roll| ≤ max_roll (rad)")
    max_joint_velocity: Optional[PositiveFloat] = Field(
        None, description="saturation of the largest |tilt˙|, |pan˙|, |roll˙| (rad/s), scaling the command as "
                          "a whole")
    max_insertion_velocity: Optional[PositiveFloat] = Field(
        None, description="saturation of |insertion˙| (m/s), scaling the command as a whole")
    dynamics: DynamicsParams = Field(default_factory=DynamicsParams,
                                     description="joint velocity-loop dynamics (default: ideal)")

    @model_validator(mode="after")
    def _limits(self):
        if self.insertion_min >= self.insertion_max:
            raise ValueError(f"insertion_min below insertion_max (found {self.insertion_min * 1e3:g} mm ≥ "
                             f"{self.insertion_max * 1e3:g} mm)")
        if self.q0 is not None:
            problem = self.outside(self.q0.vector())
            if problem:
                raise ValueError(f"q0 within the joint limits (found {problem})")
        return self

    def outside(self, q) -> Optional[str]:
        """Which limit the joints ``q`` (shape (4,)) break, in words, or None within them all."""
        cone = cone_angle(q)
        if cone > self.max_cone:
            return f"the shaft {math.degrees(cone):.2f}° from the entry direction, beyond max_cone " \
                   f"{math.degrees(self.max_cone):.2f}°"
        if not self.insertion_min <= q[2] <= self.insertion_max:
            return f"insertion {q[2] * 1e3:.2f} mm outside [{self.insertion_min * 1e3:g}, " \
                   f"{self.insertion_max * 1e3:g}] mm"
        if abs(q[3]) > self.max_roll:
            return f"roll {math.degrees(q[3]):.2f}° beyond ±{math.degrees(self.max_roll):.2f}°"
        return None


def _rotation_speed(u):
    return max(abs(u[0]), abs(u[1]), abs(u[3]))


def _insertion_speed(u):
    return abs(u[2])


@register("robot", "rcm")
class RcmHolder(VelocityRobot):
    """Laparoscope or instrument holder pivoting about a trocar: 4 joints, a remote centre of motion.

    The command is the joint velocity ``q̇ = (tilt˙, pan˙, insertion˙, roll˙)`` (rad/s, rad/s, m/s,
    rad/s); saturation scales it as a whole (keeping its direction), the velocity loop follows
    :class:`~medvs.robot.dynamics.VelocityDynamics`, and the joints are integrated over each period,
    so the shaft always passes through the trocar. Kinematics: see the module docstring.

    A step that would leave the joint limits (the tilt cone ``max_cone``, the insertion range, the
    roll range) is not taken: the run ends with status ``joint_limit``, the robot where it was.

    Parameters
    ----------
    params : RcmParams
    wTe : ndarray, shape (4, 4)
        The tip pose the start asks for (world frame): with ``q0``, it must be the pose ``q0`` gives;
        without, the start joints are its joints.
    dt : float
        Integration step (s): the control period.

    Raises
    ------
    Unreachable
        ``wTe`` is not a pose of the robot (its z axis misses the trocar), breaks a joint limit, or
        differs from the pose of ``q0``.

    Attributes
    ----------
    q : ndarray, shape (4,)
        Joint positions (rad, rad, m, rad).
    wTt : ndarray, shape (4, 4)
        The trocar frame in the world.

    Examples
    --------
    >>> p = RcmParams(trocar={"t": [0, 0, 0.15], "thetau": [np.pi, 0, 0]},
    ...               q0={"insertion": 0.05, "tilt": 0.1})
    >>> r = RcmHolder(p, RcmHolder.pose_of(p, p.q0.vector()), 0.1)
    >>> r.command(np.array([0.0, 0.0, 0.01, 0.0])); r.advance(1.0)   # 10 mm deeper
    >>> round(float(r.q[2]), 12)
    0.06
    >>> axis = r.wTe[:3, 2]; tip = r.wTe[:3, 3]; centre = np.array([0, 0, 0.15])
    >>> float(np.linalg.norm(np.cross(tip - centre, axis))) < 1e-15   # the shaft through the trocar
    True
    """

    Params = RcmParams
    ndof = 4

    def __init__(self, params: RcmParams, wTe, dt: float, rng=None):  # no noise: rng unused
        super().__init__(params, dt, ((params.max_joint_velocity, _rotation_speed),
                                      (params.max_insertion_velocity, _insertion_speed)))
        self.wTt = params.trocar.T()
        wTe = np.asarray(wTe, dtype=float)
        q, distance, nearest = rcm_joints(inverse(self.wTt) @ wTe)
        if params.q0 is not None:
            q = params.q0.vector()
            nearest = rcm_pose(q)
            off = _pose_difference(inverse(self.wTt) @ wTe, nearest)
            if off[0] > REACH_TOLERANCE or off[1] > ANGLE_TOLERANCE:
                raise Unreachable("the pose its q0 gives", f"{off[0] * 1e3:.4g} mm and {math.degrees(off[1]):.4g}° "
                                  "from it", self.wTt @ nearest)
        elif distance > REACH_TOLERANCE:
            raise Unreachable("an effector z axis through the trocar (four joints reach only such poses)",
                              f"the z axis {distance * 1e3:.4g} mm from the trocar", self.wTt @ nearest)
        problem = params.outside(q)
        if problem:
            raise Unreachable("joints within the limits", problem)
        self._set(q)

    @staticmethod
    def pose_of(params: RcmParams, q) -> np.ndarray:
        """``wTe`` of the robot of ``params`` at the joints ``q`` (shape (4,)), shape (4, 4)."""
        return params.trocar.T() @ rcm_pose(q)

    def _set(self, q):
        self.q = q
        self.wTe = self.wTt @ rcm_pose(q)

    def joints(self) -> JointState:
        """``q`` and its box limits: ``±max_cone`` for tilt and pan (the cone is tighter), the insertion
        range, ``±max_roll``."""
        p = self.params
        return JointState(self.q.copy(), np.array([-p.max_cone, -p.max_cone, p.insertion_min, -p.max_roll]),
                          np.array([p.max_cone, p.max_cone, p.insertion_max, p.max_roll]))

    def info(self) -> dict:
        """The final joints for metrics.json (``robot_info``): tilt, pan, roll (deg), insertion (mm), and the
        shaft's angle from the entry direction (deg)."""
        q = self.q
        return {"tilt_deg": math.degrees(q[0]), "pan_deg": math.degrees(q[1]), "insertion_mm": q[2] * 1e3,
                "roll_deg": math.degrees(q[3]), "cone_deg": math.degrees(cone_angle(q))}

    def jacobian(self) -> np.ndarray:
        """``eJe`` at the current joints, shape (6, 4): see :func:`rcm_jacobian`."""
        return rcm_jacobian(self.q)

    def advance(self, dt: float):
        """Integrate the joints over ``dt`` seconds (the step given at construction).

        Raises
        ------
        StopRun
            ``joint_limit``: the step would leave the joint limits; the joints are kept.
        """
        u = self.dynamics.step(self.u_cmd)
        q = self.q + u * dt
        problem = self.params.outside(q)
        if problem:
            raise StopRun("joint_limit", problem)
        self.u_real = u
        self._set(q)


def _pose_difference(aTb, aTc):
    """``(distance m, angle rad)`` between two poses given in one frame."""
    angle = float(np.linalg.norm(thetau_from_rotation(aTb[:3, :3].T @ aTc[:3, :3])))
    return float(np.linalg.norm(aTb[:3, 3] - aTc[:3, 3])), angle
