"""Dynamic look-and-move by Bézier replanning (Palmieri et al. 2012): the law plans, the robot's own loop tracks.

At each new image the law replans a cubic Bézier curve
(:mod:`medvs.controller.trajectory`) from where its plan is now, tangent to
the velocity it is commanding, to the target, tangent to ``final_direction``
there. The command is the velocity of the plan, ``u = v(t) t̂``: the
trapezoidal speed ``v`` (``vmax``, ``amax``, retimed as the remaining length
changes) along the curve's unit direction in command space. A robot with an
inner position loop (``icaro``) integrates it as its planned position.

Two planning spaces, on the rows of one feature (``feature``):

- ``cartesian`` (PBVS): the curve lives in command space, from the plan's
  position to where the robot was when the image was taken (its measured
  position, ``task.joints.q``, when the robot's joints are the integral of its
  command, as ICaRo's are) plus ``−Ĵ⁺ e``: the displacement that cancels a
  pose error (exact for a translation feature on a translating robot).
- ``image`` (IBVS): the curve lives in feature space, from ``s`` (carried to
  the plan's position by ``Ĵ``) to ``s*``; its tangent maps to a command
  direction through ``Ĵ(σ)⁺`` (eq. 11), ``Ĵ`` interpolated from the latest
  image's to the desired one's along the curve, and the speed along that
  direction is the trapezoid's: the Cartesian speed is trapezoidal whatever
  the image-space rates (the remark of eq. 12–13: a constant ḋ would let ż
  fade near the target). The tangents of eq. 8 are sized in metres.

The plan's acceleration is bounded by ``amax`` in every direction, so the
command never jumps by more than ``amax dt``, replanning or not.

The law ends the run ``converged`` (the grasp can start) at the first tick at
which the plan is at rest and the latest image puts the target within
``arrive_tolerance`` of where it should be: ``‖Ĵ⁺ e‖`` of the planned feature,
command units (m for a translating robot). The other feature's error, a
bystander, does not hold the run back.

The law sees only the task state: ``e``, ``L``, ``W``, ``s``, ``s*`` and the age of the image.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from ..errors import StopRun
from ..registry import register
from ..scenario.base import PositiveFloat, Vec3
from .base import Controller, TaskLawParams
from .trajectory import arc_length, bezier_tangent, control_points, trapezoid_speed

__all__ = ["BezierPlanner", "BezierParams"]


class BezierParams(TaskLawParams):
    type: Literal["bezier"] = "bezier"
    space: Literal["cartesian", "image"] = Field(
        "cartesian", description="where the curve is planned: cartesian (PBVS, a pose feature) or image "
                                 "(IBVS, from s to s*)")
    feature: int = Field(0, ge=0, le=255, description="index (in features) of the feature planned on; the "
                                                      "others are logged, not used")
    vmax: PositiveFloat = Field(0.1, le=10.0, description="cruise speed of the plan (m/s)")
    amax: PositiveFloat = Field(0.5, le=100.0, description="acceleration and deceleration of the plan (m/s²)")
    n: float = Field(3.0, ge=1.0, le=100.0, description="tangent-length parameter n of eq. 8 (the paper: 3)")
    arrive_tolerance: PositiveFloat = Field(1e-4, le=0.1, description="the run ends converged once the plan "
                                                                     "is at rest and the target, as the latest "
                                                                     "image puts it (‖Ĵ⁺ e‖ of the planned "
                                                                     "feature), is this close (m; command units)")
    final_direction: Vec3 = Field(default_factory=lambda: [0.0, 0.0, -1.0],
                                  description="direction of the velocity at the target, in command space "
                                              "(ICaRo: world frame; default straight down, to grasp)")


    @field_validator("final_direction")
    @classmethod
    def _a_direction(cls, v):
        if not math.hypot(*v) > 1e-6:  # it is normalised: a norm that underflows is no direction
            raise ValueError("a direction, of norm > 1e-6")
        return v


@register("controller", "bezier")
class BezierPlanner(Controller):
    """Cubic Bézier replanning at each image with a trapezoidal speed: dynamic look-and-move (PBVS or IBVS).

    Attributes
    ----------
    P : ndarray, shape (n,)
        The plan's position in command space (the integral of the commands).
    curve : ndarray, shape (4, m)
        Control points of the current curve (command space or feature space).
    replans : list of float
        Times (s) of the replannings.

    Examples
    --------
    >>> from medvs.controller.base import TaskState
    >>> c = BezierPlanner(BezierParams(vmax=0.1, amax=0.5))
    >>> c.reset(0.01, 0, 3, 3)
    >>> L = np.hstack([-np.eye(3), np.zeros((3, 3))])    # ct_o of a target 0.2 m ahead along x
    >>> W = np.vstack([np.eye(3), np.zeros((3, 3))])
    >>> e = np.array([0.2, 0.0, 0.0])
    >>> [float(c.step(TaskState(0.01 * k, 0.01, e, L, L, W))[0]) for k in range(3)]   # + amax dt a tick
    [0.005, 0.01, 0.015]
    """

    Params = BezierParams

    def bind_features(self, rows):
        if self.params.feature >= len(rows):
            raise ValueError(f"feature {self.params.feature}: the task has {len(rows)} features")
        self._rows = rows[self.params.feature]

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._rows = getattr(self, "_rows", slice(0, dim))
        self.P = np.zeros(ndof)
        self.u = np.zeros(ndof)
        self.v = 0.0
        self.curve, self._M, self._table, self._ell = None, None, None, 0.0
        self._age = None
        # The robot's past positions, to know where it was when an image was taken.
        self._past = deque(maxlen=delay + 1000)
        self.replans = []
        self.may_stop = False

    def info(self) -> dict:
        """The number of replannings."""
        return {"replans": len(self.replans)}

    def _measured(self, task):
        """Where the robot is in command space: its joints when they are the integral of the command
        (ICaRo's measured position, an arm's joint angles), else the plan itself (an ideal carrier)."""
        j = task.joints
        if j is not None and len(j.q) == len(self.P):
            return np.array(j.q, dtype=float)
        return self.P.copy()

    def _inverse(self, sigma):
        """``Ĵ(σ)⁺`` along an image-space curve, ``Ĵ(σ) = (1 − σ) Ĵ + σ Ĵ*``: from the latest image's
        interaction to the desired one's, shape (n, m), or (k, n, m) for an array of σ."""
        J0, J1 = self._J_ends
        sig = np.asarray(sigma, dtype=float)[..., None, None]
        return np.linalg.pinv((1.0 - sig) * J0 + sig * J1)

    def _replan(self, task, J):
        p = self.params
        rows = self._rows
        q_then = self._past[-1 - min(task.age, len(self._past) - 1)]  # where the robot was at the image
        f = np.asarray(p.final_direction, dtype=float)
        if p.space == "cartesian":
            self.curve = control_points(self.P, q_then - self.apply_inverse(J, task.e[rows]), self.u, f, p.n)
            self._M = None
        else:
            self.apply_inverse(J, task.e[rows])  # cond(Ĵ) for the run's singularity test
            start, end = task.s[rows] + J @ (self.P - q_then), task.s_star[rows]
            J1 = (task.L_star @ task.W)[rows]
            self._J_ends = J, J1
            # Eq. 8 with its lengths in metres, not pixels: the tangents are the images of the unit
            # Cartesian directions (û0 through L now, f̂ through L*), each ‖chord‖/n long, the chord
            # estimated through the mean L. Sized in pixels, a short chord mostly along u or v had
            # a vertical end tangent worth four times its length (d moves 4× less than u per metre
            # here) and the law looped about the target.
            chord = self._inverse(0.5) @ (end - start)
            c = float(np.linalg.norm(chord))
            nu = float(np.linalg.norm(self.u))
            u0 = self.u / nu if nu > 0 else (chord / c if c > 0 else chord)
            f = f / np.linalg.norm(f)
            self.curve = np.stack([start, start + c / p.n * (J @ u0), end - c / p.n * (J1 @ f), end])
            self._M = self._inverse(np.linspace(0.0, 1.0, 65))
        self._table = arc_length(self.curve, self._M, 64)
        self._ell = 0.0
        self.replans.append(task.t)

    def step(self, task):
        p = self.params
        J = self.jacobian(task)[self._rows]
        q = self._measured(task)
        if not self._past:
            self.P = q.copy()  # the plan starts where the robot is
        self._past.append(q)
        if self._age is None or task.age <= self._age:  # a new image: the age went down (or stayed at its minimum)
            self._replan(task, J)
        self._age = task.age
        sigma, length = self._table
        self.v = trapezoid_speed(self.v, length[-1] - self._ell, p.vmax, p.amax, task.dt)
        at = float(np.interp(self._ell, length, sigma))
        direction = bezier_tangent(self.curve, at)
        if self._M is not None:
            direction = self._inverse(at) @ direction
        norm = float(np.linalg.norm(direction))
        u = self.v / norm * direction if norm > 0 else np.zeros_like(self.u)
        # The plan's acceleration is bounded in every direction, not only along the curve: a short
        # replanned curve (a target that moved a little) turns from v̂0 to v̂f within a few ticks.
        du = u - self.u
        step = float(np.linalg.norm(du))
        if step > p.amax * task.dt:
            u = self.u + du * (p.amax * task.dt / step)
            self.v = float(np.linalg.norm(u))
        self.u = u
        self._ell += self.v * task.dt
        self.P = self.P + u * task.dt
        self.may_stop = not u.any()
        if self.may_stop:  # at rest: arrived if the latest image says so
            offset = float(np.linalg.norm(np.linalg.lstsq(J, task.e[self._rows], rcond=None)[0]))
            if offset <= p.arrive_tolerance:
                raise StopRun("converged", f"the plan at rest, the target {offset * 1e3:.3g} mm from its desired "
                                           f"place ≤ {p.arrive_tolerance * 1e3:g} mm")
        return u
