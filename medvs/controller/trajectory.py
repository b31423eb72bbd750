"""Trajectory pieces of dynamic look-and-move planning: the cubic Bézier curve and a trapezoidal speed.

Palmieri et al. (2012), eq. 7–8: the curve from ``P0`` (where the plan is now)
to ``P3`` (the target) with ``P1 = P0 + ‖P3 − P0‖/n v̂0`` and
``P2 = P3 − ‖P3 − P0‖/n v̂f``, tangent to ``v̂0`` at the start (the velocity
it continues) and to ``v̂f`` at the end (the grasping direction). The speed
along it follows a trapezoid (accelerate at ``amax``, cruise at ``vmax``,
decelerate at ``amax``) computed tick by tick from the length that remains,
so that a replanned, longer or shorter, curve retimes the profile.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["control_points", "bezier", "bezier_tangent", "arc_length", "trapezoid_speed"]


def control_points(P0, P3, v0, vf, n=3.0):
    """The four control points of the paper's cubic Bézier curve (eq. 8), shape (4, m).

    Parameters
    ----------
    P0, P3 : array_like, shape (m,)
        Start and end points (any space: m for Cartesian, px for image features).
    v0, vf : array_like, shape (m,)
        Directions of the velocity at the start and at the end (normalised here;
        a zero ``v0`` is replaced by the chord ``P3 − P0``).
    n : float
        Tangent-length parameter: larger n, tangents ‖P3 − P0‖/n shorter, a curve closer to the chord.

    Returns
    -------
    ndarray, shape (4, m)
        ``P0, P1, P2, P3``.

    Examples
    --------
    >>> control_points([0, 0, 0.3], [0, 0, 0], [1, 0, 0], [0, 0, -1]).round(3).tolist()
    [[0.0, 0.0, 0.3], [0.1, 0.0, 0.3], [0.0, 0.0, 0.1], [0.0, 0.0, 0.0]]
    """
    P0, P3 = np.asarray(P0, dtype=float), np.asarray(P3, dtype=float)
    chord = P3 - P0
    length = float(np.linalg.norm(chord))

    def unit(v, fallback):
        v = np.asarray(v, dtype=float)
        nv = float(np.linalg.norm(v))
        if nv > 0:
            return v / nv
        nf = float(np.linalg.norm(fallback))
        return fallback / nf if nf > 0 else np.zeros_like(v)

    return np.stack([P0, P0 + length / n * unit(v0, chord), P3 - length / n * unit(vf, chord), P3])


def bezier(P, sigma):
    """Points ``B(σ) = P0 (1−σ)³ + 3 P1 σ (1−σ)² + 3 P2 σ² (1−σ) + P3 σ³`` of a cubic Bézier curve (eq. 7).

    The paper prints the first term as ``P0 (1 − s³)``, a typo: with it the
    weights would not sum to one and B(0) would not be P0.

    Parameters
    ----------
    P : ndarray, shape (4, m)
        Control points.
    sigma : float or ndarray, shape (k,)
        Curve parameter(s) in [0, 1].

    Returns
    -------
    ndarray, shape (m,) or (k, m)

    Examples
    --------
    >>> P = np.array([[0.0, 0], [1, 0], [2, 1], [3, 1]])
    >>> bezier(P, np.array([0.0, 0.5, 1.0])).tolist()
    [[0.0, 0.0], [1.5, 0.5], [3.0, 1.0]]
    """
    s = np.asarray(sigma, dtype=float)[..., None]
    r = 1.0 - s
    return r ** 3 * P[0] + 3 * s * r * r * P[1] + 3 * s * s * r * P[2] + s ** 3 * P[3]


def bezier_tangent(P, sigma):
    """``dB/dσ = 3 [(1−σ)² (P1 − P0) + 2 σ (1−σ) (P2 − P1) + σ² (P3 − P2)]``, shape (m,) or (k, m).

    Examples
    --------
    >>> P = np.array([[0.0, 0], [1, 0], [2, 1], [3, 1]])
    >>> bezier_tangent(P, np.array([0.0, 1.0])).tolist()     # 3 (P1 − P0) and 3 (P3 − P2)
    [[3.0, 0.0], [3.0, 0.0]]
    """
    s = np.asarray(sigma, dtype=float)[..., None]
    r = 1.0 - s
    return 3 * (r * r * (P[1] - P[0]) + 2 * s * r * (P[2] - P[1]) + s * s * (P[3] - P[2]))


def arc_length(P, M=None, samples=64):
    """Cumulative length of the curve ``M B(σ)`` on a grid of σ, by the trapezoid rule.

    Parameters
    ----------
    P : ndarray, shape (4, m)
        Control points.
    M : ndarray, shape (n, m) or (samples + 1, n, m), optional
        Linear map from the curve's space to the space the length is measured in
        (the inverse interaction matrix for a curve planned in the image), one
        for the whole curve or one per grid value; identity if None.
    samples : int
        Intervals of the σ grid.

    Returns
    -------
    sigma : ndarray, shape (samples + 1,)
    length : ndarray, shape (samples + 1,)
        Length from σ = 0 to each grid value; ``length[-1]`` is the whole curve's.

    Examples
    --------
    >>> P = control_points([0.0, 0], [3.0, 0], [1, 0], [1, 0])   # a straight segment
    >>> round(float(arc_length(P)[1][-1]), 9)
    3.0
    """
    sigma = np.linspace(0.0, 1.0, samples + 1)
    d = bezier_tangent(P, sigma)
    if M is not None:
        d = np.einsum("...ij,...j->...i", M, d)
    speed = np.linalg.norm(d, axis=1)
    length = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(sigma))])
    return sigma, length


def trapezoid_speed(v, remaining, vmax, amax, dt):
    """The speed for the next tick of a trapezoidal profile, from the speed ``v`` and the length that remains.

    Accelerates by ``amax dt`` a tick up to ``vmax``, and never exceeds the
    speed from which braking by ``amax dt`` a tick stops within ``remaining``:
    the largest ``w`` whose braking distance, ``w²/(2 amax) + w dt/2`` tick by
    tick, is at most ``remaining``. The tick's own distance is capped by what remains.

    Parameters
    ----------
    v : float
        Speed over the last tick (m/s).
    remaining : float
        Length left to the end of the curve (m).
    vmax, amax : float
        Cruise speed (m/s) and acceleration (m/s²).
    dt : float
        Tick (s).

    Returns
    -------
    float
        The speed over the next tick, ≥ 0.

    Examples
    --------
    >>> trapezoid_speed(0.0, 1.0, 0.1, 0.5, 0.01)        # starting: + amax dt
    0.005
    >>> trapezoid_speed(0.1, 1.0, 0.1, 0.5, 0.01)        # cruising
    0.1
    >>> trapezoid_speed(0.1, 0.0, 0.1, 0.5, 0.01)        # at the end: stopped
    0.0
    """
    if remaining <= 0.0:
        return 0.0
    stop = amax * (-0.5 * dt + math.sqrt(0.25 * dt * dt + 2.0 * remaining / amax))
    w = min(v + amax * dt, vmax, stop)
    return min(w, remaining / dt)
