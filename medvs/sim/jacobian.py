"""A task Jacobian estimated from data: exploratory motions, then Broyden updates.

Lecture part 3: N small motions δr_k of the robot and the feature changes δf_k
they cause give ``Ĵ = ΔF ΔR⁺`` (ΔR of rank ndof); an online Broyden update
follows slow changes. The estimate maps robot commands to feature velocities
directly, so neither an interaction matrix nor a robot model is needed (the
flexible-endoscope case of Ott et al. 2011).

Depth adaptation (Ott et al.: "update the Jacobian in real time by estimating
the relative depth"): an image point moves as ``ṡ = L v_c`` with
``L = [Lv(s)/Z | Lω(s)]``, so for a command ``u`` (device twist ``W u``)

    J(Z) = Lv(s) W_v / Z + Lω(s) W_ω,

a translational part in 1/Z and a rotational part that does not depend on
the depth. With ``Ĵ₀`` estimated at the depth ``Z₀`` and the relative depth
``ρ = Z/Z*`` measured (``ρ₀`` at the estimate),

    Ĵ(t) = Lω W_ω + (ρ₀/ρ) (Ĵ₀ − Lω₀ W_ω₀),

where ``Lω W_ω`` comes from the features and the robot model (no depth in it).
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError, FeatureLost
from ..scenario.model import JacobianSpec
from .acquire import acquire

__all__ = ["JacobianEstimator", "estimate_jacobian", "point_jacobian_fd"]


def estimate_jacobian(sim, spec: JacobianSpec, rng) -> np.ndarray:
    """``Ĵ = ΔF ΔR⁺`` from ``spec.moves`` random motions of ``sim``'s robot at t = 0.

    Each motion δr (random direction, norm ``amplitude``) is commanded for one
    tick, left to settle, measured, then undone. The phantom is held at its
    t = 0 pose: physiological motion would corrupt the differences. Each
    measurement goes through the same path as the loop's: the same features,
    the device's mode (rendered images and their processing), its noise and
    the intrinsics the user believes.

    Returns
    -------
    ndarray, shape (m, ndof)
        Feature velocity per unit robot command.

    Raises
    ------
    ConfigError
        If fewer moves than DOF, or a feature is lost while exploring.
    """
    robot, stack, dt = sim.robot, sim.stack, sim.dt
    n = robot.ndof
    if spec.moves < n:
        raise ConfigError("<scenario>", "jacobian.moves", f"at least the robot's {n} DOF", spec.moves)

    rtype = sim.layout.robots[sim.layout.robot].type
    moves = f"exploratory motions of the {rtype} robot ({n} commands, in its own units) that keep every feature in view"

    def measure(field="jacobian.amplitude", expected=moves):
        # Through the loop's own path: the device's mode, noise and believed intrinsics.
        _, cTo = sim.world.poses(sim.layout.reference, 0.0)
        try:
            return stack.measure(acquire(sim.reference, 0, cTo, sim.world))[0]
        except FeatureLost as exc:
            raise ConfigError("<scenario>", field, expected, str(exc)) from None

    measure("start.cMo", "a start pose where every feature is visible")  # else no motion can help

    def move(delta):
        # One tick of command, then rest until the velocity loop has settled, so
        # that the realised displacement is the whole δ (unit DC gain).
        robot.command(delta / dt)
        robot.advance(dt)
        robot.command(np.zeros(n))
        for _ in range(SETTLE_TICKS):
            if np.max(np.abs(robot.u_real)) <= 1e-9 * spec.amplitude / dt:
                break
            robot.advance(dt)

    dF, dR = [], []
    for _ in range(spec.moves):
        delta = rng.normal(size=n)
        delta *= spec.amplitude / np.linalg.norm(delta)
        s0 = measure()
        move(delta)
        dF.append(measure() - s0)
        dR.append(delta)
        move(-delta)
    return np.array(dF).T @ np.linalg.pinv(np.array(dR).T)


def point_jacobian_fd(sim, t, oP, h=1e-6) -> np.ndarray:
    """The true ``∂s/∂q`` of a phantom point's image, by central differences, shape (2, ndof).

    The simulator's own kinematics (the commanded robot's joints ``q`` moved by
    ``±h``) and pinhole projection ``s = (X/Z, Y/Z)`` of the point in the
    reference device's frame, the phantom at its pose at ``t``: the truth an
    estimated or adapted Ĵ is checked against. The joints are restored.

    Parameters
    ----------
    sim : Simulation
        With a commanded robot that has joints ``q`` (rad).
    t : float
        Time (s) of the phantom pose.
    oP : array_like, shape (3,)
        The point in the phantom frame (m).
    h : float
        Step (rad).

    Examples
    --------
    >>> from medvs.scenario.load import validate_scenario
    >>> from medvs.sim.build import build
    >>> scn = {"phantom": "stomach_wall", "device": {"type": "endoscope", "mode": "ideal"},   # ℓ = 40 mm,
    ...        "robot": {"type": "flexible_endoscope", "bending_length_mm": 40},          # the wall at Z = 40 mm
    ...        "features": [{"type": "template", "marker": "lesion"}], "controller": {"type": "p"},
    ...        "start": {"cMo": {"t_mm": [0, 0, 40], "rpy_deg": [180, 0, 0]}},
    ...        "desired": {"cMo": {"t_mm": [0, 0, 40], "rpy_deg": [180, 0, 0]}}}
    >>> sim = build(validate_scenario(scn))          # shipped phantoms only: any cwd, any install
    >>> np.round(point_jacobian_fd(sim, 0.0, [0.0, 0.0, 0.0]), 1) + 0.0   # ≈ (1 + ℓ/2Z) × a quarter turn
    array([[ 0. , -1.5],
           [ 1.5,  0. ]])
    """
    robot, q0 = sim.robot, sim.robot.q.copy()

    def s_of(q):
        robot.q = q
        X = sim.world.poses(sim.layout.reference, t)[1] @ (*oP, 1.0)
        return X[:2] / X[2]

    try:
        cols = [(s_of(q0 + h * d) - s_of(q0 - h * d)) / (2 * h) for d in np.eye(len(q0))]
    finally:
        robot.q = q0
    return np.column_stack(cols)


#: longest wait (ticks) for the velocity loop to settle after an exploratory motion
SETTLE_TICKS = 2000


class JacobianEstimator:
    """Holds Ĵ and applies the Broyden update ``Ĵ += β (Δs − Ĵ Δr) Δrᵀ / ‖Δr‖²``.

    Parameters
    ----------
    J : ndarray, shape (m, n)
        The initial estimate.
    spec : JacobianSpec

    Examples
    --------
    >>> est = JacobianEstimator(np.zeros((1, 1)), JacobianSpec(broyden=True, broyden_gain=1.0))
    >>> est.update(np.array([2.0]), np.array([1.0])); est.J.tolist()
    [[2.0]]
    """

    def __init__(self, J, spec: JacobianSpec):
        self.J = np.array(J, dtype=float)
        self.spec = spec
        self._base = None  # (ρ₀, Ĵ₀ − Lω₀ W_ω₀): the translational part at the estimate's depth

    def current(self, L, W, depth_ratio) -> np.ndarray:
        """Ĵ for this tick, shape (m, n): the estimate, or with ``depth: homography`` rescaled for the depth.

        Parameters
        ----------
        L : ndarray, shape (m, 6)
            Interaction matrix of the measurement (only its rotational columns are read).
        W : ndarray, shape (6, n)
            Device twist per unit robot command, now.
        depth_ratio : float or None
            ``ρ = Z/Z*`` of that measurement. The first call takes it as the
            estimate's depth: the loop's first measurement is taken where the
            exploratory motions were (joints back at the start, phantom at t = 0).

        Examples
        --------
        >>> est = JacobianEstimator(np.eye(2), JacobianSpec(source="estimated", depth="homography"))
        >>> L, W = np.zeros((2, 6)), np.zeros((6, 2))      # no rotational part: Ĵ ∝ 1/ρ
        >>> _ = est.current(L, W, 1.0); est.current(L, W, 2.0).tolist()
        [[0.5, 0.0], [0.0, 0.5]]
        """
        if self.spec.depth == "fixed":
            return self.J
        if depth_ratio is None:
            raise ValueError("jacobian.depth: homography needs a feature that estimates the relative depth "
                             "(template with warp: homography, on rendered images)")
        rot = L[:, 3:] @ W[3:]
        if self._base is None:
            self._base = (depth_ratio, self.J - rot)
        rho0, trans0 = self._base
        return rot + (rho0 / depth_ratio) * trans0

    def update(self, ds, dr):
        """Broyden step from a feature change ``ds`` and the robot motion ``dr`` that caused it."""
        if not self.spec.broyden:
            return
        n2 = float(dr @ dr)
        if n2 > 1e-18:
            self.J += self.spec.broyden_gain * np.outer(ds - self.J @ dr, dr) / n2
