"""Homogeneous transforms and the θu (axis-angle) rotation representation.

Notation follows the field (and ViSP): ``aTb`` is the 4×4 homogeneous transform
from frame b to frame a, so a point expressed in b maps to a as
``aP = aRb @ bP + atb``. Translations are in metres, angles in radians.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = [
    "skew",
    "rotation_from_thetau",
    "thetau_from_rotation",
    "thetau_interaction",
    "rotation_from_rpy",
    "homogeneous",
    "inverse",
    "pose_from_T",
    "T_from_pose",
]


def skew(w):
    """Skew-symmetric matrix ``[w]×`` such that ``[w]× @ p == np.cross(w, p)``.

    Parameters
    ----------
    w : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> skew([0, 0, 1]) @ np.array([1.0, 0, 0])
    array([0., 1., 0.])
    """
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_from_thetau(tu):
    """Rotation matrix of the rotation vector θu (Rodrigues' formula).

    Parameters
    ----------
    tu : array_like, shape (3,)
        Unit axis u times angle θ, in radians.

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> R = rotation_from_thetau([0, 0, np.pi / 2])
    >>> np.round(R @ [1.0, 0, 0], 12)
    array([0., 1., 0.])
    """
    # Hand-written for speed, run every tick (PnP, motions): 6.5 µs vs 18 µs for scipy Rotation.from_rotvec (timeit).
    x, y, z = tu
    theta = math.sqrt(x * x + y * y + z * z)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    if theta < 1e-8:
        # Second-order Taylor expansion keeps the map smooth at the origin.
        return np.eye(3) + K + 0.5 * (K @ K)
    a = math.sin(theta) / theta
    b = (1.0 - math.cos(theta)) / (theta * theta)
    return np.eye(3) + a * K + b * (K @ K)


def thetau_from_rotation(R):
    """θu vector of a rotation matrix (inverse of :func:`rotation_from_thetau`).

    Parameters
    ----------
    R : array_like, shape (3, 3)
        A rotation matrix.

    Returns
    -------
    ndarray, shape (3,)
        θu with θ in [0, π], in radians.

    Examples
    --------
    >>> np.round(thetau_from_rotation(rotation_from_thetau([0.1, -0.2, 0.3])), 12)
    array([ 0.1, -0.2,  0.3])
    """
    # Hand-written for speed, run every tick (thetau feature): 2.8 µs vs 54-67 µs for scipy Rotation.from_matrix.
    R = np.asarray(R, dtype=float)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * math.sqrt(w @ w)
    theta = math.atan2(s, c)
    if theta < 1e-8:
        return 0.5 * w
    if theta < math.pi - 1e-4:
        return (theta / (2.0 * math.sin(theta))) * w
    # Near π the antisymmetric part vanishes: the axis comes from the symmetric
    # part, (R + Rᵀ)/2 = cos θ I + (1 − cos θ) u uᵀ, and its sign from w.
    uu = (0.5 * (R + R.T) - c * np.eye(3)) / (1.0 - c)
    k = int(np.argmax(np.diag(uu)))
    u = uu[:, k] / math.sqrt(uu[k, k])
    if w @ u < 0:
        u = -u
    return theta * u / np.linalg.norm(u)


def thetau_interaction(tu):
    """``Lω`` of ``s = θu(c*Rc)``, so that ``ṡ = Lω ω`` (ω of the camera, camera frame).

    ``Lω = I + (θ/2)[u]× + (1 − sinc θ / sinc²(θ/2)) [u]×²`` (checked against
    finite differences in the tests; texts using θu of ``cRc*`` flip the signs).

    Parameters
    ----------
    tu : ndarray, shape (3,)
        θu of ``c*Rc`` (rad).

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> thetau_interaction(np.zeros(3))
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    theta = math.sqrt(tu @ tu)
    if theta < 1e-9:
        return np.eye(3)
    U = skew(tu / theta)
    sinc = math.sin(theta) / theta
    sinc_half = math.sin(theta / 2) / (theta / 2)
    return np.eye(3) + (theta / 2) * U + (1 - sinc / sinc_half**2) * (U @ U)


def rotation_from_rpy(rpy):
    """Rotation from roll, pitch, yaw (radians): ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    rpy : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> np.allclose(rotation_from_rpy([0, 0, 0.3]), rotation_from_thetau([0, 0, 0.3]))
    True
    """
    # Not scipy's Rotation.from_euler("ZYX", [y, p, r]): it differs by an ulp, which moves the shipped metrics.
    r, p, y = rpy
    return (
        rotation_from_thetau([0.0, 0.0, y])
        @ rotation_from_thetau([0.0, p, 0.0])
        @ rotation_from_thetau([r, 0.0, 0.0])
    )


def homogeneous(R=None, t=None):
    """Assemble a 4×4 homogeneous transform from a rotation and a translation.

    Parameters
    ----------
    R : array_like, shape (3, 3), optional
        Rotation; identity when omitted.
    t : array_like, shape (3,), optional
        Translation in metres; zero when omitted.

    Returns
    -------
    ndarray, shape (4, 4)

    Examples
    --------
    >>> homogeneous(t=[0, 0, 0.5])[:3, 3]
    array([0. , 0. , 0.5])
    """
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def inverse(T):
    """Inverse of a homogeneous transform, using ``R^T`` (no general inversion).

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)
        One transform or a stack of them.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> T = T_from_pose([0.1, 0, 0], [0, 0, 1.0])
    >>> np.allclose(inverse(T) @ T, np.eye(4)), inverse(np.stack([T, T])).shape
    (True, (2, 4, 4))
    """
    T = np.asarray(T, dtype=float)
    if T.ndim > 2:  # a stack (a run's poses); one 4×4, every tick, keeps the cheaper path below
        Rt = np.swapaxes(T[..., :3, :3], -1, -2)
        Ti = np.zeros(T.shape)
        Ti[..., :3, :3] = Rt
        Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
        Ti[..., 3, 3] = 1.0
        return Ti
    Rt = T[:3, :3].T
    Ti = np.empty((4, 4))
    Ti[:3, :3] = Rt
    Ti[:3, 3] = -(Rt @ T[:3, 3])
    Ti[3] = (0.0, 0.0, 0.0, 1.0)
    return Ti


def T_from_pose(t, tu):
    """Homogeneous transform from a pose vector (t, θu), like ViSP's ``vpPoseVector``.

    Parameters
    ----------
    t : array_like, shape (3,)
        Translation in metres.
    tu : array_like, shape (3,)
        Rotation vector θu in radians.

    Returns
    -------
    ndarray, shape (4, 4)

    Examples
    --------
    >>> T_from_pose([0, 0, 0.3], [0, 0, 0])[:3, 3].tolist()
    [0.0, 0.0, 0.3]
    """
    return homogeneous(rotation_from_thetau(tu), t)


def pose_from_T(T):
    """Pose vector ``(t, θu)`` of a homogeneous transform.

    Parameters
    ----------
    T : array_like, shape (4, 4)

    Returns
    -------
    ndarray, shape (6,)
        ``[tx, ty, tz, θux, θuy, θuz]`` in metres and radians.

    Examples
    --------
    >>> np.round(pose_from_T(T_from_pose([1, 2, 3], [0, 0.5, 0])), 12)
    array([1. , 2. , 3. , 0. , 0.5, 0. ])
    """
    return np.concatenate([T[:3, 3], thetau_from_rotation(T[:3, :3])])
