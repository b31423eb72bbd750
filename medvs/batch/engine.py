"""N runs of one ideal-endoscope scenario, differing by their seed, advanced together.

The one-by-one loop (:mod:`medvs.sim.loop`) spends its time in Python bookkeeping around
small arrays; here every quantity of a tick carries a leading run axis (N, ...), and each
run stops on its own criterion at its own tick, its values then frozen. What the engine
covers is what :func:`batch_support` accepts; everything it computes mirrors, operation for
operation, the endoscope's ideal acquisition through its clock (rate, latency), the phantom's
motion, the features (:mod:`.features`: points, lines, patch moments, θu, translation), the P, PI and
repetitive laws' pseudo-inverse, and the ideal robot's saturation,
kinematic error, velocity loop and exponential integration; each run's log is kept as (N, T)
arrays whose metrics :func:`medvs.metrics.summary.run_metrics` computes, the one-by-one
engine's own implementation. Each run thus equals ``medvs.load(...).run().metrics`` with its
seed (tests/test_batch.py, to 1e-9), every metric and its status line.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import inverse
from ..robot.ideal import IdealRobot
from ..metrics.summary import run_metrics, steady_start
from ..sim import stops
from ..sim.build import build, component_rng, stream_name
from ..sim.guard import collision, inside
from ..sim.world import WORLD
from .features import BatchFeatures, features_reason, point_interactions

__all__ = ["BatchResult", "batch_support", "run_batch", "exp_twists", "saturate", "point_interactions"]

#: Runs advanced together at most; fewer for long runs, whose logs of a chunk stay under :data:`LOG_BYTES`.
CHUNK = 1000
#: Bytes of a chunk's logs (per run and tick: cTo, position, u, W u, ‖e‖, cond(Ĵ), the pre-drawn noise).
LOG_BYTES = 64e6


@dataclass
class BatchResult:
    """The outcome of each run of a batch, in the order of its seeds.

    Attributes
    ----------
    seeds : ndarray of int, shape (N,)
    status : ndarray of str, shape (N,)
        converged, completed, diverged, target_lost, singular or collision.
    status_detail : ndarray of str, shape (N,)
        The loop's line for it (:mod:`medvs.sim.stops`).
    iterations : ndarray of int, shape (N,)
        Logged control ticks (the one-by-one metrics' ``iterations``).
    stop_tick : ndarray of int, shape (N,)
        The control tick at which the run stopped (the number of ticks for a completed run).
    values : dict of str to ndarray, shape (N,)
        :func:`medvs.metrics.summary.run_metrics` of every run, NaN where a metric has no value (all of
        them but ``simulated_time_s`` for a run that logged no tick).
    steady_after : float
        The tracking window's start (s).
    controller_info : dict
        The law's facts (the same for every run).
    wall_time_s : float
        The batch's time over its runs (s a run).
    """

    seeds: np.ndarray
    status: np.ndarray
    status_detail: np.ndarray
    iterations: np.ndarray
    stop_tick: np.ndarray
    values: dict
    steady_after: float
    controller_info: dict
    wall_time_s: float = 0.0

    def metrics(self, i: int) -> dict:
        """Run ``i``'s metrics, as ``medvs.load(...).run().metrics`` gives them with its seed.

        Examples
        --------
        >>> import medvs
        >>> r = run_batch(medvs.load("scenarios/ibvs_4points.yaml", set={"run.duration": 0.1}), [3])
        >>> m = r.metrics(0); m["status"], m["iterations"], m["status_detail"]
        ('completed', 4, 'reached the end of the duration')
        """
        from ..metrics.summary import SUMMARY_KEYS, TRACKING_KEYS, metrics_row
        from ..version import __version__

        row = metrics_row(self.values, i, self.steady_after)
        k = int(self.iterations[i])
        out = {"status": str(self.status[i]), "status_detail": str(self.status_detail[i]), "iterations": k,
               "simulated_time_s": row["simulated_time_s"] if k else 0.0}
        if k:
            out.update((key, row[key]) for key in SUMMARY_KEYS)
            out["controller_info"] = dict(self.controller_info)
            out.update((key, row[key]) for key in TRACKING_KEYS)
        out.update(seed=int(self.seeds[i]), wall_time_s=round(self.wall_time_s, 3), medvs_version=__version__)
        return out

    def columns(self) -> dict:
        """Every run's scalar metrics as columns (N,): status, status_detail, iterations and the numbers of
        :attr:`values`, NaN where :meth:`metrics` has None or no key."""
        cols = {"status": self.status, "status_detail": self.status_detail, "iterations": self.iterations}
        cols.update((k, v) for k, v in self.values.items() if k != "steady_window_end")
        return cols

    @classmethod
    def concat(cls, parts):
        """One result of consecutive chunks' results."""
        first = parts[0]
        arrays = {f: np.concatenate([getattr(p, f) for p in parts])
                  for f in ("seeds", "status", "status_detail", "iterations", "stop_tick")}
        values = {k: np.concatenate([p.values[k] for p in parts]) for k in first.values}
        return cls(**arrays, values=values, steady_after=first.steady_after, controller_info=first.controller_info,
                   wall_time_s=float(np.mean([p.wall_time_s for p in parts])))


#: the laws the engine runs, by their registered type
LAWS = ("p", "pi", "repetitive")


def _model_reason(scn):
    """The first thing of the validated scenario ``scn`` the engine does not cover, or None."""
    if len(scn.devices) > 1 or len(scn.robots) > 1:
        return "several devices or robots (the engine runs one device on one robot)"
    d = next(iter(scn.devices.values())) if scn.devices else scn.device
    r = next(iter(scn.robots.values())) if scn.robots else scn.robot
    c = scn.controller
    if d.type != "endoscope" or d.mode != "ideal":
        mode = getattr(d, "mode", None)
        return f"device {d.type}{f' ({mode})' if mode else ''}: only the endoscope's ideal features"
    if any(d.distortion) or (d.believed.distortion is not None and any(d.believed.distortion)):
        return "lens distortion (undistortion is per point, Newton's steps)"
    if d.laser is not None:
        return "a laser pointer (ray casting per run)"
    if features_reason(scn.features) is not None:
        return features_reason(scn.features)
    if c.type not in LAWS:
        return (f"the {c.type} law: only P, PI and repetitive (the others keep histories of predictions "
                "or plans)")
    if c.type == "repetitive" and (c.period is None or c.depth_correction):
        return ("the repetitive law with " + ("an online period estimate" if c.period is None else
                                              "the depth correction") + ": only a known period, uncorrected")
    law = next((why for why, has in (("an adaptive gain", getattr(c, "adaptive", None) is not None),
                                      ("the target-velocity feedforward", c.feedforward),
                                      ("a secondary task", c.secondary is not None),
                                      (f"the {c.inversion} inversion (only the pseudo-inverse)", c.inversion != "pinv"))
                if has), None)
    if law is not None:
        return f"{law} in the {c.type} law"
    if scn.desired.trajectory is not None or scn.desired.source != "pose":
        return "a desired trajectory or taught features (only a fixed desired pose)"
    if scn.jacobian.source != "model" or scn.jacobian.broyden:
        return "an estimated Jacobian"
    for m in scn.motion:
        if any(v for k, v in m.model_dump().items() if k.endswith("variability")):
            return f"motion {m.type} with cycle-to-cycle variability (drawn from each run's seed)"
    if r is not None and r.type != "ideal":
        return f"robot {r.type}: only the ideal 6-DOF carrier"
    return None


def _layout_reason(scn, file="<scenario>"):
    """What the validated scenario's layout (who carries what) has that the engine does not cover, or None:
    read without building the simulation."""
    from ..scenario.layout import layout

    lay = layout(scn, file)
    (name,) = lay.devices
    if lay.placements[name].on != lay.robot:
        return "a device not on the commanded robot (eye-to-hand: W changes with the robot's pose)"
    if lay.phantom_at.on != WORLD:
        return "a phantom carried by a robot"
    return None


def batch_support(scn):
    """Whether :func:`run_batch` covers scenario ``scn``: None, or the reason it does not (to fall back on the
    one-by-one engine).

    Parameters
    ----------
    scn : Scenario or validated scenario model
        What :func:`medvs.load` returns, or its ``.model``.

    Returns
    -------
    None or str

    Examples
    --------
    >>> import medvs
    >>> batch_support(medvs.load("scenarios/ibvs_4points.yaml")) is None
    True
    >>> batch_support(medvs.load("scenarios/ibvs_4points.yaml", set={"device.mode": "image"}))
    "device endoscope (image): only the endoscope's ideal features"
    """
    model = getattr(scn, "model", scn)
    return _model_reason(model) or _layout_reason(model, getattr(scn, "file", "<scenario>"))


def _build(scn):
    return scn.build() if hasattr(scn, "build") else build(scn)


def exp_twists(u, dt):
    """SE(3) exponentials of N twists held ``dt`` seconds, shape (N, 6) → (N, 4, 4): :func:`medvs.geometry.exp_twist`
    with a run axis, in the same operations.

    Examples
    --------
    >>> from medvs.geometry import exp_twist
    >>> u = np.array([[0.1, -0.2, 0.05, 0.3, -0.1, 0.7], [0.1, 0, 0, 0, 0, 0]])
    >>> bool(np.allclose(exp_twists(u, 0.1)[0], exp_twist(u[0], 0.1), rtol=0, atol=1e-15))
    True
    """
    vx, vy, vz, wx, wy, wz = (u * dt).T
    theta2 = wx * wx + wy * wy + wz * wz
    small = theta2 < 1e-16
    with np.errstate(divide="ignore", invalid="ignore"):
        theta = np.sqrt(theta2)
        st = np.sin(theta)
        a = np.where(small, 1.0, st / theta)
        b = np.where(small, 0.5, (1.0 - np.cos(theta)) / theta2)
        c = np.where(small, 1.0 / 6.0, (theta - st) / (theta2 * theta))
    xx, yy, zz, xy, xz, yz = wx * wx, wy * wy, wz * wz, wx * wy, wx * wz, wy * wz
    k00, k11, k22 = -(yy + zz), -(xx + zz), -(xx + yy)
    T = np.zeros((len(u), 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 2] = 1 + b * k00, -a * wz + b * xy, a * wy + b * xz
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2] = a * wz + b * xy, 1 + b * k11, -a * wx + b * yz
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2] = -a * wy + b * xz, a * wx + b * yz, 1 + b * k22
    j00, j01, j02 = 1 + c * k00, -b * wz + c * xy, b * wy + c * xz
    j10, j11, j12 = b * wz + c * xy, 1 + c * k11, -b * wx + c * yz
    j20, j21, j22 = -b * wy + c * xz, b * wx + c * yz, 1 + c * k22
    T[:, 0, 3] = j00 * vx + j01 * vy + j02 * vz
    T[:, 1, 3] = j10 * vx + j11 * vy + j12 * vz
    T[:, 2, 3] = j20 * vx + j21 * vy + j22 * vz
    T[:, 3, 3] = 1.0
    return T


def saturate(u, limits):
    """:func:`medvs.robot.dynamics.saturate` of N commands (N, 6): each scaled as a whole so that every
    ``(limit, columns)`` bound on the norm of its columns holds, in the same operations.

    Examples
    --------
    >>> saturate(np.array([[0.3, 0.4, 0, 0, 0, 0.1], [0.01, 0, 0, 0, 0, 0]]), [(0.25, slice(0, 3))]).tolist()
    [[0.15, 0.2, 0.0, 0.0, 0.0, 0.05], [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]]
    """
    k = np.ones(len(u))
    for limit, cols in limits:
        a, b, c = u[:, cols].T
        n = np.sqrt(a * a + b * b + c * c)
        k = np.where(n * k > limit, limit / n, k)
    return u * k[:, None]


#: Largest cond(Ĵ) for which the normal equations give Ĵ⁺c and the eigenvalues of ĴᵀĴ give cond(Ĵ): their
#: relative errors, ≈ cond² × 1e-16 ≤ 1e-10, stay well inside the 1e-9 the engine answers for; above it the SVD
#: decides.
FAST_COND = 1e3


def _svd_step(J, c, rank_tol):
    """``(Ĵ⁺ c, cond(Ĵ))`` of N Jacobians (N, m, 6) and demands (N, m), as Controller.apply_inverse computes them."""
    ok = np.isfinite(J).all(axis=(1, 2))
    U, sv, Vt = np.linalg.svd(np.where(ok[:, None, None], J, 0.0), full_matrices=False)
    ok &= np.isfinite(sv).all(axis=1)
    keep = sv > rank_tol * sv[:, :1]  # the rank's singular values; the others' directions are dropped
    q = np.divide(np.einsum("nij,ni->nj", U, c), sv, out=np.zeros_like(sv), where=keep)
    x = np.einsum("nji,nj->ni", Vt, q)
    low = sv[:, min(sv.shape[1], 6) - 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(low > 0, sv[:, 0] / low, np.inf)
    x[~ok] = 0.0
    cond[~ok] = np.inf
    return x, cond


def _pinv_step(J, c, rank_tol, max_cond):
    """``(Ĵ⁺ c, cond(Ĵ))`` of N Jacobians (N, m, 6) and demands (N, m), as Controller.apply_inverse computes them.

    A batched SVD costs twice the eigenvalues of the 6×6 ``ĴᵀĴ`` and ten times its normal equations
    ``(ĴᵀĴ) x = Ĵᵀc``. Where ``cond(Ĵ) = √(λ_max / λ_min)`` of those eigenvalues is at most
    ``FAST_COND`` and under ``max_cond`` (by a margin of 1e-9 that their error cannot cross), Ĵ has full
    column rank, the run is not singular, and the normal equations' solution is the pseudo-inverse's;
    every other run gets :func:`_svd_step`'s.
    """
    N, m, q = J.shape
    if m < q:
        return _svd_step(J, c, rank_tol)
    Jt = np.swapaxes(J, 1, 2)
    A = Jt @ J
    with np.errstate(all="ignore"):
        ok = np.isfinite(A).all(axis=(1, 2))
        lam = np.linalg.eigvalsh(A if ok.all() else np.where(ok[:, None, None], A, np.eye(q)))  # ascending
        cond = np.sqrt(lam[:, -1] / lam[:, 0])
        fast = ok & (lam[:, 0] > 0) & (cond <= min(FAST_COND, max_cond * (1 - 1e-9)))
    b = Jt @ c[..., None]
    if fast.all():
        return np.linalg.solve(A, b)[..., 0], cond
    x = np.empty((N, q))
    x[fast] = np.linalg.solve(A[fast], b[fast])[..., 0]
    slow = ~fast
    x[slow], cond[slow] = _svd_step(J[slow], c[slow], rank_tol)
    return x, cond


def _repetitive_demand(ctrl, e, e_hist, r_hist, at, k, k0):
    """:meth:`medvs.controller.repetitive.Repetitive.demand` with a known period and no depth correction, for
    the runs ``at`` at tick ``k``: ``c = λ (e + r)``, ``r[k] = q Σ_j w_j (r[k − N − j] + k_r e[k − N + m − j])``
    over the Q filter's taps, from the runs' logged ``e`` and ``r`` (N, ticks, m) since tick ``k0`` (zero before,
    as the law's History reads)."""
    p, N, m = ctrl.params, ctrl.N, ctrl.m
    a = p.q_lowpass
    e_hist[at, k] = e
    r = np.zeros_like(e)
    for j, w in ((-1, a), (0, 1.0 - 2 * a), (1, a)) if a > 0 else ((0, 1.0),):
        i_r, i_e = k - N - j, k - N + m - j
        r += w * ((r_hist[at, i_r] if i_r >= k0 else 0.0) + p.kr * (e_hist[at, i_e] if i_e >= k0 else 0.0))
    r *= p.q
    r_hist[at, k] = r
    return p.lambda_ * (e + r)


class _Plan:
    """What the runs share, read once from a simulation built as the scenario says."""

    def __init__(self, sim):
        (d,) = sim.devices.values()
        self.stream = None  # the device's noise stream name: run_batch sets it from the scenario's layout
        self.sigma = d.modality.params.pixel_noise
        self.features = BatchFeatures(d)
        self.s_star, self.L_star = sim.s_star, sim.L_star
        world = sim.world
        # None for an identity (a camera at the effector, its W): the product by it is x itself, skipped.
        self.eTc, self.W = (None if np.array_equal(T, np.eye(len(T))) else T
                            for T in (world.devices[d.name].T, world.W_hat(d.name)))
        self.wTo = world.phantom_pose(0.0)
        self.n = int(np.floor(sim.scenario.run.duration / sim.dt + 1e-9)) + 1
        # The phantom's pose at each tick, the same for every run (a motion drawn from the seed is refused).
        self.wTos = [world.phantom_pose(k * sim.dt) for k in range(self.n)] if world.motions else None
        self.every, self.delay = d.clock.every, d.clock.delay
        self.still_at_origin = world.still_at_origin
        self.wTe0 = sim.robot.wTe.copy()
        robot = sim.robot
        lin, ang = robot.velocity_limits()
        self.limits = [(lim, sl) for lim, sl in ((lin, slice(0, 3)), (ang, slice(3, 6))) if lim is not None]
        self.E, self.abcd = robot.actuation, robot.dynamics.abcd
        self.device, self.look_axis = d.name, d.modality.look_axis
        self.cdTo, self.steady_after = sim.scenario.desired.cMo.T(), steady_start(sim.scenario)
        delay, dynamics = sim.believed()  # the law reset as the loop resets it, for its facts
        sim.controller.reset(sim.dt, delay, sim.stack.dim, sim.robot.ndof, dynamics)
        if sim.controller.params.type == "repetitive":
            sim.controller.settle()  # its phase lead, from its period: the same for every run
        self.controller_info = sim.controller.info()
        self.dt, self.spec, self.ctrl = sim.dt, sim.scenario.run, sim.controller
        self.guard = sim.guard if sim.guard is not None and sim.guard.devices else None
        self.boxes = np.array([np.array(sol.box).T for sol in self.guard.closed]) if self.guard else None


def _stream_name(scn, sim):
    from ..scenario.layout import layout

    (d,) = sim.devices.values()
    return stream_name(layout(scn, "<scenario>"), d.name, "device")


def run_batch(scn, seeds) -> BatchResult:
    """Run scenario ``scn`` once per seed, all runs together.

    Parameters
    ----------
    scn : Scenario or validated scenario model
        A scenario :func:`batch_support` accepts (its own ``seed`` is replaced by each of ``seeds``).
    seeds : sequence of int, length N

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        The scenario is one the engine does not cover (the reason of :func:`batch_support`).

    Examples
    --------
    >>> import medvs
    >>> r = run_batch(medvs.load("scenarios/ibvs_4points.yaml", set={"run.duration": 0.1}), [0, 1])
    >>> r.status.tolist(), r.iterations.tolist()
    (['completed', 'completed'], [4, 4])
    """
    reason = batch_support(scn)
    if reason is not None:
        raise ValueError(f"the batched engine does not cover this scenario: {reason}")
    sim = _build(scn)
    if not isinstance(sim.robot, IdealRobot):  # the scenario layer's default robot, should it ever change
        raise ValueError("the batched engine does not cover this scenario: a robot other than the ideal carrier")
    plan = _Plan(sim)
    plan.stream = _stream_name(getattr(scn, "model", scn), sim)
    seeds = np.asarray(seeds, dtype=int)
    repetitive = plan.ctrl.params.type == "repetitive"  # it keeps e and r of every tick too
    # A run's bytes a tick: cTo, position, u, W u, ‖e‖ and cond(Ĵ); the camera centre under a clock; the noise
    # (u, v) pairs three times at the peak (each seed's draws, their stack, its re-indexing by tick).
    clocked = plan.every > 1 or plan.delay > 0
    row_bytes = (128 + 24 + 2 * 48 + 16 + 24 * clocked + 3 * 16 * plan.features.noise_pairs
                 + 16 * len(plan.s_star) * repetitive)
    chunk = int(max(1, min(CHUNK, LOG_BYTES // (plan.n * row_bytes))))
    return BatchResult.concat([_run_chunk(plan, seeds[i:i + chunk]) for i in range(0, max(len(seeds), 1), chunk)])


def _run_chunk(plan, seeds) -> BatchResult:
    import time

    t_start = time.perf_counter()
    N, M, n, dt, spec = len(seeds), plan.features.noise_pairs, plan.n, plan.dt, plan.spec
    # Each run's pixel noise, drawn as the one-by-one endoscope draws it: one (M, 2) block a tick, in order
    # (the point markers', then the patch contours' a moment feature reads: BatchFeatures.noise_pairs).
    # Tick k uses the measurement acquired at tick acq[k] (the device's clock: every, delay), from tick k0 on.
    every, k0 = plan.every, plan.delay
    acq = np.maximum(np.arange(n) - k0, 0) // every * every
    noise = None
    if plan.sigma > 0:
        noise = np.stack([component_rng(int(s), plan.stream).normal(0.0, plan.sigma, ((n - 1) // every + 1, M, 2))
                          for s in seeds], axis=1)  # (acquisitions, runs, M, 2): an acquisition's block contiguous
        if every > 1 or k0 > 0:
            noise = noise[acq // every]  # by the tick that uses it
    wTe = np.repeat(plan.wTe0[None], N, axis=0)
    status = np.full(N, "completed", dtype=object)
    detail = np.full(N, stops.END, dtype=object)
    stop = np.full(N, n)
    iters = np.zeros(N, dtype=int)
    e0 = np.full(N, np.nan)
    # The logs (row k: tick k): what the metrics read of each run's rows, as the one-by-one Log holds them.
    log_e, log_cond = np.zeros((N, n)), np.zeros((N, n))
    log_u, log_v, log_pos = np.zeros((N, n, 6)), np.zeros((N, n, 6)), np.zeros((N, n, 3))
    log_cTo, axis0 = np.zeros((N, n, 4, 4)), np.zeros((N, 3))
    log_p = np.zeros((N, n, 3)) if every > 1 or k0 > 0 else None  # the camera centres acquisitions see
    active = np.arange(N)
    x_dyn = None if plan.abcd is None else np.zeros((N, len(plan.abcd[0]), 6))
    lam, rank_tol = plan.ctrl.params.lambda_, plan.ctrl.rank_tol
    law, ki = plan.ctrl.params.type, getattr(plan.ctrl.params, "ki", 0.0)
    # The PI law's last demand and error; the repetitive law's e and r of every tick (rows written before read).
    c_pi, e_pi = (np.zeros((N, len(plan.s_star))) for _ in range(2)) if law == "pi" else (None, None)
    e_rep, r_rep = (np.zeros((N, n, len(plan.s_star))) for _ in range(2)) if law == "repetitive" else (None, None)
    mode = plan.ctrl.params.interaction

    def end(runs, why, k, details):
        status[runs], stop[runs] = why, k
        detail[runs] = details

    def drop(hit, why, k, *arrays, details):
        """End the runs ``hit`` (a mask over the active ones) with ``why`` and their ``details`` (one string, or
        one a run of ``hit``): the active runs left and their arrays."""
        if not hit.any():
            return (active, *arrays)
        end(active[hit], why, k, details)
        return (active[~hit], *(a[~hit] for a in arrays))

    with np.errstate(all="ignore"):
        for k in range(n):
            if not len(active):
                break
            t = k * dt
            wTo = plan.wTo if plan.wTos is None else plan.wTos[k]
            all_on = len(active) == N  # all runs going: slices, not fancy-indexed copies
            at = slice(None) if all_on else active
            # All runs going: the arrays themselves, not fancy-indexed copies (wTe is rebound, never written, then).
            wTc = wTe if all_on else wTe[active]
            if plan.eTc is not None:
                wTc = wTc @ plan.eTc
            cTo = inverse(wTc) if plan.still_at_origin else inverse(wTc) @ wTo
            p = (wTc[:, :3, 3] - wTo[:3, 3]) @ wTo[:3, :3]  # the camera centre in the phantom frame
            if plan.guard is not None:
                # The guard's own test, for the runs whose camera is in a closed mesh's bounding box.
                near = np.flatnonzero(((p[:, None] >= plan.boxes[:, 0]) & (p[:, None] <= plan.boxes[:, 1]))
                                      .all(axis=2).any(axis=1))
                solids = {i: inside(plan.guard.closed, p[i]) for i in near}
                hit = np.zeros(len(active), bool)
                hit[near] = [solids[i] is not None for i in near]
                details = [stops.at(collision(plan.device, solids[i]).detail, t) for i in np.flatnonzero(hit)]
                active, wTc, cTo, p = drop(hit, "collision", k, wTc, cTo, p, details=details)
                if not len(active):
                    break
                at = slice(None) if len(active) == N else active
            # Logged now for every run left: the rows of a run that stops before its command are never read.
            log_cTo[at, k], log_pos[at, k] = cTo, wTc[:, :3, 3]
            if log_p is not None:
                log_p[at, k] = p
            if k < k0:
                continue  # no measurement delivered yet: the robot is commanded 0, and at rest it stays
            if k == k0:
                axis0[at] = wTc[:, :3, plan.look_axis]
            t_seen = acq[k] * dt  # when the delivered measurement was acquired
            if acq[k] != k:  # the features of that image: the poses then
                cTo, p = log_cTo[at, acq[k]], log_p[at, acq[k]]
            s, L, lost, why = plan.features.measure(cTo, p, None if noise is None else noise[k] if len(active) == N
                                                    else noise[k, active])
            details = [stops.at(why(i), t_seen) for i in np.flatnonzero(lost)]
            active, wTc, s, L = drop(lost, "target_lost", k, wTc, s, L, details=details)
            if not len(active):
                break
            e = plan.features.error(s, plan.s_star)
            Lh = L if mode == "current" else plan.L_star if mode == "desired" else 0.5 * (L + plan.L_star)
            J = np.broadcast_to(Lh if plan.W is None else Lh @ plan.W, L.shape)  # L* is one (2P, 6) for all runs
            if law == "pi":  # ProportionalIntegral.demand_from, a state a run
                c = lam * e if k == k0 else c_pi[active] + lam * (e - e_pi[active]) + ki * dt * e_pi[active]
                c_pi[active], e_pi[active] = c, e
            elif law == "repetitive":
                c = _repetitive_demand(plan.ctrl, e, e_rep, r_rep, at, k, k0)
            else:
                c = lam * e
            x, cond = _pinv_step(J, c, rank_tol, spec.max_cond)
            u = -x
            enorm = np.sqrt(np.einsum("ni,ni->n", e, e))
            pos = wTc[:, :3, 3]
            bad = ~(np.isfinite(enorm) & np.isfinite(np.einsum("ni,ni->n", u, u))
                    & np.isfinite(np.einsum("ni,ni->n", pos, pos)))
            active, u, enorm, cond = drop(bad, "diverged", k, u, enorm, cond, details=stops.non_finite(t))
            if plan.limits:
                u = saturate(u, plan.limits)  # what the robot is asked, and logged
            at = slice(None) if len(active) == N else active
            iters[at] += 1
            log_e[at, k], log_cond[at, k], log_u[at, k] = enorm, cond, u
            log_v[at, k] = u if plan.W is None else u @ plan.W.T
            first = np.isnan(e0[active])
            e0[active[first]] = np.maximum(enorm[first], spec.divergence_floor)
            checks = ((cond > spec.max_cond, "singular", lambda i: stops.singular(cond[i], spec.max_cond, t)),
                      (enorm < spec.stop_error, "converged", lambda i: stops.converged(enorm[i], spec.stop_error, t)),
                      (enorm > spec.divergence_factor * e0[active], "diverged",
                       lambda i: stops.grew(enorm[i], spec.divergence_factor, e0[active[i]], t)))
            done = np.zeros(len(active), bool)
            for hit, why, say in checks:
                hit = hit & ~done
                if hit.any():
                    end(active[hit], why, k, [say(i) for i in np.flatnonzero(hit)])
                done |= hit
            active, u = active[~done], u[~done]
            if plan.E is not None:
                u = u @ plan.E.T
            if plan.abcd is not None:  # the velocity loop's state, one column an axis, as VelocityDynamics.step
                A, B, C, D = plan.abcd
                x_dyn[active] = A @ x_dyn[active] + B * u[:, None, :]
                u = (C @ x_dyn[active])[:, 0] + D[0, 0] * u
            if len(active) == N:
                wTe = wTe @ exp_twists(u, dt)
            else:
                wTe[active] = wTe[active] @ exp_twists(u, dt)
        some = iters > 0
        # The logged ticks; a latency as long as the run logs none (then one row stands in, its values all dropped).
        k1 = min(k0, n - 1)
        rows = slice(k1, None)
        values = run_metrics(np.arange(k1, n)[None] * dt, np.maximum(iters, 1), log_e[:, rows], log_pos[:, rows],
                             axis0, log_v[:, rows], log_u[:, rows], log_cond[:, rows], log_cTo[:, rows],
                             status == "converged", plan.cdTo, plan.steady_after)
    for key, v in values.items():
        v[~some] = 0.0 if key == "simulated_time_s" else np.nan
    return BatchResult(np.asarray(seeds), status, detail, iters, stop, values, plan.steady_after,
                       plan.controller_info, (time.perf_counter() - t_start) / max(N, 1))
