"""Fourier-series motions: heartbeat, and heartbeat plus breathing (dual Fourier series).

Ginhoux, Gangloff, de Mathelin, Soler, Arenas Sanchez, Marescaux, "Active
filtering of physiological motion in robotized surgery using predictive
control", IEEE T-RO 21(1), 2005: the motion of a point of the heart surface is
a cardiac Fourier series (fundamental = heart rate, 1–2 Hz, harmonics up to
~5–10 Hz) plus a respiratory one (~0.2–0.3 Hz). Each series here is
``p(Φ) = Σ_k a_k cos(k Φ + φ_k)`` over the 6 pose components (translation and
θu), with ``Φ`` the phase of the fundamental.
"""
from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..registry import register
from ..scenario.base import ANGLE_BOUND, Angle, NonNegFloat, RotationVector, Vec3
from .base import Motion, MotionParams, displacement
from .lujan import CycleClock

__all__ = ["FourierSeries", "CardiacParams", "CardiacMotion", "HeartBreathingParams", "HeartBreathing"]

TWO_PI = 2.0 * math.pi


class FourierSeries:
    """``Σ_k a_k cos(k Φ + φ_k)`` for harmonics ``k = 1..K`` of a fundamental ``f0``.

    Parameters
    ----------
    f0 : float
        Fundamental frequency (Hz).
    amplitudes : array_like, shape (K, 3)
        Translation amplitude vector of each harmonic (m).
    phases : array_like, shape (K,), optional
        Phase of each harmonic (rad); zeros by default.
    rotations : array_like, shape (K, 3), optional
        θu amplitude vector of each harmonic (rad), sharing ``phases``.

    Examples
    --------
    >>> s = FourierSeries(1.0, [[0, 0, 0.004], [0, 0, 0.001]])
    >>> s.at_phase(0.0).tolist()
    [0.0, 0.0, 0.005, 0.0, 0.0, 0.0]
    >>> s.at_phase(math.pi / 2).round(12).tolist()  # cos(π/2) = 0, cos(π) = −1
    [0.0, 0.0, -0.001, 0.0, 0.0, 0.0]
    >>> s.harmonics_hz()
    [1.0, 2.0]
    """

    def __init__(self, f0, amplitudes, phases=None, rotations=None):
        self.f0 = float(f0)
        self.amplitudes = np.array(amplitudes, dtype=float).reshape(-1, 3)
        n = len(self.amplitudes)
        self.phases = np.zeros(n) if phases is None else np.array(phases, dtype=float)
        self.rotations = None if rotations is None else np.array(rotations, dtype=float).reshape(-1, 3)
        if self.phases.shape != (n,) or (self.rotations is not None and len(self.rotations) != n):
            raise ValueError("amplitudes, phases and rotations need one entry per harmonic")
        self._k = np.arange(1.0, n + 1.0)
        self._coefficients = np.hstack([self.amplitudes, np.zeros((n, 3)) if self.rotations is None
                                        else self.rotations])

    def harmonics_hz(self):
        """Frequencies of the harmonics ``k f0`` (Hz), ``k = 1..K``."""
        return [k * self.f0 for k in range(1, len(self.amplitudes) + 1)]

    def at_phase(self, phase):
        """Translation (m) then θu (rad), shape (6,), at fundamental phase ``phase`` (rad)."""
        return np.cos(self._k * phase + self.phases) @ self._coefficients


def _check_series(amplitudes, phases, rotations, prefix):
    """Length check of one series' per-harmonic lists (``ValueError`` naming the fields)."""
    n = len(amplitudes)
    for name, values in (("phases", phases), ("rotation_amplitudes", rotations)):
        if values is not None and len(values) != n:
            raise ValueError(f"{prefix}{name} has {len(values)} entries, {prefix}amplitudes has {n}: "
                             f"give one per harmonic")


#: Most harmonics of a series: each is evaluated at every tick, and physiological motion has
#: its energy in the first few (Ginhoux et al. 2005 use 4 for the heartbeat, 2 for breathing).
MAX_HARMONICS = 20
#: Fastest fundamentals (Hz): a mouse heart beats at 8–12 Hz and breathes at 2–4 Hz; every
#: cycle of a motion with variability is drawn and kept. The slowest ones keep the period finite.
MAX_HEART_RATE_HZ = 20.0
MAX_BREATHING_RATE_HZ = 5.0
MIN_HEART_RATE_HZ = 0.1
MIN_BREATHING_RATE_HZ = 0.01


def _default_cardiac():
    # About 10 mm peak-to-peak along z (3.5 mm along x, 2.3 mm along y) with zero phases.
    return [[1.5e-3, 1.0e-3, 4.5e-3], [0.6e-3, 0.4e-3, 1.8e-3],
            [0.25e-3, 0.15e-3, 0.7e-3], [0.1e-3, 0.05e-3, 0.3e-3]]


def _default_breathing():
    # About 10 mm peak-to-peak along z (2 mm along x) with zero phases.
    return [[1.0e-3, 0.5e-3, 5.0e-3], [0.3e-3, 0.1e-3, 1.5e-3]]


class CardiacParams(MotionParams):
    type: Literal["cardiac"] = "cardiac"
    heart_rate: float = Field(1.2, ge=MIN_HEART_RATE_HZ, le=MAX_HEART_RATE_HZ,
                              description="fundamental frequency (Hz): 1–2 Hz, 1.2 Hz = 72 bpm; "
                                          f"{MIN_HEART_RATE_HZ:g} … {MAX_HEART_RATE_HZ:g} Hz")
    amplitudes: list[Vec3] = Field(default_factory=_default_cardiac, min_length=1, max_length=MAX_HARMONICS,
                                   description="translation amplitude vector a_k of harmonics k = 1, 2, … "
                                               "(m); default ≈ 10 mm peak-to-peak mostly along z; at most "
                                               f"{MAX_HARMONICS} harmonics")
    phases: Optional[list[Angle]] = Field(None, max_length=MAX_HARMONICS,
                                          description=f"phase φ_k of each harmonic (rad), {ANGLE_BOUND}; "
                                                      "zeros by default")
    rotation_amplitudes: Optional[list[RotationVector]] = Field(
        None, max_length=MAX_HARMONICS, description="θu amplitude vector of each harmonic (rad), sharing the "
                                                    f"phases, each angle {ANGLE_BOUND}; "
                                                    "none by default")
    rotation_center: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                  description="point the rotations are about (world frame, m)")
    rate_variability: NonNegFloat = Field(0.0, le=1.0, description="relative std of each beat's period "
                                                                   "(0.05 = 5 %), seeded; the phase stays continuous")

    @model_validator(mode="after")
    def _cardiac_lengths(self):
        _check_series(self.amplitudes, self.phases, self.rotation_amplitudes, "")
        return self


class HeartBreathingParams(CardiacParams):
    type: Literal["heart_breathing"] = "heart_breathing"
    breathing_rate: float = Field(0.25, ge=MIN_BREATHING_RATE_HZ, le=MAX_BREATHING_RATE_HZ,
                                  description="respiratory fundamental (Hz): 0.2–0.33 Hz (12–20 breaths/min); "
                                              f"{MIN_BREATHING_RATE_HZ:g} … {MAX_BREATHING_RATE_HZ:g} Hz")
    breathing_amplitudes: list[Vec3] = Field(default_factory=_default_breathing, min_length=1,
                                             max_length=MAX_HARMONICS,
                                             description="translation amplitude vector of respiratory "
                                                         "harmonics k = 1, 2, … (m); default ≈ 10 mm "
                                                         f"peak-to-peak along z; at most {MAX_HARMONICS} "
                                                         "harmonics")
    breathing_phases: Optional[list[Angle]] = Field(None, max_length=MAX_HARMONICS,
                                                    description="phase of each respiratory harmonic "
                                                                f"(rad), {ANGLE_BOUND}; zeros by default")
    breathing_rotation_amplitudes: Optional[list[RotationVector]] = Field(
        None, max_length=MAX_HARMONICS,
        description="θu amplitude vector of each respiratory harmonic (rad), each angle "
                    f"{ANGLE_BOUND}; none by default")
    breathing_rate_variability: NonNegFloat = Field(0.0, le=1.0, description="relative std of each breath's "
                                                                             "period (0.1 = 10 %), seeded")

    @model_validator(mode="after")
    def _breathing_lengths(self):
        _check_series(self.breathing_amplitudes, self.breathing_phases,
                      self.breathing_rotation_amplitudes, "breathing_")
        return self


class _FourierMotion(Motion):
    """Sum of Fourier series, each clocked by its own seeded :class:`CycleClock`.

    A clock's cycle is one period of its fundamental, so ``Φ = 2π u`` with
    ``u`` the elapsed fraction of the current cycle: the phase advances at the
    rate of the current cycle and stays continuous across cycles.
    """

    def __init__(self, params, rng, parts):
        """``parts``: list of ``(FourierSeries, rate_variability)``; each clock gets a child of ``rng``."""
        super().__init__(params, rng)
        rngs = rng.spawn(len(parts))
        self._parts = [(series, CycleClock(1.0 / series.f0, child, sigma))
                       for (series, sigma), child in zip(parts, rngs)]
        self._rotates = any(series.rotations is not None for series, _ in parts)
        self._center = np.asarray(params.rotation_center, dtype=float)

    def pose_at(self, t):
        pose = sum(series.at_phase(TWO_PI * clock.at(t)[0]) for series, clock in self._parts)
        if not self._rotates:
            return displacement(pose[:3])
        return displacement(pose[:3], pose[3:], self._center)

    def harmonics_hz(self):
        return sorted({f for series, _ in self._parts for f in series.harmonics_hz()})


def _cardiac_series(p):
    return FourierSeries(p.heart_rate, p.amplitudes, p.phases, p.rotation_amplitudes)


@register("motion", "cardiac")
class CardiacMotion(_FourierMotion):
    """Heartbeat: a Fourier series at the heart rate, Σ a_k cos(2π k f t + φ_k).

    Parameters
    ----------
    params : CardiacParams
    rng : numpy.random.Generator
        Stream of the beat-to-beat variability.

    Examples
    --------
    >>> m = CardiacMotion(CardiacParams(amplitudes=[[0, 0, 0.005]]), np.random.default_rng(0))
    >>> [round(float(m.pose_at(t)[2, 3]), 12) for t in (0.0, 1 / 2.4)]
    [0.005, -0.005]
    >>> m.harmonics_hz()
    [1.2]
    """

    Params = CardiacParams

    def __init__(self, params: CardiacParams, rng):
        super().__init__(params, rng, [(_cardiac_series(params), params.rate_variability)])


@register("motion", "heart_breathing")
class HeartBreathing(_FourierMotion):
    """Heartbeat plus breathing: the dual Fourier series of Ginhoux et al. 2005.

    Parameters
    ----------
    params : HeartBreathingParams
    rng : numpy.random.Generator
        Source of the beat-to-beat and breath-to-breath variability (one child
        stream each, so neither depends on the other's draws).

    Examples
    --------
    >>> m = HeartBreathing(HeartBreathingParams(), np.random.default_rng(0))
    >>> [round(f, 6) for f in m.harmonics_hz()]
    [0.25, 0.5, 1.2, 2.4, 3.6, 4.8]
    """

    Params = HeartBreathingParams

    def __init__(self, params: HeartBreathingParams, rng):
        breathing = FourierSeries(params.breathing_rate, params.breathing_amplitudes,
                                  params.breathing_phases, params.breathing_rotation_amplitudes)
        super().__init__(params, rng, [(_cardiac_series(params), params.rate_variability),
                                       (breathing, params.breathing_rate_variability)])
