"""Label maps of plane sections: each pixel's tissue, 0 outside every mesh, i + 1 inside mesh i.

The cut segments of each mesh (:func:`medvs.sections.cut.plane_segments`) are
filled by the even-odd rule along the pixel rows; a later mesh is painted over
an earlier one, so nested meshes are listed outside-in. Pixel (u, v) is the
point x = (u − cu)·pixel, y = v·pixel of the plane.
"""
from __future__ import annotations

import numpy as np

__all__ = ["fill_labels", "label_map"]


def fill_labels(out: np.ndarray, P: np.ndarray, Q: np.ndarray, label: int, pixel: float, cu: float) -> None:
    """Paint ``label`` into ``out`` (H, W uint8) inside the closed contour made of segments P–Q (even-odd).

    Pixel (u, v) is the point x = (u − cu)·pixel, y = v·pixel.

    Examples
    --------
    >>> out = np.zeros((6, 6), np.uint8)
    >>> sq = np.array([[-1.5, 0.5], [1.5, 0.5], [1.5, 3.5], [-1.5, 3.5]])
    >>> fill_labels(out, sq, np.roll(sq, -1, 0), 2, 1.0, 2.0)
    >>> out[:, :5].tolist()
    [[0, 0, 0, 0, 0], [0, 2, 2, 2, 0], [0, 2, 2, 2, 0], [0, 2, 2, 2, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]
    """
    H, W = out.shape
    crossings = _row_crossings(P, Q, H, W, pixel, cu)
    if crossings is None:
        return
    rows, cols, _seg = crossings
    # Only the rows and columns the contour spans: a pixel left of every crossing of its row, or
    # right of every one (a closed contour crosses a row an even number of times), is outside.
    v0, v1 = int(rows.min()), int(rows.max()) + 1
    u0, u1 = int(cols.min()), int(cols.max())
    if u1 <= u0:
        return
    w = u1 - u0 + 1
    tog = np.bincount((rows - v0) * w + (cols - u0), minlength=(v1 - v0) * w).reshape(v1 - v0, w)
    inside = (np.cumsum(tog[:, :-1], axis=1, dtype=np.uint8) & 1).view(bool)   # the parity survives mod 256
    out[v0:v1, u0:u1][inside] = label


def _row_crossings(P, Q, H, W, pixel, cu):
    """Where segments P–Q cross the pixel rows (half-open: no double count at a shared end).

    Returns the row, the column ``ceil(x)`` (both clipped to the image, the column to 0 … W) and the
    segment of every crossing, or None if there is none.
    """
    y1, y2 = P[:, 1] / pixel, Q[:, 1] / pixel
    x1, x2 = P[:, 0] / pixel + cu, Q[:, 0] / pixel + cu
    lo = np.ceil(np.minimum(y1, y2))
    hi = np.ceil(np.maximum(y1, y2))  # rows lo … hi − 1 cross the segment
    lo = np.clip(lo, 0, H).astype(np.int64)
    hi = np.clip(hi, 0, H).astype(np.int64)
    cnt = hi - lo
    if not cnt.any():
        return None
    seg = np.repeat(np.arange(len(cnt)), cnt)
    rows = lo[seg] + (np.arange(len(seg)) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    s = (rows - y1[seg]) / (y2[seg] - y1[seg])
    x = x1[seg] + s * (x2[seg] - x1[seg])
    cols = np.clip(np.ceil(x), 0, W).astype(np.int64)
    return rows, cols, seg


#: Highest set bit + 1 of a byte (0 for 0): the last of 8 meshes whose inside holds a pixel.
_TOP_BIT = np.array([m.bit_length() for m in range(256)], np.uint8)


def label_map(shape, cuts, pixel: float, cu: float) -> np.ndarray:
    """The label map (H, W) uint8 of the cut segments: what :func:`fill_labels` of each mesh's
    ``(P, Q, n)`` in ``cuts`` with label i + 1, in order, paints, bit for bit; 8 meshes at a time.

    Each mesh owns a bit: the crossings toggle it in their pixel, and an XOR scan along the rows
    leaves in every pixel the meshes whose inside holds it; the last of them labels the pixel.
    One scan of the image for 8 meshes costs less than a fill per mesh.

    Examples
    --------
    >>> sq = np.array([[-1.5, 0.5], [1.5, 0.5], [1.5, 3.5], [-1.5, 3.5]])
    >>> inner = sq * [1 / 3, 1 / 3] + [0, 1.3]
    >>> label_map((6, 5), [(sq, np.roll(sq, -1, 0), None), (inner, np.roll(inner, -1, 0), None)],
    ...           1.0, 2.0).tolist()
    [[0, 0, 0, 0, 0], [0, 1, 1, 1, 0], [0, 1, 2, 1, 0], [0, 1, 1, 1, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]
    """
    import cv2

    H, W = shape
    out = np.zeros(shape, np.uint8)
    # The grid is stored column by column (the scan runs along its first axis, row after row of
    # contiguous bytes); an odd row length avoids the power-of-two stride that slows the scan.
    Hp = H | 1
    for g0 in range(0, len(cuts), 8):
        group = [(k, c) for k, c in enumerate(cuts[g0:g0 + 8]) if len(c[0])]
        if not group:
            continue
        P = np.concatenate([c[0] for _, c in group])
        Q = np.concatenate([c[1] for _, c in group])
        crossings = _row_crossings(P, Q, H, W, pixel, cu)
        if crossings is None:
            continue
        rows, cols, seg = crossings
        nseg = [len(c[0]) for _, c in group]
        bits = [1 << k for k, _ in group]
        tog = np.zeros((W + 1, Hp), np.uint8)
        np.bitwise_xor.at(tog.reshape(-1), cols * Hp + rows, np.repeat(np.array(bits, np.uint8), nseg)[seg])
        # Crossings at columns ≤ u toggle pixel u (a crossing right of the image, at W, none).
        inside = np.bitwise_xor.accumulate(tog[:W], axis=0, out=tog[:W])
        # As fill_labels, nothing right of a mesh's last crossing (an open contour leaves rows odd).
        ends = np.searchsorted(seg, np.cumsum([0] + nseg)).tolist()
        for bit, u, v in zip(bits, ends[:-1], ends[1:]):
            if v > u:
                inside[int(cols[u:v].max()):] &= np.uint8(~bit & 0xFF)
        lut = np.where(_TOP_BIT > 0, _TOP_BIT + g0, 0).astype(np.uint8)
        lab = cv2.transpose(cv2.LUT(inside[:, :H], lut))
        np.maximum(out, lab, out=out)      # later meshes have higher labels: they paint over
    return out
