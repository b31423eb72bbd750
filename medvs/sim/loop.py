"""The closed loop: acquire → measure → (latency) → control → command → log."""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..controller.base import TaskState
from ..errors import FeatureLost, StopRun, describe
from ..geometry import inverse
from .acquire import acquire
from .log import Log

__all__ = ["run"]


class _Measurement:
    """A processed frame of one device: what the controller receives once the latency has passed."""

    __slots__ = ("k", "frame", "e", "L", "s", "s_star", "valid", "lost", "depth")

    def __init__(self, k, stack, frame, s_star):
        self.k, self.frame, self.lost, self.s_star = k, frame, None, s_star
        try:
            self.s, data, measured = stack.measure_available(frame, s_star)
        except FeatureLost as exc:
            self.lost = exc
            return
        # Z/Z* of the first feature that estimates it, read now: the feature keeps only its latest.
        self.depth = next((f.depth_ratio for f in stack.features if f.estimates_depth), None)
        # Rows of optional features not measured: s = s*, L = 0, and marked so (None: all measured).
        self.valid = stack.valid(measured)
        self.e = stack.error(self.s, s_star)
        self.L = stack.interaction(data, measured)


class _Channel:
    """One device's clock in the loop: acquisitions in flight and the latest delivered measurement."""

    __slots__ = ("name", "run", "pending", "current", "previous", "columns", "log_values", "features",
                 "rows", "every", "delay")

    def __init__(self, device_run, columns):
        self.name, self.run = device_run.name, device_run
        self.pending, self.current, self.previous, self.columns = deque(), None, None, columns
        # Looked up once: the loop calls them every tick.
        self.log_values, self.features = device_run.modality.log_values, device_run.stack.features
        self.rows, self.every, self.delay = device_run.rows, device_run.clock.every, device_run.clock.delay

    def tick(self, k, cTo, world, wTo, s_star):
        """Acquire if due at tick ``k``; deliver what is due. True if a new measurement arrived.

        ``cTo`` is the phantom pose in this device's frame, or None to compute
        it (only when due) from the world and the phantom pose ``wTo``;
        ``s_star`` the task's desired features now (this device's rows are taken).
        """
        if k % self.every == 0:
            if cTo is None:
                cTo = inverse(world.device_pose(self.name)) @ wTo
            d = self.run
            self.pending.append(_Measurement(k, d.stack, acquire(d, k, cTo, world), s_star[self.rows]))
        arrived = False
        while self.pending and self.pending[0].k + self.delay <= k:
            self.previous, self.current = self.current, self.pending.popleft()
            arrived = True
        return arrived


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
        One row per control tick from the first tick at which every device
        has delivered a measurement, with ``status`` and ``status_detail``.

    Notes
    -----
    Control tick k (t = k Tc): physiology moves the phantom; each device
    acquires every ``every`` ticks of its own rate, and each processed frame
    reaches the controller ``delay`` ticks later (its delay frames and
    processing time); the controller computes ``u[k]`` from the latest
    delivered measurement of every device, the task stacking their features,
    and the commanded robot integrates it, held, over Tc. The run stops on
    convergence (‖e‖ < stop_error with every row measured: an ``optional``
    feature not measured reads e = 0), a lost feature (target_lost), a component
    that ends the run (:class:`~medvs.errors.StopRun`), a camera in the tissue
    (collision) or a needle tip in a forbidden tissue (obstacle_hit), cond(Ĵ) > max_cond
    (singular), a non-finite or growing error (diverged), an exception
    (error), or at the end of the duration (completed).
    """
    scn = sim.scenario
    spec = scn.run
    dt = sim.dt
    n = int(math.floor(spec.duration / dt + 1e-9)) + 1
    world, robot, ctrl = sim.world, sim.robot, sim.controller
    devices = list(sim.devices.values())
    ref = sim.reference
    columns = {d.name: d.modality.log_columns(d.stack.features) for d in devices}
    joints = robot.joints()
    log = Log(n, sim.stack.labels, robot.ndof, columns, list(world.robots), ref.name, sim.s_star,
              sim.stack.units, 0 if joints is None else len(joints.q))
    for d in devices:
        d.seen.clear()
    channels = [_Channel(d, log.device_columns[d.name]) for d in devices]
    refc = next(c for c in channels if c.name == ref.name)
    others = [c for c in channels if c is not refc]
    ref_block = channels.index(refc)
    L_star, s_star = sim.L_star, sim.s_star
    # A moving reference s*(t) = s* + r(t) on two rows: e is then the tracking error, each device's rows
    # against the s* of their image's time; the run may converge only once the reference has stopped.
    path = scn.desired.trajectory
    if path is not None:
        rows, s_star0, s_star_dot = list(path.rows), sim.s_star, np.zeros(sim.stack.dim)
        s_star_now, path_end = s_star0, path.duration()
    else:
        s_star_dot, s_star_now, path_end = None, s_star, 0.0
    delay, dynamics = sim.believed()
    ctrl.reset(dt, delay, sim.stack.dim, robot.ndof, dynamics)
    ctrl.bind_features(sim.stack.slices)
    dim = sim.stack.dim
    robots = list(world.robots.values())
    single_robot = len(robots) == 1
    est = sim.jacobian
    guard = sim.guard
    # Commands of the last ticks, to know what motion separates two measurements (Broyden).
    recent_u = deque(maxlen=refc.delay + refc.every + 1)
    e0 = None
    status, detail = "completed", "reached the end of the duration"
    every = max(1, n // 20)
    zero = np.zeros(robot.ndof)
    stale = True  # a device delivered since the task's s, e, L were assembled
    # Overflow and invalid operations are caught by the finiteness checks below and named
    # in the status; numpy's warnings would only print noise on the terminal.
    with np.errstate(all="ignore"):
        try:
            for k in range(n):
                t = k * dt
                # The phantom's pose once a tick for whoever needs it: the other devices, the guard.
                wTo = world.phantom_pose(t)
                if path is not None:  # new arrays: a measurement and a law keep the ones they were given
                    r, r_dot = path.at(t)
                    s_star_now, s_star_dot = s_star0.copy(), s_star_dot.copy()
                    s_star_now[rows] += r
                    s_star_dot[rows] = r_dot
                wTc, cTo = world.poses(ref.name, t, wTo)
                if guard is not None:
                    guard.check(world, wTo)
                for c in channels:
                    arrived = c.tick(k, cTo if c is refc else None, world, wTo, s_star_now)
                    stale |= arrived
                    if arrived and est is not None and c.previous is not None and c.previous.lost is None \
                            and c.current.lost is None:
                        # The robot moved by the commands of ticks previous.k … current.k − 1.
                        lags = range(k - c.current.k + 1, k - c.previous.k + 1)
                        dr = sum((recent_u[-lag] for lag in lags if lag <= len(recent_u)), np.zeros(robot.ndof))
                        est.update(c.current.s - c.previous.s, dr * dt)
                if any(c.current is None for c in channels):
                    # a first image is still being processed
                    robot.command(zero)
                    recent_u.append(zero)
                    for r in robots:
                        r.advance(dt)
                    continue
                lost = next((c for c in channels if c.current.lost is not None), None)
                if lost is not None:
                    where = f"{lost.name}: " if others else ""
                    status, detail = "target_lost", f"{where}{lost.current.lost} at t = {lost.current.k * dt:.3f} s"
                    break
                if stale:  # new arrays, never refilled in place: a law may keep the ones it was given
                    s, e, L = np.empty(dim), np.empty(dim), np.empty((dim, 6))
                    if path is not None:
                        s_star = np.empty(dim)
                    valid = None
                    for c in channels:
                        s[c.rows], e[c.rows], L[c.rows] = c.current.s, c.current.e, c.current.L
                        if path is not None:
                            s_star[c.rows] = c.current.s_star
                        if c.current.valid is not None:
                            if valid is None:
                                valid = np.ones(dim, bool)
                            valid[c.rows] = c.current.valid
                    stale = False
                # W follows the robots' configuration, every tick.
                blocks = tuple((c.rows, world.W_hat(c.name)) for c in channels)
                W = blocks[ref_block][1]
                age = max(k - c.current.k for c in channels)
                joints = robot.joints()
                depth = refc.current.depth
                task = TaskState(t, dt, e, L, L_star, W, age, None if est is None else est.current(L, W, depth),
                                 blocks, s, s_star, joints, valid, depth, s_star_dot)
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
                row = log.n
                views = [(c.name, inverse(world.device_pose(c.name)) @ wTo) for c in others]
                log.record(t=t, s=s, e=e, enorm=enorm, v=task.W @ u, u=u, wTc=wTc, cTo=cTo, cond=ctrl.cond,
                           robots_wTe=(robot.wTe,) if single_robot else [r.wTe for r in robots], views=views,
                           q=None if joints is None else joints.q, valid=valid,
                           s_star=None if path is None else s_star)
                for c in channels:
                    c.log_values(c.current.frame, c.features, c.columns[row])
                if e0 is None:
                    e0 = max(enorm, spec.divergence_floor)
                if ctrl.cond > spec.max_cond:
                    status, detail = "singular", f"cond(Ĵ) = {ctrl.cond:.3g} > {spec.max_cond:.3g} at t = {t:.3f} s"
                    break
                # Rows not measured read e = 0: a small ‖e‖ says nothing of them.
                if enorm < spec.stop_error and ctrl.may_stop and valid is None and t >= path_end:
                    status, detail = "converged", f"‖e‖ = {enorm:.3g} < {spec.stop_error:.3g} at t = {t:.3f} s"
                    break
                if enorm > spec.divergence_factor * e0:
                    status, detail = "diverged", (f"‖e‖ grew to {enorm:.3g}, over {spec.divergence_factor:g} × "
                                                  f"{e0:.3g} at t = {t:.3f} s")
                    break
                for r in robots:
                    r.advance(dt)
                if progress is not None and k % every == 0:
                    progress(k / n)
        except StopRun as exc:  # a component's own reason to end the run (a lost contact, a force limit)
            status, detail = exc.status, f"{exc.detail} at t = {k * dt:.3f} s"
        except Exception as exc:  # noqa: BLE001 - any component (OpenCV, pybullet, a solve) may fail
            # It ends the run with a named status and one line, never a traceback.
            status, detail = "error", f"{describe(exc)} at t = {k * dt:.3f} s"
    log.finish(status, detail)
    return log
