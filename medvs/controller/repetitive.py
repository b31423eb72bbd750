"""Repetitive control: an internal model of a periodic disturbance (Ott et al. 2011)."""
from __future__ import annotations

from typing import Annotated, Literal, Union

import numpy as np
from pydantic import Field

from ..registry import register
from ..scenario.base import DEPTH_SOURCE, PositiveFloat
from .feedback import FeedbackController, History, PeriodicParams, plant_response

__all__ = ["Repetitive"]


class RepetitiveParams(PeriodicParams):
    type: Literal["repetitive"] = "repetitive"
    q: float = Field(0.98, gt=0, le=1, description="Q filter DC gain (< 1 for robustness)")
    q_lowpass: float = Field(0.25, ge=0, lt=0.5, description="Q filter: weight α of the zero-phase FIR "
                                                             "α z + (1 − 2α) + α z⁻¹ (0: constant Q)")
    kr: PositiveFloat = Field(1.0, le=2.0, description="repetitive gain k_r")
    lead: Union[Annotated[int, Field(ge=0, le=100_000)], Literal["auto"]] = Field(
        "auto", description="phase lead m (ticks) of L(z) = z^m, 0 … 100 000 (and at most the period "
                            "− 2); auto: the m that keeps the peak of the sensitivity |S| lowest on the "
                            "loop model (plant with the latency)")
    depth_correction: bool = Field(
        False, description="rescale the stored inputs by the depth ratio between then and now (Z_then/Z_now, "
                           "from a feature that estimates Z/Z*), so that a change of depth leaves only parallax")

    def feature_problems(self, depth_known):
        """``depth_correction`` without a depth estimate would push ρ = 1 at every tick: a silent no-op.

        Examples
        --------
        >>> RepetitiveParams(depth_correction=True).feature_problems(False)[0][0]
        'depth_correction'
        """
        if self.depth_correction and not depth_known:
            return [("depth_correction", f"false, or {DEPTH_SOURCE}", "true")]
        return []


@register("controller", "repetitive")
class Repetitive(FeedbackController):
    """Plug-in repetitive control: ``c = λ (e + r)``, ``r = Q z⁻ᴺ (r + k_r z^m e)``.

    The internal model ``Q z⁻ᴺ / (1 − Q z⁻ᴺ)`` has poles near every harmonic
    of ``1/(N Te)``, so a disturbance of that period (fundamental and
    harmonics) is rejected; ``Q < 1`` (constant, or a zero-phase low-pass)
    trades rejection for robustness, and the phase lead ``z^m`` compensates
    the loop delay (Ott, Nageotte, Zanne, de Mathelin 2011). The period is
    known (``period``) or estimated online from the autocorrelation of the
    error; until an estimate exists the law is plain P.

    With ``depth_correction`` the stored signals are image motions seen at
    their own depth: a periodic motion of the tissue seen at the depth Z
    moves the image by ∝ 1/Z, so an input learnt when the depth was Z_then is
    used now scaled by ``Z_then/Z_now = ρ_then/ρ_now`` (``ρ`` the task's
    ``depth_ratio``; Ott et al.'s "update past control inputs to take into
    account change of depth"). The law is then equivariant: errors
    ``e[k] = e₀[k]/ρ[k]`` give ``c[k] = c₀[k]/ρ[k]``, ``c₀`` being the plain
    law's demand on ``e₀``.
    """

    Params = RepetitiveParams

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        p = self.params
        n_max = int(round(p.period_range[1] / dt))
        # The memory reaches back one period (+ the Q taps); the online estimate, 3 longest periods.
        n_hist = (max(int(round(p.period / dt)), n_max) if p.period is not None else 3 * n_max) + 4
        self.history_ticks = n_hist
        super().reset(dt, delay, dim, ndof, dynamics)
        if self.N is not None:
            self.N = max(2, int(round(self.N)))  # the memory is indexed in whole ticks
        self.r_hist = History(n_hist, dim)
        # ρ = Z/Z* at each tick's measurement, for the correction (1: no depth change known)
        self.rho_hist = History(n_hist if self.params.depth_correction else 1, 1)
        self.m = None

    def memory(self):
        """The feedback histories and the repetitive memory ``r``, each ``(rows, dim)``."""
        return [*super().memory(), self.r_hist.buf]

    def lead_ticks(self):
        """Phase lead m (ticks): given, or the one that keeps the peak of |S| lowest (robustness)."""
        if self.params.lead != "auto":
            return int(min(self.params.lead, self.N - 2))
        # Up to a few closed-loop time constants plus the latency is where the best lead lies.
        span = self.delay + 2 + int(3 / (self.params.lambda_ * self.dt))
        return _best_lead(self, self.dt, self.delay, range(min(span, self.N - 1)), self.dynamics)[0]

    def settle(self):
        """The lead, once the period is known: the law's linear model is then the one that runs."""
        if self.N is not None:
            self.m = self.lead_ticks()

    def demand(self, task):
        if self.track_period():
            self.m = None
        e = task.e
        if self.params.depth_correction:
            self.rho_hist.push(1.0 if task.depth_ratio is None else task.depth_ratio)
        if self.N is None:
            self.r_hist.push(np.zeros(self.dim))
            return self.params.lambda_ * e
        if self.m is None:
            self.m = self.lead_ticks()
        p, N, m = self.params, self.N, self.m
        a = p.q_lowpass
        # r[k] = Q(z) z^-N (r + kr z^m e): the FIR taps reach N-1..N+1 ticks back.
        taps = ((-1, a), (0, 1.0 - 2 * a), (1, a)) if a > 0 else ((0, 1.0),)
        r = np.zeros(self.dim)
        if p.depth_correction:
            rho, past = self.rho_hist[0][0], self.rho_hist
            for j, w in taps:
                # r_hist's lag 0 is the last tick's (this tick's r is not pushed yet): its ρ is one lag
                # further. A lag beyond the start reads ρ = 0 with a zero input: 0, as without the correction.
                r += w * (past[N + j][0] / rho * self.r_hist[N - 1 + j]
                          + p.kr * past[N - m + j][0] / rho * self.e_hist[N - m + j])
        else:
            for j, w in taps:
                r += w * (self.r_hist[N - 1 + j] + p.kr * self.e_hist[N - m + j])
        r *= p.q
        self.r_hist.push(r)
        return p.lambda_ * (e + r)

    def frequency_response(self, freqs_hz, dt):
        """``C(e^{jωTe})`` at ``freqs_hz`` by complex arithmetic (no polynomial of degree N)."""
        p = self.params
        z = np.exp(1j * 2 * np.pi * np.asarray(freqs_hz) * dt)
        a = p.q_lowpass
        Q = p.q * (a * z + (1 - 2 * a) + a / z)
        zN = z ** (-self.N)
        return p.lambda_ * (1 + p.kr * Q * z ** self.m * zN / (1 - Q * zN))

    def transfer_function(self, dt):
        """``C(z) = λ (1 + k_r Q(z) z^(m−N) / (1 − Q(z) z^(−N)))`` (python-control)."""
        p = self.params
        N = self.N if self.N is not None else int(round(p.period / dt))
        m = self.m if self.m is not None else 0
        a = p.q_lowpass
        # Q(z) z^-N as a polynomial in z^-1: taps at N-1, N, N+1.
        den_len = N + 2
        qz = np.zeros(den_len)
        for j, w in ((-1, a), (0, 1 - 2 * a), (1, a)):
            if w:
                qz[N + j] += p.q * w
        one = np.zeros(den_len)
        one[0] = 1.0
        # Numerator kr Q z^(m-N): the same taps shifted by m (m ≤ N − 2).
        num = np.zeros(den_len)
        num[: den_len - m] = p.kr * qz[m:]
        return p.lambda_ * (1 + _tf_z_inverse(num, one - qz, dt))


def _best_lead(controller, dt, delay, candidates, dynamics=None, n=4000):
    """Phase lead m (ticks) of a repetitive controller that minimises the peak of ``|S|``.

    At the harmonics the rejection is set by Q, whatever m; between them the
    sensitivity peaks, and how high depends on how well ``z^m`` lines the
    memory up with the closed-loop delay. The best m keeps that peak lowest.

    Parameters
    ----------
    controller : Repetitive
        Its ``m`` is set to each candidate in turn (its own frequency response is used).
    dt : float
    delay : int
        Latency D of the plant (:func:`plant_response`).
    candidates : iterable of int
    dynamics : DynamicsParams, optional
        Robot velocity loop of the plant model.
    n : int
        Frequencies of the grid up to Nyquist.

    Returns
    -------
    (int, float)
        The best m and its peak sensitivity.
    """
    f = np.linspace(0.0, 0.5 / dt, n, endpoint=False)[1:]
    Gj = plant_response(f, dt, delay, dynamics)
    best = None
    for m in candidates:
        controller.m = m
        peak = float(np.max(1.0 / np.abs(1.0 + controller.frequency_response(f, dt) * Gj)))
        if best is None or peak < best[1]:
            best = (m, peak)
    return best


def _tf_z_inverse(num, den, dt):
    """Transfer function from coefficient lists in powers of z⁻¹ (index i ↔ z^-i)."""
    import control

    n = max(len(num), len(den))
    num = np.pad(num, (0, n - len(num)))
    den = np.pad(den, (0, n - len(den)))
    # Multiply numerator and denominator by z^(n-1): coefficients read as powers of z.
    return control.tf(num, den, dt)
