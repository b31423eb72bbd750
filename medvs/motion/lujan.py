"""Breathing motion of Lujan et al. (1999) and the seeded cycle clock shared by periodic motions.

Lujan, Larsen, Balter, Ten Haken, "A method for incorporating organ motion due
to breathing into 3D dose calculations", Med. Phys. 26(5), 1999:
``z(t) = z0 − b cos^{2n}(π t/τ − φ)``. ``b`` is the peak-to-peak excursion,
``τ`` the breathing period, and ``n`` shapes the waveform (larger ``n``: longer
rest at exhale, sharper inhale); the waveform holds exactly ``n`` harmonics,
at ``k/τ`` for ``k = 1..n``.
"""
from __future__ import annotations

import bisect
import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..registry import register
from ..scenario.base import ANGLE_BOUND, MAX_DISTANCE_M, Angle, MAX_PERIOD_S, NonNegFloat, Vec3
from .base import Motion, MotionParams, displacement

__all__ = ["CycleClock", "LujanParams", "LujanBreathing"]

#: Shortest cycle, as a fraction of the nominal period, when the period varies.
MIN_PERIOD_FRACTION = 0.3
#: Shortest breathing period (s), a mouse's: every cycle up to the end of the run is kept.
MIN_BREATHING_PERIOD_S = 0.2


class CycleClock:
    """Where in its cycle a quasi-periodic motion is at time ``t``, with seeded variability.

    Cycle ``k`` lasts ``τ_k = τ max(0.3, 1 + σ_τ ξ_k)`` and carries an amplitude
    factor ``s_k = max(0, 1 + σ_b η_k)``, with ``ξ_k, η_k`` standard normal draws
    from ``rng``. Cycles are generated in order, lazily, as later times are
    asked for, and cached: the answer for a given ``t`` does not depend on the
    order of the queries. Times before the first cycle repeat nominal cycles
    (period ``τ``, factor 1).

    Parameters
    ----------
    period : float
        Nominal period ``τ`` (s).
    rng : numpy.random.Generator or None
        Source of ``ξ_k, η_k``; unused (may be None) when both variabilities are 0.
    period_variability : float
        ``σ_τ``, relative standard deviation of the cycle period.
    amplitude_variability : float
        ``σ_b``, relative standard deviation of the cycle amplitude.
    start_fraction : float
        Fraction of the first cycle already elapsed at ``t = 0``, in [0, 1).

    Examples
    --------
    >>> clock = CycleClock(4.0, None)
    >>> clock.at(5.0)
    (0.25, 1.0)
    >>> a = CycleClock(4.0, np.random.default_rng(0), period_variability=0.1)
    >>> b = CycleClock(4.0, np.random.default_rng(0), period_variability=0.1)
    >>> late_first = a.at(30.0), a.at(1.0)
    >>> b.at(1.0) == late_first[1]
    True
    """

    def __init__(self, period, rng, period_variability=0.0, amplitude_variability=0.0,
                 start_fraction=0.0):
        self.period = float(period)
        self._rng = rng
        self._sigma_period = float(period_variability)
        self._sigma_amplitude = float(amplitude_variability)
        self._varies = self._sigma_period > 0.0 or self._sigma_amplitude > 0.0
        self._starts: list = []
        self._periods: list = []
        self._scales: list = []
        tau0, s0 = self._draw()
        self._append(-start_fraction * tau0, tau0, s0)

    def _draw(self):
        """Period (s) and amplitude factor of the next cycle."""
        if not self._varies:
            return self.period, 1.0
        xi, eta = self._rng.standard_normal(2)
        tau = self.period * max(MIN_PERIOD_FRACTION, 1.0 + self._sigma_period * float(xi))
        return tau, max(0.0, 1.0 + self._sigma_amplitude * float(eta))

    def _append(self, start, tau, scale):
        self._starts.append(start)
        self._periods.append(tau)
        self._scales.append(scale)
        self._end = start + tau

    def at(self, t):
        """Fraction of the current cycle and its amplitude factor.

        Parameters
        ----------
        t : float
            Time (s), finite.

        Returns
        -------
        u : float
            Elapsed fraction of the cycle containing ``t``, in [0, 1).
        scale : float
            Amplitude factor ``s_k`` of that cycle (1 without variability).
        """
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t}")
        first = self._starts[0]
        if t < first:
            n = (t - first) / self.period
            return n - math.floor(n), 1.0
        while t >= self._end:
            self._append(self._end, *self._draw())
        k = bisect.bisect_right(self._starts, t) - 1
        return (t - self._starts[k]) / self._periods[k], self._scales[k]


def unit_vector(v, what):
    """``v / |v|`` as a float array; ``ValueError`` naming ``what`` when ``v`` is zero.

    Examples
    --------
    >>> unit_vector([0, 3, 4], "direction").tolist()
    [0.0, 0.6, 0.8]
    """
    a = np.asarray(v, dtype=float)
    norm = float(np.linalg.norm(a))
    if not norm > 0.0:
        raise ValueError(f"{what} must be a non-zero vector")
    return a / norm


class LujanParams(MotionParams):
    type: Literal["lujan"] = "lujan"
    period: float = Field(4.0, ge=MIN_BREATHING_PERIOD_S, le=MAX_PERIOD_S,
                          description="breathing period τ (s); 3–5 s at rest; "
                                      f"{MIN_BREATHING_PERIOD_S:g} … {MAX_PERIOD_S:g} s")
    amplitude: NonNegFloat = Field(0.015, le=1.0, description="peak-to-peak excursion b (m); liver 10–20 mm; "
                                                              "≤ 1 m")
    n: int = Field(1, ge=1, le=6, description="shape exponent: z = z0 − b cos^{2n}(π t/τ − φ); 1–3 typical")
    phase: Angle = Field(0.0, description=f"phase φ (rad), {ANGLE_BOUND}; 0 starts at full inhale (z = z0 − b)")
    offset: float = Field(0.0, ge=-MAX_DISTANCE_M, le=MAX_DISTANCE_M,
                          description=f"exhale position z0 along the direction (m), within ±{MAX_DISTANCE_M:g} m")
    direction: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 1.0],
                            description="direction of the excursion in the world frame (normalised)")
    rotation_axis: Optional[Vec3] = Field(None, description="axis of the breathing rotation (world frame, "
                                                            "normalised); needed when rotation_amplitude ≠ 0")
    rotation_amplitude: Angle = Field(0.0, description="peak rotation θmax (rad): angle −θmax cos^{2n}(…), "
                                                       f"{ANGLE_BOUND}")
    rotation_center: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                  description="point the rotation is about (world frame, m)")
    period_variability: NonNegFloat = Field(0.0, le=1.0, description="relative std of each cycle's period "
                                                                     "(0.1 = 10 %), seeded")
    amplitude_variability: NonNegFloat = Field(0.0, le=1.0, description="relative std of each cycle's "
                                                                        "amplitude (0.1 = 10 %), seeded")

    @field_validator("direction")
    @classmethod
    def _nonzero_direction(cls, v):
        unit_vector(v, "direction")
        return v

    @model_validator(mode="after")
    def _rotation_axis(self):
        if self.rotation_amplitude != 0.0:
            if self.rotation_axis is None:
                raise ValueError("rotation_amplitude needs a rotation_axis")
            unit_vector(self.rotation_axis, "rotation_axis")
        return self


@register("motion", "lujan")
class LujanBreathing(Motion):
    """Breathing of Lujan et al. 1999: z = z0 − b cos^{2n}(π t/τ − φ) along a direction.

    The translation is ``z(t)`` times the unit ``direction``; the optional
    rotation has angle ``−θmax cos^{2n}(π t/τ − φ)`` about ``rotation_axis``
    through ``rotation_center``. With variability, cycle ``k`` has its own
    period and amplitude factor (which scales both ``b`` and ``θmax``), drawn
    from ``rng`` (see :class:`CycleClock`). Cycles start where
    ``cos^{2n} = 0`` (end of exhale, ``z = z0``, zero velocity), so the motion
    stays continuous when period or amplitude change between cycles.

    Parameters
    ----------
    params : LujanParams
    rng : numpy.random.Generator
        Stream of the cycle-to-cycle variability.

    Examples
    --------
    >>> m = LujanBreathing(LujanParams(amplitude=0.02), np.random.default_rng(0))
    >>> [round(float(m.pose_at(t)[2, 3]), 12) for t in (0.0, 2.0, 4.0)]
    [-0.02, 0.0, -0.02]
    >>> m.harmonics_hz()
    [0.25]
    """

    Params = LujanParams

    def __init__(self, params: LujanParams, rng):
        super().__init__(params, rng)
        self._direction = unit_vector(params.direction, "direction")
        self._rotation = None
        if params.rotation_amplitude != 0.0:
            self._rotation = -params.rotation_amplitude * unit_vector(params.rotation_axis, "rotation_axis")
        self._center = np.asarray(params.rotation_center, dtype=float)
        # Cycle boundaries sit where the argument π t/τ − φ is π/2 mod π; the
        # argument at t = 0 is −φ, hence the fraction of the first cycle elapsed.
        start = (-params.phase / math.pi - 0.5) % 1.0
        self._clock = CycleClock(params.period, rng, params.period_variability,
                                 params.amplitude_variability, start_fraction=start)

    def waveform(self, t):
        """``s_k cos^{2n}(π t/τ − φ)`` at ``t`` (s): 0 at exhale, ``s_k`` at full inhale.

        Examples
        --------
        >>> m = LujanBreathing(LujanParams(n=2), np.random.default_rng(0))
        >>> round(m.waveform(0.5), 12)  # cos^4(π/8)
        0.728553390593
        """
        u, scale = self._clock.at(t)
        # Within a cycle the argument is π/2 + π u, and cos(π/2 + π u)^2 = sin(π u)^2.
        return scale * math.sin(math.pi * u) ** (2 * self.params.n)

    def pose_at(self, t):
        w = self.waveform(t)
        p = self.params
        translation = (p.offset - p.amplitude * w) * self._direction
        if self._rotation is None:
            return displacement(translation)
        return displacement(translation, w * self._rotation, self._center)

    def harmonics_hz(self):
        return [k / self.params.period for k in range(1, self.params.n + 1)]
