"""Pose of a planar target from the homography between its plane and the image (course 002, §1.3).

The target's points lie on its plane ``z_o = 0``, so the projection
``w (u, v, 1)ᵀ = K [R t] (x_o, y_o, 0, 1)ᵀ = K [r1 r2 t] (x_o, y_o, 1)ᵀ``
is a homography ``H ∝ K [r1 r2 t]``. Stage 1 estimates H linearly (DLT, with
Hartley's normalisation); stage 2 reads ``[r1 r2 t] = K⁻¹ H / μ`` off it and
makes the rotation orthonormal by SVD.
"""
from __future__ import annotations

import numpy as np

__all__ = ["DegenerateHomography", "dlt_homography", "pose_from_homography", "hartley_normalization"]

#: relative singular-value level below which a DLT system, or a point set, is called rank-deficient
RANK_TOL = 1e-9


class DegenerateHomography(ValueError):
    """The points do not determine a homography; :attr:`reason` says why (one short phrase)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def hartley_normalization(xy):
    """Similarity ``N`` that moves the points' centroid to the origin and their mean distance to it to √2.

    Parameters
    ----------
    xy : ndarray, shape (n, 2)
        Points (any unit).

    Returns
    -------
    ndarray, shape (3, 3)
        ``N`` acting on homogeneous points ``(x, y, 1)``.

    Examples
    --------
    >>> N = hartley_normalization(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]))
    >>> q = (N @ np.array([[0.0, 0, 1], [2, 2, 1]]).T).T
    >>> np.round(q, 12).tolist()
    [[-1.0, -1.0, 1.0], [1.0, 1.0, 1.0]]
    """
    c = xy.mean(axis=0)
    d = np.mean(np.hypot(*(xy - c).T))
    if not d > 0:
        raise DegenerateHomography("all points coincide")
    k = np.sqrt(2.0) / d
    return np.array([[k, 0.0, -k * c[0]], [0.0, k, -k * c[1]], [0.0, 0.0, 1.0]])


def _check_spread(xy, what):
    """DegenerateHomography when the points of ``xy`` are all collinear, or (n = 4) three of them are."""
    q = xy - xy.mean(axis=0)
    sv = np.linalg.svd(q, compute_uv=False)
    if sv[1] <= RANK_TOL * sv[0]:
        raise DegenerateHomography(f"all {what} points collinear")
    if len(xy) == 4:
        # Twice the area of each of the four triangles (the point left out: 0, 1, 2, 3).
        a, b, c = xy[[1, 0, 0, 0]], xy[[2, 2, 1, 1]], xy[[3, 3, 3, 2]]
        area2 = np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        if area2.min() <= RANK_TOL * sv[0] ** 2:
            raise DegenerateHomography(f"3 of the 4 {what} points collinear")


def dlt_homography(obj_xy, img_xy):
    """Homography ``H`` with ``(u, v, 1)ᵀ ∝ H (x, y, 1)ᵀ``, by normalised DLT.

    Both point sets are normalised (:func:`hartley_normalization`); each
    correspondence gives the two rows
    ``[−x −y −1 0 0 0 u x u y u]`` and ``[0 0 0 −x −y −1 v x v y v]`` of ``A h = 0``,
    solved in least squares (``‖h‖ = 1``) by the right singular vector of the
    smallest singular value; ``H = N_img⁻¹ H' N_obj``.

    Parameters
    ----------
    obj_xy : ndarray, shape (n, 2)
        Points on the object plane (its ``x_o, y_o``, m), n ≥ 4.
    img_xy : ndarray, shape (n, 2)
        Their images (pixels, or normalised coordinates).

    Returns
    -------
    ndarray, shape (3, 3)
        H scaled so that ``‖H‖_F = 1`` and ``H[2, 2] ≥ 0``.

    Raises
    ------
    DegenerateHomography
        Fewer than 4 points, collinear ones (all, or 3 of 4, in either set), or
        a DLT system of rank below 8.

    Examples
    --------
    >>> obj = np.array([[0.0, 0.0], [1, 0], [1, 1], [0, 1]])
    >>> H = dlt_homography(obj, 2 * obj + 3)
    >>> bool(np.allclose(H / H[2, 2], [[2, 0, 3], [0, 2, 3], [0, 0, 1]], atol=1e-12))
    True
    """
    obj_xy, img_xy = np.asarray(obj_xy, dtype=float), np.asarray(img_xy, dtype=float)
    n = len(obj_xy)
    if n < 4:
        raise DegenerateHomography(f"{n} point{'' if n == 1 else 's'}, a homography needs 4")
    if not (np.all(np.isfinite(obj_xy)) and np.all(np.isfinite(img_xy))):
        raise DegenerateHomography("non-finite points")
    _check_spread(obj_xy, "object")
    _check_spread(img_xy, "image")
    No, Ni = hartley_normalization(obj_xy), hartley_normalization(img_xy)
    p = obj_xy @ No[:2, :2].T + No[:2, 2]
    q = img_xy @ Ni[:2, :2].T + Ni[:2, 2]
    A = np.zeros((2 * n, 9))
    A[0::2, 0:2], A[0::2, 2] = -p, -1.0
    A[1::2, 3:5], A[1::2, 5] = -p, -1.0
    A[0::2, 6:8], A[0::2, 8] = q[:, :1] * p, q[:, 0]
    A[1::2, 6:8], A[1::2, 8] = q[:, 1:] * p, q[:, 1]
    _, sv, Vt = np.linalg.svd(A)
    # h spans the null space: it must be one-dimensional (8 independent rows).
    if sv[7] <= RANK_TOL * sv[0]:
        raise DegenerateHomography(f"rank-deficient DLT (σ8/σ1 = {sv[7] / sv[0]:.2g})")
    H = np.linalg.solve(Ni, Vt[-1].reshape(3, 3) @ No)
    H /= np.linalg.norm(H)
    return -H if H[2, 2] < 0 else H


def pose_from_homography(H, K):
    """Pose ``cTo`` of the plane ``z_o = 0`` from its homography to the image.

    ``[c1 c2 c3] = K⁻¹ H``; the scale is ``μ = (‖c1‖ + ‖c2‖) / 2`` with the sign that
    puts the target in front of the camera (``t_z > 0``); ``r1 = c1/μ``,
    ``r2 = c2/μ``, ``r3 = r1 × r2``, ``t = c3/μ``, and the rotation is replaced by
    the nearest one in the Frobenius norm, ``R = U Vᵀ`` from the SVD of
    ``[r1 r2 r3]`` (det +1).

    Parameters
    ----------
    H : ndarray, shape (3, 3)
        Object plane (m) → pixels, any scale or sign (:func:`dlt_homography`).
    K : ndarray, shape (3, 3)
        Camera intrinsics (pixels).

    Returns
    -------
    ndarray, shape (4, 4)
        ``cTo``: rotation and translation (m) of the object frame in the camera frame.

    Raises
    ------
    DegenerateHomography
        When ``K⁻¹ H`` has a null column (a plane seen edge-on).

    Examples
    --------
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> H = -K @ np.array([[1.0, 0, 0.01], [0, -1, 0.02], [0, 0, 0.3]])   # R = diag(1, -1, -1)
    >>> cTo = pose_from_homography(H, K)
    >>> cTo[:3, 3].round(12).tolist(), bool(np.allclose(cTo[:3, :3], np.diag([1, -1, -1]), atol=1e-12))
    ([0.01, 0.02, 0.3], True)
    """
    M = np.linalg.solve(np.asarray(K, dtype=float), np.asarray(H, dtype=float))
    n1, n2 = np.linalg.norm(M[:, 0]), np.linalg.norm(M[:, 1])
    if not min(n1, n2) > RANK_TOL * max(n1, n2, np.abs(M[:, 2]).max()):
        raise DegenerateHomography("plane seen edge-on (a null column of K⁻¹H)")
    mu = 0.5 * (n1 + n2)
    if M[2, 2] < 0:   # the scale's sign: the target's origin in front of the camera
        mu = -mu
    r1, r2, t = M[:, 0] / mu, M[:, 1] / mu, M[:, 2] / mu
    # det [r1 r2 r1×r2] = ‖r1×r2‖² > 0, so the nearest orthogonal matrix U Vᵀ is a rotation (det +1).
    r3 = [r1[1] * r2[2] - r1[2] * r2[1], r1[2] * r2[0] - r1[0] * r2[2], r1[0] * r2[1] - r1[1] * r2[0]]   # r1 × r2
    U, _, Vt = np.linalg.svd(np.column_stack([r1, r2, r3]))
    R = U @ Vt
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T
