"""A task Jacobian estimated from data: exploratory motions, then Broyden updates.

Lecture part 3: N small motions δr_k of the robot and the feature changes δf_k
they cause give ``Ĵ = ΔF ΔR⁺`` (ΔR of rank ndof); an online Broyden update
follows slow changes. The estimate maps robot commands to feature velocities
directly, so neither an interaction matrix nor a robot model is needed (the
flexible-endoscope case of Ott et al. 2011).
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError, FeatureLost
from ..scenario.model import JacobianSpec
from .acquire import acquire

__all__ = ["JacobianEstimator", "estimate_jacobian"]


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

    def update(self, ds, dr):
        """Broyden step from a feature change ``ds`` and the robot motion ``dr`` that caused it."""
        if not self.spec.broyden:
            return
        n2 = float(dr @ dr)
        if n2 > 1e-18:
            self.J += self.spec.broyden_gain * np.outer(ds - self.J @ dr, dr) / n2
