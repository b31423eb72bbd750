"""N runs of one ideal point-feature IBVS scenario, differing by their seed, advanced together.

The one-by-one loop (:mod:`medvs.sim.loop`) spends its time in Python bookkeeping around
small arrays; here every quantity of a tick carries a leading run axis (N, ...), and each
run stops on its own criterion at its own tick, its values then frozen. What the engine
covers is what :func:`batch_support` accepts; everything it computes mirrors, operation for
operation, the endoscope's ideal acquisition, the point feature, the P law's pseudo-inverse
and the ideal robot's exponential integration, so that each run equals ``medvs.load(...).run()``
with its seed (tests/test_batch.py, to 1e-9).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import inverse
from ..robot.ideal import IdealRobot
from ..sim.build import _stream, build, component_rng
from ..sim.guard import _inside
from ..sim.world import WORLD
from .features import BatchFeatures, features_reason, point_interactions

__all__ = ["BatchResult", "batch_support", "run_batch", "exp_twists", "point_interactions"]

#: Runs advanced together: the pre-drawn pixel noise of a chunk is runs × ticks × markers × 16 B.
CHUNK = 1000


@dataclass
class BatchResult:
    """The outcome of each run of a batch, in the order of its seeds.

    Attributes
    ----------
    seeds : ndarray of int, shape (N,)
    status : ndarray of str, shape (N,)
        converged, completed, diverged, target_lost, singular or collision.
    iterations : ndarray of int, shape (N,)
        Logged control ticks (the one-by-one metrics' ``iterations``).
    stop_tick : ndarray of int, shape (N,)
        The control tick at which the run stopped (the number of ticks for a completed run).
    final_feature_error : ndarray, shape (N,)
        ‖e‖ of the last logged tick; NaN for a run that logged none.
    convergence_time_s : ndarray, shape (N,)
        Time of the converged tick (s); NaN unless converged.
    simulated_time_s : ndarray, shape (N,)
        Time of the last logged tick (s), 0 for a run that logged none.
    """

    seeds: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    stop_tick: np.ndarray
    final_feature_error: np.ndarray
    convergence_time_s: np.ndarray
    simulated_time_s: np.ndarray

    def metrics(self, i: int) -> dict:
        """Run ``i``'s values under the one-by-one metrics' names (None where they give None).

        Examples
        --------
        >>> import medvs
        >>> r = run_batch(medvs.load("scenarios/ibvs_4points.yaml", set={"run.duration": 0.1}), [3])
        >>> m = r.metrics(0); m["status"], m["iterations"]
        ('completed', 4)
        """
        conv = self.convergence_time_s[i]
        out = {"status": str(self.status[i]), "iterations": int(self.iterations[i]),
               "simulated_time_s": float(self.simulated_time_s[i])}
        if self.iterations[i]:
            out["final_feature_error"] = float(self.final_feature_error[i])
            out["convergence_time_s"] = None if np.isnan(conv) else float(conv)
        return out

    @classmethod
    def concat(cls, parts):
        """One result of consecutive chunks' results."""
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__))


def _model_reason(scn):
    """The first thing of the validated scenario ``scn`` the engine does not cover, or None."""
    if scn.devices or scn.robots or scn.controllers:
        return "named devices, robots or laws (the engine runs one device on one robot under one law)"
    d, c, r = scn.device, scn.controller, scn.robot
    if d.type != "endoscope" or d.mode != "ideal":
        return f"device {d.type} ({getattr(d, 'mode', '')}): only the endoscope's ideal features"
    if any(d.distortion) or (d.believed.distortion is not None and any(d.believed.distortion)):
        return "lens distortion (undistortion is per point, Newton's steps)"
    if d.laser is not None:
        return "a laser pointer (ray casting per run)"
    if features_reason(scn.features) is not None:
        return features_reason(scn.features)
    if c.type != "p" or c.adaptive is not None or c.feedforward or c.secondary is not None or c.inversion != "pinv":
        return ("a law other than P with a constant gain and a pseudo-inverse (no adaptive gain, feedforward, "
                "secondary task; PI, repetitive and predictors keep a history)")
    if scn.desired.trajectory is not None or scn.desired.source != "pose":
        return "a desired trajectory or taught features (only a fixed desired pose)"
    if scn.jacobian.source != "model" or scn.jacobian.broyden:
        return "an estimated Jacobian"
    if scn.motion:
        return "physiological motion (only a still phantom)"
    if r is not None and (r.type != "ideal" or r.max_linear_velocity is not None
                          or r.max_angular_velocity is not None or r.dynamics.type != "none"
                          or r.kinematic_error.scale != 0.0 or any(r.kinematic_error.rotation)):
        return "a robot other than the free ideal one (no saturation, velocity dynamics or kinematic error)"
    return None


def _sim_reason(sim):
    """What the built simulation has that the engine does not cover, or None."""
    (d,) = sim.devices.values()
    if not isinstance(sim.robot, IdealRobot):
        return "a robot other than the free ideal one"
    if sim.world.devices[d.name].on == WORLD:
        return "a device fixed in the world (eye-to-hand: W changes with the robot's pose)"
    if d.clock.every != 1 or d.clock.delay != 0:
        return "a device slower than the control rate, or a latency"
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
    reason = _model_reason(getattr(scn, "model", scn))
    return reason if reason is not None else _sim_reason(_build(scn))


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


#: Largest cond(Ĵ) bound for which the normal equations give Ĵ⁺c: their relative error, ≈ cond² × 1e-16 ≤ 1e-10,
#: stays well inside the 1e-9 the engine answers for; above it the SVD decides.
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


def _cholesky_inverse(A):
    """The inverse ``M = C⁻¹`` of the Cholesky factors ``A = C Cᵀ`` of N symmetric (N, n, n), shape (N, n, n):
    column by column over all runs at once (LAPACK's per-matrix calls cost ten times more for 6×6); NaN or
    inf entries where A is not positive definite."""
    n = A.shape[1]
    C = np.zeros_like(A)
    for j in range(n):
        C[:, j, j] = np.sqrt(A[:, j, j] - np.einsum("nk,nk->n", C[:, j, :j], C[:, j, :j]))
        C[:, j + 1:, j] = (A[:, j + 1:, j] - (C[:, j + 1:, :j] @ C[:, j, :j, None])[..., 0]) / C[:, j, j, None]
    M = np.zeros_like(A)
    for i in range(n):
        M[:, i, i] = 1.0 / C[:, i, i]
        M[:, i, :i] = -(C[:, i, None, :i] @ M[:, :i, :i])[:, 0] * M[:, i, i, None]
    return M


def _pinv_step(J, c, rank_tol, max_cond):
    """``(Ĵ⁺ c, κ)`` of N Jacobians (N, m, 6) and demands (N, m), with κ > max_cond exactly when cond(Ĵ) > max_cond.

    A batched SVD costs ≈ 11 µs a run, ten times the 6×6 normal equations ``(ĴᵀĴ) x = Ĵᵀc``, solved
    with the Cholesky factors ``ĴᵀĴ = C Cᵀ``. They are used where ``κ_F = ‖C⁻¹‖_F ‖ĴᵀĴ‖_F^½``, an upper
    bound of cond(Ĵ) (as ``‖(ĴᵀĴ)⁻¹‖_F ≤ ‖C⁻¹‖_F²``), is at most ``FAST_COND`` and ``max_cond``: there Ĵ has
    full column rank, the run cannot be singular (κ = κ_F is returned) and the solution is the
    pseudo-inverse's. Every other run gets :func:`_svd_step`'s exact cond(Ĵ).
    """
    Jt = np.swapaxes(J, 1, 2)
    x, cond = np.empty((len(J), J.shape[2])), np.empty(len(J))
    fast = np.zeros(len(J), bool)
    if J.shape[1] >= J.shape[2]:
        A = Jt @ J
        with np.errstate(all="ignore"):
            M = _cholesky_inverse(A)
            kF = np.linalg.norm(M, axis=(1, 2)) * np.sqrt(np.linalg.norm(A, axis=(1, 2)))
            fast = np.isfinite(kF) & (kF <= min(FAST_COND, max_cond))
        if fast.all():
            x = (np.swapaxes(M, 1, 2) @ (M @ (Jt @ c[..., None])))[..., 0]
            return x, kF
        Mf = M[fast]
        x[fast] = (np.swapaxes(Mf, 1, 2) @ (Mf @ (Jt[fast] @ c[fast, :, None])))[..., 0]
        cond[fast] = kF[fast]
    slow = ~fast
    x[slow], cond[slow] = _svd_step(J[slow], c[slow], rank_tol)
    return x, cond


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
        self.still_at_origin = world._still_at_origin
        self.wTe0 = sim.robot.wTe.copy()
        self.dt, self.spec, self.ctrl = sim.dt, sim.scenario.run, sim.controller
        self.n = int(np.floor(self.spec.duration / self.dt + 1e-9)) + 1
        self.guard = sim.guard if sim.guard is not None and sim.guard.devices else None
        self.boxes = np.array([np.array(sol.box).T for sol in self.guard._closed]) if self.guard else None


def _stream_name(scn, sim):
    from ..scenario.layout import layout

    (d,) = sim.devices.values()
    return _stream(layout(scn, "<scenario>"), d.name, "device")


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
    reason = _model_reason(getattr(scn, "model", scn))
    sim = _build(scn)
    reason = reason or _sim_reason(sim)
    if reason is not None:
        raise ValueError(f"the batched engine does not cover this scenario: {reason}")
    plan = _Plan(sim)
    plan.stream = _stream_name(getattr(scn, "model", scn), sim)
    seeds = np.asarray(seeds, dtype=int)
    return BatchResult.concat([_run_chunk(plan, seeds[i:i + CHUNK]) for i in range(0, max(len(seeds), 1), CHUNK)])


def _run_chunk(plan, seeds) -> BatchResult:
    N, M, n, dt, spec = len(seeds), plan.features.noise_pairs, plan.n, plan.dt, plan.spec
    # Each run's pixel noise, drawn as the one-by-one endoscope draws it: one (M, 2) block a tick, in order
    # (the point markers', then the patch contours' a moment feature reads: BatchFeatures.noise_pairs).
    noise = None
    if plan.sigma > 0:
        noise = np.stack([component_rng(int(s), plan.stream).normal(0.0, plan.sigma, (n, M, 2)) for s in seeds],
                         axis=1)  # (ticks, runs, M, 2): a tick's block is contiguous
    wTe = np.repeat(plan.wTe0[None], N, axis=0)
    status = np.full(N, "completed", dtype=object)
    stop = np.full(N, n)
    iters = np.zeros(N, dtype=int)
    last_e, last_t = np.full(N, np.nan), np.zeros(N)
    conv = np.full(N, np.nan)
    e0 = np.full(N, np.nan)
    active = np.arange(N)
    lam, rank_tol = plan.ctrl.params.lambda_, plan.ctrl._rank_tol
    mode = plan.ctrl.params.interaction
    R_o, t_o = plan.wTo[:3, :3], plan.wTo[:3, 3]

    def end(runs, why, k):
        status[runs], stop[runs] = why, k

    def drop(hit, why, k, *arrays):
        """End the runs ``hit`` (a mask over the active ones) with ``why``: the active runs left and their arrays."""
        if not hit.any():
            return (active, *arrays)
        end(active[hit], why, k)
        return (active[~hit], *(a[~hit] for a in arrays))

    with np.errstate(all="ignore"):
        for k in range(n):
            if not len(active):
                break
            t = k * dt
            # All runs going: the arrays themselves, not fancy-indexed copies (wTe is rebound, never written, then).
            wTc = wTe if len(active) == N else wTe[active]
            if plan.eTc is not None:
                wTc = wTc @ plan.eTc
            cTo = inverse(wTc) if plan.still_at_origin else inverse(wTc) @ plan.wTo
            p = (wTc[:, :3, 3] - t_o) @ R_o  # the camera centre in the phantom frame
            if plan.guard is not None:
                # The guard's own test, for the runs whose camera is in a closed mesh's bounding box.
                near = np.flatnonzero(((p[:, None] >= plan.boxes[:, 0]) & (p[:, None] <= plan.boxes[:, 1]))
                                      .all(axis=2).any(axis=1))
                hit = np.zeros(len(active), bool)
                hit[near] = [_inside(plan.guard._closed, p[i]) is not None for i in near]
                active, wTc, cTo, p = drop(hit, "collision", k, wTc, cTo, p)
                if not len(active):
                    break
            s, L, lost = plan.features.measure(cTo, p, None if noise is None else noise[k] if len(active) == N
                                               else noise[k, active])
            active, wTc, s, L = drop(lost, "target_lost", k, wTc, s, L)
            if not len(active):
                break
            e = plan.features.error(s, plan.s_star)
            Lh = L if mode == "current" else plan.L_star if mode == "desired" else 0.5 * (L + plan.L_star)
            J = np.broadcast_to(Lh if plan.W is None else Lh @ plan.W, L.shape)  # L* is one (2P, 6) for all runs
            x, cond = _pinv_step(J, lam * e, rank_tol, spec.max_cond)
            u = -x
            enorm = np.sqrt(np.einsum("ni,ni->n", e, e))
            pos = wTc[:, :3, 3]
            bad = ~(np.isfinite(enorm) & np.isfinite(np.einsum("ni,ni->n", u, u))
                    & np.isfinite(np.einsum("ni,ni->n", pos, pos)))
            active, u, enorm, cond = drop(bad, "diverged", k, u, enorm, cond)
            iters[active] += 1
            last_e[active], last_t[active] = enorm, t
            first = np.isnan(e0[active])
            e0[active[first]] = np.maximum(enorm[first], spec.divergence_floor)
            checks = ((cond > spec.max_cond, "singular"),
                      (enorm < spec.stop_error, "converged"),
                      (enorm > spec.divergence_factor * e0[active], "diverged"))
            done = np.zeros(len(active), bool)
            for hit, why in checks:
                hit = hit & ~done
                end(active[hit], why, k)
                if why == "converged":
                    conv[active[hit]] = t
                done |= hit
            active, u = active[~done], u[~done]
            if len(active) == N:
                wTe = wTe @ exp_twists(u, dt)
            else:
                wTe[active] = wTe[active] @ exp_twists(u, dt)
    return BatchResult(seeds, status, iters, stop, last_e, conv, last_t)
