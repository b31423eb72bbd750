"""Feedback controllers in feature space: ``u = −Ĵ⁺ c[k]`` with ``c = C(z){e}``.

The disturbance-rejection laws (P, PI, repetitive, Smith, predictive) differ
only in the discrete filter ``C(z)`` that turns the error history into a
feature-space velocity demand ``c`` (feature units per second). The Jacobian
inverse stays outside the filter (Ott et al. 2011: "put the Jacobian inverse
out of the repetitive controller"), so every law works with any stack of
features and any robot. This module holds what they share: the gain, the
histories, the optional feedforward of the target velocity and the secondary
task.
"""
from __future__ import annotations

from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, model_validator

from ..scenario.base import MAX_PERIOD_S, MIN_PERIOD_S, Period, PositiveFloat, StrictModel
from .base import Controller, TaskLawParams
from .joint_limits import joint_limit_avoidance

__all__ = ["FeedbackParams", "JointLimitAvoidance", "PeriodicParams", "FeedbackController", "History", "estimate_period",
           "plant_response"]


class SecondaryTask(StrictModel):
    """A secondary motion, projected onto the null space of the main task."""

    type: Literal["velocity"] = Field("velocity", description="velocity (the default): a constant robot command")
    velocity: list[float] = Field(min_length=1, max_length=64,
                                  description="desired robot command for the secondary task (m/s, rad/s, "
                                              "or rad/s per joint): one value per robot DOF, at most 64")


class JointLimitAvoidance(StrictModel):
    """Joint-limit avoidance (ViSP's secondaryTaskJointLimitAvoidance, Marey & Chaumette 2010), projected by
    (I − Ĵ⁺Ĵ): :func:`~medvs.controller.joint_limits.joint_limit_avoidance`."""

    type: Literal["joint_limits"] = Field(description="joint_limits: push the joints near a limit away from it")
    rho: float = Field(0.1, gt=0.0, lt=0.5, description="activation threshold ρ: a joint is pushed within ρ of "
                                                         "its range from a limit")
    rho1: float = Field(0.3, gt=0.0, lt=1.0, description="full activation ρ1: at ρ (1 − ρ1) of its range from "
                                                          "a limit the push is whole (a sigmoid before)")
    lambda_: float = Field(0.7, alias="lambda", gt=0.0, le=10.0,
                           description="gain λ: a fully pushed joint backs off at λ times its main-task speed")


def _secondary_kind(value) -> str:
    """The tag of a secondary-task entry: its ``type``, ``velocity`` when it has none. The tags are not
    identifiers, so that an error's field path (medvs.scenario.validate) leaves them out."""
    kind = value.get("type", "velocity") if isinstance(value, dict) else getattr(value, "type", "velocity")
    return f"secondary-{kind}"


class FeedbackParams(TaskLawParams):
    """Shared options of the feedback laws."""

    lambda_: PositiveFloat = Field(0.5, alias="lambda", description="proportional gain λ (1/s)")
    feedforward: bool = Field(
        False, description="add the estimated target velocity ∂̂f/∂t = ė − Ĵ u[k−1−d] (lecture part 4)")
    secondary: Optional[Annotated[Union[Annotated[SecondaryTask, Tag("secondary-velocity")],
                                        Annotated[JointLimitAvoidance, Tag("secondary-joint_limits")]],
                                  Discriminator(_secondary_kind)]] = Field(
        None, description="secondary task, projected by (I − Ĵ⁺Ĵ) so that it does not disturb e: a constant "
                          "{velocity: [...]}, or {type: joint_limits} (a robot with joints)")

    def setup_problems(self, ndof: int, every: int) -> list:
        """A secondary velocity of the robot's size; feedforward only with a new image every tick.

        Examples
        --------
        >>> FeedbackParams(feedforward=True).setup_problems(6, 2)[0][0]
        'feedforward'
        """
        problems = []
        if isinstance(self.secondary, SecondaryTask) and len(self.secondary.velocity) != ndof:
            problems.append(("secondary.velocity", f"{ndof} values (the robot's DOF)", self.secondary.velocity))
        if self.feedforward and every > 1:
            problems.append(("feedforward", "false when the control rate exceeds a device rate (the velocity "
                             "estimate needs a new image every tick)", True))
        return problems

    def robot_problems(self, joints) -> list:
        """Joint-limit avoidance only for a robot with joints (``joints``: its JointState, None for a free carrier).

        Examples
        --------
        >>> FeedbackParams(secondary={"type": "joint_limits"}).robot_problems(None)[0][0]
        'secondary.type'
        """
        if isinstance(self.secondary, JointLimitAvoidance) and joints is None:
            return [("secondary.type", "a commanded robot with joints and limits (an arm) for joint_limits",
                     "joint_limits")]
        return []


class PeriodicParams(FeedbackParams):
    """Options of the laws with an internal model of a periodic disturbance."""

    period: Optional[Period] = Field(
        None, description=f"disturbance period (s), {MIN_PERIOD_S:g} … {MAX_PERIOD_S:g} s; null: estimated "
                          "online from the disturbance")
    period_range: list[Period] = Field(
        default_factory=lambda: [0.3, 8.0], min_length=2, max_length=2,
        description=f"search range of the online period estimate (s), {MIN_PERIOD_S:g} … {MAX_PERIOD_S:g} s; "
                    "the estimate keeps three of the longest periods of history")

    @model_validator(mode="after")
    def _range(self):
        if self.period_range[0] >= self.period_range[1]:
            raise ValueError("period_range must be [min, max] with min < max")
        return self


class History:
    """Ring buffer of vectors indexed by control tick: ``h[lag]`` is the value ``lag`` ticks ago.

    Examples
    --------
    >>> h = History(3, 1)
    >>> for v in (1.0, 2.0, 3.0): h.push(np.array([v]))
    >>> h[0].tolist(), h[2].tolist(), h[5].tolist()   # beyond the start: zeros
    ([3.0], [1.0], [0.0])
    """

    def __init__(self, size: int, dim: int):
        self.buf = np.zeros((max(size, 1), dim))
        self.k = -1
        self._zero = np.zeros(dim)

    def push(self, x):
        self.k += 1
        self.buf[self.k % len(self.buf)] = x

    def __getitem__(self, lag: int):
        if lag > self.k or lag >= len(self.buf):
            return self._zero
        return self.buf[(self.k - lag) % len(self.buf)]

    def sum(self, first: int, last: int):
        """Sum of ``h[first] + ... + h[last]`` (lags, inclusive)."""
        out = np.zeros_like(self._zero)
        for lag in range(first, last + 1):
            out += self[lag]
        return out


def estimate_period(x, n_min, n_max):
    """Period (samples) of a signal by the first strong peak of its autocorrelation.

    Parameters
    ----------
    x : ndarray, shape (n,) or (n, m)
        Recent samples (channels summed after normalisation).
    n_min, n_max : int
        Search range of the period (samples), n_max < n/2.

    Returns
    -------
    int or None
        None when no lag correlates above 0.5 (no clear period yet).

    Examples
    --------
    >>> t = np.arange(400)
    >>> estimate_period(np.sin(2 * np.pi * t / 37.0), 10, 100)
    37
    """
    from scipy.signal import correlate

    x = np.asarray(x, dtype=float).reshape(len(x), -1)
    x = x - x.mean(axis=0)
    n = len(x)
    energy = (x * x).sum()
    if energy <= 0 or n_max >= n // 2 + n // 4:
        return None
    lags = np.arange(n_min, n_max + 1)
    # Σ_i x[i + lag] x[i] summed over the channels (the "full" output holds lag 0 at index n − 1),
    # normalised by the energy and unbiased by the n − lag products of each lag.
    full = sum(correlate(c, c, mode="full") for c in x.T)
    r = full[n - 1 + lags] / energy * n / (n - lags)
    if r.max() < 0.5:
        return None
    # The first local maximum close to the best one: a multiple of the period
    # correlates as well, the period itself comes first.
    peak = np.r_[False, (r[1:-1] >= r[:-2]) & (r[1:-1] >= r[2:]), False] & (r >= 0.9 * r.max())
    i = int(np.argmax(peak)) if peak.any() else int(np.argmax(r))
    if 0 < i < len(r) - 1:  # parabolic interpolation: the sampled peak is biased by up to a tick
        den = r[i - 1] - 2 * r[i] + r[i + 1]
        if den < 0:
            return int(round(lags[i] + 0.5 * (r[i - 1] - r[i + 1]) / den))
    return int(lags[i])


def plant_response(freqs_hz, dt, delay=0, dynamics=None):
    """``G(e^{jωTe})`` of the plant, in closed form (no python-control import).

    The plant of one feature channel, ``G(z) = Te R(z) z^(−D) / (z − 1)``:
    controllers tune themselves with it at the start of a run, where importing
    python-control would cost more than the whole run. It equals the response
    of :func:`medvs.analysis.loop.plant_tf` (checked there).

    Parameters
    ----------
    freqs_hz : array_like, shape (n,)
        Frequencies (Hz), below Nyquist ``0.5 / dt``.
    dt : float
        Control period Te (s).
    delay : int
        Measurement latency D (ticks).
    dynamics : DynamicsParams, optional
        Robot velocity loop ``R(z)``; ideal when None.

    Returns
    -------
    ndarray of complex, shape (n,)

    Examples
    --------
    >>> G = plant_response([2.5], 0.1)      # a quarter of the sampling rate: z = j
    >>> np.round(G, 12).tolist()            # Te / (j − 1)
    [(-0.05-0.05j)]
    """
    z = np.exp(1j * 2 * np.pi * np.asarray(freqs_hz) * dt)
    G = dt * z ** (-delay) / (z - 1)
    if dynamics is not None and dynamics.type != "none":
        from ..robot.dynamics import VelocityDynamics

        G = G * VelocityDynamics(dynamics, 1, dt).response(freqs_hz)
    return G


class FeedbackController(Controller):
    """``u = −Ĵ⁺ (c[k] + ff[k] − ṡ*) + (I − Ĵ⁺Ĵ) u₂``; subclasses give ``c[k]`` by :meth:`demand`.

    ``ṡ*`` is a moving reference's velocity (``TaskState.s_star_dot``, 0 for a
    fixed ``s*``): with ``e = s − s*(t)``, ``ė = ṡ − ṡ*``, so every law follows
    the reference by feeding it forward and acts on what is left.

    Histories kept for the subclasses (lag 0 = this tick):

    - ``self.e_hist``: measured errors ``e``;
    - ``self.own``: ``Ĵ R(z){u} Te``, the feature change the robot's own
      commands should have caused through the model ``R(z)`` of its velocity
      loop (used by Smith prediction, the predictor and feedforward);
    - ``self.O``: its running sum since the start, and ``self.dist``: the
      disturbance it reveals, ``z = e[k−D] − O[k−D]``: the target's own motion
      in feature space (plus a constant), whatever the controller does.
    """

    #: ticks of history the law needs beyond the loop delay
    history_ticks = 4
    #: the law predicts with its own-motion model (``own``), whatever ``feedforward`` says
    uses_own_motion = False

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        size = self.history_ticks + delay + 2
        self.dist = History(size, dim)
        self.O = np.zeros(dim)
        periodic = isinstance(self.params, PeriodicParams)  # an internal model of the disturbance's period
        period = self.params.period if periodic else None
        range_ = self.params.period_range if periodic else None
        self.N = None if period is None else period / dt  # period in ticks (laws may round it)
        self.period_window = 0 if period is not None or range_ is None else 3 * int(round(range_[1] / dt))
        self._next_estimate = self.period_window or None
        # Bookkeeping only for the laws that read it: P and PI skip it in the inner loop.
        self._track_dist = range_ is not None
        self._track_own = self._track_dist or self.uses_own_motion or self.params.feedforward
        self._u_model = None
        if dynamics is not None and dynamics.type != "none":
            from ..robot.dynamics import VelocityDynamics

            self._u_model = VelocityDynamics(dynamics, ndof, dt)
        self.e_hist = History(size, dim)
        self.own = History(size, dim)
        secondary = self.params.secondary
        self._u2 = np.asarray(secondary.velocity) if isinstance(secondary, SecondaryTask) else None
        self._avoid = secondary if isinstance(secondary, JointLimitAvoidance) else None
        if self._u2 is not None and len(self._u2) != ndof:
            raise ValueError(f"secondary.velocity has {len(self._u2)} values, the robot takes {ndof}")

    def memory(self):
        """The histories of errors, own motion and disturbance, each ``(rows, dim)``."""
        return [self.e_hist.buf, self.own.buf, self.dist.buf]

    def demand(self, task) -> np.ndarray:
        """Feature-space velocity demand ``c[k]`` (feature units/s), shape (m,)."""
        raise NotImplementedError

    def own_motion_since(self, age: int) -> np.ndarray:
        """``Σ Ĵ u Te`` over the ``age`` commands issued since the measurement was taken."""
        return self.own.sum(0, age - 1) if age > 0 else np.zeros(self.dim)

    def target_velocity(self, task) -> np.ndarray:
        """Feedforward ``∂̂f/∂t = (e[k] − e[k−1])/Te − Ĵ u[k−1−age]`` (feature units/s)."""
        if self.e_hist.k < 1:
            return np.zeros(self.dim)
        return (self.e_hist[0] - self.e_hist[1] - self.own[task.age]) / task.dt

    def transfer_function(self, dt):
        """``C(z)`` of the law alone (python-control), per feature channel."""
        raise NotImplementedError(f"{type(self).__name__} has no linear model")

    def loop_controller(self, dt):
        """``C(z)`` including the feedforward: ``(C + (1 − z⁻¹)/Te) / (1 − z^(−1−D))``.

        The feedforward term is ``(e[k] − e[k−1])/Te + R c[k−1−D]`` (own motion
        ``Ĵ R u Te = −R c Te``), which feeds the demand back on itself: integral action.
        """
        import control

        C = self.transfer_function(dt)
        if not self.params.feedforward:
            return C
        zinv = control.tf([1], [1, 0], dt)
        return (C + (1 - zinv) / dt) / (1 - zinv ** (1 + self.delay) * self.robot_model_tf(dt))

    def robot_model_tf(self, dt):
        """``R(z)``: the controller's model of the robot's velocity loop (1 when ideal)."""
        from ..robot.dynamics import DynamicsParams, VelocityDynamics

        return VelocityDynamics(self.dynamics or DynamicsParams(), 1, dt).transfer_function()

    def info(self) -> dict:
        """What the law settled on, for metrics.json: the period it used (s), when it has one."""
        return {} if self.N is None else {"period_s": float(self.N) * self.dt}

    def track_period(self) -> bool:
        """Online period estimate (ticks) from the disturbance ``self.dist``; True when it changed.

        Runs for laws with a ``period_range`` and no given ``period``: once three
        of the longest periods have been seen, then every estimated period.
        """
        k = self.dist.k
        if self._next_estimate is None or k < self._next_estimate:
            return False
        lo, hi = (int(round(T / self.dt)) for T in self.params.period_range)
        window = np.array([self.dist[lag] for lag in range(min(self.period_window, k + 1))][::-1])
        N = estimate_period(window, max(2, lo), hi)
        self._next_estimate = k + (N or hi)
        if N is None or N == self.N:
            return False
        self.N = N
        return True

    def step(self, task):
        self.e_hist.push(task.e)
        if self._track_dist:
            if self.own.k >= 0:
                self.O = self.O + self.own[0]  # O[k]: the commands up to u[k−1]
            self.dist.push(task.e - (self.O - self.own_motion_since(task.age)))
        J = self.jacobian(task)
        c = self.demand(task)
        if self.params.feedforward:
            c = c + self.target_velocity(task)
        if task.s_star_dot is not None:
            c = c - task.s_star_dot
        u = -self.apply_inverse(J, c)
        if self._u2 is not None:
            u = u + self.null_projector() @ self._u2
        elif self._avoid is not None:
            a, j = self._avoid, task.joints
            u = u + joint_limit_avoidance(j.q, u, j.q_min, j.q_max, self.null_projector(), a.rho, a.rho1, a.lambda_)
        if self._track_own:
            realised = u if self._u_model is None else self._u_model.step(u)
            self.own.push((J @ realised) * task.dt)
        return u
