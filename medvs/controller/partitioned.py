"""Partitioned control: each task drives its own command axes (lecture part 5, FEMTO-ST's camera / OCT servo).

``u = −Σᵢ λᵢ Sᵢ Ĵᵢ⁺ eᵢ``: task i is a set of rows of the stacked task vector (named by
feature index or by row), ``Ĵᵢ`` those rows of ``Ĵ = L̂ W``, and ``Sᵢ`` a diagonal
selection of the command axes it may move. With two tasks and ``S₂ = I − S₁`` it is
the lecture's ``U = S₁ λ₁ J₁⁺ ε₁ + λ₂ (I − S₁) J₂⁺ ε₂``; with one task, that task alone
on its axes (the others are left where they are). The rows no task names are ignored.
The selections act on the robot's command: an ideal robot's effector twist in its
effector frame, so the scenario places that frame where the split means something
(docs/scenarios/partitioned_camera_oct.md).

``hybrid`` (:mod:`medvs.controller.hybrid`) is the two-task case with names for a force
and a vision task; this law names neither.
"""
from __future__ import annotations

from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..registry import register
from ..scenario.base import PositiveFloat, StrictModel
from .base import Controller, TaskLawParams
from .hybrid import Row, Selection, _feature_rows, _one_of, _rows

__all__ = ["Partitioned", "PartitionedParams", "PartitionTask"]


class PartitionTask(StrictModel):
    features: Optional[list[Row]] = Field(None, min_length=1, max_length=64,
                                          description="indices into 'features' of the features of this task "
                                                      "(resolved to rows at the start); neither features nor "
                                                      "rows: every row")
    rows: Optional[list[Row]] = Field(None, min_length=1, max_length=10_000,
                                      description="or: the rows of the task vector of this task")
    selection: Selection = Field(min_length=1, max_length=6,
                                 description="diagonal of S: the command axes this task drives, one 0 … 1 per "
                                             "robot DOF (e.g. [0, 1, 1, 1, 0, 0]: vy, vz, ωx)")
    lambda_: PositiveFloat = Field(1.0, alias="lambda", description="gain λ of this task (1/s)")

    @model_validator(mode="after")
    def _one_source(self):
        _one_of(self, "rows", "features")
        return self


class PartitionedParams(TaskLawParams):
    type: Literal["partitioned"] = "partitioned"
    tasks: list[PartitionTask] = Field(min_length=1, max_length=8,
                                       description="the tasks, each with its rows and its selection S")

    @model_validator(mode="after")
    def _same_size(self):
        sizes = {len(t.selection) for t in self.tasks}
        if len(sizes) > 1:
            raise ValueError(f"selections of one length, one per robot DOF each, not of lengths {sorted(sizes)}")
        return self

    def setup_problems(self, ndof: int, every: int) -> list:
        """Selections of the robot's size.

        Examples
        --------
        >>> PartitionedParams(tasks=[{"selection": [1, 0, 0]}]).setup_problems(6, 1)[0][:2]
        ('tasks.0.selection', '6 values (one per DOF of the robot, a 0 … 1 each)')
        """
        return [(f"tasks.{i}.selection", f"{ndof} values (one per DOF of the robot, a 0 … 1 each)", t.selection)
                for i, t in enumerate(self.tasks) if len(t.selection) != ndof]


@register("controller", "partitioned")
class Partitioned(Controller):
    """Partitioned law ``u = −Σᵢ λᵢ Sᵢ Ĵᵢ⁺ eᵢ``, each task on the command axes its selection keeps.

    Each ``Ĵᵢ⁺`` follows ``inversion``; :attr:`cond` is the largest condition number of the
    tasks' blocks. Where ``Ĵᵢ`` has full column rank, ``Ĵᵢ⁺ Ĵᵢ = I``: near the goal task i
    alone brings the axes of ``Sᵢ`` to their goal and leaves the others' error as it is.

    Examples
    --------
    >>> from medvs.controller.base import TaskState
    >>> c = Partitioned(PartitionedParams(tasks=[{"rows": [0], "selection": [1, 0], "lambda": 2.0},
    ...                                          {"rows": [1, 2], "selection": [0, 1]}]))
    >>> c.reset(0.01, 0, 3, 2)
    >>> J = np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    >>> u = c.step(TaskState(0, 0.01, np.array([0.2, 0.1, 0.3]), J, J, np.eye(2)))
    >>> np.round(u, 6).tolist()     # u0 = −2 · (J0⁺ e0)_0 = −2 · 0.1; u1 = −e2
    [-0.2, -0.3]
    """

    Params = PartitionedParams
    _slices = None

    def bind_features(self, rows):
        """Keep where each feature sits; ValueError for a feature index beyond them."""
        self._slices = list(rows)
        for i, t in enumerate(self.params.tasks):
            if t.features is not None:
                _feature_rows(t.features, self._slices, f"tasks.{i}.features")

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._split = None  # checked at the first step: a bad row ends the run with status error

    def _setup(self, task):
        dim, n = len(task.e), self.jacobian(task).shape[1]
        split = []
        for i, t in enumerate(self.params.tasks):
            if len(t.selection) != n:
                raise ValueError(f"tasks.{i}.selection has {len(t.selection)} values, the robot takes {n}")
            if t.rows is not None:
                rows = t.rows
            elif t.features is not None:
                rows = _feature_rows(t.features, self._slices, f"tasks.{i}.features")
            else:
                rows = range(dim)
            split.append((_rows(rows, dim, f"tasks.{i}.rows")[0], t.lambda_ * np.asarray(t.selection, float)))
        self._split = split

    def step(self, task):
        if self._split is None:
            self._setup(task)
        J = self.jacobian(task)
        u = np.zeros(J.shape[1])
        cond = 1.0
        for rows, gain in self._split:
            u -= gain * self.apply_inverse(J[rows], task.e[rows])
            cond = max(cond, self.cond)
        self.cond = cond
        return u
