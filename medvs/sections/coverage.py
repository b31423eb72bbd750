"""Exact area coverage of a pixel grid by polygons: an anti-aliased (partial-area) region mask."""
from __future__ import annotations

import numpy as np

__all__ = ["polygon_coverage"]


def _crossings(a0, a1):
    """Per segment, the integers strictly between its ends ``a0``, ``a1``: (segment index, value)."""
    lo = np.floor(np.minimum(a0, a1)) + 1
    hi = np.ceil(np.maximum(a0, a1))                  # integers lo … hi − 1
    cnt = np.maximum(hi - lo, 0).astype(np.int64)
    seg = np.repeat(np.arange(len(cnt)), cnt)
    k = lo[seg] + (np.arange(len(seg)) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    return seg, k


def polygon_coverage(loops, shape, pixel, cu):
    """Fraction of each pixel's area inside the region bounded by closed loops (non-zero winding).

    Pixel (u, v) is the square of side ``pixel`` centred on x = (u − cu)·pixel,
    y = v·pixel (the grid of a 2D probe's :class:`~medvs.modality.ultrasound.frame.UsFrame`). Every edge
    is split where it crosses the pixel rows and columns; each piece adds, in
    its row, its signed height times the part of its pixel right of it, and its
    whole height to the pixels further right (the accumulation of a scanline
    rasteriser); a sum along the rows gives the covered area. It is exact for
    polygons, and continuous in their vertices: a sub-pixel motion of the
    region changes the fractions of its boundary pixels, where a mask of pixel
    centres only changes when the boundary crosses one.

    Parameters
    ----------
    loops : list of ndarray, shape (n, 2)
        Closed polygons (m), counter-clockwise outer loops and clockwise holes
        (an orientation reversed throughout gives the same result).
    shape : (int, int)
        Grid (height, width) in pixels.
    pixel : float
        Pixel side (m).
    cu : float
        Column of x = 0, in pixels.

    Returns
    -------
    ndarray, shape (height, width)
        Covered fraction of each pixel, in [0, 1].

    Examples
    --------
    A 2 × 1.5 pixel rectangle from the centre of pixel (1, 1) to the edge between rows 2 and 3:

    >>> sq = np.array([[0.0, 1.0], [2.0, 1.0], [2.0, 2.5], [0.0, 2.5]])
    >>> polygon_coverage([sq], (4, 4), 1.0, 1.0).tolist()
    [[0.0, 0.0, 0.0, 0.0], [0.0, 0.25, 0.5, 0.25], [0.0, 0.5, 1.0, 0.5], [0.0, 0.0, 0.0, 0.0]]
    """
    H, W = shape
    pieces = [_pieces(xy, pixel, cu) for xy in loops]
    cov = np.zeros(shape)
    if not pieces:
        return cov
    row, col, dy, f = (np.concatenate(p) for p in zip(*pieces))
    keep = (row >= 0) & (row < H) & (col < W)
    row, col, dy, f = row[keep], col[keep], dy[keep], f[keep]
    if not len(row):
        return cov
    left = col < 0                                    # left of the grid: all of it lies to the right
    f[left], col[left] = 0.0, -1
    # Only the rows the pieces span, from their first column (−1: left of the grid) to the right edge.
    r0, c0 = int(row.min()), int(col.min())
    h, w = int(row.max()) + 1 - r0, W + 1 - c0
    at = (row - r0) * w + col - c0
    acc = np.bincount(np.concatenate([at, at + 1]), np.concatenate([dy * (1.0 - f), dy * f]),
                      minlength=h * w).reshape(h, w)
    # The sums along the rows, from one running sum over the contiguous buffer (numpy's row-wise
    # cumsum is several times slower) less its value before each row.
    run = np.cumsum(acc.reshape(-1)).reshape(h, w)
    run -= (run[:, 0] - acc[:, 0])[:, None]
    u0 = max(c0, 0)
    np.clip(np.abs(run[:, u0 - c0:W - c0]), 0.0, 1.0, out=cov[r0:r0 + h, u0:])
    return cov


def _pieces(xy, pixel, cu):
    """A loop's edges split at the grid lines: each piece's row, column, signed height and where
    its midpoint lies across its pixel (0 … 1), in grid units."""
    # Grid units: pixel (u, v) is the unit square [u, u + 1) × [v, v + 1).
    P = np.column_stack([xy[:, 0] / pixel + cu + 0.5, xy[:, 1] / pixel + 0.5])
    Q = np.roll(P, -1, axis=0)
    d = Q - P
    # The pieces' ends: each edge's ends and its crossings of the grid lines, ordered along it.
    parts = [(np.arange(len(P)), np.zeros(len(P))), (np.arange(len(P)), np.ones(len(P)))]
    for i in range(2):
        seg, k = _crossings(P[:, i], Q[:, i])
        parts.append((seg, (k - P[seg, i]) / d[seg, i]))
    seg = np.concatenate([p[0] for p in parts])
    t = np.concatenate([p[1] for p in parts])
    o = np.lexsort((t, seg))
    seg, t = seg[o], t[o]
    same = seg[1:] == seg[:-1]
    e, ta, tb = seg[:-1][same], t[:-1][same], t[1:][same]
    A = P[e] + ta[:, None] * d[e]
    B = P[e] + tb[:, None] * d[e]
    mid = 0.5 * (A + B)
    row = np.floor(mid[:, 1]).astype(np.int64)
    col = np.floor(mid[:, 0]).astype(np.int64)
    return row, col, B[:, 1] - A[:, 1], mid[:, 0] - col
