"""Velocity-loop dynamics of a robot: how the realised velocity follows the command.

The "kinematic" assumption of lecture part 2 is an ideal velocity loop (``none``); real
carriers lag (``first_order``) or ring (``second_order``). The continuous model
is discretised exactly for a zero-order-held command with python-control.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ..scenario.base import PositiveFloat, StrictModel
from .base import Robot

__all__ = ["DynamicsParams", "VelocityDynamics", "VelocityRobot", "saturate", "state_space_response"]


def state_space_response(A, B, C, D, freqs_hz, dt):
    """Frequency response ``C (zI − A)⁻¹ B + D`` at ``z = e^{j 2π f dt}`` of a discrete single-input single-output model.

    Evaluated from the state space, not from polynomials: with fast sampling
    every pole crowds near z = 1, where polynomial coefficients lose all precision.

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (n, n), (n, 1), (1, n), (1, 1)
    freqs_hz : array_like, shape (m,)
    dt : float
        Sample time (s).

    Returns
    -------
    ndarray, shape (m,), complex

    Examples
    --------
    >>> G = state_space_response(np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 1)), [0.25], 1.0)
    >>> np.round(G, 12)                     # 1 / (z − 1) at z = j
    array([-0.5-0.5j])
    """
    z = np.exp(1j * 2 * np.pi * np.asarray(freqs_hz, dtype=float) * dt)
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(zi * eye - A, B))[0, 0] + D[0, 0] for zi in z])


def saturate(u, limits):
    """The command ``u`` scaled as a whole (its direction kept) so that every limit holds.

    Parameters
    ----------
    u : ndarray
        The command.
    limits : sequence of (float or None, callable)
        ``(limit, norm)`` pairs: ``norm(u)`` must not exceed ``limit`` (None: no limit).

    Returns
    -------
    ndarray
        ``k u`` with the largest ``k ≤ 1`` that meets every limit (``u`` itself when k = 1).

    Examples
    --------
    >>> saturate(np.array([3.0, 4.0]), [(2.5, np.linalg.norm)]).tolist()   # |u| = 5 halved
    [1.5, 2.0]
    """
    k = 1.0
    for limit, norm in limits:
        if limit is not None:
            n = norm(u)
            if n * k > limit:
                k = limit / n
    return u * k if k != 1.0 else u


class DynamicsParams(StrictModel):
    """Velocity loop, the same for every axis."""

    type: Literal["none", "first_order", "second_order"] = Field(
        "none", description="none: u_real = u; first_order: 1/(τs+1); second_order: ωn²/(s²+2ζωn s+ωn²)")
    time_constant: PositiveFloat = Field(0.05, description="first_order: τ (s)")
    bandwidth: PositiveFloat = Field(10.0, description="second_order: natural frequency ωn/2π (Hz)")
    damping: float = Field(0.7, gt=0, le=10, description="second_order: damping ratio ζ")


class VelocityDynamics:
    """Discrete state-space model ``x+ = A x + B u, y = C x + D u``, one copy per axis.

    Parameters
    ----------
    params : DynamicsParams
    n : int
        Number of axes (6 for a 6-DOF twist, 2 for a bending tip).
    dt : float
        Sample time (s) of the zero-order hold.

    Examples
    --------
    >>> dyn = VelocityDynamics(DynamicsParams(type="first_order", time_constant=0.1), 1, 0.1)
    >>> round(float(dyn.step(np.array([1.0]))[0]), 6)   # 1 − e^(−1) after one time constant
    0.632121
    """

    def __init__(self, params: DynamicsParams, n: int, dt: float):
        self.params = params
        self.n = n
        self.dt = dt
        if params.type == "none":
            self._abcd = None
            return
        import control

        if params.type == "first_order":
            sys = control.tf([1.0], [params.time_constant, 1.0])
        else:
            wn = 2 * np.pi * params.bandwidth
            sys = control.tf([wn * wn], [1.0, 2 * params.damping * wn, wn * wn])
        d = control.ss(control.c2d(sys, dt, method="zoh"))
        self._abcd = tuple(np.asarray(m, dtype=float) for m in (d.A, d.B, d.C, d.D))
        self.x = np.zeros((d.A.shape[0], n))  # one state column per axis

    @property
    def abcd(self):
        """``(A, B, C, D)`` of the discrete model, one axis's (states × states, states × 1, 1 × states, 1 × 1);
        None for the ideal loop (``u_real = u``)."""
        return self._abcd

    def response(self, freqs_hz):
        """Frequency response of the realised velocity per command, shape (n,) complex.

        Of the map :meth:`step` implements: ``y = C (A x + B u) + D u``.
        """
        if self._abcd is None:
            return np.ones(np.shape(freqs_hz), dtype=complex)
        A, B, C, D = self._abcd
        return state_space_response(A, B, C @ A, C @ B + D, freqs_hz, self.dt)

    def transfer_function(self):
        """The same map as a python-control transfer function (sample time ``dt``)."""
        import control

        if self._abcd is None:
            return control.tf([1], [1], self.dt)
        A, B, C, D = self._abcd
        return control.ss2tf(control.ss(A, B, C @ A, C @ B + D, self.dt))

    def reset(self):
        """Back to rest."""
        if self._abcd is not None:
            self.x[:] = 0.0

    def step(self, u: np.ndarray) -> np.ndarray:
        """Realised velocity over the next ``dt`` for the held command ``u``, shape (n,)."""
        if self._abcd is None:
            return u
        A, B, C, D = self._abcd
        # The output is taken after the update: the mean velocity over the hold
        # is approximated by its end value (exact for dt ≪ the loop's time constant).
        self.x = A @ self.x + B * u
        return (C @ self.x)[0] + D[0, 0] * u


class VelocityRobot(Robot):
    """Base of the robots driven in velocity: :meth:`command` saturates, the velocity loop realises.

    A subclass sets ``ndof``, calls ``super().__init__`` with its saturation
    limits, and in its ``advance`` integrates ``self.dynamics.step(target)``
    for the command its actuation errors turn ``u_cmd`` into.

    Parameters
    ----------
    params : StrictModel
        The robot's parameters, with a ``dynamics`` (:class:`DynamicsParams`) field.
    dt : float
        Sample time (s) of the velocity loop: the control period.
    limits : sequence of (float or None, callable)
        The ``(limit, norm)`` pairs of :func:`saturate`.

    Attributes
    ----------
    u_cmd : ndarray, shape (ndof,)
        The command after saturation.
    u_real : ndarray, shape (ndof,)
        The velocity realised over the last step.
    """

    ndof: int

    def __init__(self, params, dt: float, limits=()):
        self.params = params
        self.dynamics = VelocityDynamics(params.dynamics, self.ndof, dt)
        self.velocity_loop = params.dynamics
        self.u_cmd = np.zeros(self.ndof)
        self.u_real = np.zeros(self.ndof)
        self._limits = tuple((limit, norm) for limit, norm in limits if limit is not None)

    def command(self, u):
        """Set the velocity command, scaled as a whole to the saturation limits, shape (ndof,)."""
        self.u_cmd = saturate(u, self._limits)
