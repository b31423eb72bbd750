"""The discrete loop of one feature channel, built with python-control.

With ``J Ĵ⁺ = I`` the servo decouples into identical channels: the controller
``C(z)`` maps the measured error to a feature-space velocity demand ``c``, the
robot realises ``−c`` (through ``u = −Ĵ⁺ c``) after its velocity loop ``R(z)``
and integrates it over the control period with a zero-order hold, and the
measurement arrives ``D`` ticks late:

    G(z) = Te R(z) z^(−D) / (z − 1),    L(z) = C(z) G(z),    S(z) = 1 / (1 + L(z)).

``S`` is the transfer from a target (disturbance) motion in feature space to
the error: ``|S(e^{jωTe})| < 1`` means the motion at ω is attenuated.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["plant_tf", "sensitivity", "seen_poles", "verdict", "HIDDEN_TOL", "UNIT_TOL", "margins", "delay_stability_bound", "frequency_response",
           "simulate_channel"]


def _z(dt):
    import control

    return control.tf([1, 0], [1], dt)


def plant_tf(dt, delay=0, dynamics=None):
    """``G(z) = Te R(z) z^(−D) / (z − 1)``: feature response to a unit velocity demand.

    Parameters
    ----------
    dt : float
        Control period Te (s).
    delay : int
        Measurement latency D (ticks).
    dynamics : DynamicsParams, optional
        Robot velocity loop; ideal when None.

    Returns
    -------
    control.TransferFunction

    Examples
    --------
    >>> G = plant_tf(0.1, 1)
    >>> [float(c) for c in G.den[0][0]]
    [1.0, -1.0, 0.0]

    Controllers tune themselves on its closed form,
    :func:`~medvs.controller.feedback.plant_response`, which is the same:

    >>> from medvs.controller.feedback import plant_response
    >>> G = plant_tf(0.01, 2)
    >>> bool(np.allclose(plant_response([1.0, 5.0], 0.01, 2), frequency_response(G, [1.0, 5.0], 0.01)))
    True
    """
    import control

    z = _z(dt)
    G = dt / (z - 1)
    if delay:
        G = G * control.tf([1], [1] + [0] * delay, dt)
    if dynamics is not None and dynamics.type != "none":
        from ..robot.dynamics import VelocityDynamics

        G = G * VelocityDynamics(dynamics, 1, dt).transfer_function()
    return G


def sensitivity(C, G):
    """``S = 1 / (1 + C G)`` (python-control feedback)."""
    import control

    return control.feedback(1, C * G)


#: A mode whose normalised coupling to the disturbance or to the error is below this is one the error never
#: sees. Rounding leaves a hidden mode's coupling near eps times the eigenvector's conditioning (1e-17 for the
#: predictor's unit mode on endoscope_breathing); the weakest coupling of a mode that shows is 1e-3 or more
#: on the shipped loops. 1e-8 sits between, 5 decades from either.
HIDDEN_TOL = 1e-8
#: A pole this close to the unit circle is on it (marginal). Rounding moves a simple eigenvalue by about
#: eps ‖A‖ (1e-15) and a double one by √eps (1e-8); the slowest true pole of a shipped loop, a repetitive
#: memory at 500 Hz, is 5e-5 inside (0.98^(1/417)).
UNIT_TOL = 1e-7


def seen_poles(C, G, tol=HIDDEN_TOL):
    """Closed-loop poles of the modes the error sees, and those of the modes it never sees.

    The minimal realisation of ``S = 1 / (1 + C G)`` (disturbance → error),
    by the modal (PBH) test on the state-space closed loop: a pole whose right
    eigenvector the error row does not see, or whose left eigenvector the
    disturbance column does not reach, is removed. State space, because
    python-control's ``feedback`` of two high-order transfer functions (a
    repetitive law has order N) can report spurious poles; the modal test,
    because python-control's ``minreal`` needs slycot for a state space, and
    on a transfer function it cancels polynomial roots, whose rounding near
    z = 1 (3e-7 for the predictor on ``endoscope_breathing``) exceeds any
    tolerance that keeps slow true poles.

    Parameters
    ----------
    C, G : control.TransferFunction or control.StateSpace
        The law and the plant, discrete, SISO.
    tol : float
        Normalised coupling below which a mode is hidden (:data:`HIDDEN_TOL`).

    Returns
    -------
    seen, hidden : ndarray of complex

    Examples
    --------
    >>> import control
    >>> C = control.ss([[1.0]], [[1.0]], [[0.0]], [[0.5]], 0.1)      # an accumulator the output ignores
    >>> seen, hidden = seen_poles(C, plant_tf(0.1))
    >>> np.round(np.abs(seen), 6).tolist(), np.round(np.abs(hidden), 6).tolist()   # 1 − 0.5 Te, and the z = 1
    ([0.95], [1.0])
    """
    import control
    from scipy.linalg import eig

    S = control.feedback(1, control.ss(C) * control.ss(G))
    A, B, Co = (np.asarray(M, dtype=float) for M in (S.A, S.B, S.C))
    if A.size == 0:
        return np.zeros(0, complex), np.zeros(0, complex)
    poles, W, V = eig(A, left=True, right=True)
    seen_out = np.abs(Co @ V)[0] / (np.linalg.norm(Co) * np.linalg.norm(V, axis=0))
    reached = np.abs(W.conj().T @ B)[:, 0] / (np.linalg.norm(B) * np.linalg.norm(W, axis=0))
    keep = (seen_out > tol) & (reached > tol)
    return poles[keep], poles[~keep]


def verdict(rho, tol=UNIT_TOL):
    """``stable`` (ρ < 1 − tol), ``marginal`` (|ρ − 1| ≤ tol) or ``unstable`` for the largest pole modulus ρ.

    Examples
    --------
    >>> verdict(0.99995), verdict(1.0 + 1e-12), verdict(1.001)
    ('stable', 'marginal', 'unstable')
    """
    if rho < 1.0 - tol:
        return "stable"
    return "marginal" if rho <= 1.0 + tol else "unstable"


def frequency_response(sys, freqs_hz, dt):
    """Complex response of a discrete system (transfer function or state space) at ``freqs_hz``.

    State-space models are evaluated as ``C (zI − A)⁻¹ B + D``
    (:func:`~medvs.robot.dynamics.state_space_response`).
    """
    if hasattr(sys, "A"):
        from ..robot.dynamics import state_space_response

        return state_space_response(*(np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D)),
                                    freqs_hz, dt)
    z = np.exp(1j * 2 * np.pi * np.asarray(freqs_hz, dtype=float) * dt)
    num, den = np.asarray(sys.num[0][0], float), np.asarray(sys.den[0][0], float)
    return np.polyval(num, z) / np.polyval(den, z)


def margins(Lj, f):
    """Margins of a loop from its frequency response ``Lj`` on the grid ``f`` (Hz, increasing).

    Returns
    -------
    dict
        ``modulus_margin`` = min |1 + L| (the distance to −1, 1 / max |S|);
        ``phase_margin_deg`` and ``crossover_hz`` at the gain crossover
        (|L| = 1) with the smallest margin; ``gain_margin_db``: the smallest
        gain increase that reaches −1 (phase crossings with |L| < 1). None when
        a crossing does not exist.

    Examples
    --------
    >>> f = np.linspace(0.01, 15, 3000)
    >>> L = frequency_response(plant_tf(1 / 30, 0), f, 1 / 30) * 1.0   # λ = 1 on the integrator
    >>> round(margins(L, f)["phase_margin_deg"], 4)   # 90° − asin(Te/2): the crossover's |z − 1| = λ Te
    89.045
    """
    out = {"modulus_margin": float(np.min(np.abs(1 + Lj))), "phase_margin_deg": None,
           "crossover_hz": None, "gain_margin_db": None}
    mag = np.abs(Lj)
    cross = np.nonzero(np.diff(np.sign(mag - 1.0)) != 0)[0]
    if len(cross):
        w = (1.0 - mag[cross]) / (mag[cross + 1] - mag[cross])
        Lc = Lj[cross] + w * (Lj[cross + 1] - Lj[cross])
        pm = 180.0 + np.degrees(np.angle(Lc))
        k = int(np.argmin(pm))
        out["phase_margin_deg"], out["crossover_hz"] = float(pm[k]), float(f[cross[k]] + w[k] * (f[cross[k] + 1] - f[cross[k]]))
    # Where L crosses the real axis, between grid points: a repetitive law's phase turns by tens of
    # degrees between points, so L at the point before the crossing can be far off the axis.
    im = Lj.imag
    i = np.nonzero(np.diff(np.sign(im)) != 0)[0]
    re = Lj.real[i] + im[i] / (im[i] - im[i + 1]) * (Lj.real[i + 1] - Lj.real[i])
    reach = -re[(re < 0) & (re > -1.0)]
    if len(reach):
        out["gain_margin_db"] = float(-20 * np.log10(reach.max()))
    return out


def delay_stability_bound(d):
    """Largest stable ``λ Te`` of the P loop with ``d`` ticks of delay: ``2 sin(π / (2(2d + 1)))``.

    Examples
    --------
    >>> [round(delay_stability_bound(d), 3) for d in range(3)]
    [2.0, 1.0, 0.618]
    """
    return 2.0 * math.sin(math.pi / (2 * (2 * d + 1)))


def simulate_channel(controller, dt, delay, disturbance, dynamics=None):
    """Run a controller object on the linear one-channel loop, for a disturbance sequence.

    ``y[k+1] = y[k] + Te R{u}[k]`` (``J = 1``, ``u = −c``, R the robot's
    velocity loop), the controller sees ``e[k − D] = y[k − D] + p[k − D]``.
    Used to check the linear models against the controllers' own code.

    Parameters
    ----------
    controller : FeedbackController
    dt : float
    delay : int
    disturbance : ndarray, shape (n,)
        ``p[k]`` in feature units.
    dynamics : DynamicsParams, optional
        The robot's velocity loop (also given to the controller as its model).

    Returns
    -------
    ndarray, shape (n,)
        The true error ``y[k] + p[k]``.
    """
    from ..controller.base import TaskState

    from ..robot.dynamics import DynamicsParams, VelocityDynamics

    n = len(disturbance)
    controller.reset(dt, delay, 1, 1, dynamics)
    robot = VelocityDynamics(dynamics or DynamicsParams(), 1, dt)
    one = np.ones((1, 1))
    y = np.zeros(n + 1)
    e_true = np.zeros(n)
    for k in range(n):
        e_true[k] = y[k] + disturbance[k]
        e_meas = np.array([e_true[max(k - delay, 0)]])
        task = TaskState(k * dt, dt, e_meas, one, one, one, delay, one)
        u = controller.step(task)           # u = −c (J = 1)
        y[k + 1] = y[k] + dt * float(robot.step(u)[0])
    return e_true
