"""The closed loop: acquire → measure → (latency) → control → command → log."""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..controller.base import TaskState
from ..feature.base import FeatureLost
from .log import Log

__all__ = ["run", "STATUSES"]

#: Every run ends with exactly one of these.
STATUSES = ("converged", "completed", "diverged", "target_lost", "singular", "error")


class _Measurement:
    """A processed frame: what the controller receives once the latency has passed."""

    __slots__ = ("k", "e", "L", "s", "px", "visible", "lost")

    def __init__(self, k, stack, frame, s_star):
        self.k, self.px, self.visible, self.lost = k, frame.points_px, frame.points_in_view, None
        try:
            self.s, data = stack.measure(frame)
        except FeatureLost as exc:
            self.lost = exc
            return
        self.e = stack.error(self.s, s_star)
        self.L = stack.interaction(data)


def _one_line(exc, t):
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__} at t = {t:.3f} s: {text[:200]}{'…' if len(text) > 200 else ''}"


def run(sim, progress=None) -> Log:
    """Simulate ``sim`` (a :class:`~medvs.sim.build.Simulation`) until a stop criterion.

    Parameters
    ----------
    sim : Simulation
    progress : callable(fraction), optional
        Called now and then with the simulated fraction of the duration.

    Returns
    -------
    Log
        One row per control tick from the first delivered measurement on,
        with ``status`` and ``status_detail``.

    Notes
    -----
    Control tick k (t = k Tc): physiology moves the phantom, the device
    acquires every ``sim.frame_every`` ticks, each processed frame reaches the
    controller ``sim.delay`` ticks later (delay frames + processing time), the
    controller computes ``u[k]`` from the latest delivered measurement and the
    robot integrates it, held, over Tc. The run stops on convergence
    (‖e‖ < stop_error), a lost feature (target_lost), cond(Ĵ) > max_cond
    (singular), a non-finite or growing error (diverged), or at the end of
    the duration (completed).
    """
    scn = sim.scenario
    spec = scn.run
    dt = sim.dt
    n = int(math.floor(spec.duration / dt + 1e-9)) + 1
    stack, device, world, robot, ctrl = sim.stack, sim.device, sim.world, sim.robot, sim.controller
    log = Log(n, stack.labels, len(sim.phantom.points), robot.ndof)
    s_star, L_star = sim.s_star, sim.L_star
    ctrl.reset(dt, sim.delay, stack.dim, robot.ndof, getattr(scn.robot, "dynamics", None))
    pending = deque()
    current = previous = None
    est = sim.jacobian
    # Commands of the last ticks, to know what motion separates two measurements (Broyden).
    recent_u = deque(maxlen=sim.delay + sim.frame_every + 1)
    e0 = None
    status, detail = "completed", "reached the end of the duration"
    every = max(1, n // 20)
    zero = np.zeros(robot.ndof)
    # Overflow and invalid operations are caught by the finiteness checks below and named
    # in the status; numpy's warnings would only print noise on the terminal.
    with np.errstate(all="ignore"):
        try:
            for k in range(n):
                t = k * dt
                wTc, cTo = world.poses(t)
                if k % sim.frame_every == 0:
                    pending.append(_Measurement(k, stack, device.acquire(cTo, t), s_star))
                while pending and pending[0].k + sim.delay <= k:
                    previous, current = current, pending.popleft()
                    if est is not None and previous is not None and previous.lost is None and current.lost is None:
                        # The robot moved by the commands of ticks previous.k … current.k − 1.
                        lags = range(k - current.k + 1, k - previous.k + 1)
                        dr = sum((recent_u[-lag] for lag in lags if lag <= len(recent_u)), np.zeros(robot.ndof))
                        est.update(current.s - previous.s, dr * dt)
                if current is None:  # the first image is still being processed
                    robot.command(zero)
                    recent_u.append(zero)
                    robot.advance(dt)
                    continue
                if current.lost is not None:
                    status, detail = "target_lost", f"{current.lost} at t = {current.k * dt:.3f} s"
                    break
                e = current.e
                task = TaskState(t, dt, e, current.L, L_star, world.W_hat(), k - current.k,
                                 None if est is None else est.J)
                u = ctrl.step(task)
                enorm = math.sqrt(e @ e)
                # Checked before the robot and the log see them: a non-finite (or overflowing) value
                # never reaches the outputs, nor hides behind a saturation.
                if not (math.isfinite(enorm) and math.isfinite(u @ u) and math.isfinite(wTc[:3, 3] @ wTc[:3, 3])):
                    status, detail = "diverged", f"non-finite error, command or pose at t = {t:.3f} s"
                    break
                robot.command(u)
                u = robot.u_cmd  # after saturation: what the robot was really asked
                recent_u.append(u)
                log.record(t, current.s, s_star, e, enorm, task.W @ u, u, wTc, cTo, ctrl.cond,
                           current.px, current.visible)
                if e0 is None:
                    e0 = max(enorm, spec.divergence_floor)
                if ctrl.cond > spec.max_cond:
                    status, detail = "singular", f"cond(Ĵ) = {ctrl.cond:.3g} > {spec.max_cond:.3g} at t = {t:.3f} s"
                    break
                if enorm < spec.stop_error and ctrl.may_stop:
                    status, detail = "converged", f"‖e‖ = {enorm:.3g} < {spec.stop_error:.3g} at t = {t:.3f} s"
                    break
                if enorm > spec.divergence_factor * e0:
                    status, detail = "diverged", (f"‖e‖ grew to {enorm:.3g}, over {spec.divergence_factor:g} × "
                                                  f"{e0:.3g} at t = {t:.3f} s")
                    break
                robot.advance(dt)
                if progress is not None and k % every == 0:
                    progress(k / n)
        except Exception as exc:  # noqa: BLE001 - any component (OpenCV, pybullet, a solve) may fail
            # It ends the run with a named status and one line, never a traceback.
            status, detail = "error", _one_line(exc, k * dt)
    log.finish(status, detail)
    return log
