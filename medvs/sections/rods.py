"""Pose of a fiducial frame of straight rods from the points where a slice crosses them.

A slice (CT, MRI, one ultrasound plane) is the plane z = 0 of the slice frame
s. The fiducial frame f carries straight rods, rod i the line
``p0_i + λ d_i`` (fiducial frame, m). The slice measures where each rod
crosses it, ``q_i = (x_i, y_i, 0)`` (slice frame, m). The pose ``sTf`` is
wanted.

Counting. The crossing ``sRf (p0_i + λ_i d_i) + stf = (x_i, y_i, 0)`` is
three equations for one unknown λ_i: each rod removes **two** degrees of
freedom of the pose (a line through a known point), so the 2n × 6 Jacobian of
the residuals reaches rank 6 from three rods in general position. Three rods
leave no redundancy, and the crossing equations are polynomial with several
roots (as P3P), so a residual of zero cannot tell a wrong root from the right
one: :func:`pose_from_rods` asks for at least :data:`MIN_RODS` = 4 rods.
Rods all parallel lose the translation along them (rank 5) whatever their
number. The linear start below has 9 unknowns and two equations a rod, so it
needs 5 rods, and more: along a family of parallel rods it sees only one
equation per other rod, so it needs 3 rods off the family (the N-localizer's
and the Z-frame's diagonals); without it, give a start.

Methods:

- :func:`pose_from_rods`: least squares on the in-slice crossing residuals
  (the measurement's own error, m), Gauss–Newton from a linear start: the
  slice axes ``c1, c2`` and origin ``o`` in the fiducial frame satisfy
  ``(I − d_i d_iᵀ)(x_i c1 + y_i c2 + o − p0_i) = 0``, linear in the 9 entries;
  ``[c1 c2]`` is then made orthonormal (polar decomposition).
- :func:`pose_from_n_localizer`: Brown–Roberts–Wells. Each N is two parallel
  rods and a diagonal from a point ``e0`` of the first to a point ``e1`` of the
  second. The slice cuts the N's plane in a line; the two parallel rods divide
  every transversal in proportion to the distance from the first, so the ratio
  ``r = |q_a q_b| / |q_a q_c|`` of the in-slice distances (first rod a,
  diagonal b, second rod c) is where the slice crosses the diagonal:
  ``e0 + r (e1 − e0)``, a fiducial point matched with ``q_b``. Three N's (not
  in line) give the pose by absolute orientation (Kabsch, through
  ``scipy.spatial.transform.Rotation.align_vectors`` on centred points).

Both return a :class:`RodPose`: ``sTf`` only when ``status == "ok"``, the rank
of the Jacobian always when a pose could be evaluated, so a degenerate set is
reported, never answered with a wrong pose.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..geometry.transforms import homogeneous, inverse, skew
from ..geometry.twist import exp_twist
from .crossings import crossing_interaction

__all__ = ["RodPose", "MIN_RODS", "RANK_RTOL", "pose_from_rods", "pose_from_n_localizer",
           "crossings", "jacobian_rank", "identify_rods"]

#: Fewest rods for which a pose is given (3 reach rank 6 but leave no check of the root, see the module).
MIN_RODS = 4
#: A singular value below this fraction of the largest (columns in m and m/rad × the points' spread) is a rank loss.
RANK_RTOL = 1e-6
#: Smallest |d_z| of a rod's direction in the slice frame (a rod in the slice has no crossing).
MIN_DZ = 1e-3


@dataclass
class RodPose:
    """Result of a pose estimation from rod points.

    Attributes
    ----------
    sTf : ndarray (4, 4) or None
        Pose of the fiducial frame in the slice frame (m); None unless ``status == "ok"``.
    rank : int or None
        Numerical rank (:data:`RANK_RTOL`) of the residuals' Jacobian w.r.t. the 6 pose
        parameters at the returned (or last) pose; None when there was no pose to evaluate it at.
    rms : float
        RMS of the residuals (m): in-slice crossing errors, or 3D point errors for the N-localizer.
    status : str
        ``"ok"``, ``"too_few_rods"``, ``"rank_deficient"``, ``"no_start"`` (no init and the
        linear start is singular) or ``"not_converged"``.
    detail : str
        Why, in words, for a status other than ``"ok"``.
    """

    sTf: Optional[np.ndarray]
    rank: Optional[int]
    rms: float
    status: str
    detail: str = ""


def crossings(sTf, p0, d):
    """Crossings (n, 2) with the plane z = 0 of the rods moved by ``sTf``, and their directions (n, 3).

    Parameters
    ----------
    sTf : ndarray, shape (4, 4)
    p0, d : ndarray, shape (n, 3)
        Rod points and directions in the fiducial frame.

    Examples
    --------
    >>> c, ds = crossings(homogeneous(t=[0, 0, -0.01]), np.array([[0.01, 0.02, 0.0]]), np.array([[0, 0, 1.0]]))
    >>> (c * 1e3).round(6).tolist()
    [[10.0, 20.0]]
    """
    R, t = sTf[:3, :3], sTf[:3, 3]
    p, ds = p0 @ R.T + t, d @ R.T
    return p[:, :2] - (p[:, 2] / ds[:, 2])[:, None] * ds[:, :2], ds


def _jacobian(c, ds):
    """Jacobian (2n, 6) of the crossings w.r.t. ``δ`` in ``sTf ← exp(δ) sTf`` (δ in the slice frame).

    Moving the rods by δ is moving the slice by −δ: the negative of the crossing
    interaction (:func:`medvs.sections.crossings.crossing_interaction`).
    """
    return -np.vstack([crossing_interaction(x, y, di) for (x, y), di in zip(c, ds)])


def jacobian_rank(J, points):
    """Numerical rank of a (m, 6) pose Jacobian, rotation columns scaled by the points' spread.

    Parameters
    ----------
    J : ndarray, shape (m, 6)
        Columns ``(v, ω)``: m/m and m/rad.
    points : ndarray, shape (n, k)
        The points the residuals are measured at (m): their RMS distance to their
        centroid turns the rotation columns into metres.

    Examples
    --------
    Two crossings of rods along z: a planar motion only (vx, vy, ωz).

    >>> J = np.vstack([crossing_interaction(x, 0.0, [0, 0, 1]) for x in (-0.01, 0.01)])
    >>> jacobian_rank(J, np.array([[-0.01, 0.0], [0.01, 0.0]]))
    3
    """
    spread = float(np.sqrt(((points - points.mean(0)) ** 2).sum(1).mean())) or 1.0
    sv = np.linalg.svd(J * np.r_[1, 1, 1, [spread] * 3], compute_uv=False)
    return int((sv > RANK_RTOL * sv[0]).sum()) if sv[0] > 0 else 0


def _linear_start(q, p0, d):
    """``sTf`` from the linear equations in (c1, c2, o), or the rank (< 9) of that system."""
    P = np.eye(3) - d[:, :, None] * d[:, None, :]                      # (n, 3, 3) projectors across the rods
    I = np.eye(3)
    M = np.concatenate([q[:, 0, None, None] * I, q[:, 1, None, None] * I, np.broadcast_to(I, (len(q), 3, 3))],
                       axis=2)                                          # (n, 3, 9): x c1 + y c2 + o
    A = (P @ M).reshape(-1, 9)
    b = (P @ p0[:, :, None]).reshape(-1)
    # Columns of o in m, of c1, c2 in m per unit: scale by the points' spread so the rank test is unit-free.
    spread = float(np.sqrt(((q - q.mean(0)) ** 2).sum(1).mean())) or 1.0
    scale = np.r_[[spread] * 6, 1, 1, 1]
    u, sv, vt = np.linalg.svd(A * scale, full_matrices=False)
    rank = int((sv > RANK_RTOL * sv[0]).sum())
    if rank < 9:
        return None, rank
    z = scale * (vt.T @ ((u.T @ b) / sv))
    U, _, Vt = np.linalg.svd(z[:6].reshape(2, 3).T, full_matrices=False)
    C = U @ Vt                                                          # nearest orthonormal pair
    Q = np.column_stack([C, np.cross(C[:, 0], C[:, 1])])
    return inverse(homogeneous(Q, z[6:])), rank


def pose_from_rods(q, p0, d, init=None, max_iter=50):
    """Least-squares pose ``sTf`` of a fiducial frame of rods from their crossings with the slice.

    Gauss–Newton on the in-slice residuals ``c_i(sTf) − q_i`` from ``init`` or
    the linear start (module docstring).

    Parameters
    ----------
    q : array_like, shape (n, 2)
        Measured crossings ``(x, y)`` in the slice frame (m).
    p0, d : array_like, shape (n, 3)
        A point and the direction of each rod, fiducial frame (m; d of any length).
    init : ndarray (4, 4), optional
        A start for ``sTf`` (the previous estimate, the nominal pose); needed when the
        linear start is singular (module docstring).
    max_iter : int
        Gauss–Newton iterations at most.

    Returns
    -------
    RodPose

    Examples
    --------
    A Z-frame: four parallel edges of a 50 mm cube and three face diagonals, seen by a tilted slice:

    >>> from medvs.geometry import T_from_pose
    >>> p0 = np.array([[0, 0, 0], [.05, 0, 0], [.05, .05, 0], [0, .05, 0], [0, 0, 0], [.05, 0, 0], [.05, .05, 0]])
    >>> d = np.array([[0, 0, 1]] * 4 + [[1, 0, 1], [0, 1, 1], [-1, 0, 1]], float)
    >>> sTf = T_from_pose([-0.02, -0.02, -0.03], [0.2, -0.1, 0.05])
    >>> r = pose_from_rods(crossings(sTf, p0, d)[0], p0, d)
    >>> r.status, r.rank, bool(np.abs(r.sTf - sTf).max() < 1e-12)
    ('ok', 6, True)

    All parallel: the translation along the rods is lost.

    >>> r = pose_from_rods(crossings(sTf, p0[:4], d[:4])[0], p0[:4], d[:4], init=sTf)
    >>> r.status, r.rank, r.sTf
    ('rank_deficient', 5, None)
    """
    q, p0, d = (np.asarray(a, float) for a in (q, p0, d))
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    n = len(q)
    if init is None:
        T, lrank = _linear_start(q, p0, d)
        if T is None:
            return RodPose(None, None, np.nan, "no_start",
                           f"{n} rods: the linear start has rank {lrank} < 9 (too few rods off a "
                           "parallel family); give init")
    else:
        T = np.array(init, float)
    for _ in range(max_iter):
        c, ds = crossings(T, p0, d)
        if np.min(np.abs(ds[:, 2])) < MIN_DZ:
            return RodPose(None, None, np.nan, "not_converged", "a rod lies in the slice plane at an iterate")
        r = (c - q).reshape(-1)
        J = _jacobian(c, ds)
        delta = np.linalg.lstsq(J, -r, rcond=None)[0]
        T = exp_twist(delta) @ T
        if np.linalg.norm(delta[:3]) < 1e-15 + 1e-12 * np.linalg.norm(T[:3, 3]) and \
                np.linalg.norm(delta[3:]) < 1e-12:
            break
    else:
        return RodPose(None, jacobian_rank(J, q), np.nan, "not_converged", f"{max_iter} iterations")
    c, ds = crossings(T, p0, d)
    rank = jacobian_rank(_jacobian(c, ds), q)
    rms = float(np.sqrt(((c - q) ** 2).sum(1).mean()))
    if rank < 6:
        return RodPose(None, rank, rms, "rank_deficient", f"rank {rank} < 6 (rods parallel or degenerate)")
    if n < MIN_RODS:
        return RodPose(None, rank, rms, "too_few_rods",
                       f"{n} rods: rank {rank} but no redundancy to reject a wrong root (≥ {MIN_RODS})")
    return RodPose(T, rank, rms, "ok")


def _cyclic_order(points):
    """Indices of 2D ``points`` (n, 2) by angle about their centroid."""
    c = points - points.mean(0)
    return np.argsort(np.arctan2(c[:, 1], c[:, 0]), kind="stable")


def identify_rods(q, p0, d, tol, up=None):
    """Which crossing is which rod, from the frame's pattern alone (no pose known): ``q[order]`` are the rods.

    The rods of an N-localizer or a Z-frame are the sides of a polygon around the frame: a
    slice through it (within the frame's extent, not along the rods) meets them in the
    cyclic order they have about the frame's mean rod direction, or in the mirrored order
    when it is seen from the other side. Each of the 2n cyclic assignments is fitted
    (:func:`pose_from_rods`); the residual tells the right labelling from the others, as an
    operator labelling the blobs of a scan would. A frame with a symmetry (the U of three
    N's or Z's, turned half a turn) has two labellings that fit exactly, with poses half a
    turn apart: ``up``, the way the frame is mounted, keeps the one that agrees with it.

    Parameters
    ----------
    q : array_like, shape (n, 2)
        The crossings found in the slice (m), in any order; one per rod.
    p0, d : array_like, shape (n, 3)
        The rods (fiducial frame, m): ``p0`` the middle of each rod (the centroid of its mesh), so that
        the plane across the rods through their mean point crosses every rod within the frame.
    tol : float
        Largest RMS residual (m) of the right labelling: a few times the points' error.
    up : array_like, shape (3,), optional
        A direction of the fiducial frame known to point towards +z of the slice frame (within
        90°): how the frame is mounted in the scanner. Without it, a symmetric frame is ambiguous.

    Returns
    -------
    (ndarray of int, RodPose) or (None, str)
        ``order`` (n,) and the pose fitted with it; or None and why.

    Examples
    --------
    The Z-frame of :func:`pose_from_rods` (the rods by their middles), its crossings shuffled:

    >>> from medvs.geometry import T_from_pose
    >>> p0 = np.array([[0, 0, .025], [.05, 0, .025], [.05, .05, .025], [0, .05, .025],
    ...                [.025, 0, .025], [.05, .025, .025], [.025, .05, .025]])
    >>> d = np.array([[0, 0, 1]] * 4 + [[1, 0, 1], [0, 1, 1], [-1, 0, 1]], float)
    >>> sTf = T_from_pose([-0.02, -0.02, -0.03], [0.2, -0.1, 0.05])
    >>> q = crossings(sTf, p0, d)[0]
    >>> shuffle = np.array([3, 6, 0, 5, 1, 4, 2])
    >>> identify_rods(q[shuffle], p0, d, tol=1e-4)[1]     # this U has a half-turn symmetry
    'two labellings of the 7 crossings fit the frame within 0.1 mm'
    >>> order, r = identify_rods(q[shuffle], p0, d, tol=1e-4, up=[0, 0, 1])
    >>> bool((shuffle[order] == np.arange(7)).all()), bool(np.abs(r.sTf - sTf).max() < 1e-12)
    (True, True)
    """
    q, p0, d = (np.asarray(a, float) for a in (q, p0, d))
    n = len(q)
    if n < MIN_RODS or len(p0) != n:
        return None, f"{n} crossings for {len(p0)} rods (at least {MIN_RODS}, one per rod)"
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    u = (d * np.sign(d @ d[0])[:, None]).sum(0)
    u /= np.linalg.norm(u)                                  # the frame's mean rod direction
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    m = p0.mean(0)
    hits = p0 + (((m - p0) @ u) / (d @ u))[:, None] * d   # the rods' crossings with a plane across u
    rods = _cyclic_order(np.c_[hits @ e1, hits @ e2])
    blobs = _cyclic_order(q)
    fits = []
    for sense in (1, -1):
        for shift in range(n):
            order = np.empty(n, int)
            order[rods] = blobs[(shift + sense * np.arange(n)) % n]
            r = pose_from_rods(q[order], p0, d)
            if r.status == "ok":
                fits.append((r.rms, shift, sense, order, r))
    fits.sort(key=lambda f: f[0])
    if not fits or fits[0][0] > tol:
        best = f"{fits[0][0] * 1e3:.3g} mm" if fits else "no labelling gave a pose"
        return None, f"no labelling of the {n} crossings fits the frame within {tol * 1e3:.3g} mm ({best})"
    good = [f for f in fits if f[0] <= tol]
    if up is not None:
        good = [f for f in good if (f[4].sTf[2, :3] @ np.asarray(up, float)) > 0]
        if not good:
            return None, f"the labellings that fit the {n} crossings turn the frame's 'up' away from the slice's +z"
    if len(good) > 1:
        return None, f"two labellings of the {n} crossings fit the frame within {tol * 1e3:.3g} mm"
    return good[0][3], good[0][4]


def pose_from_n_localizer(q, ns):
    """Pose ``sTf`` from the N-localizer's distance ratios (Brown–Roberts–Wells) and absolute orientation.

    Parameters
    ----------
    q : array_like, shape (k, 3, 2)
        For each N, the measured crossings (slice frame, m) of its first parallel
        rod, its diagonal and its second parallel rod, in that order.
    ns : array_like, shape (k, 2, 3)
        For each N, the diagonal's ends in the fiducial frame (m): ``e0`` on the
        first parallel rod, ``e1`` on the second. The parallel rods' direction is
        not needed; they must be parallel, and the diagonal must not be.

    Returns
    -------
    RodPose
        ``rank`` is that of the 3k × 6 Jacobian of the matched points' residuals
        (6 unless the diagonal crossings are in line); ``rms`` the 3D residual (m).

    Examples
    --------
    Three N's on three faces of a 60 mm box, parallel rods along z:

    >>> from medvs.geometry import T_from_pose
    >>> ns = np.array([[[0, 0, 0], [.06, 0, .06]], [[.06, 0, 0], [.06, .06, .06]], [[.06, .06, 0], [0, .06, .06]]])
    >>> sTf = T_from_pose([-0.03, -0.03, -0.03], [0.1, 0.05, 0.2])
    >>> R, t = sTf[:3, :3], sTf[:3, 3]
    >>> def cross(a, u):  # crossing of the rod a + λu with z = 0, slice frame
    ...     p, v = R @ a + t, R @ u
    ...     return (p - p[2] / v[2] * v)[:2]
    >>> z = np.array([0, 0, 1.0])
    >>> q = np.array([[cross(e0, z), cross(e0, e1 - e0), cross(e1, z)] for e0, e1 in ns])
    >>> r = pose_from_n_localizer(q, ns)
    >>> r.status, r.rank, bool(np.abs(r.sTf - sTf).max() < 1e-12)
    ('ok', 6, True)
    """
    from scipy.spatial.transform import Rotation

    q, ns = np.asarray(q, float), np.asarray(ns, float)
    ratio = np.linalg.norm(q[:, 1] - q[:, 0], axis=1) / np.linalg.norm(q[:, 2] - q[:, 0], axis=1)
    fp = ns[:, 0] + ratio[:, None] * (ns[:, 1] - ns[:, 0])             # diagonal crossings, fiducial frame
    sp = np.column_stack([q[:, 1], np.zeros(len(q))])                   # the same points, slice frame
    # Residual s_i − (R f_i + t): its Jacobian w.r.t. the left twist is −[I | −[s_i]×].
    J = np.vstack([np.hstack([np.eye(3), -skew(p)]) for p in sp])
    rank = jacobian_rank(J, sp)
    if rank < 6:
        return RodPose(None, rank, np.nan, "rank_deficient",
                       f"rank {rank} < 6 ({len(q)} diagonal crossings, in line or too few)")
    fc, sc = fp.mean(0), sp.mean(0)
    rot = Rotation.align_vectors(sp - sc, fp - fc)[0]
    R = rot.as_matrix()
    T = homogeneous(R, sc - R @ fc)
    rms = float(np.sqrt(((fp @ R.T + T[:3, 3] - sp) ** 2).sum(1).mean()))
    return RodPose(T, rank, rms, "ok")
