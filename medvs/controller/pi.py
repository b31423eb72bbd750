"""PI control: zero steady-state error for a constant-velocity target (lecture part 4)."""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..registry import register
from ..scenario.base import NonNegFloat
from .feedback import FeedbackController, FeedbackParams

__all__ = ["ProportionalIntegral"]


class PIParams(FeedbackParams):
    type: Literal["pi"] = "pi"
    ki: NonNegFloat = Field(1.0, description="integral gain (1/s²): C(z) = λ + ki Te / (z − 1)")


@register("controller", "pi")
class ProportionalIntegral(FeedbackController):
    """PI visual servo ``C(z) = λ + μ/(z − 1)`` with ``μ = ki Te`` (lecture part 4).

    Difference form: ``c[k] = c[k−1] + λ e[k] + (μ − λ) e[k−1]``, so with a
    constant Ĵ, ``U(k) = U(k−1) + λ Ĵ⁺ε(k) + (μ − λ) Ĵ⁺ε(k−1)`` as in
    lecture part 4 (ε = −e). The integrator gives a type-2 loop with the robot's
    integrator: a target moving at constant velocity leaves no steady error.

    Examples
    --------
    >>> import numpy as np
    >>> c = ProportionalIntegral(PIParams(**{"lambda": 1.0, "ki": 2.0}))
    >>> c.reset(0.1, 0, 1, 1)
    >>> [round(float(c.demand_from(np.array([1.0]))[0]), 3) for _ in range(3)]   # λ·1, then + ki Te each tick
    [1.0, 1.2, 1.4]
    """

    Params = PIParams

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._c = None
        self._e_prev = None

    def demand_from(self, e):
        """One step of the PI difference equation for the error ``e``."""
        p = self.params
        if self._c is None:
            c = p.lambda_ * e
        else:
            c = self._c + p.lambda_ * (e - self._e_prev) + p.ki * self.dt * self._e_prev
        self._c, self._e_prev = c, e.copy()
        return c

    def demand(self, task):
        return self.demand_from(task.e)

    def transfer_function(self, dt):
        """``C(z) = λ + ki Te / (z − 1)`` (python-control, sample time ``dt``)."""
        import control

        z = control.tf([1, 0], [1], dt)
        return self.params.lambda_ + self.params.ki * dt / (z - 1)
