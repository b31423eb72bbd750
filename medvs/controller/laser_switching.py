"""Switching IBVS with a laser pointer (Xie, Sun, Mills 2009, paper 004 §III.C).

Three features of one camera, named by their index in ``features`` (resolved to
task rows through :meth:`Controller.bind_features`): the object's corners
``f`` (n points, ``optional``: while a corner is out of view the loop marks their
rows not valid, ``TaskState.valid``, and they read ``s*`` with zero ``L``),
the laser spot ``fˡ`` and the centroid ``f_c`` of the object's visible region.
Each stage computes a camera twist ``v`` on some of its axes; the robot command
is ``u = Ŵ⁺ v``. Errors are compared with thresholds in pixels, ``‖e‖ f̂``
(``f̂ = focal_px``, the believed focal length, normalised → px).

- **1B** (a corner out of view): ``e = fˡ − f_c``; ``(ω_x, ω_y) = −K (L_l − L_c)⁺ e``
  on the ω_x, ω_y columns. The paper writes ``J_img(fˡ)⁺``, the spot as a point
  fixed on the object: but the spot is fixed to the *camera*; turning the camera
  moves the object's image under the nearly still spot, so ``ė ≈ −L_c ω`` and
  the paper's Jacobian taken literally has the wrong sign. ``L_l`` (the sliding
  spot's true L) minus ``L_c`` is the derivative of ``e``.
  Leaves for 1A at ``‖e‖ ≤ 10 px`` with every corner in view.
- **1A** (all corners in view): imaginary features ``f_iof = [f_d − (f_dˡ − fˡ), fˡ]``,
  the target shape moved onto the current spot (eq. 10), against
  ``[f, f_cg]`` (corners and their mean); ``ω = −K J⁺ e`` on the rotation
  columns, ``J`` the derivative of ``e`` (the spot's own motion included,
  which the paper's (15) neglects: it moves along its epipolar line by a few %
  of a point's motion). Leaves for 2 at ``‖e‖ ≤ 10 px``.
- **2**: ``e = [f − f_d, fˡ − f_dˡ]``, ``v = −K L_v⁺ e`` on the translation columns
  (the corners' L at the laser depth: ``depth: laser`` on their feature).
  Leaves for 3 at ``‖e‖ ≤ 10 px``.
- **3**: ``e = f − f_d``, ``v = −K L*⁺ e`` with the constant desired ``L*`` (eq. 34).
  Stops the run (``converged``) at ``‖e‖ ≤ 3 px``: servoing ends, grasping starts.

A corner lost in 1A, 2 or 3 sends the law back to 1B.
"""
from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from ..errors import StopRun
from ..registry import register
from ..scenario.base import PositiveFloat
from .base import Controller, TaskLawParams

__all__ = ["LaserSwitching", "LaserSwitchingParams", "STAGES"]

#: The stages, in the order a run goes through them (1B only when a corner starts out of view).
STAGES = ("1B", "1A", "2", "3")
Index = Annotated[int, Field(ge=0, le=63)]
#: The camera-twist axes each stage drives: 1B ω_x, ω_y; 1A ω; 2 v; 3 all.
AXES = {"1B": [3, 4], "1A": [3, 4, 5], "2": [0, 1, 2], "3": [0, 1, 2, 3, 4, 5]}


class LaserSwitchingParams(TaskLawParams):
    type: Literal["laser_switching"] = "laser_switching"
    corners: Index = Field(0, description="index into 'features' of the object's corner points "
                                          "(make it optional: true)")
    spot: Index = Field(1, description="index into 'features' of the laser_spot feature")
    region: Index = Field(2, description="index into 'features' of the visible region's centroid "
                                         "(visible_centroid)")
    focal_px: PositiveFloat = Field(description="believed focal length (px): turns normalised errors into the "
                                                "thresholds' pixels")
    threshold_1b_px: PositiveFloat = Field(10.0, description="stage 1B → 1A: ‖fˡ − f_c‖ (px); paper: 10")
    threshold_1a_px: PositiveFloat = Field(10.0, description="stage 1A → 2: ‖f_s1A − f_iof‖ (px); paper: 10")
    threshold_2_px: PositiveFloat = Field(10.0, description="stage 2 → 3: ‖f_s2 − f_s2,D‖ (px); paper: 10")
    threshold_3_px: PositiveFloat = Field(3.0, description="stage 3 ends the run: ‖f − f_d‖ (px); paper: 3")
    gain_1b: PositiveFloat = Field(1.0, description="K_l2 of stage 1B (1/s); paper: 1")
    gain_1a: PositiveFloat = Field(1.0, description="K_l of stage 1A (1/s); paper: 1")
    gain_2: PositiveFloat = Field(1.0, description="K_s2 of stage 2 (1/s); paper: 1")
    gain_3: PositiveFloat = Field(1.0, description="K_s3 of stage 3 (1/s); paper: 1")

    @model_validator(mode="after")
    def _distinct(self):
        if len({self.corners, self.spot, self.region}) < 3:
            raise ValueError("corners, spot and region must be three different features")
        return self


@register("controller", "laser_switching")
class LaserSwitching(Controller):
    """Paper 004's three-stage switching IBVS with a laser pointer (see the module docstring).

    :meth:`info` gives the stages entered, with the tick and time of each switch
    and the stage's error (px) there.

    Examples
    --------
    >>> from medvs.controller.base import TaskState
    >>> from medvs.feature.camera.point import point_interaction
    >>> c = LaserSwitching(LaserSwitchingParams(focal_px=800.0))
    >>> c.bind_features([slice(0, 8), slice(8, 10), slice(10, 12)])
    >>> c.reset(0.04, 0, 12, 6)
    >>> xy = np.array([[-.1, -.1], [.1, -.1], [.1, .1], [-.1, .1], [0, 0], [0, 0]])
    >>> s = xy.ravel(); L = point_interaction(xy[:, 0], xy[:, 1], np.full(6, 0.05))
    >>> u = c.step(TaskState(0.0, 0.04, 0 * s, L, L, np.eye(6), s=s, s_star=s.copy()))
    Traceback (most recent call last):
    ...
    medvs.errors.StopRun: converged: corner error 0 px ≤ 3 px in stage 3
    >>> [(x["stage"], x["tick"]) for x in c.info()["stages"]]   # at the goal: through 1A and 2 at once
    [('1A', 0), ('2', 0), ('3', 0)]
    """

    Params = LaserSwitchingParams
    _slices = None

    def bind_features(self, rows):
        """Keep where each feature sits; ValueError for a corners, spot or region index beyond them."""
        self._slices = list(rows)
        self._rows()

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self.stage, self._switches = None, []

    def info(self) -> dict:
        return {"stages": list(self._switches)}

    def _rows(self):
        p = self.params
        if self._slices is None or max(p.corners, p.spot, p.region) >= len(self._slices):
            raise ValueError("laser_switching needs its corners, spot and region features in 'features' "
                             f"(indices {p.corners}, {p.spot}, {p.region})")
        return [np.arange(self._slices[i].start, self._slices[i].stop) for i in (p.corners, p.spot, p.region)]

    def _enter(self, stage, task, err_px):
        self.stage = stage
        self._switches.append({"stage": stage, "tick": int(round(task.t / task.dt)), "t": round(task.t, 9),
                               "error_px": None if err_px is None else round(float(err_px), 6)})

    def _stage_task(self, stage, task, c, l, r):
        """The error (normalised) and its Jacobian (camera twist) that ``stage`` regulates."""
        s, s_star, L = task.s, task.s_star, task.L
        n = len(c) // 2
        if stage == "1B":
            return s[l] - s[r], L[l] - L[r]
        if stage == "1A":
            shift = np.tile(s[l] - s_star[l], n)                    # f_iof = f_d − (f_dˡ − fˡ)
            cg, L_cg = s[c].reshape(n, 2).mean(0), L[c].reshape(n, 2, 6).mean(0)
            e = np.concatenate([s[c] - s_star[c] - shift, cg - s[l]])
            J = np.vstack([L[c] - np.tile(L[l], (n, 1)), L_cg - L[l]])
            return e, J
        if stage == "2":
            rows = np.concatenate([c, l])
            return s[rows] - s_star[rows], L[rows]
        return s[c] - s_star[c], task.L_star[c]

    def step(self, task):
        c, l, r = self._rows()
        f = self.params.focal_px
        corners_in_view = task.valid is None or bool(task.valid[c].all())
        if self.stage is None:
            self._enter("1A" if corners_in_view else "1B", task, None)   # no error leads here
        elif self.stage != "1B" and not corners_in_view:
            self._enter("1B", task, None)
        # Switch as many stages as this tick's errors allow (the goal reached at once goes straight to 3).
        while True:
            e, J = self._stage_task(self.stage, task, c, l, r)
            err = float(np.linalg.norm(e)) * f
            nxt = self._next(err, corners_in_view)
            if nxt is None:
                break
            if nxt == "done":
                raise StopRun("converged", f"corner error {err:.3g} px ≤ {self.params.threshold_3_px:g} px "
                                           "in stage 3")
            self._enter(nxt, task, err)
        axes = AXES[self.stage]
        v = np.zeros(6)
        v[axes] = -self._gain() * self.apply_inverse(J[:, axes], e)
        return np.linalg.lstsq(task.W, v, rcond=None)[0]

    def _next(self, err, corners_in_view):
        p, stage = self.params, self.stage
        if stage == "1B":
            return "1A" if err <= p.threshold_1b_px and corners_in_view else None
        if stage == "1A":
            return "2" if err <= p.threshold_1a_px else None
        if stage == "2":
            return "3" if err <= p.threshold_2_px else None
        return "done" if err <= p.threshold_3_px else None

    def _gain(self):
        p = self.params
        return {"1B": p.gain_1b, "1A": p.gain_1a, "2": p.gain_2, "3": p.gain_3}[self.stage]
