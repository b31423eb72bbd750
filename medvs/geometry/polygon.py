"""Exact spatial moments of a planar polygon (Green's theorem), moments of a moved region, polygon normals."""
from __future__ import annotations

import functools
from math import comb

import numpy as np

__all__ = ["polygon_moments", "binomial_basis", "shift_moments", "newell_normal"]


def binomial_basis(c, k):
    """``B[i, p] = C(i, p) c^(i−p)``: the powers of a shifted coordinate, ``(x + c)^i = Σ_p B[i, p] x^p``.

    Parameters
    ----------
    c : float
        The shift.
    k : int
        Highest power.

    Returns
    -------
    ndarray, shape (k + 1, k + 1)
        Lower triangular.

    Examples
    --------
    >>> binomial_basis(2.0, 2)        # (x + 2)² = x² + 4 x + 4
    array([[1., 0., 0.],
           [2., 1., 0.],
           [4., 4., 1.]])
    """
    n = range(k + 1)
    return np.array([[comb(i, p) * c ** (i - p) if p <= i else 0.0 for p in n] for i in n])


def shift_moments(m, dx, dy):
    """Moments ``m[i, j] = ∬ x^i y^j dx dy`` of a region after translating it by ``(dx, dy)``.

    Binomial expansion of ``(x + dx)^i (y + dy)^j``: ``B(dx) m B(dy)ᵀ`` with
    :func:`binomial_basis`, entries beyond the order of ``m`` (``i + j > k``) zero.

    Parameters
    ----------
    m : ndarray, shape (k + 1, k + 1)
        Moments up to order k (zero for i + j > k).
    dx, dy : float
        Translation.

    Returns
    -------
    ndarray, shape (k + 1, k + 1)

    Examples
    --------
    >>> m = shift_moments(polygon_moments([[0, 0], [2, 0], [2, 1], [0, 1]]), 10.0, 0.0)
    >>> m[0, 0], m[1, 0] / m[0, 0]    # same area, centroid moved from 1 to 11
    (np.float64(2.0), np.float64(11.0))
    """
    k = m.shape[0] - 1
    out = binomial_basis(dx, k) @ m @ binomial_basis(dy, k).T
    n = np.arange(k + 1)
    out[n[:, None] + n[None, :] > k] = 0.0  # truncated products beyond the known order
    return out


def newell_normal(poly):
    """Unit normal of a planar polygon by Newell's method (robust for any, even non-convex, polygon).

    Parameters
    ----------
    poly : array_like, shape (m, 3)
        Vertices in order.

    Returns
    -------
    ndarray, shape (3,)
        Oriented so that the polygon turns counter-clockwise seen from the side it points to.

    Examples
    --------
    >>> newell_normal([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]).tolist()
    [0.0, 0.0, 1.0]
    """
    poly = np.asarray(poly, dtype=float)
    n = np.cross(poly, np.roll(poly, -1, axis=0)).sum(0)
    return n / np.linalg.norm(n)


def polygon_moments(xy, order=3):
    """Spatial moments ``m[i, j] = ∬ x^i y^j dx dy`` of a simple polygon.

    Exact for any simple polygon (convex or not), whatever the vertex order:
    the result is signed so that ``m[0, 0]`` (the area) is positive.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Vertices in order, n ≥ 3 (not repeated at the end).
    order : int
        Highest total order ``i + j`` computed.

    Returns
    -------
    ndarray, shape (order + 1, order + 1)
        ``m[i, j]``; entries with ``i + j > order`` are zero.

    Examples
    --------
    >>> m = polygon_moments([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> m[:3, 0].tolist(), m[0, 1]    # area 2, centroid (1, 0.5), m20 = 8/3
    ([2.0, 2.0, 2.6666666666666665], np.float64(1.0))
    """
    xy = np.asarray(xy, dtype=float)
    x0, y0 = xy[:, 0], xy[:, 1]
    x1, y1 = np.concatenate((x0[1:], x0[:1])), np.concatenate((y0[1:], y0[:1]))  # next vertex
    cross = x0 * y1 - x1 * y0
    P, Q, I, J, coef = moment_terms(order)
    pw = np.arange(order + 1)[:, None]
    px0, px1, py0, py1 = x0 ** pw, x1 ** pw, y0 ** pw, y1 ** pw
    # Every (p, q, i, j) term of every edge at once, then summed into m[p, q].
    terms = (coef[:, None] * px0[I] * px1[P - I] * py0[J] * py1[Q - J]) @ cross
    m = np.zeros((order + 1, order + 1))
    np.add.at(m, (P, Q), terms)
    return m if m[0, 0] >= 0 else -m


@functools.lru_cache(maxsize=8)
def moment_terms(order):
    """Index arrays and coefficients of :func:`polygon_moments`' double sum, for all p + q ≤ order.

    Examples
    --------
    >>> P, Q, I, J, coef = moment_terms(0)   # the area: one term, ½ (x_k y_k+1 − x_k+1 y_k)
    >>> P.tolist(), coef.tolist()
    ([0], [0.5])
    """
    rows = []
    for p in range(order + 1):
        for q in range(order + 1 - p):
            scale = 1.0 / ((p + q + 2) * (p + q + 1) * comb(p + q, p))
            for i in range(p + 1):
                for j in range(q + 1):
                    rows.append((p, q, i, j, scale * comb(i + j, i) * comb(p + q - i - j, q - j)))
    P, Q, I, J, coef = (np.array(c) for c in zip(*rows))
    return P.astype(int), Q.astype(int), I.astype(int), J.astype(int), coef.astype(float)
