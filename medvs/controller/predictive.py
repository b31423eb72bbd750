"""Predictive control: a Kalman filter on the target motion with a harmonic model.

Design (documented in docs/controllers.md): of the two designs the literature
offers (GPC with a repetitive noise model, Ginhoux et al. 2005; Kalman filtering
of the target motion), this is the second, because it needs no identification
of a plant polynomial model, it works per feature channel with any feature
stack, and a harmonic state model is what physiological motions are
(breathing: the harmonics of cos^{2n}; heartbeat: a Fourier series).
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ..registry import register
from ..scenario.base import MAX_PERIOD_S, MIN_PERIOD_S, Period, PositiveFloat
from .feedback import FeedbackController, PeriodicParams

__all__ = ["Predictive", "harmonic_model"]


def harmonic_model(omegas, dt, harmonics):
    """State model of a bias plus harmonics of one or more fundamentals: ``(F, H)``.

    State ``[b, a1, b1, a2, b2, ...]``: for each fundamental ω and each of its
    harmonics h a pair rotating by ``h ω Te`` per tick; the output is the bias
    plus the first element of every pair. Two fundamentals model the dual
    Fourier series of heartbeat plus breathing (Ginhoux et al. 2005).

    Parameters
    ----------
    omegas : float or sequence of float
        Fundamentals (rad/s).
    dt : float
        Tick (s).
    harmonics : int or sequence of int
        Harmonics of each fundamental.

    Returns
    -------
    F : ndarray, shape (n, n)
    H : ndarray, shape (1, n), n = 1 + 2 Σ harmonics

    Examples
    --------
    >>> F, H = harmonic_model(2 * np.pi, 0.25, 1)   # a quarter turn per tick
    >>> np.round(F, 12).tolist()
    [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
    """
    omegas = np.atleast_1d(omegas)
    harmonics = np.broadcast_to(np.atleast_1d(harmonics), omegas.shape)
    n = 1 + 2 * int(harmonics.sum())
    F = np.eye(n)
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    i = 1
    for omega, nh in zip(omegas, harmonics):
        for h in range(1, int(nh) + 1):
            c, s = np.cos(h * omega * dt), np.sin(h * omega * dt)
            F[i:i + 2, i:i + 2] = [[c, -s], [s, c]]
            H[0, i] = 1.0
            i += 2
    return F, H


class PredictiveParams(PeriodicParams):
    type: Literal["predictive"] = "predictive"
    harmonics: int = Field(3, ge=1, le=20, description="harmonics of the state model, 1 … 20")
    extra_periods: list[Period] = Field(
        default_factory=list, max_length=4,
        description=f"further fundamentals (s), e.g. breathing beside the heartbeat; at most 4, each "
                    f"{MIN_PERIOD_S:g} … {MAX_PERIOD_S:g} s (the filter state has 1 + 2 Σ harmonics ≤ 201 "
                    "values)")
    extra_harmonics: int = Field(2, ge=1, le=20, description="harmonics of each extra fundamental, 1 … 20")
    process_noise: PositiveFloat = Field(1e-7, description="variance of the harmonic states' random "
                                                           "walk per tick (feature units²)")
    bias_noise: PositiveFloat = Field(1e-8, description="variance of the bias random walk per tick")
    measurement_noise: PositiveFloat = Field(1e-6, description="variance of the measured error "
                                                               "(feature units²), e.g. (σ_px / f)²")


@register("controller", "predictive")
class Predictive(FeedbackController):
    """Kalman prediction of the target motion + Smith prediction of the robot's own motion.

    Per feature channel the error is ``e = O + p``: ``O[k] = Σ Ĵ u Te``, the
    robot's own (modelled) contribution, and ``p`` the target's, plus a bias.
    ``z = e[k−D] − O[k−D]`` measures ``p`` ``D`` ticks late; a Kalman filter
    (filterpy) with the :func:`harmonic_model` tracks it, and the law
    places the predicted error one tick ahead on ``(1 − λTe)`` times the
    predicted present one:

        ê[k] = O[k] + p̂(k),   c = λ ê[k] + (p̂(k+1+h) − p̂(k+h)) / Te.

    ``p̂(k + j) = H F^(D + j) x̂`` with x̂ the filter state at the measurement
    time, and h the lag of the robot's velocity loop (its model), so that the
    fed-forward velocity is realised when the target has it. Until the period is known (given, or estimated online as in the
    repetitive controller) the law is the Smith predictor.
    """

    Params = PredictiveParams

    @classmethod
    def prepare(cls):
        import filterpy.kalman  # noqa: F401  (≈ 1 s to import: once, before the workers fork)

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        p = self.params
        self.history_ticks = 3 * int(round(p.period_range[1] / dt)) if p.period is None else 4
        super().reset(dt, delay, dim, ndof, dynamics)
        self.kf = None

    def _make_filter(self):
        """The harmonic model and a filterpy KalmanFilter that propagates its covariance.

        Every channel has the same model, noise and sampling, so the same
        covariance and gain: filterpy runs once (on channel 0) and its gain
        updates the states of all channels, ``X`` of shape (n, channels).
        """
        from filterpy.kalman import KalmanFilter

        p = self.params
        F1, H1 = self._model_matrices(self.dt)
        n1 = F1.shape[0]
        Q1 = np.eye(n1) * p.process_noise
        Q1[0, 0] = p.bias_noise
        kf = KalmanFilter(dim_x=n1, dim_z=1)
        kf.x = np.zeros(n1)
        kf.F, kf.H, kf.Q, kf.R = F1, H1, Q1, np.array([[p.measurement_noise]])
        self.X = np.zeros((n1, self.dim))
        self._g_now, self._g_ff = self._operators(F1, H1, self.dt)
        self.kf = kf

    def robot_lag_ticks(self, dt):
        """Phase delay (ticks) of the robot's velocity loop at the fundamental: how early to ask."""
        if self.dynamics is None or self.dynamics.type == "none":
            return 0
        from ..robot.dynamics import VelocityDynamics

        f0 = 1.0 / (self.N * dt)
        R = VelocityDynamics(self.dynamics, 1, dt).response([f0])[0]
        return max(0, int(round(-np.angle(R) / (2 * np.pi * f0 * dt))))

    def _operators(self, F1, H1, dt):
        """Row operators on the filter state: the disturbance now, and the velocity to feed forward.

        ``p̂(k) = H F^D x̂``; the feedforward ``(p̂(k+1+h) − p̂(k+h)) / Te`` looks
        ``h`` ticks further, the robot velocity loop's lag, so that the robot
        realises the velocity when the target has it.
        """
        FD = np.linalg.matrix_power(F1, self.delay)
        Fh = np.linalg.matrix_power(F1, self.robot_lag_ticks(dt))
        return H1 @ FD, (H1 @ FD @ Fh @ F1 - H1 @ FD @ Fh) / dt

    def _model_matrices(self, dt):
        p = self.params
        periods = [self.N * dt, *p.extra_periods]
        return harmonic_model([2 * np.pi / T for T in periods], dt,
                              [p.harmonics] + [p.extra_harmonics] * len(p.extra_periods))

    def demand(self, task):
        if self.track_period():
            self.kf = None
        lam = self.params.lambda_
        if self.N is None:
            return lam * (task.e + self.own_motion_since(task.age))
        if self.kf is None:
            self._make_filter()
        kf = self.kf
        kf.predict()
        self.X = kf.F @ self.X
        if task.age == self.delay:  # a new measurement has just been delivered
            z = self.dist[0]
            kf.update(z[:1])
            self.X += kf.K @ (z[None, :] - kf.H @ self.X)
        return lam * (self.O + (self._g_now @ self.X)[0]) + (self._g_ff @ self.X)[0]

    def transfer_function(self, dt):
        """Linear model of the law with the filter's steady-state gain (control.dlqe), per channel.

        State ``[O[k], O[k−1] … O[k−D], x̂[k−1], x_R]`` (x_R: the robot model
        R(z), through which the own motion is ``−Te R c``), input the measured
        error, output ``c[k]``.
        """
        import control

        from ..robot.dynamics import DynamicsParams, VelocityDynamics

        if self.N is None:
            if self.params.period is None:
                raise NotImplementedError("predictive with an estimated period has no linear model "
                                          "before the period is known")
            self.N = self.params.period / dt
        F1, H1 = self._model_matrices(dt)
        n1 = F1.shape[0]
        Q1 = np.eye(n1) * self.params.process_noise
        Q1[0, 0] = self.params.bias_noise
        # dlqe returns the gain on the predicted state; the update gain is P Hᵀ (H P Hᵀ + R)⁻¹.
        _, P, _ = control.dlqe(F1, np.eye(n1), H1, Q1, [[self.params.measurement_noise]])
        P = np.asarray(P)
        K = P @ H1.T / (H1 @ P @ H1.T + self.params.measurement_noise)
        D, lam = self.delay, self.params.lambda_
        g_now, g_ff = self._operators(F1, H1, dt)
        g = lam * g_now + g_ff                                        # c = lam O + g x̂_k
        A1 = (np.eye(n1) - K @ H1) @ F1                               # x̂_k = A1 x̂_{k−1} + K(e − O[k−D])
        R = control.ss(VelocityDynamics(self.dynamics or DynamicsParams(), 1, dt).transfer_function())
        Ar, Br, Cr, Dr = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (R.A, R.B, R.C, R.D))
        nr = Ar.shape[0]
        ns = 1 + D + n1 + nr
        iO, iD, iX, iR = 0, D, slice(1 + D, 1 + D + n1), slice(1 + D + n1, ns)  # O[k−D] is index D
        # c[k] = lam O[k] + g (A1 x̂ − K O[k−D]) + g K e
        Cc = np.zeros((1, ns))
        Cc[0, iO] += lam
        Cc[0, iD] += -(g @ K).item()
        Cc[0, iX] += (g @ A1).ravel()
        Dc = np.array([[(g @ K).item()]])
        A = np.zeros((ns, ns))
        B = np.zeros((ns, 1))
        # Robot model: x_R+ = Ar x_R + Br c, realised y = Cr x_R + Dr c; O[k+1] = O[k] − Te y.
        A[iR] = Br @ Cc
        A[iR, iR] += Ar
        B[iR] = Br @ Dc
        A[iO] = np.eye(ns)[iO] - dt * Dr[0, 0] * Cc[0]
        A[iO, iR] -= dt * Cr[0]
        B[iO] = -dt * Dr[0, 0] * Dc[0]
        for j in range(1, D + 1):                                     # delay line O[k−j+1] → O[k−j]
            A[j, j - 1] = 1.0
        A[iX, iD] -= K.ravel()
        A[iX, iX] = A1
        B[iX, 0] = K.ravel()
        # State space, not a transfer function: with fast sampling the poles crowd
        # near z = 1 and polynomial coefficients lose their precision.
        return control.ss(A, B, Cc, Dc, dt)
