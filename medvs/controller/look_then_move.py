"""Look-then-move: iterative positioning, the baseline of lecture part 2."""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ..registry import register
from ..scenario.base import PositiveFloat
from .base import Controller, TaskLawParams

__all__ = ["LookThenMove"]


class LookThenMoveParams(TaskLawParams):
    type: Literal["look_then_move"] = "look_then_move"
    move_time: PositiveFloat = Field(1.0, description="duration of each open-loop move (s)")
    settle_time: float = Field(0.2, ge=0, description="pause after each move before the next look (s)")
    step: PositiveFloat = Field(1.0, le=1.0, description="fraction of the estimated displacement executed")


@register("controller", "look_then_move")
class LookThenMove(Controller):
    """Look, compute the whole displacement, move open loop, look again.

    At each look the displacement is the Gauss–Newton step ``δ = −step Ĵ⁺ e``
    (exact for pose features up to second order). It is executed as a constant
    command ``δ / move_time`` during ``move_time`` without looking at the
    images; after ``settle_time`` the next look starts. With an error on the
    robot's kinematic model each move misses, and the error shrinks over the
    iterations: convergence is not controlled in between (lecture part 2).
    The Gauss–Newton step held as a constant twist is a screw motion, so even
    an exact robot needs a few looks; the run can only stop at a look.
    """

    Params = LookThenMoveParams

    def __init__(self, params):
        super().__init__(params)
        self.reset()

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._until = -np.inf
        self._u = None
        self.looks = 0

    def info(self):
        return {"looks": self.looks}

    def step(self, task):
        p = self.params
        self.may_stop = False  # during a blind move the error is not looked at
        if task.t < self._until - 1e-9:
            return self._u if task.t < self._until - p.settle_time - 1e-9 else self._zero(task)
        self.may_stop = True
        self.looks += 1
        delta = -p.step * self.apply_inverse(self.jacobian(task), task.e)
        self._u = delta / p.move_time
        self._until = task.t + p.move_time + p.settle_time
        return self._u

    def _zero(self, task):
        return np.zeros(task.W.shape[1])
