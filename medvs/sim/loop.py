"""The closed loop: acquire → measure → (latency) → control → command → log."""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..controller.base import Controller, TaskLawParams, TaskState
from ..errors import FeatureLost, StopRun, describe
from ..geometry import inverse
from . import stops
from .acquire import acquire
from .log import Log

__all__ = ["run", "Loop", "jacobian_cond"]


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


class Loop:
    """The closed loop of one run, a control tick at a time: :func:`run` drives it, and so does
    :class:`medvs.gym.ScenarioEnv` with a policy's commands in place of the law's.

    Parameters
    ----------
    sim, progress
        As :func:`run`'s.

    Attributes
    ----------
    task : TaskState or None
        The task of the tick awaiting its command (None once the run has ended).
    done : bool
        Whether the run has ended; then :attr:`log` is finished (trimmed, with its status).
    log : Log
    k : int
        The control tick awaiting its command (t = k Tc).

    Examples
    --------
    >>> from medvs.scenario.load import load_scenario
    >>> from medvs.sim.build import build
    >>> loop = Loop(build(load_scenario("scenarios/quickstart.yaml", ["run.duration=0.05"]), "scenarios"))
    >>> loop.reset().e.shape                 # the first tick's task: 4 points, 8 values
    (8,)
    >>> while not loop.step(): pass          # the law's own commands
    >>> loop.log.status, loop.log.n
    ('completed', 2)
    """

    def __init__(self, sim, progress=None):
        self.sim, self.progress = sim, progress
        self.task, self.done, self.log = None, True, None

    def reset(self):
        """Start the run over (the simulation as built, its components reset); the first task, or None
        when the run ended before any (a feature lost in the first image)."""
        sim = self.sim
        scn = sim.scenario
        self.spec = scn.run
        dt = self.dt = sim.dt
        self.n = int(math.floor(self.spec.duration / dt + 1e-9)) + 1
        world, robot, ctrl = sim.world, sim.robot, sim.controller
        self.world, self.robot, self.ctrl = world, robot, ctrl
        devices = list(sim.devices.values())
        ref = self.ref = sim.reference
        columns = {d.name: d.modality.log_columns(d.stack.features) for d in devices}
        joints = robot.joints()
        self.log = Log(self.n, sim.stack.labels, robot.ndof, columns, list(world.robots), ref.name, sim.s_star,
                       sim.stack.units, 0 if joints is None else len(joints.q))
        for d in devices:
            d.seen.clear()
        channels = self.channels = [_Channel(d, self.log.device_columns[d.name]) for d in devices]
        refc = self.refc = next(c for c in channels if c.name == ref.name)
        self.others = [c for c in channels if c is not refc]
        self.ref_block = channels.index(refc)
        self.whole = len(channels) == 1  # the one device's rows are the whole task
        self.L_star, self.s_star = sim.L_star, sim.s_star
        # A moving reference s*(t) = s* + r(t) on two rows: e is then the tracking error, each device's rows
        # against the s* of their image's time; the run may converge only once the reference has stopped.
        path = self.path = scn.desired.trajectory
        if path is not None:
            self.rows, self.s_star0, self.s_star_dot = list(path.rows), sim.s_star, np.zeros(sim.stack.dim)
            self.s_star_now, self.path_end = self.s_star0, path.duration()
        else:
            self.s_star_dot, self.s_star_now, self.path_end = None, self.s_star, 0.0
        delay, dynamics = sim.believed()
        ctrl.reset(dt, delay, sim.stack.dim, robot.ndof, dynamics)
        ctrl.bind_features(sim.stack.slices)
        self.dim = sim.stack.dim
        self.robots = list(world.robots.values())
        self.single_robot = len(self.robots) == 1
        self.est, self.guard = sim.jacobian, sim.guard
        # Commands of the last ticks, to know what motion separates two measurements (Broyden).
        self.recent_u = deque(maxlen=refc.delay + refc.every + 1)
        self.e0 = None
        self.status, self.detail = "completed", stops.END
        self.every = max(1, self.n // 20)
        self.zero = np.zeros(robot.ndof)
        self.stale = True  # a device delivered since the task's s, e, L were assembled
        self.e = np.zeros(self.dim)  # the error of the last task (zero before the first)
        self.k, self.task, self.done = 0, None, False
        with np.errstate(all="ignore"):  # see run()
            self._guarded(self._advance)
        return self.task

    def step(self, u=None, cond=None, may_stop=None, check_cond=True) -> bool:
        """Command the robot with ``u`` at the awaiting tick, and run on to the next tick's task.

        Parameters
        ----------
        u : ndarray, shape (ndof,), optional
            The robot command; None: the scenario's law computes it from :attr:`task`.
        cond : float, optional
            cond(Ĵ) of the law that made ``u``, for the log and the ``singular`` stop; None with a
            ``u`` given: that of ``Ĵ = L W`` (or the estimated J), as the default law computes it.
        may_stop : bool, optional
            Whether the run may stop on convergence at this tick (default: the law's when it makes
            ``u``, True otherwise).
        check_cond : bool
            Whether cond(Ĵ) > ``run.max_cond`` ends the run (``singular``); False for a command that no
            law derived from Ĵ (a learned policy's): cond(Ĵ) is then only logged.

        Returns
        -------
        bool
            :attr:`done`: whether the run has ended.
        """
        if self.done:
            raise RuntimeError("the run has ended: reset() starts it over")
        with np.errstate(all="ignore"):  # see run()
            self._guarded(self._command, u, cond, may_stop, check_cond)
        return self.done

    def _guarded(self, fn, *args):
        try:
            fn(*args)
        except StopRun as exc:  # a component's own reason to end the run (a lost contact, a force limit)
            self.end(exc.status, stops.at(exc.detail, self.k * self.dt))
        except Exception as exc:  # noqa: BLE001 - any component (OpenCV, pybullet, a solve) may fail
            # It ends the run with a named status and one line, never a traceback.
            self.end("error", stops.at(describe(exc), self.k * self.dt))

    def end(self, status, detail):
        """End the run now with ``status`` and its ``detail`` (the log trimmed to the ticks run)."""
        self.status, self.detail, self.task, self.done = status, detail, None, True
        self.log.finish(status, detail)

    def _advance(self):
        """Run ticks from :attr:`k` until one has a task for the law (or the run ends)."""
        world, robot, dt, channels, est, recent_u = self.world, self.robot, self.dt, self.channels, self.est, \
            self.recent_u
        path = self.path
        while self.k < self.n:
            k = self.k
            t = k * dt
            # The phantom's pose once a tick for whoever needs it: the other devices, the guard.
            wTo = world.phantom_pose(t)
            if path is not None:  # new arrays: a measurement and a law keep the ones they were given
                r, r_dot = path.at(t)
                self.s_star_now, self.s_star_dot = self.s_star0.copy(), self.s_star_dot.copy()
                self.s_star_now[self.rows] += r
                self.s_star_dot[self.rows] = r_dot
            wTc, cTo = world.poses(self.ref.name, t, wTo)
            if self.guard is not None:
                self.guard.check(world, wTo)
            refc = self.refc
            for c in channels:
                arrived = c.tick(k, cTo if c is refc else None, world, wTo, self.s_star_now)
                self.stale |= arrived
                if arrived and est is not None and c.previous is not None and c.previous.lost is None \
                        and c.current.lost is None:
                    # The robot moved by the commands of ticks previous.k … current.k − 1.
                    lags = range(k - c.current.k + 1, k - c.previous.k + 1)
                    dr = sum((recent_u[-lag] for lag in lags if lag <= len(recent_u)), np.zeros(robot.ndof))
                    est.update(c.current.s - c.previous.s, dr * dt)
            whole = self.whole  # one device: its own tests, without a generator over the devices
            if refc.current is None if whole else any(c.current is None for c in channels):
                # a first image is still being processed
                robot.command(self.zero)
                recent_u.append(self.zero)
                for r in self.robots:
                    r.advance(dt)
                self.k += 1
                continue
            if whole:
                lost = refc if refc.current.lost is not None else None
            else:
                lost = next((c for c in channels if c.current.lost is not None), None)
            if lost is not None:
                where = f"{lost.name}: " if self.others else ""
                self.end("target_lost", stops.at(f"{where}{lost.current.lost}", lost.current.k * dt))
                return
            if self.stale and whole:  # one device: its measurement's own arrays, new for each image
                cur = refc.current
                self.s, self.e, self.L, self.valid = cur.s, cur.e, cur.L, cur.valid
                if path is not None:
                    self.s_star = cur.s_star
                self.stale = False
            if self.stale:  # new arrays, never refilled in place: a law may keep the ones it was given
                dim = self.dim
                s, e, L = np.empty(dim), np.empty(dim), np.empty((dim, 6))
                if path is not None:
                    self.s_star = np.empty(dim)
                valid = None
                for c in channels:
                    s[c.rows], e[c.rows], L[c.rows] = c.current.s, c.current.e, c.current.L
                    if path is not None:
                        self.s_star[c.rows] = c.current.s_star
                    if c.current.valid is not None:
                        if valid is None:
                            valid = np.ones(dim, bool)
                        valid[c.rows] = c.current.valid
                self.s, self.e, self.L, self.valid = s, e, L, valid
                self.stale = False
            # W follows the robots' configuration, every tick.
            if whole:
                W = world.W_hat(refc.name)
                blocks, age = ((refc.rows, W),), k - refc.current.k
            else:
                blocks = tuple((c.rows, world.W_hat(c.name)) for c in channels)
                W = blocks[self.ref_block][1]
                age = max(k - c.current.k for c in channels)
            joints = robot.joints()
            depth = refc.current.depth
            self.wTo, self.wTc, self.cTo = wTo, wTc, cTo
            self.task = TaskState(t, dt, self.e, self.L, self.L_star, W, age,
                                  None if est is None else est.current(self.L, W, depth), blocks, self.s,
                                  self.s_star, joints, self.valid, depth, self.s_star_dot)
            return
        self.end(self.status, self.detail)

    def _command(self, u, cond, may_stop, check_cond=True):
        """The awaiting tick's command, its checks and its log row; then on to the next task."""
        task, ctrl, spec, world, robot = self.task, self.ctrl, self.spec, self.world, self.robot
        t, e, wTc, wTo, valid = task.t, task.e, self.wTc, self.wTo, task.valid
        if u is None:
            u = ctrl.step(task)
            cond, may_stop = ctrl.cond, ctrl.may_stop
        else:
            u = np.asarray(u, dtype=float)
            if cond is None:
                cond = jacobian_cond(task)
            if may_stop is None:
                may_stop = True
        enorm = math.sqrt(e @ e)
        # Checked before the robot and the log see them: a non-finite (or overflowing) value
        # never reaches the outputs, nor hides behind a saturation.
        if not (math.isfinite(enorm) and math.isfinite(u @ u) and math.isfinite(wTc[:3, 3] @ wTc[:3, 3])):
            self.end("diverged", stops.non_finite(t))
            return
        robot.command(u)
        u = robot.u_cmd  # after saturation: what the robot was really asked
        self.recent_u.append(u)
        log = self.log
        row = log.n
        views = [(c.name, inverse(world.device_pose(c.name)) @ wTo) for c in self.others]
        joints = task.joints
        log.record(t=t, s=task.s, e=e, enorm=enorm, v=task.W @ u, u=u, wTc=wTc, cTo=self.cTo, cond=cond,
                   robots_wTe=(robot.wTe,) if self.single_robot else [r.wTe for r in self.robots], views=views,
                   q=None if joints is None else joints.q, valid=valid,
                   s_star=None if self.path is None else task.s_star)
        for c in self.channels:
            c.log_values(c.current.frame, c.features, c.columns[row])
        if self.e0 is None:
            self.e0 = max(enorm, spec.divergence_floor)
        self.enorm = enorm
        if cond > spec.max_cond and check_cond:
            self.end("singular", stops.singular(cond, spec.max_cond, t))
            return
        # Rows not measured read e = 0: a small ‖e‖ says nothing of them.
        if enorm < spec.stop_error and may_stop and valid is None and t >= self.path_end:
            self.end("converged", stops.converged(enorm, spec.stop_error, t))
            return
        if enorm > spec.divergence_factor * self.e0:
            self.end("diverged", stops.grew(enorm, spec.divergence_factor, self.e0, t))
            return
        for r in self.robots:
            r.advance(self.dt)
        if self.progress is not None and self.k % self.every == 0:
            self.progress(self.k / self.n)
        self.k += 1
        self._advance()


def jacobian_cond(task) -> float:
    """cond(Ĵ) of ``Ĵ = L W`` (each device's rows by its own W), or of the estimated J, as the default law
    (:meth:`~medvs.controller.base.Controller.apply_inverse`) defines it: the first singular value over the
    smallest of the first min(m, n, 6); inf for a Ĵ without a finite SVD.

    Examples
    --------
    >>> from medvs.controller.base import TaskState
    >>> jacobian_cond(TaskState(0.0, 0.01, np.zeros(2), np.diag([2.0, 1.0, 0, 0, 0, 0])[:2], None, np.eye(6)))
    2.0
    """
    from scipy.linalg import lapack

    J = _DEFAULT_LAW.jacobian(task)
    sv, info = lapack.dgesdd(J, compute_uv=0)[1::2]  # the singular values alone: the command is given
    svl = sv.tolist()
    if info != 0 or not svl or not all(math.isfinite(x) for x in svl):
        return math.inf
    low = svl[min(len(svl), 6) - 1]
    return svl[0] / low if low > 0 else math.inf


#: the default law (L̂ = L, pseudo-inverse), whose Ĵ and cond(Ĵ) a command from outside is judged by
_DEFAULT_LAW = Controller(TaskLawParams())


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
    loop = Loop(sim, progress)
    loop.reset()
    # Overflow and invalid operations are caught by the finiteness checks and named in the
    # status; numpy's warnings would only print noise on the terminal. Set once for the run,
    # not at each tick as Loop.step does.
    with np.errstate(all="ignore"):
        while not loop.done:
            loop._guarded(loop._command, None, None, None)
    return loop.log
