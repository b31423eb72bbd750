"""Bevel-tip flexible needle driven by an insertion device (Webster et al. 2006, IJRR 25(5)).

The effector is the needle tip frame: z along the shaft, out of the tip (the
insertion direction); x and y across it, fixed to the bevel. The insertion
device commands ``u = (v, ω)``: insertion speed v (m/s, along the tip's z) and
spin rate ω (rad/s, about it). The unicycle-like nonholonomic model gives the
tip body twist

    ``ξ = (0, 0, v, κ v, 0, ω)``   (linear m/s, angular rad/s, tip frame),

κ the needle's natural curvature in the tissue (1/m). Sign convention: the tip
turns about its +x at ``κ v``, so it deflects towards **−y** of the tip frame
(its z axis tips to ``(0, −sin κs, cos κs)`` after an inserted length s). The
bevel orientation θ is the angle the tip has spun about z; spinning by α turns
the direction of deflection by α.

The twist is held over each control period and integrated exactly (the SE(3)
exponential). κ comes from a preset (a needle in a gel, by its radius of
curvature) or a number; tissue inhomogeneity is seeded relative noise on κ,
constant over each ``inhomogeneity_length`` of insertion (κ is the value where
the tip is at the start of a tick). Duty-cycled spinning is the controller's
pattern (:mod:`medvs.controller.needle_steering`): the robot only integrates
``(v, ω)``.
"""
from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Field

from ..geometry import exp_twist, inverse
from ..registry import register
from ..scenario.base import NonNegFloat, PositiveFloat
from .base import STEEL, Instrument, Robot, RobotParams

__all__ = ["Needle", "NeedleParams", "NEEDLE_PRESETS", "fit_circle"]

#: Spacing (m) of the shaft polyline of :meth:`Needle.shape`: the chord of a 5 cm radius bends
#: 0.6 µm from the arc over it, far under a voxel.
SHAFT_STEP = 0.0005

#: Radius of curvature (m) of a bevel-tip needle in gel, by preset name: the span
#: 5–25 cm of references.md (Needles), from a very flexible to a stiffer shaft.
NEEDLE_PRESETS = {"gel_flexible": 0.05, "gel_medium": 0.10, "gel_stiff": 0.25}


class NeedleParams(RobotParams):
    type: Literal["needle"] = "needle"
    radius_of_curvature: Union[Literal["gel_flexible", "gel_medium", "gel_stiff"],
                               Annotated[float, Field(gt=0, le=10.0)]] = Field(
        "gel_medium", description="natural radius of curvature 1/κ of the needle in the tissue (m; "
                                  "radius_of_curvature_mm allowed), or a preset: "
                                  + ", ".join(f"{k} ({v * 100:g} cm)" for k, v in NEEDLE_PRESETS.items()))
    inhomogeneity: NonNegFloat = Field(0.0, le=0.5, description="relative std of κ along the path (tissue "
                                                                "inhomogeneity), ≤ 0.5; 0: uniform tissue")
    inhomogeneity_length: float = Field(0.005, ge=1e-4, le=1.0,
                                        description="insertion length (m) over which κ keeps one random "
                                                    "value, 0.1 mm … 1 m (κ is drawn once per length)")
    seed: Optional[int] = Field(None, ge=0, le=2**63 - 1,
                                description="seed of the inhomogeneity noise (same seed, same path); null: "
                                            "drawn from the scenario's seed, so that compare --seeds varies "
                                            "the tissue")
    max_insertion_speed: PositiveFloat = Field(0.01, le=1.0, description="saturation of v (m/s); the "
                                                                         "needle is never retracted (v ≥ 0)")
    max_spin_rate: PositiveFloat = Field(20 * math.pi, le=1000.0, description="saturation |ω| (rad/s)")
    shaft_radius: PositiveFloat = Field(0.0005, le=0.005, description="radius of the steel shaft (m; "
                                                                      "shaft_radius_mm allowed), as imaging "
                                                                      "devices see it")
    start_depth: NonNegFloat = Field(0.0, le=0.5, description="straight shaft already behind the start tip "
                                                              "(m; start_depth_mm allowed): inserted through "
                                                              "a guide before the run")


def _kappa(params) -> float:
    r = params.radius_of_curvature
    return 1.0 / (NEEDLE_PRESETS[r] if isinstance(r, str) else r)


@register("robot", "needle")
class Needle(Robot):
    """A bevel-tip needle and its insertion device: ``u = (v, ω)``, tip twist ``(0, 0, v, κv, 0, ω)``.

    Conventions and model: see the module docstring.

    Parameters
    ----------
    params : NeedleParams
    wTe : ndarray, shape (4, 4)
        Initial tip pose in the world frame (z along the shaft, into the tissue).
    dt : float
        Integration step (s): the control period.
    rng : numpy.random.Generator, optional
        Source of the inhomogeneity when ``params.seed`` is null (the robot's stream of the
        scenario's seed; default: seed 0).

    Attributes
    ----------
    kappa : float
        Nominal natural curvature κ (1/m).
    inserted : float
        Inserted length so far (m).
    spin : float
        Signed total spin angle θ of the shaft (rad).

    Examples
    --------
    >>> r = Needle(NeedleParams(radius_of_curvature=0.1), np.eye(4), 0.01)
    >>> r.command(np.array([0.002, 0.0]))
    >>> for _ in range(100): r.advance(0.01)      # 2 mm on a circle of 10 cm radius
    >>> x, y, z = r.wTe[:3, 3]                    # towards −y: y = −R(1 − cos s/R), z = R sin s/R
    >>> bool(np.allclose([x, y, z], [0, -0.1 * (1 - np.cos(0.02)), 0.1 * np.sin(0.02)], rtol=0, atol=1e-15))
    True
    """

    Params = NeedleParams
    ndof = 2
    inserts = True

    def __init__(self, params: NeedleParams, wTe, dt: float, rng=None):
        self.params = params
        self.wTe = np.array(wTe, dtype=float)
        self.kappa = _kappa(params)
        self.u_cmd = np.zeros(2)
        self.inserted = 0.0
        self.spin = 0.0
        self._rng = np.random.default_rng(params.seed) if params.seed is not None else \
            rng if rng is not None else np.random.default_rng(0)
        self._segments = []  # κ of each inhomogeneity segment, drawn in insertion order
        self._path = [self.wTe[:3, 3].copy()]
        self.wTe0 = self.wTe.copy()
        self._J = np.zeros((6, 2))
        self._J[2, 0], self._J[5, 1] = 1.0, 1.0

    def curvature_at(self, s: float) -> float:
        """True curvature κ (1/m) at inserted length ``s`` (m): nominal times ``1 + σ n``, clipped at 0."""
        p = self.params
        if p.inhomogeneity == 0.0:
            return self.kappa
        i = int(s / p.inhomogeneity_length)
        while len(self._segments) <= i:
            self._segments.append(self.kappa * max(0.0, 1.0 + p.inhomogeneity * float(self._rng.standard_normal())))
        return self._segments[i]

    def jacobian(self) -> np.ndarray:
        """``eJe``: tip twist per unit ``(v, ω)`` with the curvature at the tip now, shape (6, 2)."""
        self._J[3, 0] = self.curvature_at(self.inserted)
        return self._J

    def command(self, u):
        """Set ``u = (v, ω)`` (m/s, rad/s): v clipped to ``[0, max_insertion_speed]``, ω to ±``max_spin_rate``."""
        p = self.params
        v, w = float(u[0]), float(u[1])
        self.u_cmd = np.array([min(max(v, 0.0), p.max_insertion_speed), min(max(w, -p.max_spin_rate),
                                                                             p.max_spin_rate)])

    def advance(self, dt: float):
        """Hold the tip twist over ``dt`` seconds: ``wTe ← wTe exp(ξ dt)`` (exact for a constant twist)."""
        v, w = float(self.u_cmd[0]), float(self.u_cmd[1])
        k = self.curvature_at(self.inserted)
        self.wTe = self.wTe @ exp_twist((0.0, 0.0, v, k * v, 0.0, w), dt)
        self.inserted += v * dt
        self.spin += w * dt
        self._path.append(self.wTe[:3, 3].copy())

    @property
    def path(self) -> np.ndarray:
        """Tip positions in the world frame since the start, one per step, shape (n, 3) (m)."""
        return np.array(self._path)

    def shape(self) -> Optional[Instrument]:
        """The shaft in the world frame: the tip's path (the shaft follows its tip in the tissue) after
        ``start_depth`` of straight shaft, every :data:`SHAFT_STEP` of it and the tip; None before any
        shaft is in.

        Examples
        --------
        >>> r = Needle(NeedleParams(start_depth=0.00225), np.eye(4), 0.01)
        >>> r.command(np.array([0.01, 0.0]))
        >>> for _ in range(10): r.advance(0.01)       # 1 mm more, bending 0.05 µm
        >>> s = r.shape()                   # the guided 2.25 mm, then a point per 0.5 mm of arc, the tip
        >>> np.round(s.points[:, 2] * 1e3, 3).tolist(), s.tissue.name
        ([-2.25, 0.0, 0.3, 0.8, 1.0], 'steel')
        """
        P = self.path
        back = self.params.start_depth
        if back > 0.0:
            P = np.vstack([P[0] - back * self.wTe0[:3, 2], P])
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
        if arc[-1] <= 0.0:
            return None
        keep = np.r_[True, np.diff(np.floor(arc / SHAFT_STEP)) > 0]
        keep[-1] = True
        return Instrument(P[keep], self.params.shaft_radius, STEEL, self.wTe.copy())

    def info(self) -> dict:
        """Needle facts for metrics.json (``robot_info``): the shaft length in the tissue (``start_depth``
        and the run's insertion) and the tip's path length (mm), spins (turns)."""
        P = self.path
        return {"insertion_mm": (self.params.start_depth + self.inserted) * 1e3,
                "path_length_mm": float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1))) * 1e3,
                "spins": abs(self.spin) / (2 * math.pi),
                "curvature_1_m": self.kappa}


    def metrics(self, cTo, cdTo) -> dict:
        """The tip (the reference device) to where ``desired.cMo`` puts it, the target, at the end.

        ``targeting_error_mm`` is the tip's distance to it (mm); ``shaft_angle_deg`` the angle
        between the shaft (the tip's z) and its desired direction (deg): the law spins the bevel
        about the shaft, so its roll is no goal.

        Examples
        --------
        >>> from medvs.geometry import T_from_pose
        >>> n = Needle(NeedleParams(), np.eye(4), 0.01)
        >>> m = n.metrics(T_from_pose([0, 0.003, 0.004], [0, 0, 0]), T_from_pose([0, 0, 0], [0.1, 0, 0]))
        >>> round(m["targeting_error_mm"], 9), round(m["shaft_angle_deg"], 6)
        (5.0, 5.729578)
        """
        z, zd = cTo[2, :3], cdTo[2, :3]  # the tip's z (the shaft) in the phantom frame
        return {"targeting_error_mm": float(np.linalg.norm((cdTo @ inverse(cTo))[:3, 3])) * 1e3,
                "shaft_angle_deg": math.degrees(math.atan2(float(np.linalg.norm(np.cross(z, zd))),
                                                           float(z @ zd)))}


def fit_circle(P):
    """Least-squares circle through 3D points: the best plane (SVD), then the algebraic (Kåsa) fit in it.

    Parameters
    ----------
    P : array_like, shape (n, 3)
        Points (m), n ≥ 3, not all on one line: a nearly straight path (a sagitta of microns, as
        at DC = 1) has no meaningful fitted circle.

    Returns
    -------
    (ndarray (3,), float, ndarray (3,))
        Centre (m), radius (m) and the unit normal of the fitted plane.

    Examples
    --------
    >>> a = np.linspace(0, 1, 20)
    >>> c, r, n = fit_circle(np.c_[np.zeros(20), 0.1 * np.cos(a), 0.1 * np.sin(a)] + [0, 0, 0.5])
    >>> (np.round(c, 12) + 0.0).tolist(), round(r, 12), np.abs(np.round(n, 12)).tolist()
    ([0.0, 0.0, 0.5], 0.1, [1.0, 0.0, 0.0])
    """
    P = np.asarray(P, dtype=float)
    m = P.mean(axis=0)
    _, _, Vt = np.linalg.svd(P - m, full_matrices=False)
    e1, e2, n = Vt
    Q = np.c_[(P - m) @ e1, (P - m) @ e2]
    # x² + y² = 2 a x + 2 b y + c: linear in (a, b, c); radius² = c + a² + b².
    A = np.c_[2 * Q, np.ones(len(Q))]
    (a, b, c), *_ = np.linalg.lstsq(A, (Q ** 2).sum(axis=1), rcond=None)
    return m + a * e1 + b * e2, math.sqrt(c + a * a + b * b), n
