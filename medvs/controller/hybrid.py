"""Laws that combine two tasks of one stack: hybrid force/vision and the task hierarchy (lecture part 5).

Both split the stacked task ``e = s − s*`` into two sets of rows without
asking which feature made them: the scenario names the rows (indices into the
task vector, in the order the features are stacked; ``medvs snapshot`` and
the ``e_*`` columns of ``timeseries.csv`` list them), or the features (indices
into ``features``), which the loop resolves to rows through
:meth:`Controller.bind_features`.

- ``hybrid``: ``u = λf Sf Jf⁺ (F* − F) + λv Sv Jv⁺ (s* − s)``, selection
  matrices on the command axes (Nadeau & Krupa 2013: the force along the
  probe axis, the image on the others).
- ``hierarchical``: ``u = λ1 J1⁺ e1 + (J2 P1)⁺ (λ2 e2 − λ1 J2 J1⁺ e1)``,
  ``P1 = I − J1⁺ J1``, with ``e_i = s*_i − s_i``: the secondary task acts in the
  null space of the priority one (Siciliano & Slotine 1991; Chatelain 2016).

``J`` is ``Ĵ = L̂ W`` of the controller base, rows taken as named; the command
is the robot's (the effector twist of an ideal robot: mount the probe with
``eMc`` the identity for the selections to be the probe's axes).
"""
from __future__ import annotations

from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..registry import register
from ..scenario.base import PositiveFloat
from .base import Controller, TaskLawParams

__all__ = ["Hybrid", "HybridParams", "Hierarchical", "HierarchicalParams"]

Row = Annotated[int, Field(ge=0, le=10_000)]
Selection = list[Annotated[float, Field(ge=0.0, le=1.0)]]


def _rows(rows, dim, name):
    """The rows and the other rows of a task of size ``dim`` (ValueError if a row is outside)."""
    rows = np.asarray(rows, dtype=int)
    if rows.size and rows.max() >= dim:
        raise ValueError(f"{name} has row {int(rows.max())}, the task has {dim} rows (0 … {dim - 1})")
    other = np.setdiff1d(np.arange(dim), rows)
    return rows, other


def _feature_rows(features, slices, name):
    """Task rows of the features of index ``features``, from the stack's ``slices`` (ValueError if unknown).

    Examples
    --------
    >>> _feature_rows([1], [slice(0, 1), slice(1, 3)], "force_features").tolist()
    [1, 2]
    """
    if slices is None:
        raise ValueError(f"{name} needs the loop to tell the controller where each feature sits "
                         "(Controller.bind_features); give the task rows instead")
    if max(features) >= len(slices):
        raise ValueError(f"{name} has feature {max(features)}, the task has {len(slices)} features")
    return np.concatenate([np.arange(slices[i].start, slices[i].stop) for i in features])


def _one_of(params, rows, features):
    """At most one of two fields given, without repeats (ValueError otherwise)."""
    given = [f for f in (rows, features) if getattr(params, f) is not None]
    if len(given) > 1:
        raise ValueError(f"one of {rows} (task rows) or {features} (feature indices), not both")
    if given and len(set(getattr(params, given[0]))) != len(getattr(params, given[0])):
        raise ValueError(f"{given[0]} names a row or feature twice")


def _chosen_rows(rows, features, slices, name):
    """The task rows given, or those of the features given, or the first row by default."""
    if rows is not None:
        return rows
    if features is not None:
        return _feature_rows(features, slices, name)
    return [0]


class HybridParams(TaskLawParams):
    type: Literal["hybrid"] = "hybrid"
    lambda_f: PositiveFloat = Field(1.0, description="gain λf of the force rows (1/s)")
    lambda_v: PositiveFloat = Field(0.5, description="gain λv of the other (vision) rows (1/s)")
    force_rows: Optional[list[Row]] = Field(None, min_length=1, max_length=64,
                                            description="rows of the task vector regulated by the force law "
                                                        "(default [0], the first row: put the force feature "
                                                        "first)")
    force_features: Optional[list[Row]] = Field(None, min_length=1, max_length=64,
                                                description="or: indices into 'features' of the features the "
                                                            "force law regulates (resolved to rows at the start)")
    sf: Selection = Field(default_factory=lambda: [0.0, 1.0, 0.0, 0.0, 0.0, 0.0], min_length=1, max_length=6,
                          description="diagonal of Sf: the command axes the force law drives (default the "
                                      "probe axis y: [0, 1, 0, 0, 0, 0])")
    sv: Optional[Selection] = Field(None, min_length=1, max_length=6,
                                    description="diagonal of Sv: the command axes the vision law drives "
                                                "(default I − Sf)")

    @model_validator(mode="after")
    def _same_size(self):
        if self.sv is not None and len(self.sv) != len(self.sf):
            raise ValueError(f"sv has {len(self.sv)} values, sf {len(self.sf)}: one per robot DOF each")
        _one_of(self, "force_rows", "force_features")
        return self


@register("controller", "hybrid")
class Hybrid(Controller):
    """Hybrid force/vision control ``u = λf Sf Jf⁺ (F* − F) + λv Sv Jv⁺ (s* − s)``.

    ``Jf`` and ``Jv`` are the rows ``force_rows`` and the others of ``Ĵ``; each
    is inverted as ``inversion`` says. On an ideal robot pressing a spring of
    stiffness k with ``L = [0, k̂, 0, 0, 0, 0]`` the force loop is
    ``e[n+1] = (1 − λf Te k / k̂) e[n]``: time constant ``k̂ / (k λf)``.
    :attr:`cond` is the larger condition number of the two blocks.

    Examples
    --------
    >>> from medvs.controller.base import TaskState
    >>> c = Hybrid(HybridParams(lambda_f=2.0, lambda_v=1.0, force_rows=[0]))
    >>> c.reset(0.01, 0, 3, 6)
    >>> L = np.array([[0, 1000.0, 0, 0, 0, 0], [-10, 0, 0, 0, 0, 0], [0, 0, -10, 0, 0, 0]])
    >>> u = c.step(TaskState(0, 0.01, np.array([-0.5, 0.1, 0.2]), L, L, np.eye(6)))
    >>> np.round(u, 6)[:3].tolist()   # v_y = λf 0.5 N / 1000 N/m; v_x, v_z = λv e / 10
    [0.01, 0.001, 0.02]
    """

    Params = HybridParams
    _slices = None

    def bind_features(self, rows):
        """Keep where each feature sits; ValueError for a force feature index beyond them."""
        self._slices = list(rows)
        _chosen_rows(self.params.force_rows, self.params.force_features, self._slices, "force_features")

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._split = None  # checked at the first step: a bad row ends the run with status error

    def _setup(self, task):
        p = self.params
        dim, n = len(task.e), self.jacobian(task).shape[1]
        if len(p.sf) != n:
            raise ValueError(f"sf has {len(p.sf)} values, the robot takes {n}")
        rows = _chosen_rows(p.force_rows, p.force_features, self._slices, "force_features")
        f, v = _rows(rows, dim, "force_rows")
        sf = np.asarray(p.sf, float)
        sv = 1.0 - sf if p.sv is None else np.asarray(p.sv, float)
        self._split = f, v, sf, sv

    def step(self, task):
        if self._split is None:
            self._setup(task)
        f, v, sf, sv = self._split
        p = self.params
        J = self.jacobian(task)
        u = -p.lambda_f * sf * self.apply_inverse(J[f], task.e[f])
        cond = self.cond
        if v.size:
            u -= p.lambda_v * sv * self.apply_inverse(J[v], task.e[v])
            self.cond = max(cond, self.cond)
        return u


class HierarchicalParams(TaskLawParams):
    type: Literal["hierarchical"] = "hierarchical"
    lambda_1: PositiveFloat = Field(1.0, description="gain λ1 of the priority task (1/s)")
    lambda_2: PositiveFloat = Field(0.5, description="gain λ2 of the secondary task (1/s)")
    priority_rows: Optional[list[Row]] = Field(None, min_length=1, max_length=64,
                                               description="rows of the task vector of the priority task (e.g. "
                                                           "the force and the centring; default [0]); the other "
                                                           "rows are the secondary task")
    priority_features: Optional[list[Row]] = Field(None, min_length=1, max_length=64,
                                                   description="or: indices into 'features' of the features of "
                                                               "the priority task (resolved to rows at the start)")
    damping: float = Field(0.0, ge=0.0, le=1e6,
                           description="μ of the damped inverse of the secondary task, (J2 P1)ᵀ((J2 P1)(J2 P1)ᵀ "
                                       "+ μ² I)⁻¹ (units of J2's rows): bounds the command where J2 P1 loses "
                                       "rank (a secondary task that the priority one leaves nearly no room "
                                       "for); 0: the pseudo-inverse")

    @model_validator(mode="after")
    def _distinct(self):
        _one_of(self, "priority_rows", "priority_features")
        return self


@register("controller", "hierarchical")
class Hierarchical(Controller):
    """Two-level hierarchy ``u = λ1 J1⁺ e1 + (J2 P1)⁺ (λ2 e2 − λ1 J2 J1⁺ e1)``, ``e_i = s*_i − s_i``.

    ``P1 = I − J1⁺ J1`` projects onto the null space of the priority task
    (rows ``priority_rows`` of ``Ĵ``); the secondary task (the other rows)
    does what it can there and never disturbs the first: ``J1 u = λ1 e1``
    whenever ``J1`` has full row rank. ``J1⁺`` follows ``inversion``;
    ``(J2 P1)⁺`` is the SVD pseudo-inverse, or the damped inverse when
    ``damping`` μ > 0 (Nakamura & Hanafusa 1986): the secondary command then
    stays bounded by ``|r2| / (2μ)`` where ``J2 P1`` loses rank. The gain λ2 multiplies ``e2`` only,
    as in Siciliano & Slotine: ``(J2 P1)⁺ (λ2 e2 − λ1 J2 J1⁺ e1)``, which is the
    lecture's form for λ2 = 1 (with λ2 on the whole bracket the coupling term
    would be compensated by λ2 only).

    Examples
    --------
    >>> from medvs.controller.base import TaskState
    >>> c = Hierarchical(HierarchicalParams(lambda_1=1.0, lambda_2=1.0, priority_rows=[0]))
    >>> c.reset(0.01, 0, 2, 2)
    >>> J = np.array([[1.0, 0.0], [1.0, 1.0]])   # the secondary task also moves the first DOF
    >>> u = c.step(TaskState(0, 0.01, np.array([0.1, 0.3]), J, J, np.eye(2)))
    >>> np.round(u, 6).tolist()                  # u1 serves row 0; u2 gives row 1 what is left
    [-0.1, -0.2]
    """

    Params = HierarchicalParams
    _slices = None

    def bind_features(self, rows):
        """Keep where each feature sits; ValueError for a priority feature index beyond them."""
        self._slices = list(rows)
        _chosen_rows(self.params.priority_rows, self.params.priority_features, self._slices, "priority_features")

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        self._split = None

    def step(self, task):
        if self._split is None:
            p = self.params
            rows = _chosen_rows(p.priority_rows, p.priority_features, self._slices, "priority_features")
            self._split = _rows(rows, len(task.e), "priority_rows")
        one, two = self._split
        p = self.params
        J = self.jacobian(task)
        J1 = J[one]
        u1 = p.lambda_1 * self.apply_inverse(J1, -task.e[one])   # λ1 J1⁺ e1
        if not two.size:
            return u1
        P1 = self.null_projector()
        cond = self.cond
        J2 = J[two]
        A = J2 @ P1
        r2 = -p.lambda_2 * task.e[two] - J2 @ u1
        if p.damping > 0.0:
            u2 = A.T @ np.linalg.solve(A @ A.T + p.damping ** 2 * np.eye(len(two)), r2)
        else:
            u2 = np.linalg.pinv(A, rcond=1e-10) @ r2
        self.cond = cond
        return u1 + u2
