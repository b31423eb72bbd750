"""Steering a bevel-tip needle by duty-cycled spinning (lecture part 2; Krupa 2014, Chatelain 2015).

The task error is the target in the tip frame, ``e = (x, y, z)`` (feature
``needle_target``, s* = 0): x and y its normal distances to the needle axis in
the two orthogonal planes x–z and y–z of the tip, z its depth ahead. The
needle (:class:`~medvs.robot.needle.Needle`, ``u = (v, ω)``) deflects towards
−y of its tip with curvature κ; the law acts through two quantities:

- the bevel orientation θ: a spin by ``α = atan2(x, −y)`` turns the direction
  of deflection (−y) towards the target;
- the duty cycle DC: spinning during a fraction DC of the insertion averages
  the bevel out, ``κ_eff = κ (1 − DC)``. The curvature needed is that of the
  circle through the tip, tangent to its axis, through the target:
  ``κ_req = 2 r / (r² + z²)``, ``r = √(x² + y²)``, so ``DC = 1 − κ_req / κ̂``
  clipped to [0, 1], with κ̂ the believed curvature (``1 / radius_of_curvature``).

Which part executes the duty cycle: this controller. The robot only integrates
``(v, ω)``; the law inserts at a constant speed v and, at the start of each
cycle of ``cycle_time`` seconds, plans it: during its first ``n = round(DC N)``
ticks (N ticks a cycle) the shaft spins by one turn plus α at a constant rate,
then it holds the bevel. A rotation that ``spin_rate`` cannot fit in n ticks
lengthens the spin (the smallest nonzero DC is one turn at ``spin_rate``); a
reorientation without a turn (DC = 0) takes the ticks that α needs. In the
equivalent form of the lecture, ``ω_x = cos θ κ_eff v``, ``ω_y = sin θ κ_eff v``.

Modes: ``feedback`` plans every cycle from the latest measurement;
``open_loop`` plans once, from the first measurement and κ̂, then keeps its DC
without looking (the baseline that misses when κ̂ is wrong); ``fixed`` spins
with the given ``duty_cycle`` and never reorients (the curvature sweep). In
every mode the run ends, status ``completed``, at the first measurement with the
target at or behind the tip's depth (z ≤ 0): the end of the insertion.
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from ..errors import StopRun
from ..registry import register
from ..scenario.base import PositiveFloat
from .base import Controller, TaskLawParams

__all__ = ["NeedleSteering", "required_curvature"]


def required_curvature(x: float, y: float, z: float) -> float:
    """Curvature (1/m) of the circle through the tip, tangent to its axis z, through the point (x, y, z) (m).

    Examples
    --------
    >>> round(required_curvature(0.0, -0.1, 0.1), 12)   # a quarter circle of 10 cm radius
    10.0
    >>> required_curvature(0.0, 0.0, 0.05)               # straight ahead
    0.0
    """
    r2 = x * x + y * y
    return 2.0 * math.sqrt(r2) / (r2 + z * z)


class NeedleSteeringParams(TaskLawParams):
    type: Literal["needle_steering"] = "needle_steering"
    mode: Literal["feedback", "open_loop", "fixed"] = Field(
        "feedback", description="feedback: plan θ and DC every cycle; open_loop: plan once from the first "
                                "measurement; fixed: the given duty_cycle, no reorientation")
    insertion_speed: PositiveFloat = Field(0.002, le=0.05, description="insertion speed v (m/s; "
                                                                       "insertion_speed_mm allowed), ≤ 50 mm/s")
    radius_of_curvature: PositiveFloat = Field(0.1, le=10.0, description="believed natural radius of "
                                                                         "curvature 1/κ̂ of the needle (m; "
                                                                         "radius_of_curvature_mm allowed)")
    cycle_time: PositiveFloat = Field(1.0, le=60.0, description="length of one duty cycle (s)")
    spin_rate: PositiveFloat = Field(20 * math.pi, le=1000.0, description="fastest spin the law commands "
                                                                          "(rad/s)")
    duty_cycle: float = Field(0.0, ge=0.0, le=1.0, description="DC of the fixed mode")


@register("controller", "needle_steering")
class NeedleSteering(Controller):
    """Steers a bevel-tip needle through its bevel angle θ and duty cycle DC = 1 − κ_req/κ̂, once a cycle.

    ``u = (v, ω)``: constant insertion, a spin of one turn plus the reorientation during the first
    DC of each cycle (module docstring). Ends the run (``completed``) when the tip passes the target's depth.

    Examples
    --------
    >>> from medvs.controller.base import TaskState
    >>> c = NeedleSteering(NeedleSteering.Params(mode="fixed", duty_cycle=0.25))
    >>> c.reset(0.01, 0, 3, 2)
    >>> u = [c.step(TaskState(k * 0.01, 0.01, np.array([0, 0, 0.05]), None, None, np.zeros((6, 2))))
    ...      for k in range(100)]
    >>> int(sum(w > 0 for _, w in u)), round(float(sum(w for _, w in u)) * 0.01 / (2 * np.pi), 12)  # 25 ticks: one turn
    (25, 1.0)
    """

    Params = NeedleSteeringParams

    def __init__(self, params):
        super().__init__(params)
        self.reset()

    @property
    def aims(self):
        """False in the fixed mode: its duty cycle ignores the target."""
        return self.params.mode != "fixed"

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._N = max(1, int(round(self.params.cycle_time / dt)))
        self._k = 0
        self._dc = None
        self._n_spin, self._omega = 0, 0.0
        self._theta = 0.0
        self.plan = []  # (t, DC executed, θ) of each cycle

    def info(self):
        dcs = [p[1] for p in self.plan]
        return {"mode": self.params.mode, "cycles": len(self.plan),
                "mean_duty_cycle": float(np.mean(dcs)) if dcs else None,
                "plan": [[round(t, 9), round(dc, 9), round(math.degrees(th), 9)] for t, dc, th in self.plan]}

    def _plan_cycle(self, t, e):
        p = self.params
        x, y, z = (float(c) for c in e)
        if p.mode == "fixed":
            dc, alpha = p.duty_cycle, 0.0
        elif p.mode == "open_loop" and self._dc is not None:
            dc, alpha = self._dc, 0.0
        else:
            dc = min(1.0, max(0.0, 1.0 - required_curvature(x, y, z) * p.radius_of_curvature))
            alpha = math.atan2(x, -y) if x * x + y * y > 0.0 else 0.0
            self._dc = dc
        n = int(round(dc * self._N))
        delta = alpha + (2 * math.pi if n > 0 else 0.0)
        n_spin = max(n, int(math.ceil(abs(delta) / (p.spin_rate * self.dt) - 1e-9)))
        self._n_spin, self._omega = n_spin, (delta / (n_spin * self.dt) if n_spin else 0.0)
        self._theta = math.remainder(self._theta + alpha, 2 * math.pi)
        self.plan.append((t, n_spin / self._N, self._theta))

    def step(self, task):
        e = task.e
        if e.shape != (3,) or task.W.shape[1] != 2:
            raise StopRun("error", "needle_steering needs the target in the tip frame (one needle_target "
                                   "feature) and a needle robot (u = (v, ω))")
        if e[2] <= 0.0:
            raise StopRun("completed", f"end of insertion: the measured tip passed the target's depth, "
                                       f"{math.hypot(e[0], e[1]) * 1e3:.3g} mm off its axis")
        j = self._k % self._N
        if j == 0:
            self._plan_cycle(task.t, e)
        self._k += 1
        return np.array([self.params.insertion_speed, self._omega if j < self._n_spin else 0.0])
