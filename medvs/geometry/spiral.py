"""The Archimedean spiral at constant speed: the scan path of confocal mosaicking (Rosa et al. 2013)."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["spiral", "spiral_length"]


def spiral(t, pitch, speed, radius):
    """Point and velocity at time ``t`` of an Archimedean spiral ``ρ = b θ`` run at constant speed.

    ``b = pitch / 2π``; the arc length from the centre, ``ℓ(θ) = (b/2)(θ√(1+θ²) + asinh θ)``,
    equals ``speed · t`` (θ by Newton's method from ``√(2 ℓ / b)``), and
    ``r = b θ (cos θ, sin θ)``, ``ṙ = b θ̇ (cos θ − θ sin θ, sin θ + θ cos θ)``
    with ``θ̇ = speed / (b √(1+θ²))``. Once ``ρ`` reaches ``radius`` the point stays there.

    Parameters
    ----------
    t : float
        Time since the start (s).
    pitch : float
        Distance between two turns (m).
    speed : float
        Speed along the path (m/s).
    radius : float
        Outer radius (m).

    Returns
    -------
    r, r_dot : ndarray, shape (2,)
        Position (m) from the centre and velocity (m/s).

    Examples
    --------
    >>> r, v = spiral(0.0, 1.0, 1.0, 10.0)
    >>> r.tolist(), np.round(v, 9).tolist()              # leaves the centre along +x at the speed
    ([0.0, 0.0], [1.0, 0.0])
    >>> r, v = spiral(100.0, 1.0, 1.0, 2.0)              # past the end: at rest on the outer radius
    >>> round(float(np.hypot(*r)), 9), v.tolist()
    (2.0, [0.0, 0.0])
    """
    b = pitch / (2.0 * math.pi)
    length = speed * max(t, 0.0)
    end = radius / b
    if length >= spiral_length(pitch, radius):
        return b * end * np.array([math.cos(end), math.sin(end)]), np.zeros(2)
    th = math.sqrt(2.0 * length / b)
    for _ in range(50):
        g = math.sqrt(1.0 + th * th)
        step = (0.5 * b * (th * g + math.asinh(th)) - length) / (b * g)
        th -= step
        if abs(step) < 1e-13 * (1.0 + th):
            break
    c, s = math.cos(th), math.sin(th)
    th_dot = speed / (b * math.sqrt(1.0 + th * th))
    return b * th * np.array([c, s]), b * th_dot * np.array([c - th * s, s + th * c])


def spiral_length(pitch, radius):
    """Length of the Archimedean spiral ``ρ = b θ`` (``b = pitch / 2π``) from its centre to ``radius``.

    ``ℓ = (b/2)(θ√(1+θ²) + asinh θ)`` at ``θ = radius / b``; about ``π radius² / pitch``.

    Examples
    --------
    >>> round(spiral_length(0.3, 1.2) / (np.pi * 1.2 ** 2 / 0.3), 2)
    1.01
    """
    b = pitch / (2.0 * math.pi)
    th = radius / b
    return 0.5 * b * (th * math.sqrt(1.0 + th * th) + math.asinh(th))
