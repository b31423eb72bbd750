"""The controller seam: the task-function law shared by every controller.

A controller sees the task error ``e = s − s*`` (any stack of features), the
interaction matrices at the current and desired states, and ``W``, the map
from the robot command to the device twist. It returns the robot command
``u``. It never asks which modality or feature produced ``e`` (ViSP's
``vpServo`` split).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..robot.base import JointState
from ..robot.dynamics import DynamicsParams
from ..scenario.base import NonNegFloat, StrictModel

__all__ = ["TaskState", "TaskLawParams", "ControllerModel", "Controller"]


@dataclass
class TaskState:
    """What a controller is given at each control tick.

    Attributes
    ----------
    t : float
        Time (s).
    dt : float
        Control period Te (s).
    e : ndarray, shape (m,)
        Task error ``s − s*`` (feature units), from the latest delivered measurement.
    L : ndarray, shape (m, 6)
        Interaction matrix at that measurement.
    L_star : ndarray, shape (m, 6)
        Interaction matrix at the desired features.
    W : ndarray, shape (6, n)
        Device twist (device frame) per unit robot command: ``cVe eJe`` for
        eye-in-hand, ``−cVe eJe`` for eye-to-hand (estimated).
    age : int
        Control ticks between the acquisition of the measurement and now
        (latency: delay frames, processing time, hold between images).
    J : ndarray, shape (m, n), optional
        A task Jacobian estimated from data (e.g. exploratory motions); when
        given it replaces ``L̂ W``.
    blocks : tuple of (slice, ndarray (6, n)), optional
        The rows of each device's features and that device's own ``W``
        (``W`` is the reference device's). The loop always gives them, one
        device being the n = 1 case; None (one ``W`` maps every row) is for a
        task state made by hand.
    s : ndarray, shape (m,), optional
        The features themselves (feature units), for a law that plans or switches
        on where they are, not only on the error (a switching IBVS's imaginary features).
    s_star : ndarray, shape (m,), optional
        The desired features ``s*``.
    joints : JointState, optional
        The commanded robot's joint positions and limits, for a robot that has
        joints (None for a free carrier): what a joint-limit avoidance reads.
    valid : ndarray of bool, shape (m,), optional
        Which rows were measured this frame; None when every row was (the common
        case). A row of an ``optional`` feature that could not be measured is
        False, and reads ``s = s*`` (so ``e = 0``) with zero ``L``: a law that does
        not look does not act on it, and the run never ends ``converged`` while
        any row is False. A law that switches on what it sees reads this mask.
    depth_ratio : float, optional
        ``Z/Z*``, the target's depth at the measurement over its depth in the
        reference view, when a feature estimates it (a homography, Ott et al.);
        None otherwise. A law with a memory of image-space signals rescales it.
    s_star_dot : ndarray, shape (m,), optional
        ``ṡ*``, the velocity of a moving reference (``desired.trajectory``) now,
        for a law that feeds it forward; None for a fixed ``s*``. With a moving
        reference ``s_star`` holds each row's ``s*`` at the time of its image, so
        that ``e = s − s_star`` still.
    """

    t: float
    dt: float
    e: np.ndarray
    L: np.ndarray
    L_star: np.ndarray
    W: np.ndarray
    age: int = 0
    J: Optional[np.ndarray] = None
    blocks: Optional[tuple] = None
    s: Optional[np.ndarray] = None
    s_star: Optional[np.ndarray] = None
    joints: Optional[JointState] = None
    valid: Optional[np.ndarray] = None
    depth_ratio: Optional[float] = None
    s_star_dot: Optional[np.ndarray] = None


class ControllerModel(StrictModel):
    """What the controller believes of the loop it runs in; each field left out is the truth.

    A wrong model is how mismatch is studied: a Smith predictor with a wrong
    delay, a predictor with the wrong robot dynamics.
    """

    delay_frames: Optional[int] = Field(None, ge=0, le=1000, description="believed latency in frames of the "
                                                                         "first device, ≤ 1000")
    processing_time: Optional[float] = Field(None, ge=0, le=10.0, description="believed processing time "
                                                                             "(s), ≤ 10")
    dynamics: Optional[DynamicsParams] = Field(None, description="believed velocity-loop dynamics of "
                                                                 "the commanded robot")


class TaskLawParams(StrictModel):
    """Options of the task law ``u = −Ĵ⁺ c`` with ``Ĵ = L̂ W``."""

    robot: Optional[str] = Field(None, description="the robot it commands (a key of 'robots'; may be left "
                                                   "out when there is one robot)")
    model: ControllerModel = Field(default_factory=ControllerModel,
                                   description="the controller's model of latency and robot dynamics "
                                               "(default: the truth)")

    interaction: Literal["current", "desired", "mean"] = Field(
        "current", description="L̂ = L(s, Z), L(s*, Z*) or ½(L(s, Z) + L(s*, Z*))")
    inversion: Literal["pinv", "transpose", "lm"] = Field(
        "pinv", description="Ĵ⁺ (SVD pseudo-inverse), Ĵᵀ, or Levenberg–Marquardt (ĴᵀĴ + μI)⁻¹Ĵᵀ")
    mu: NonNegFloat = Field(0.01, description="Levenberg–Marquardt damping μ")

    def setup_problems(self, ndof: int, every: int) -> list:
        """What in these options does not fit the robot and the devices, as ``(field, expected, found)``.

        Parameters
        ----------
        ndof : int
            DOF of the commanded robot.
        every : int
            Control ticks between two images of the slowest device (1: one image every tick).

        Returns
        -------
        list of tuple
            Empty when the law can run; each entry names a field relative to the
            controller entry, what it should be and what it is.

        Examples
        --------
        >>> TaskLawParams().setup_problems(6, 1)
        []
        """
        return []

    def reference_problems(self, trajectory) -> list:
        """What in these options does not fit the reference, as ``(field, expected, found)``.

        ``trajectory`` is the scenario's ``desired.trajectory`` (a moving ``s*``), None for a fixed one.

        Examples
        --------
        >>> TaskLawParams().reference_problems(None)
        []
        """
        return []

    def feature_problems(self, depth_known: bool) -> list:
        """What in these options does not fit the features, as ``(field, expected, found)``.

        ``depth_known`` tells whether a feature estimates the relative depth ``Z/Z*`` (its
        ``depth_ratio`` was set by the measurement at the desired pose).

        Examples
        --------
        >>> TaskLawParams().feature_problems(False)
        []
        """
        return []

    def robot_problems(self, joints) -> list:
        """What in these options does not fit the commanded robot's joints, as ``(field, expected, found)``.

        ``joints`` is the robot's :class:`~medvs.robot.base.JointState`, None for a free carrier.

        Examples
        --------
        >>> TaskLawParams().robot_problems(None)
        []
        """
        return []

    @model_validator(mode="after")
    def _lm_needs_mu(self):
        if self.inversion == "lm" and self.mu <= 0:
            raise ValueError("Levenberg–Marquardt inversion needs mu > 0")
        return self


class Controller:
    """Base class: builds ``Ĵ`` and applies the chosen generalised inverse.

    Subclasses implement :meth:`step`. After each :meth:`apply_inverse`,
    :attr:`cond` holds the 2-norm condition number of ``Ĵ``.

    Parameters
    ----------
    params : TaskLawParams subclass
    """

    #: whether the run may stop on convergence at this tick (look-then-move: only at a look)
    may_stop = True
    #: whether the law drives the error to zero; False for one that ignores it (a fixed duty cycle)
    aims = True
    #: ticks of history the online period estimate copies each time it runs (0: no online estimate)
    period_window = 0

    def __init__(self, params):
        self.params = params
        self.cond = 1.0
        self.rank = 0
        self._Vt = None
        self._rank_tol = 1e-10
        self.dt, self.delay, self.dim, self.ndof, self.dynamics = 1.0, 0, 0, 0, None

    @property
    def rank_tol(self) -> float:
        """Singular values under ``rank_tol`` × the largest are dropped by :meth:`apply_inverse` (the rank)."""
        return self._rank_tol

    @classmethod
    def prepare(cls):
        """Import heavy dependencies once per process, before runs start (default: none).

        ``medvs compare`` calls it in the parent process so that its workers,
        forked afterwards, inherit the loaded modules.
        """

    def reset(self, dt: float = 1.0, delay: int = 0, dim: int = 0, ndof: int = 0, dynamics=None):
        """Start of a run: forget internal state.

        Parameters
        ----------
        dt : float
            Control period Te (s).
        delay : int
            Nominal measurement latency in control ticks (delay frames and
            processing time), for controllers that compensate it.
        dim : int
            Size of the task error.
        ndof : int
            Size of the robot command.
        dynamics : DynamicsParams, optional
            Model of the robot's velocity loop (the "system model" of lecture part 4),
            for controllers that predict the robot's own motion.
        """
        self.dt, self.delay, self.dim, self.ndof, self.dynamics = dt, delay, dim, ndof, dynamics

    def info(self) -> dict:
        """Controller-specific facts for metrics.json (``controller_info``); none by default."""
        return {}

    def memory(self) -> list:
        """The arrays the law keeps across ticks, allocated by :meth:`reset` (default: none).

        Each is ``(rows, dim)``: its rows reach a period or the latency back.
        The memory budget (:mod:`medvs.sim.budget`) sizes a run's controller
        by them before the run, from a copy reset with ``dim = 0``.

        Examples
        --------
        >>> from medvs.controller.repetitive import Repetitive, RepetitiveParams
        >>> c = Repetitive(RepetitiveParams(period=1.0, period_range=[0.3, 1.0]))
        >>> c.reset(0.01, 2, 0, 6)             # 100 ticks a period, 2 of latency, no width
        >>> [a.shape for a in c.memory()]      # errors, own motion, disturbance; r: a period back
        [(108, 0), (108, 0), (108, 0), (104, 0)]
        """
        return []

    def settle(self) -> None:
        """Settle now what the law would settle at its first tick (default: nothing to settle).

        Called after :meth:`reset` by the loop analysis, so that the linear
        model (:meth:`loop_controller`) is that of the law that runs: a
        repetitive law's phase lead, for one.
        """

    def loop_controller(self, dt):
        """``C(z)``, the law's linear model on one feature channel (python-control).

        Raises
        ------
        NotImplementedError
            For a law that is no linear feedback (the default; :mod:`medvs.analysis` skips it).
        """
        raise NotImplementedError("not a linear feedback law")

    def bind_features(self, rows) -> None:
        """Told once, before a run, where each feature sits in the task vector (default: ignored).

        ``rows`` holds one ``slice`` per feature, in scenario order (the
        stack's ``slices``). Laws that split the task by feature (``hybrid``,
        ``hierarchical``) resolve feature indices to task rows with it, still
        without asking what a feature is.
        """

    def jacobian(self, task: TaskState) -> np.ndarray:
        """``Ĵ = L̂ W`` with L̂ chosen by ``params.interaction`` (or the estimated J), shape (m, n).

        With several devices each block of rows is mapped by its own device's
        ``W``: ``Ĵ = [L̂₁ W₁; L̂₂ W₂; …]`` (two cameras, or a camera and a probe, in one law).
        """
        if task.J is not None:
            return task.J
        mode = self.params.interaction
        if mode == "current":
            Lh = task.L
        elif mode == "desired":
            Lh = task.L_star
        else:
            Lh = 0.5 * (task.L + task.L_star)
        if task.blocks is None:
            return Lh @ task.W
        # Each device's rows where they sit in the task, whatever order the devices are listed in.
        J = np.empty((Lh.shape[0], task.W.shape[1]))
        for rows, W in task.blocks:
            J[rows] = Lh[rows] @ W
        return J

    def apply_inverse(self, J, e):
        """``Ĵ⁺ e`` (or ``Ĵᵀ e``, or LM) for the configured inversion, shape (n,).

        Also updates :attr:`cond` and :attr:`rank` from the singular values of Ĵ: cond(Ĵ) is the first
        over the smallest of the first min(m, n, 6), since Ĵ maps the command through a 6-D twist.
        """
        from scipy.linalg import lapack  # here, not at import: scipy.linalg costs a short run's start 0.2 s

        U, sv, Vt, info = lapack.dgesdd(J, full_matrices=0)
        svl = sv.tolist()  # scalar bookkeeping in Python floats: cheaper than numpy calls
        if info != 0 or not all(math.isfinite(x) for x in svl):
            self.cond, self.rank = math.inf, 0
            return np.zeros(J.shape[1])
        tol = self._rank_tol * svl[0]
        r = sum(1 for x in svl if x > tol)
        self.rank = r
        # A twist has 6 components, so Ĵ = L̂ W has rank 6 at most: a redundant arm's 7th singular value
        # is 0 by construction, and cond(Ĵ) is that of the 6 (or fewer) the task can have.
        low = svl[min(len(svl), 6) - 1]
        self.cond = svl[0] / low if low > 0 else math.inf
        self._Vt = Vt if r == len(svl) else Vt[:r]
        inv = self.params.inversion
        if inv == "pinv":
            if r == len(svl):
                return Vt.T @ ((U.T @ e) / sv)
            return Vt[:r].T @ ((U[:, :r].T @ e) / sv[:r])
        if inv == "transpose":
            return J.T @ e
        A = J.T @ J
        A[np.diag_indices_from(A)] += self.params.mu
        return lapack.dposv(A, J.T @ e)[1]

    def null_projector(self) -> np.ndarray:
        """``I − Ĵ⁺Ĵ`` of the last :meth:`apply_inverse`, shape (n, n)."""
        Vt = self._Vt
        return np.eye(Vt.shape[1]) - Vt.T @ Vt

    def step(self, task: TaskState) -> np.ndarray:
        """Robot command ``u`` for this tick, shape (n,)."""
        raise NotImplementedError
