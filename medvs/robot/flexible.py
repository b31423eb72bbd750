"""Flexible endoscope: a 2-DOF constant-curvature bending tip carrying the camera (Ott et al. 2011).

The bending section of length ℓ bends as a circular arc (constant curvature).
Its joints ``q = (q1, q2)`` (rad) are the bending angles about the base x and
y axes: the tip orientation is the rotation ``θu = (q1, q2, 0)``, of angle
``θ = |q|`` about the axis ``u`` perpendicular to the bending plane, and the
tip lies in the bending direction ``u × z`` at ``ℓ (1 − cos θ)/θ`` from the
axis and ``ℓ sin θ / θ`` along the base z (the endoscope axis, which is the
optical axis at q = 0 when eMc is the identity).

Sign convention: a positive ``q1`` turns the tip about +x and moves it towards
−y; a positive ``q2`` turns it about +y and moves it towards +x. At q = 0,
``eJe = [[0, ℓ/2], [−ℓ/2, 0], [0, 0], [1, 0], [0, 1], [0, 0]]``.

An arc is the exponential of a constant twist: the tip pose is
``exp(ξ)`` with ``ξ = (ℓ e_z, (q1, q2, 0))`` and, since that twist has no pitch
(v ⊥ ω), its body Jacobian has the closed form ``I − b ad_ξ + c ad_ξ²``.
"""
from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..geometry import inverse, skew
from ..registry import register
from ..scenario.base import PositiveFloat
from .base import RobotParams
from .dynamics import DynamicsParams, VelocityRobot

__all__ = ["FlexibleEndoscope", "bending_pose", "bending_jacobian"]


def _max_abs(u):
    return float(np.max(np.abs(u)))


def _coefficients(theta):
    """``a = sin θ/θ``, ``b = (1 − cos θ)/θ²``, ``c = (θ − sin θ)/θ³`` for θ (rad), accurate down to 0."""
    if theta == 0.0:
        return 1.0, 0.5, 1.0 / 6.0
    t2 = theta * theta
    sh = math.sin(0.5 * theta) / (0.5 * theta)
    s = math.sin(theta)
    # 1 − cos θ = 2 sin²(θ/2) avoids its cancellation; θ − sin θ has no such
    # form, so its Taylor series is used near 0 (both errors ≈ 1e-13 at the switch).
    c = (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0)) / 6.0 if theta < 0.05 else (theta - s) / (t2 * theta)
    return s / theta, 0.5 * sh * sh, c


def bending_pose(q, length):
    """Pose of the tip in the base frame of a constant-curvature bending section.

    Parameters
    ----------
    q : array_like, shape (2,)
        Bending angles (rad) about the base x and y axes.
    length : float
        Length ℓ of the bending section (m).

    Returns
    -------
    ndarray, shape (4, 4)
        ``bTe``: rotation ``θu = (q1, q2, 0)``, translation
        ``ℓ (b (q2, −q1, 0) + a e_z)`` with ``a = sin θ/θ``, ``b = (1 − cos θ)/θ²``.

    Examples
    --------
    >>> T = bending_pose([np.pi / 2, 0.0], 0.04)   # a quarter circle towards −y
    >>> np.round(T[:3, 3] * np.pi / 0.04, 12).tolist()   # radius ℓ/θ = 2ℓ/π
    [0.0, -2.0, 2.0]
    >>> np.allclose(bending_pose([0, 0], 0.04)[:3, 3], [0, 0, 0.04])
    True
    """
    q1, q2 = float(q[0]), float(q[1])
    a, b, _ = _coefficients(math.hypot(q1, q2))
    K = skew((q1, q2, 0.0))
    T = np.eye(4)
    T[:3, :3] += a * K + b * (K @ K)
    T[:3, 3] = (length * b * q2, -length * b * q1, length * a)
    return T


def bending_jacobian(q, length):
    """``eJe``: tip twist in the tip frame per unit joint velocity, shape (6, 2).

    Parameters
    ----------
    q : array_like, shape (2,)
        Bending angles (rad).
    length : float
        Length ℓ of the bending section (m).

    Returns
    -------
    ndarray, shape (6, 2)
        Rows ``(v, ω)`` (m/rad, no unit) of the tip in its own frame, columns
        q̇1, q̇2: ``(I − b ad_ξ + c ad_ξ²)`` restricted to the ω_x, ω_y inputs,
        with ``c = (θ − sin θ)/θ³``.

    Examples
    --------
    >>> bending_jacobian([0.0, 0.0], 0.04)   # a small q1 turns about x and moves by −ℓ q1/2 along y
    array([[ 0.  ,  0.02],
           [-0.02,  0.  ],
           [ 0.  ,  0.  ],
           [ 1.  ,  0.  ],
           [ 0.  ,  1.  ],
           [ 0.  ,  0.  ]])
    """
    q1, q2 = float(q[0]), float(q[1])
    _, b, c = _coefficients(math.hypot(q1, q2))
    K = skew((q1, q2, 0.0))
    ad = np.zeros((6, 6))
    ad[:3, :3] = ad[3:, 3:] = K
    ad[:3, 3:] = skew((0.0, 0.0, length))
    # Only the ω_x, ω_y columns of the twist depend on q.
    cols = ad[:, 3:5]
    return np.eye(6)[:, 3:5] - b * cols + c * (ad @ cols)


class FlexibleEndoscopeParams(RobotParams):
    type: Literal["flexible_endoscope"] = "flexible_endoscope"
    bending_length: PositiveFloat = Field(0.04, le=1.0, description="length ℓ of the bending section (m), "
                                                                    "≤ 1 m; 2–10 cm on endoscopes")
    q0: list[float] = Field(default_factory=lambda: [0.0, 0.0], min_length=2, max_length=2,
                            description="initial bending angles (rad) about the base x and y axes")
    joint_limit: float = Field(1.2, gt=0, le=math.pi, description="|q_i| ≤ joint_limit (rad)")
    max_joint_velocity: Optional[PositiveFloat] = Field(
        None, description="saturation max |q̇_i| (rad/s), scaling the command as a whole")
    dynamics: DynamicsParams = Field(default_factory=DynamicsParams,
                                     description="joint velocity-loop dynamics (default: ideal)")
    joint_error_scale: float = Field(0.0, gt=-0.9, lt=1.0,
                                     description="relative error of the realised joint motion (0.1 = "
                                                 "+10 %): a backlash-free but miscalibrated actuation")

    @model_validator(mode="after")
    def _q0_within_limits(self):
        if max(abs(v) for v in self.q0) > self.joint_limit:
            raise ValueError(f"q0 {self.q0} exceeds joint_limit {self.joint_limit}")
        return self


@register("robot", "flexible_endoscope")
class FlexibleEndoscope(VelocityRobot):
    """Flexible endoscope with a 2-DOF constant-curvature bending tip, driven in joint velocity.

    The base (the distal end of the rigid shaft) is fixed, placed at
    construction so that the tip is at ``wTe`` for the joints ``q0``. The
    command is the joint velocity ``q̇`` (rad/s); saturation scales it as a
    whole (keeping its direction), the velocity loop follows
    :class:`VelocityDynamics`, the actuation error scales it by
    ``1 + joint_error_scale``, and the integrated joints are clamped to
    ``±joint_limit``. Conventions and kinematics: see the module docstring.

    Parameters
    ----------
    params : FlexibleEndoscopeParams
    wTe : ndarray, shape (4, 4)
        Initial tip (effector) pose in the world frame, at ``q0``.
    dt : float
        Integration step (s): the control period.

    Attributes
    ----------
    q : ndarray, shape (2,)
        Joint positions (rad).
    u_cmd : ndarray, shape (2,)
        Joint velocity command after saturation (rad/s).
    u_real : ndarray, shape (2,)
        Joint velocity realised over the last step, limits included (rad/s).
    wTb : ndarray, shape (4, 4)
        Fixed base pose in the world frame.

    Examples
    --------
    >>> r = FlexibleEndoscope(FlexibleEndoscopeParams(), np.eye(4), 0.1)
    >>> r.command(np.array([0.1, 0.0])); r.advance(1.0)
    >>> r.q.tolist()
    [0.1, 0.0]
    >>> bool(r.wTe[1, 3] < 0)   # bent about +x: the tip moved towards −y
    True
    """

    Params = FlexibleEndoscopeParams
    ndof = 2

    def __init__(self, params: FlexibleEndoscopeParams, wTe, dt: float, rng=None):  # no noise: rng unused
        super().__init__(params, dt, ((params.max_joint_velocity, _max_abs),))
        self.q = np.array(params.q0, dtype=float)
        self.wTb = np.asarray(wTe, dtype=float) @ inverse(bending_pose(self.q, params.bending_length))

    @property
    def wTe(self) -> np.ndarray:
        """Tip pose in the world frame, shape (4, 4)."""
        return self.wTb @ bending_pose(self.q, self.params.bending_length)

    def jacobian(self) -> np.ndarray:
        """``eJe`` at the current joints, shape (6, 2): see :func:`bending_jacobian`."""
        return bending_jacobian(self.q, self.params.bending_length)

    def command(self, u):
        """Set the joint velocity command (rad/s), shape (2,)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (2,):
            raise ValueError(f"the flexible endoscope takes 2 joint velocities, got shape {u.shape}")
        super().command(u)

    def advance(self, dt: float):
        """Integrate the joints over ``dt`` seconds (the step given at construction)."""
        p = self.params
        target = self.u_cmd if p.joint_error_scale == 0.0 else (1.0 + p.joint_error_scale) * self.u_cmd
        q = np.clip(self.q + self.dynamics.step(target) * dt, -p.joint_limit, p.joint_limit)
        self.u_real = (q - self.q) / dt
        self.q = q
