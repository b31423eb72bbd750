"""Joint-limit avoidance as a secondary task: ViSP's ``vpServo::secondaryTaskJointLimitAvoidance``.

The scheme of Marey and Chaumette (IROS 2010, "New strategies for avoiding
robot joint limits: application to visual servoing using a large projection
operator"), as ViSP implements it. For joint i with range ``Δ = q_max − q_min``:

- activation thresholds ``q_l0 = q_min + ρ Δ`` and ``q_max − ρ Δ``: inside them
  the joint is left alone;
- full-activation thresholds ``q_l1 = q_l0 ∓ ρ ρ1 Δ``, nearer the limits;
- beyond ``q_l0`` a push along ``g_i = ±e_i`` (+ near the upper limit) projected
  onto the null space of the main task, ``P g_i`` with ``P = I − Ĵ⁺Ĵ``, scaled
  by ``b = |q̇1_i| / |(P g_i)_i|`` (q̇1: the main task's joint velocity), so that
  at full activation joint i moves away from its limit at ``λ |q̇1_i|``:

  ``q̇2 = Σ_i −λ_l(q_i) (1 + λ) b P g_i``,

  with ``λ_l`` = 1 beyond ``q_l1`` and the sigmoid
  ``1 / (1 + exp(−12 (q_i − q_l0)/(q_l1 − q_l0) + 6))`` between ``q_l0`` and ``q_l1``.

As in ViSP, a joint whose ratio ``b`` is 1 or more is not pushed (the null
space leaves it too little room: ``(P g_i)_i`` is small), nor one whose range
is unbounded. The projector is the classical ``I − Ĵ⁺Ĵ``, not the paper's large
projection operator: ``Ĵ q̇2 = 0`` holds, so ė is untouched.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["joint_limit_avoidance"]


def joint_limit_avoidance(q, dq1, q_min, q_max, P, rho=0.1, rho1=0.3, lambda_=0.7):
    """The secondary joint velocity that keeps the joints off their limits, already projected.

    Parameters
    ----------
    q, q_min, q_max : ndarray, shape (n,)
        Joint positions and limits (rad; ±inf for an unbounded joint).
    dq1 : ndarray, shape (n,)
        The main task's joint velocity ``−Ĵ⁺ c`` (rad/s).
    P : ndarray, shape (n, n)
        The null-space projector of the main task, ``I − Ĵ⁺Ĵ``.
    rho, rho1 : float
        Activation thresholds ρ and ρ1 (fractions, ViSP's defaults 0.1 and 0.3).
    lambda_ : float
        Gain λ (ViSP's ``lambda_tune``, default 0.7): at full activation the joint moves away at
        ``λ |q̇1_i|``.

    Returns
    -------
    ndarray, shape (n,)
        ``q̇2`` (rad/s), to add to ``dq1``; zero when every joint is inside its activation thresholds.

    Examples
    --------
    Two joints, a main task that moves their sum (``Ĵ = [1, 1]``) with joint 0 near its upper limit:

    >>> J = np.array([[1.0, 1.0]]); P = np.eye(2) - np.linalg.pinv(J) @ J
    >>> dq1 = np.array([0.1, 0.1])                      # towards the limit
    >>> dq2 = joint_limit_avoidance(np.array([0.95, 0.0]), dq1, -np.ones(2), np.ones(2), P)
    >>> (dq1 + dq2).round(3).tolist()        # joint 0 backs off at λ · 0.1 = 0.07 rad/s
    [-0.07, 0.27]
    >>> bool(abs(J @ dq2)[0] < 1e-15)        # and the task does not see it
    True
    """
    q, dq1 = np.asarray(q, dtype=float), np.asarray(dq1, dtype=float)
    dq2 = np.zeros(len(q))
    for i in range(len(q)):
        lo, hi = q_min[i], q_max[i]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            continue
        span = hi - lo
        l0_min, l0_max = lo + rho * span, hi - rho * span
        if l0_min < q[i] < l0_max:
            continue
        l1_min, l1_max = l0_min - rho * rho1 * span, l0_max + rho * rho1 * span
        g = 1.0 if q[i] >= l0_max else -1.0
        Pg = g * P[:, i]
        if abs(Pg[i]) <= 1e-12:
            continue
        b = abs(dq1[i]) / abs(Pg[i])
        if b >= 1.0:
            continue
        if q[i] < l1_min or q[i] > l1_max:
            active = 1.0
        elif g > 0:
            active = 1.0 / (1.0 + math.exp(-12.0 * (q[i] - l0_max) / (l1_max - l0_max) + 6.0))
        else:
            active = 1.0 / (1.0 + math.exp(-12.0 * (q[i] - l0_min) / (l1_min - l0_min) + 6.0))
        dq2 -= active * (1.0 + lambda_) * b * Pg
    return dq2
