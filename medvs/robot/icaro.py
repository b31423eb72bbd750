"""ICaRo: a 3-DOF translating parallel manipulator under dynamic look-and-move (Palmieri et al. 2012).

The effector only translates: its orientation ``wRe`` stays the one it starts
with, and its position ``x`` (world frame, m) is the state. The command ``u``
is a Cartesian velocity in the world (base) frame, shape (3,), m/s; it is
the velocity of the *planned* position ``x_plan = ∫ u dt``.

Inside each control period an operational-space PD loop with gravity
compensation runs at 1 kHz (``dt · 1000`` substeps) on a lumped model:

``M ẍ = Kp (x_plan − x) + Kd (u − ẋ) + ĝ − M g e_z − b ẋ − Fc tanh(ẋ / v_c)``

with ``M = m I₃`` the effector and limbs' operational-space mass (constant:
the limbs' configuration-dependent inertia is left out), ``ĝ = M g e_z`` the
compensation (or 0), ``Kp = M ωn²``, ``Kd = 2 ζ ωn M`` (a second-order error
dynamics of natural frequency ωn and damping ζ), ``b`` viscous and ``Fc``
Coulomb friction. Velocity feedforward and no acceleration feedforward: the
tracking error at constant planned velocity ``v`` settles to ``b v / Kp``
(friction the PD must push through), and during an acceleration ``a`` it adds
``M a / Kp``. The measured position, not the plan, moves the effector.

The workspace is the cube, free of singular points, of 0.6 m edge (the
paper's): leaving it ends the run with status ``workspace_limit``; a start outside
it is refused (:class:`~medvs.robot.base.Unreachable`).
"""
from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..errors import StopRun
from ..registry import register
from ..scenario.base import NonNegFloat, PositiveFloat, StrictModel, Vec3
from .base import JointState, Robot, RobotParams, Unreachable
from .dynamics import saturate

__all__ = ["ICaRo", "ICaRoParams"]

#: Gravity (m/s²), along −z of the world (base) frame.
GRAVITY = 9.81
#: Inner-loop rate (Hz): the paper's joint servo.
INNER_RATE_HZ = 1000.0


class Workspace(StrictModel):
    """The singularity-free cube the effector must stay in (world frame)."""

    center: Optional[Vec3] = Field(None, description="centre of the cube (world frame, m); default: the "
                                                     "effector's start position")
    edge: PositiveFloat = Field(0.6, le=10.0, description="edge of the cube (m); ICaRo's is 0.6 m")


class ICaRoParams(RobotParams):
    type: Literal["icaro"] = "icaro"
    mass: PositiveFloat = Field(6.0, le=1000.0, description="operational-space mass m of the effector and "
                                                             "limbs (kg), the same along x, y, z")
    bandwidth: PositiveFloat = Field(6.0, le=100.0, description="natural frequency ωn/2π of the PD error "
                                                                "dynamics (Hz): Kp = m ωn², ≤ 100 Hz (the "
                                                                "1 kHz loop must resolve it)")
    damping: float = Field(1.0, gt=0, le=10, description="damping ratio ζ of the PD: Kd = 2 ζ ωn m")
    viscous_friction: NonNegFloat = Field(40.0, le=1e4, description="viscous friction b (N·s/m), "
                                                                    "not compensated")
    coulomb_friction: NonNegFloat = Field(0.0, le=1e4, description="Coulomb friction Fc (N), not "
                                                                   "compensated (smoothed over 1 mm/s)")
    gravity_compensation: bool = Field(True, description="add the model's weight m g to the PD force")
    max_velocity: Optional[PositiveFloat] = Field(None, description="saturation of the command |u| (m/s)")
    workspace: Workspace = Field(default_factory=Workspace)

    @model_validator(mode="after")
    def _stable_inner_loop(self):
        # Semi-implicit Euler on ẍ = −a ẋ − ωn² x is stable iff a h < 2 and ωn² h² + 2 a h < 4 (its
        # update matrix has det 1 − a h and trace 2 − a h − ωn² h²); half that bound keeps its poles well
        # inside. a: the PD's and the friction's damping, Coulomb's at its 1 mm/s smoothing slope.
        h, wn = 1.0 / INNER_RATE_HZ, 2 * math.pi * self.bandwidth
        a = 2 * self.damping * wn + (self.viscous_friction + self.coulomb_friction / 1e-3) / self.mass
        margin = (wn * h) ** 2 + 2 * a * h
        if margin >= 2.0:
            raise ValueError(f"mass, bandwidth, damping and friction that the 1 kHz loop integrates stably: "
                             f"ωn² h² + 2 (2ζωn + (b + Fc/1 mm/s)/m) h < 2, here {margin:.3g} (a heavier "
                             f"mass, less friction or a lower bandwidth)")
        return self


@register("robot", "icaro")
class ICaRo(Robot):
    """ICaRo, a translating parallel robot: Cartesian velocity command, inner 1 kHz PD with gravity compensation.

    Parameters
    ----------
    params : ICaRoParams
    wTe : ndarray, shape (4, 4)
        Initial effector pose in the world (base) frame; its rotation is kept for ever.
    dt : float
        Control period (s): each :meth:`advance` runs ``round(dt · 1000)`` inner steps.

    Attributes
    ----------
    x, xd : ndarray, shape (3,)
        Measured position (m) and velocity (m/s) of the effector, world frame.
    x_plan : ndarray, shape (3,)
        Planned position: the integral of the commands (m).
    u_cmd : ndarray, shape (3,)
        The command after saturation (m/s).
    trace : list of (float, ndarray (3,), ndarray (3,))
        ``(t, x_plan, x)`` at the end of each control period, for plots of the tracking.

    Examples
    --------
    >>> r = ICaRo(ICaRoParams(), np.eye(4), 0.04)
    >>> r.command(np.array([0.1, 0.0, 0.0]))
    >>> for _ in range(50): r.advance(0.04)                  # 2 s at 0.1 m/s
    >>> round(float(r.x_plan[0]), 9)
    0.2
    >>> lag = r.x_plan[0] - r.x[0]          # b v / Kp at constant velocity: 40 · 0.1 / (6 (12π)²)
    >>> bool(abs(lag - 40 * 0.1 / (6 * (12 * np.pi) ** 2)) < 1e-6)
    True
    """

    Params = ICaRoParams
    ndof = 3

    def __init__(self, params: ICaRoParams, wTe, dt: float, rng=None):  # no noise: rng unused
        self.params = params
        wTe = np.asarray(wTe, dtype=float)
        self._R = wTe[:3, :3].copy()
        self.x = wTe[:3, 3].copy()
        self.xd = np.zeros(3)
        self.x_plan = self.x.copy()
        self.u_cmd = np.zeros(3)
        self._steps = max(1, int(round(dt * INNER_RATE_HZ)))
        wn = 2 * math.pi * params.bandwidth
        m = params.mass
        self.kp, self.kd = m * wn * wn, 2 * params.damping * wn * m
        ws = params.workspace
        self._center = self.x.copy() if ws.center is None else np.asarray(ws.center, dtype=float)
        self._half = 0.5 * ws.edge
        self._limits = (self._center - self._half, self._center + self._half)  # asked every tick: made once
        self._J = np.zeros((6, 3))
        self._J[:3] = self._R.T  # a world-frame velocity in the effector frame; no rotation
        self._J.flags.writeable = False
        self.t = 0.0
        self.trace = []
        self._err_max = 0.0
        self._err_sq, self._err_n = 0.0, 0
        off = np.abs(self.x - self._center)
        if np.any(off > self._half):  # bad input, refused before the run: the build names the pose
            raise Unreachable(f"an effector inside the {2e3 * self._half:.0f} mm workspace cube centred at "
                              f"{np.round(self._center * 1e3, 1).tolist()} mm",
                              f"the effector at {np.round(self.x * 1e3, 1).tolist()} mm, "
                              f"{1e3 * float(np.max(off - self._half)):.1f} mm outside along {'xyz'[int(np.argmax(off))]}")

    @property
    def wTe(self) -> np.ndarray:
        """Measured effector pose in the world frame, shape (4, 4): the start rotation, the measured position."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self._R, self.x
        return T

    def joints(self) -> JointState:
        """The measured position as ICaRo's coordinates (its limbs are not modelled) and the workspace
        cube as their limits, world frame (m), shape (3,) each: the integral of the command, measured."""
        return JointState(self.x.copy(), *self._limits)

    def jacobian(self) -> np.ndarray:
        """``eJe``: effector twist (effector frame) per unit world-frame velocity, ``[wReᵀ; 0]``, shape (6, 3)."""
        return self._J

    def velocity_limits(self):
        """``(max_velocity, None)``: no rotation to limit."""
        return self.params.max_velocity, None

    def command(self, u):
        """Set the planned velocity (world frame, m/s), shape (3,), scaled as a whole to ``max_velocity``."""
        u = np.asarray(u, dtype=float)
        if u.shape != (3,):
            raise ValueError(f"ICaRo takes a 3-vector Cartesian velocity, got shape {u.shape}")
        self.u_cmd = saturate(u, [(self.params.max_velocity, np.linalg.norm)])

    def _check_workspace(self):
        off = np.abs(self.x - self._center)
        if np.any(off > self._half):
            axis = "xyz"[int(np.argmax(off))]
            raise StopRun("workspace_limit", f"effector at {np.round(self.x * 1e3, 1).tolist()} mm, outside "
                          f"the {2e3 * self._half:.0f} mm workspace cube along {axis}")

    def advance(self, dt: float):
        """Run the inner PD loop at 1 kHz over ``dt`` (the step given at construction), tracking ``x_plan``."""
        p = self.params
        h = dt / self._steps
        m, kp, kd = p.mass, self.kp, self.kd
        u = self.u_cmd
        comp = m * GRAVITY if p.gravity_compensation else 0.0
        x, xd, xp = self.x, self.xd, self.x_plan
        for _ in range(self._steps):
            f = kp * (xp - x) + kd * (u - xd) - p.viscous_friction * xd
            if p.coulomb_friction:
                f = f - p.coulomb_friction * np.tanh(xd / 1e-3)
            f[2] += comp - m * GRAVITY
            xd = xd + (h / m) * f  # semi-implicit Euler, stable by ICaRoParams' check
            x = x + h * xd
            xp = xp + u * h
            err = xp - x
            e2 = float(err @ err)
            self._err_sq += e2
            self._err_n += 1
            if e2 > self._err_max:
                self._err_max = e2
        self.x, self.xd, self.x_plan = x, xd, xp
        self.t += dt
        self.trace.append((self.t, xp, x))
        self._check_workspace()

    def metrics(self, cTo, cdTo) -> dict:
        """The planned-against-measured Cartesian error over every inner step (mm): its max and RMS.

        Examples
        --------
        >>> r = ICaRo(ICaRoParams(), np.eye(4), 0.01)
        >>> r.command(np.zeros(3)); r.advance(0.01)
        >>> r.metrics(np.eye(4), np.eye(4))
        {'plan_error_max_mm': 0.0, 'plan_error_rms_mm': 0.0}
        """
        rms = math.sqrt(self._err_sq / self._err_n) if self._err_n else 0.0
        return {"plan_error_max_mm": math.sqrt(self._err_max) * 1e3, "plan_error_rms_mm": rms * 1e3}
