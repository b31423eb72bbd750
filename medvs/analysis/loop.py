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

__all__ = ["plant_tf", "sensitivity", "loop_modes", "seen_poles", "verdict", "HIDDEN_TOL", "UNIT_TOL", "margins", "delay_stability_bound", "frequency_response",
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


#: A mode whose normalised coupling to both loop inputs, or to both loop outputs, is below this is one the
#: loop never shows. Rounding leaves a hidden mode's coupling near eps times the eigenvector's conditioning
#: (1e-16 to 1e-13 on the shipped loops: the predictor's unit mode); the weakest mode that shows couples at
#: 1e-6 or more (tests/test_gpc.py measures both over the shipped scenarios). 1e-9 sits between.
HIDDEN_TOL = 1e-9
#: A pole this close to the unit circle is on it (marginal). Rounding moves a simple eigenvalue by about
#: eps ‖A‖ (1e-15) and a double one by √eps (1e-8); the slowest true pole of a shipped loop, a repetitive
#: memory at 500 Hz, is 5e-5 inside (0.98^(1/417)).
UNIT_TOL = 1e-7


def loop_modes(C, G):
    """Closed-loop poles and each mode's coupling to the loop, for the internal-stability test.

    The loop ``e = d_o + G u``, ``u = d_i − C e`` with its two inputs (an output
    disturbance ``d_o``, an input disturbance ``d_i``) and two outputs (``e``
    and ``u``): the four transfers whose stability is the loop's (internal)
    stability. A mode's coupling is the smaller of how much the inputs reach
    it (left eigenvector against the input columns) and how much the outputs
    see it (output rows against the right eigenvector), each normalised, on
    the balanced state matrix. A mode hidden from all four transfers is one of
    ``C`` or ``G`` alone that the loop never excites or shows (the predictor's
    own-motion accumulator and bias drifting together, at z = 1); a cancellation
    between ``C`` and ``G`` is *not* hidden (``d_i`` reaches it, ``e`` sees it).

    Parameters
    ----------
    C, G : control.TransferFunction or control.StateSpace
        The law and the plant, discrete, SISO.

    Returns
    -------
    poles, coupling : ndarray (n,) of complex, ndarray (n,) of float

    Examples
    --------
    >>> import control
    >>> C = control.tf([5.0, -5.0], [1.0, -0.5], 0.1)        # a zero at z = 1 on the plant's integrator
    >>> p, c = loop_modes(C, plant_tf(0.1))
    >>> sorted(np.round(np.abs(p), 6).tolist()), bool(c.min() > HIDDEN_TOL)   # the integrator stays, at 1
    ([0.0, 1.0], True)
    """
    import control
    from scipy.linalg import eig, matrix_balance

    c, g = control.ss(C), control.ss(G)
    Ac, Bc, Cc, Dc = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (c.A, c.B, c.C, c.D))
    Ag, Bg, Cg, Dg = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (g.A, g.B, g.C, g.D))
    nc, ng = Ac.shape[0] if Ac.size else 0, Ag.shape[0] if Ag.size else 0
    Ac, Bc, Cc = Ac.reshape(nc, nc), Bc.reshape(nc, 1), Cc.reshape(1, nc)
    Ag, Bg, Cg = Ag.reshape(ng, ng), Bg.reshape(ng, 1), Cg.reshape(1, ng)
    dc, dg = float(Dc[0, 0]), float(Dg[0, 0])
    k = 1.0 / (1.0 + dg * dc)
    # e = He x + Fe d and u = Hu x + Fu d, with x = [x_G; x_C] and d = [d_i, d_o].
    He = k * np.hstack([Cg, -dg * Cc])
    Fe = k * np.array([[dg, 1.0]])
    Hu = np.hstack([np.zeros((1, ng)), -Cc]) - dc * He
    Fu = np.array([[1.0, 0.0]]) - dc * Fe
    into_G = np.vstack([Bg, np.zeros((nc, 1))])
    into_C = np.vstack([np.zeros((ng, 1)), Bc])
    A = np.block([[Ag, np.zeros((ng, nc))], [np.zeros((nc, ng)), Ac]]) + into_G @ Hu + into_C @ He
    if A.size == 0:
        return np.zeros(0, complex), np.zeros(0)
    B, Co = into_G @ Fu + into_C @ Fe, np.vstack([He, Hu])
    A, (scale, _) = matrix_balance(A, permute=False, separate=True)   # A ← T⁻¹ A T, T = diag(scale)
    B, Co = B / scale[:, None], Co * scale[None, :]
    poles, W, V = eig(A, left=True, right=True)
    seen = np.linalg.norm(Co @ V, axis=0) / (np.linalg.norm(Co) * np.linalg.norm(V, axis=0))
    reached = np.linalg.norm(W.conj().T @ B, axis=1) / (np.linalg.norm(B) * np.linalg.norm(W, axis=0))
    return poles, np.minimum(seen, reached)


def seen_poles(C, G, tol=HIDDEN_TOL):
    """Closed-loop poles of the modes the loop shows, and those of the modes it never shows.

    The minimal realisation of the loop's four transfers (:func:`loop_modes`):
    a mode hidden from all of them is removed, unless it lies outside the unit
    circle (its state grows inside ``C`` or ``G`` unseen), every other is judged. The
    modal test on the state space, because python-control's ``feedback`` of two
    high-order transfer functions (a repetitive law has order N) can report
    spurious poles, its ``minreal`` needs slycot for a state space, and on a
    transfer function it cancels polynomial roots, whose rounding near z = 1
    (3e-7 for the predictor on ``endoscope_breathing``) exceeds any tolerance
    that keeps slow true poles.

    Parameters
    ----------
    C, G : control.TransferFunction or control.StateSpace
        The law and the plant, discrete, SISO.
    tol : float
        Coupling below which a mode is hidden (:data:`HIDDEN_TOL`).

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
    poles, coupling = loop_modes(C, G)
    # A hidden mode outside the circle still grows inside C or G (its state overflows): never removed.
    keep = (coupling > tol) | (np.abs(poles) > 1.0 + UNIT_TOL)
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
