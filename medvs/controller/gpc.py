"""Generalized Predictive Control with a repetitive disturbance model (Clarke et al. 1987; Ginhoux et al. 2005).

Per feature channel, on the plant every medvs loop has: the velocity demand
``c`` is realised as ``−c`` by the robot's velocity loop ``R(z)`` and integrated,
and the measured error is ``D`` ticks late (:func:`~medvs.analysis.loop.plant_tf`).
The unconstrained GPC is solved once, at reset: the law is linear, an RST
polynomial form, and a tick costs two dot products.
"""
from __future__ import annotations

from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..registry import register
from ..scenario.base import MAX_PERIOD_S, MIN_PERIOD_S, NonNegFloat, Period
from .feedback import FeedbackController, FeedbackParams

__all__ = ["Gpc", "carima", "gpc_rst"]


class GpcParams(FeedbackParams):
    type: Literal["gpc"] = "gpc"
    lambda_: NonNegFloat = Field(1000.0, alias="lambda",
                                 description="weight λ on the squared generalised increments (Te ũ)² against "
                                             "the squared predicted errors (dimensionless; 0: no weight)")
    n1: int = Field(1, ge=1, le=1000, description="first predicted tick N1, counted from the first tick "
                                                  "a command can move the measured error (1: that tick)")
    n2: int = Field(30, ge=1, le=1000, description="last predicted tick N2, counted as N1, ≤ 1000")
    nu: int = Field(3, ge=1, le=100, description="control horizon Nu: moves optimised (ũ = 0 beyond), ≤ 100")
    observer: float = Field(0.95, ge=0, lt=1, description="pole β of the observer polynomial T = (1 − β q⁻¹)²: "
                                                         "the predictor's noise filter (0: T = 1, deadbeat)")
    period: Optional[Period] = Field(
        None, description=f"disturbance period (s), {MIN_PERIOD_S:g} … {MAX_PERIOD_S:g} s: the noise model's "
                          "denominator is Δ (1 − Q(z) z^−N); null: Δ only (Clarke's GPC)")
    q: float = Field(0.98, gt=0, le=1, description="DC gain q of the periodic noise model's Q(z) in "
                                                   "(1 − Q(z) z^−N)")
    q_lowpass: float = Field(0.25, ge=0, lt=0.5, description="Q(z) = q (α z + (1 − 2α) + α z⁻¹): weight α of "
                                                             "its zero-phase FIR (0: Q = q, the full band)")

    @model_validator(mode="after")
    def _horizons(self):
        if self.n2 < self.n1:
            raise ValueError("n2 must be ≥ n1 (the prediction horizon is N1 … N2)")
        if self.nu > self.n2 - self.n1 + 1:
            raise ValueError("nu must be ≤ n2 − n1 + 1 (no more moves than predicted errors)")
        return self

    def setup_problems(self, ndof: int, every: int) -> list:
        """A new measurement every tick: the noise model counts ticks of measurements.

        Examples
        --------
        >>> GpcParams().setup_problems(6, 2)[0][0]
        'type'
        """
        problems = super().setup_problems(ndof, every)
        if every > 1:
            problems.append(("type", "a device with a new image every control tick for gpc (its model "
                             "counts measurements in ticks)", "gpc"))
        return problems


def carima(G, Dn):
    """CARIMA polynomials of a plant and a noise model: ``Ā(q⁻¹) y(k) = B(q⁻¹) ũ(k−1) + ξ(k)``.

    With ``G(z) = q⁻¹ B / A`` and the noise ``ξ / (A Dn)`` the model is
    ``A Dn y = B Dn u(k−1) + ξ``: ``Ā = A Dn`` and the input is the generalised
    increment ``ũ = Dn u``.

    Parameters
    ----------
    G : control.TransferFunction
        Strictly proper SISO discrete plant.
    Dn : ndarray, shape (r + 1,)
        Noise-model denominator in powers of ``q⁻¹`` (``Dn[0] = 1``).

    Returns
    -------
    Abar, B : ndarray
        Coefficients in powers of ``q⁻¹`` (``Abar[0] = 1``; ``B``'s leading zeros are the dead ticks).

    Examples
    --------
    >>> import control
    >>> Abar, B = carima(control.tf([0.1], [1, -1], 0.1), np.array([1.0, -1.0]))   # integrator, Δ
    >>> Abar.tolist(), B.tolist()
    ([1.0, -2.0, 1.0], [0.1])
    """
    num = np.trim_zeros(np.asarray(G.num[0][0], dtype=float), "f")
    den = np.asarray(G.den[0][0], dtype=float)
    lead = len(den) - len(num)            # relative degree n − m ≥ 1: G = z^−(n−m) num / den in q⁻¹
    if lead < 1:
        raise ValueError("the plant must be strictly proper")
    B = np.concatenate([np.zeros(lead - 1), num]) / den[0]
    return np.convolve(den / den[0], Dn), B


def _divide(num, den, j):
    """``num = Q den + q^−j Rm`` in powers of ``q⁻¹`` (``den[0] = 1``): the first ``j`` terms of ``num / den``."""
    n = max(len(num), len(den) + j)
    rem = np.zeros(n)
    rem[:len(num)] = num
    Q = np.zeros(j)
    for i in range(j):
        Q[i] = rem[i]
        rem[i:i + len(den)] -= Q[i] * den
    return Q, rem[j:]


def gpc_rst(Abar, B, n1, n2, nu, weight, T=(1.0,)):
    """The unconstrained GPC law as polynomials: ``R(q⁻¹) ũ(k) = −S(q⁻¹) y(k)``.

    Minimises ``Σ_{j=N1..N2} ŷ(k+j)² + weight Σ_{i<Nu} ũ(k+i)²`` for a zero
    reference, with the j-step predictions of the CARIMA model
    ``Ā y = B ũ(k−1) + T ξ`` from the Diophantine identities
    ``T = E_j Ā + q^−j F_j`` and ``E_j B = G_j T + q^−j Γ_j`` (Clarke, Mohtadi
    & Tuffs 1987; T the observer polynomial): ``ŷ(k+j) = G_j ũ(k+j−1) +
    (Γ_j ũ(k−1) + F_j y(k)) / T``. ``j`` counts ticks from ``k``; ``n1``, ``n2``
    are absolute here. The first move ``ũ(k) = −K f`` of the minimiser, with
    ``f`` the free response, is ``R = T + q⁻¹ Σ K_j Γ_j``, ``S = Σ K_j F_j``.

    Parameters
    ----------
    Abar, B : ndarray
        :func:`carima` polynomials.
    n1, n2, nu : int
        Horizons, ``1 ≤ n1 ≤ n2``, ``nu ≥ 1``.
    weight : float
        λ on ``ũ²`` (in ``ũ``'s units squared, inverse).
    T : array_like
        Observer polynomial, ``T[0] = 1``, stable (1: the deadbeat predictor).

    Returns
    -------
    R, S : ndarray
        In powers of ``q⁻¹``, ``R[0] = 1``.

    Examples
    --------
    Deadbeat: ``N1 = N2 = Nu = 1``, no weight, on an integrator with Δ (``Ā = (1 − q⁻¹)²``):

    >>> R, S = gpc_rst(np.array([1.0, -2.0, 1.0]), np.array([0.1]), 1, 1, 1, 0.0)
    >>> R.tolist(), np.round(S, 12).tolist()          # Δu = −(2 y(k) − y(k−1)) / Te
    ([1.0], [20.0, -10.0])
    """
    T = np.asarray(T, dtype=float)
    g, _ = _divide(B, Abar, n2)                          # impulse response of B / Ā: G_j's coefficients
    Fs, Gams = [], []
    for j in range(n1, n2 + 1):
        E, F = _divide(T, Abar, j)
        _, Gam = _divide(np.convolve(E, B), T, j)
        Fs.append(F[:len(Abar) - 1])
        Gams.append(Gam[:max(len(B), len(T)) - 1])
    # Gm[j, i]: effect of ũ(k+i) on ŷ(k+n1+j)
    rows = np.arange(n1, n2 + 1)[:, None] - 1 - np.arange(nu)[None, :]
    Gm = np.where(rows >= 0, g[np.clip(rows, 0, None)], 0.0)
    K = np.linalg.solve(Gm.T @ Gm + weight * np.eye(nu), Gm.T)[0]
    S = sum(k * f for k, f in zip(K, Fs))
    Gam = sum(k * x for k, x in zip(K, Gams))
    R = np.zeros(max(len(T), len(Gam) + 1))
    R[:len(T)] = T
    R[1:len(Gam) + 1] += Gam
    return np.trim_zeros(R, "b"), S


@register("controller", "gpc")
class Gpc(FeedbackController):
    """GPC per feature channel, the law ``P(q⁻¹) c(k) = S(q⁻¹) e(k)``, ``P = R Dn``.

    The CARIMA model is that of the loop (``u = −c`` is the realised
    feature velocity): ``G(z) = Te R_robot(z) z^(−D) / (z − 1)`` with the
    controller's model of latency and robot, and the noise ``ξ / (A Dn)`` with
    ``Dn = Δ (1 − q z^(−N))`` (Ginhoux et al. 2005's repetitive model; ``Δ``
    only without a period): the predictor anticipates a disturbance that
    repeats every ``N`` ticks. The cost weights the predicted errors over
    ``N1 … N2`` and the generalised increments ``ũ = Dn u`` (``Δu`` without a
    period) over ``Nu`` moves.

    Examples
    --------
    >>> c = Gpc(GpcParams(n2=1, nu=1, observer=0, **{"lambda": 0}))    # deadbeat: ideal robot, no latency
    >>> c.reset(0.1, 0, 1, 1)
    >>> [round(float(c.demand_from(np.array([1.0]))[0]), 9) for _ in range(3)]   # (2e − e₋₁)/Te, summed
    [20.0, 30.0, 40.0]
    """

    Params = GpcParams

    @classmethod
    def prepare(cls):
        import control  # noqa: F401  (≈ 1.5 s to import: once, before the workers fork)

    def reset(self, dt=1.0, delay=0, dim=0, ndof=0, dynamics=None):
        super().reset(dt, delay, dim, ndof, dynamics)
        p = self.params
        self.N = None if p.period is None else max(2, int(round(p.period / dt)))
        Abar, B = carima(self.plant_model_tf(dt), self.noise_denominator())
        dead = int(np.argmax(np.abs(B) > 0))          # leading zeros: ticks before a command shows
        R, S = gpc_rst(Abar, B, dead + p.n1, dead + p.n2, p.nu, p.lambda_ * dt * dt,
                       np.convolve([1.0, -p.observer], [1.0, -p.observer]))
        self._S, self._P = S, np.convolve(R, self.noise_denominator())
        # Doubled ring buffers: rows i+1 … i+L of a (2L, dim) array are the last L values, oldest first,
        # so that a tick is two contiguous dot products.
        self._Srev = self._S[::-1].copy()
        self._Prev = self._P[:0:-1].copy()
        self._e = np.zeros((2 * len(self._Srev), dim))
        self._c = np.zeros((2 * len(self._Prev), dim))
        self._k = -1

    def memory(self):
        """The feedback histories and the RST law's two buffers, each ``(rows, dim)``."""
        return [*super().memory(), self._e, self._c]

    def noise_denominator(self):
        """``Dn(q⁻¹) = Δ (1 − Q(q) q^−N)``, or ``Δ`` without a period, in powers of ``q⁻¹``."""
        Dn = np.array([1.0, -1.0])
        if self.N is None:
            return Dn
        a, q = self.params.q_lowpass, self.params.q
        rep = np.zeros(self.N + 2)
        rep[0] = 1.0
        rep[self.N - 1:] -= q * np.array([a, 1.0 - 2.0 * a, a])   # Q(z) z^−N: taps N−1, N, N+1
        return np.convolve(Dn, rep)

    def plant_model_tf(self, dt):
        """``G(z) = Te R(z) z^(−D) / (z − 1)`` with the controller's own model of latency and robot."""
        import control

        return control.tf([dt], [1.0, -1.0] + [0.0] * self.delay, dt) * self.robot_model_tf(dt)

    def demand_from(self, e):
        """One tick of ``c(k) = Σ S_i e(k−i) − Σ_{i≥1} P_i c(k−i)``, shape (m,)."""
        self._k += 1
        Le, Lc = len(self._Srev), len(self._Prev)
        i, j = self._k % Le, self._k % Lc
        self._e[i] = self._e[i + Le] = e
        c = self._Srev @ self._e[i + 1:i + 1 + Le] - self._Prev @ self._c[j:j + Lc]
        self._c[j] = self._c[j + Lc] = c
        return c

    def demand(self, task):
        return self.demand_from(task.e)

    def transfer_function(self, dt):
        """``C(z) = S(z⁻¹) / (R(z⁻¹) Dn(z⁻¹))`` (python-control), per feature channel."""
        from .repetitive import _tf_z_inverse

        return _tf_z_inverse(self._S, self._P, dt)
