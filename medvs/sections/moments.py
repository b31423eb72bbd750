"""Moments of a plane region and the algebra of its centroid and orientation, with their gradients.

The moments ``m[i, j] = ∬ x^i y^j dx dy`` (i + j ≤ k) of a region: a section of
meshes by a plane (:func:`section_moments`, metres in the device frame) or a
camera patch (normalised image coordinates). A feature built on them gives its
value and its gradient ``∂s/∂m``, shape (dim, k + 1, k + 1), whose chain rule
with the moments' interaction rows is the feature's ``L``; :func:`centroid`,
:func:`central_moments` and :func:`orientation` are that algebra, written once
for the camera's and the ultrasound's moment features.
"""
from __future__ import annotations

import numpy as np

from ..errors import FeatureLost
from ..geometry.polygon import binomial_basis, polygon_moments

__all__ = ["signed_area", "section_moments", "unit_moment", "centroid", "central_moments", "orientation"]

#: why an orientation is lost (the batched engine says it in the same words)
ISOTROPIC = "orientation undefined (isotropic second-order moments)"


def signed_area(xy):
    """Signed area (m²) of a closed polygon (n, 2): positive counter-clockwise, negative clockwise (a hole).

    Examples
    --------
    >>> ccw, cw = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float), np.array([[0, 0], [0, 1], [1, 0]], float)
    >>> signed_area(ccw), signed_area(cw)
    (2.0, -0.5)
    """
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def section_moments(sections, order=3):
    """Moments ``m[i, j] = ∬ x^i y^j`` of the region bounded by the loops (holes subtract).

    Parameters
    ----------
    sections : list of Section
        Counter-clockwise outer loops and clockwise holes (as :func:`~medvs.sections.cut.plane_sections` gives them).
    order : int
        Highest total order i + j.

    Returns
    -------
    ndarray, shape (order + 1, order + 1)

    Examples
    --------
    >>> from medvs.sections.cut import Section
    >>> sq = lambda s: Section(np.array([[0, 0], [s, 0], [s, s], [0, s]], float), np.zeros((4, 3)))
    >>> hole = sq(1.0); hole.xy = hole.xy[::-1] + 1.0          # clockwise: a hole
    >>> section_moments([sq(3.0), hole])[0, 0]                  # 9 − 1
    np.float64(8.0)
    """
    m = np.zeros((order + 1, order + 1))
    for s in sections:
        m += np.sign(signed_area(s.xy)) * polygon_moments(s.xy, order)
    return m


def unit_moment(p, q, k):
    """The (k + 1, k + 1) array with a one at ``[p, q]``: the gradient of ``m[p, q]`` itself.

    Examples
    --------
    >>> unit_moment(1, 0, 2).tolist()
    [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    """
    e = np.zeros((k + 1, k + 1))
    e[p, q] = 1.0
    return e


def centroid(m):
    """Centroid ``(xg, yg) = (m10, m01) / m00`` and its gradient.

    Parameters
    ----------
    m : ndarray, shape (k + 1, k + 1)
        Moments, k ≥ 1.

    Returns
    -------
    c : ndarray, shape (2,)
    G : ndarray, shape (2, k + 1, k + 1)
        ``∂c/∂m``.

    Examples
    --------
    >>> m = polygon_moments([[0, 0], [2, 0], [2, 1], [0, 1]], 1)     # centred on (1, 0.5), area 2
    >>> c, G = centroid(m)
    >>> c.tolist(), G[0].tolist()
    ([1.0, 0.5], [[-0.5, 0.0], [0.5, 0.0]])
    """
    k = m.shape[0] - 1
    a = m[0, 0]
    xg, yg = m[1, 0] / a, m[0, 1] / a
    gx = (unit_moment(1, 0, k) - xg * unit_moment(0, 0, k)) / a
    gy = (unit_moment(0, 1, k) - yg * unit_moment(0, 0, k)) / a
    return np.array([xg, yg]), np.stack([gx, gy])


def central_moments(m):
    """Central moments μ (k + 1, k + 1) and their gradients ``∂μ_pq/∂m``, shape (k + 1, k + 1, k + 1, k + 1).

    ``μ = Bx m Byᵀ`` with the binomial bases of the shifts −xg, −yg, and
    ``∂μ_pq/∂xg = −p μ_{p−1,q}``, ``∂μ_pq/∂yg = −q μ_{p,q−1}``.

    Examples
    --------
    >>> m = polygon_moments([[0, 0], [2, 0], [2, 1], [0, 1]], 2)
    >>> mu, G = central_moments(m)
    >>> round(float(mu[2, 0]), 12), round(float(mu[0, 2]), 12), round(float(mu[1, 1]), 12)   # 2·2²/12, 2·1²/12
    (0.666666666667, 0.166666666667, 0.0)
    """
    k = m.shape[0] - 1
    (xg, yg), (gx, gy) = centroid(m)
    Bx, By = binomial_basis(-xg, k), binomial_basis(-yg, k)
    mu = Bx @ m @ By.T
    n = np.arange(k + 1)
    mu[n[:, None] + n[None, :] > k] = 0.0
    G = np.einsum("pk,ql->pqkl", Bx, By)
    for p in range(k + 1):
        for q in range(k + 1 - p):
            if p:
                G[p, q] -= p * mu[p - 1, q] * gx
            if q:
                G[p, q] -= q * mu[p, q - 1] * gy
    return mu, G


def orientation(m, what):
    """Orientation ``α = ½ atan2(2μ11, μ20 − μ02)`` (rad, (−π/2, π/2]) of the principal axis, and ∂α/∂m.

    Parameters
    ----------
    m : ndarray, shape (k + 1, k + 1)
        Moments, k ≥ 2.
    what : str
        The region, named in the :class:`~medvs.errors.FeatureLost` of an isotropic one.

    Returns
    -------
    alpha : ndarray, shape (1,)
    G : ndarray, shape (1, k + 1, k + 1)
        ``∂α/∂m``.

    Raises
    ------
    FeatureLost
        When the second-order central moments are isotropic (a disc, a square): no principal axis.

    Examples
    --------
    >>> m = polygon_moments([[0, 0], [2, 0], [2, 1], [0, 1]], 2)
    >>> float(orientation(m, "patch P")[0][0])                  # long along x
    0.0
    >>> orientation(polygon_moments([[0, 0], [1, 0], [1, 1], [0, 1]], 2), "patch P")
    Traceback (most recent call last):
    ...
    medvs.errors.FeatureLost: patch P: orientation undefined (isotropic second-order moments)
    """
    mu, G = central_moments(m)
    P, Q = 2 * mu[1, 1], mu[2, 0] - mu[0, 2]
    r2 = P * P + Q * Q
    if r2 < 1e-12 * (mu[2, 0] + mu[0, 2]) ** 2:
        raise FeatureLost(what, ISOTROPIC)
    g = (Q * 2 * G[1, 1] - P * (G[2, 0] - G[0, 2])) / (2 * r2)
    return np.array([0.5 * np.arctan2(P, Q)]), g[None]
