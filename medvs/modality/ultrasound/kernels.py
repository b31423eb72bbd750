"""Compiled scatterer kernels of the B-mode synthesisers: one loop hash → position → weight → splat.

The 2D slice (:class:`~medvs.modality.ultrasound.speckle.SpeckleModel`) and the 3D volume
(:class:`~medvs.modality.ultrasound.us3d.VolumeModel`) walk the same tissue lattice: cells of side
``h`` in the phantom frame, one scatterer each, whose jitter, amplitude and presence are the 32 bits
of :func:`~medvs.modality.ultrasound.speckle.cell_hash` (the numpy reference these kernels are tested
against). The callers enumerate the lattice *columns* (a few thousand, in numpy); a kernel visits
the cells of each column in order and adds every scatterer's complex amplitude
``a · E(label) · [elevation profile] · exp(−i k₂ r)`` to its grid: bilinearly on the 2D scan grid,
trilinearly in the volume.

Compiled by numba (``cache=True``: a process reuses the machine code of the last one), without
``parallel`` (the pool's workers share the cores, and a sum in threads has no fixed order) and
without ``fastmath`` (no reassociation, no contraction to FMA): each bin adds its sources in the
order of the columns and of the cells along them, so a pose gives the same bits in every process.
Positions and weights are float64; the 2D accumulator is complex128 (rounded to float32 once, by the
caller), the 3D one float32 (≈ 10 terms a voxel).

This module imports numba: the synthesisers import it when a model makes its first image.
"""
from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .speckle import HASH_PRIMES, KEEP_SALT

__all__ = ["add_axial", "add_bilinear", "envelope_3d", "lattice_points", "line_crossings", "splat_2d", "splat_3d",
           "sum_down"]

_M32 = np.uint64(0xFFFFFFFF)
_PRIMES = np.array(HASH_PRIMES, np.uint64)
_KEEP = np.uint64(KEEP_SALT)
#: exp(2πi k/N_CIS), k = 0 … N_CIS: the table :func:`_cis` corrects by a Taylor series.
N_CIS = 1024
_CIS = np.exp(2j * np.pi * np.arange(N_CIS + 1) / N_CIS)
_COS, _SIN = _CIS.real.copy(), _CIS.imag.copy()


@njit(cache=True)
def _mix32(x):
    """lowbias32 of a uint64 holding 32 bits (speckle._mix32's finaliser; products < 2⁶⁴, then masked)."""
    x ^= x >> np.uint64(16)
    x = (x * np.uint64(0x7FEB352D)) & _M32
    x ^= x >> np.uint64(15)
    x = (x * np.uint64(0x846CA68B)) & _M32
    x ^= x >> np.uint64(16)
    return x


@njit(cache=True)
def _column(k, cols, k0, axes, R, t, h, seed):
    """Column ``k``'s share of its cells' hash (the a and b indices' terms and the seed) and the probe-frame
    position (m) of its first cell's corner plus the half-step of the jitter bytes."""
    a, b, c = axes[0], axes[1], axes[2]
    hcol = seed ^ ((np.uint64(cols[k, 0] & 0xFFFFFFFF) * _PRIMES[a]) & _M32) \
        ^ ((np.uint64(cols[k, 1] & 0xFFFFFFFF) * _PRIMES[b]) & _M32)
    base = np.empty(3)
    for j in range(3):
        base[j] = t[j] + R[j, a] * (cols[k, 0] * h) + R[j, b] * (cols[k, 1] * h) + R[j, c] * (k0[k] * h) \
            + (R[j, 0] + R[j, 1] + R[j, 2]) * (0.5 * h / 256.0)
    return hcol, base[0], base[1], base[2]


@njit(cache=True)
def _cell(hcol, Ic, i, x0, y0, z0, R, Rc, h):
    """The scatterer of the cell ``i`` steps along a column (index ``Ic`` on axis c, :func:`_column`'s ``hcol``
    and base x0, y0, z0): its 32 hash bits (:func:`~medvs.modality.ultrasound.speckle.cell_hash`) and
    probe-frame x, y, z (m), the jitter bytes j placing it at (I + (j + ½)/256)·h along each phantom axis."""
    bits = _mix32(hcol ^ ((np.uint64(Ic & 0xFFFFFFFF) * Rc) & _M32))
    b = np.int64(bits)                            # int64 → float64 is one instruction, uint64 is not
    j0, j1, j2 = float(b & 255) * (h / 256.0), float((b >> 8) & 255) * (h / 256.0), \
        float((b >> 16) & 255) * (h / 256.0)
    s = i * h
    return (bits, x0 + R[0, 0] * j0 + R[0, 1] * j1 + R[0, 2] * j2 + R[0, 3] * s,
            y0 + R[1, 0] * j0 + R[1, 1] * j1 + R[1, 2] * j2 + R[1, 3] * s,
            z0 + R[2, 0] * j0 + R[2, 1] * j1 + R[2, 2] * j2 + R[2, 3] * s)


@njit(cache=True)
def _with_step(R, axes):
    """R (3, 3) with its column of the walked axis c appended, (3, 4): the step of :func:`_cell`."""
    Rs = np.empty((3, 4))
    Rs[:, :3] = R
    Rs[:, 3] = R[:, axes[2]]
    return Rs


@njit(cache=True)
def _cis(ph):
    """cos and sin of ``ph`` (rad) within 1e-12 at |ph| < 10⁴: the table entry at the turn's 1/N_CIS below
    it, turned by the rest δ < 2π/N_CIS through exp(iδ) to δ⁴ (δ⁵/120 < 1e-13). Five times faster
    than libm's sin and cos of the phases a scan line reaches (≈ 10³ rad), which cost most of a kernel."""
    u = ph * (N_CIS / (2.0 * math.pi))
    k = math.floor(u)
    d = (u - k) * (2.0 * math.pi / N_CIS)
    j = int(k) & (N_CIS - 1)
    d2 = d * d
    c = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0))
    s = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)))
    return _COS[j] * c - _SIN[j] * s, _SIN[j] * c + _COS[j] * s


@njit(cache=True)
def _amplitude(bits):
    """Bits 24–31 as a uniform amplitude of unit variance."""
    return float(np.int64(bits >> np.uint64(24))) * (2.0 * math.sqrt(3.0) / 255.0) - math.sqrt(3.0)


@njit(cache=True)
def _kept(bits, keep32):
    """The presence draw of a scatterer against its tissue's 32-bit threshold."""
    return _mix32(bits ^ _KEEP) < np.uint64(keep32)


@njit(cache=True)
def _scan(X, Y, grid):
    """Probe (x, y) → scan-grid column, row and depth r (SpeckleModel.to_scan); ``grid`` as in :func:`splat_2d`."""
    if grid[0] == 0.0:
        return X * grid[1] + grid[2], Y * grid[3], Y
    yc = Y + grid[4]
    r = math.hypot(X, yc) - grid[4]
    return (math.atan2(X, yc) + grid[5]) * grid[6], r * grid[3], r


@njit(cache=True)
def lattice_points(cols, k0, cnt, axes, R, t, h, seed):
    """Every cell of the columns, in the kernels' order: (n, 3) probe-frame positions (m) and (n,) hash bits.

    ``cols`` (m, 2) int64: the cell index of each column along phantom axes ``axes[0]``, ``axes[1]``;
    its cells run along ``axes[2]`` from ``k0`` (m,), ``cnt`` (m,) of them.

    Examples
    --------
    >>> import numpy as np
    >>> from medvs.modality.ultrasound.speckle import cell_hash
    >>> cols, k0, cnt = np.array([[3, -2]]), np.array([5]), np.array([2])
    >>> P, bits = lattice_points(cols, k0, cnt, np.array([0, 1, 2]), np.eye(3), np.zeros(3), 1e-3, np.uint64(7))
    >>> bool(np.all(bits == cell_hash(np.int32(3), np.int32(-2), np.array([5, 6], np.int32), 7)))
    True
    >>> np.floor(P / 1e-3).astype(int).tolist()          # each scatterer inside its cell
    [[3, -2, 5], [3, -2, 6]]
    """
    n = 0
    for k in range(len(cnt)):
        n += cnt[k]
    P = np.empty((n, 3))
    bits = np.empty(n, np.uint32)
    Rs, Pc = _with_step(R, axes), _PRIMES[axes[2]]
    j = 0
    for k in range(len(cnt)):
        hcol, x0, y0, z0 = _column(k, cols, k0, axes, R, t, h, seed)
        for i in range(cnt[k]):
            b, P[j, 0], P[j, 1], P[j, 2] = _cell(hcol, k0[k] + i, i, x0, y0, z0, Rs, Pc, h)
            bits[j] = b
            j += 1
    return P, bits


@njit(cache=True)
def splat_2d(acc, cols, k0, cnt, axes, R, t, h, seed, grid, lab, echo, keep32, sparse, reach, el_scale, k2):
    """Add the scatterers of the lattice columns to the scan grid's IQ, bilinearly.

    Parameters
    ----------
    acc : ndarray (2 ns nl,) float64
        The complex128 accumulator (ns, nl) viewed as float64 (re, im interleaved), added to.
    cols, k0, cnt, axes : ndarray of int64
        The columns, as :func:`lattice_points`.
    R, t : ndarray (3, 3), (3,)
        cTo: phantom → probe.
    h : float
        Cell side (m).
    seed : uint64
        The 32-bit hash seed.
    grid : ndarray (7,)
        convex (0 or 1), 1/pixel, cu, 1/dr, radius, fov/2, 1/dθ (the scan grid of ``SpeckleModel``).
    lab : ndarray (ns, nl) uint8
        Labels on the scan grid; a scatterer takes the label of its nearest sample (as in 3D).
    echo : ndarray float64, keep32 : ndarray uint32
        Echogenicity and presence threshold by label.
    sparse : bool
        Whether to draw the presence.
    reach, el_scale, k2 : float
        Half-thickness of the slab (m), −1/(2σe²) (m⁻²), round-trip wavenumber (rad/m).
    """
    ns, nl = lab.shape
    Rs, Pc = _with_step(R, axes), _PRIMES[axes[2]]
    for k in range(len(cnt)):
        hcol, x0, y0, z0 = _column(k, cols, k0, axes, R, t, h, seed)
        for i in range(cnt[k]):
            bits, X, Y, Z = _cell(hcol, k0[k] + i, i, x0, y0, z0, Rs, Pc, h)
            if not abs(Z) < reach:
                continue
            col, row, r = _scan(X, Y, grid)
            c0, r0 = math.floor(col), math.floor(row)
            if not (c0 >= 0 and c0 <= nl - 2 and r0 >= 0 and r0 <= ns - 2):
                continue
            c0i, r0i = int(c0), int(r0)
            fc, fr = col - c0, row - r0
            lb = lab[r0i + (fr >= 0.5), c0i + (fc >= 0.5)]       # the nearest sample's tissue
            if sparse and not _kept(bits, keep32[lb]):
                continue
            w = _amplitude(bits) * echo[lb] * math.exp(Z * Z * el_scale)
            cs, sn = _cis(k2 * r)
            wr, wi = w * cs, -w * sn
            q = 2 * (r0i * nl + c0i)
            for dq, b in ((0, (1.0 - fc) * (1.0 - fr)), (2, fc * (1.0 - fr)),
                          (2 * nl, (1.0 - fc) * fr), (2 * nl + 2, fc * fr)):
                acc[q + dq] += b * wr
                acc[q + dq + 1] += b * wi


@njit(cache=True)
def add_bilinear(acc, nl, idx, b00, b01, b10, b11, amp):
    """Add complex sources ``amp`` at flat top-left samples ``idx`` of a grid ``nl`` wide, with their four
    bilinear weights, to ``acc`` (complex128 viewed as float64, as :func:`splat_2d`), in order."""
    for s in range(len(idx)):
        q = 2 * idx[s]
        wr, wi = amp[s].real, amp[s].imag
        for dq, b in ((0, b00[s]), (2, b01[s]), (2 * nl, b10[s]), (2 * nl + 2, b11[s])):
            acc[q + dq] += b * wr
            acc[q + dq + 1] += b * wi


@njit(cache=True)
def _corners(g, n):
    """The first of the two voxels of a linear splat at coordinate ``g`` ∈ (−1, n) on an axis of ``n`` ≥ 2
    voxels, and the weights max(0, 1 − |g − j|) of it and the next: within a voxel of the axis' ends the
    pair is the axis' end pair, so both stay inside (one with weight 0) and lie next to each other."""
    i = min(max(int(math.floor(g)), 0), n - 2)
    return i, np.float32(max(0.0, 1.0 - abs(g - i))), np.float32(max(0.0, 1.0 - abs(g - i - 1)))


@intrinsic
def _add4(typingctx, out, q, b, x, y):
    """``out[q:q + 4] += (b · x) · y`` in one 4-wide float32 vector operation: ``out`` a contiguous float32
    array, ``x``, ``y`` 4-tuples of float32, ``b`` a float32 taken for each lane. Each lane rounds as the
    scalar ``out[q + d] += (b * x[d]) * y[d]`` does (the same bits); LLVM does not vectorise those itself."""
    if not (isinstance(out, types.Array) and out.dtype == types.float32 and out.layout == "C"
            and all(isinstance(v, types.UniTuple) and v.count == 4 and v.dtype == types.float32 for v in (x, y))):
        return None
    v4 = ir.VectorType(ir.FloatType(), 4)

    def codegen(context, builder, sig, args):
        def vec(lanes):
            v = ir.Constant(v4, ir.Undefined)
            for d, lane in enumerate(lanes):
                v = builder.insert_element(v, lane, ir.Constant(ir.IntType(32), d))
            return v

        arr, at, bv, xt, yt = args
        ptr = builder.bitcast(builder.gep(context.make_array(sig.args[0])(context, builder, arr).data, [at]),
                              v4.as_pointer())
        xv, yv = (vec([builder.extract_value(t, d) for d in range(4)]) for t in (xt, yt))
        add = builder.fmul(builder.fmul(vec([bv] * 4), xv), yv)
        builder.store(builder.fadd(builder.load(ptr, align=4), add), ptr, align=4)
        return context.get_dummy_value()

    return types.void(out, q, b, x, y), codegen


@njit(cache=True)
def splat_3d(iq, pad, cols, k0, cnt, axes, R, t, h, seed, cu, cw, inv_vox, lab, echo, keep32, sparse, k2):
    """Add the scatterers of the lattice columns to the volume's IQ, trilinearly (sub-voxel).

    ``iq`` (nz, ny + 2 pad, nx, 2) float32: the slices with ``pad`` rows of axial border each side,
    added to (voxel (w, v, u) at ``iq[w, v + pad, u]``). A scatterer at voxel coordinates
    g = (x/voxel + cu, y/voxel, z/voxel + cw) adds to the eight voxels around it those weights of the
    corners in the box, and takes the label of its nearest voxel in the box (a scatterer within a voxel
    outside the box still adds its share to the box's edge: nothing jumps in as the probe moves).
    The other arguments as :func:`splat_2d`; ``lab`` (nz, ny, nx).
    """
    nz, ny, nx = lab.shape
    out = iq.reshape(-1)
    flat = lab.reshape(-1)
    sy, sz = 2 * nx, 2 * nx * (ny + 2 * pad)                 # float32 strides of a row and a slice
    Rs, Pc = _with_step(R, axes), _PRIMES[axes[2]]
    # A column's scatterers are weighted first, then added: the additions' loop is short and the
    # processor overlaps more of it (12 % faster; the same sums in the same order).
    m = 1
    for k in range(len(cnt)):
        m = max(m, cnt[k])
    Q = np.empty(m, np.uint64)                              # unsigned indices: no negative-index wrap
    Wt = np.empty((m, 8), np.float32)
    usy, usz = np.uint64(sy), np.uint64(sz)
    for k in range(len(cnt)):
        hcol, x0, y0, z0 = _column(k, cols, k0, axes, R, t, h, seed)
        n = 0
        for i in range(cnt[k]):
            bits, X, Y, Z = _cell(hcol, k0[k] + i, i, x0, y0, z0, Rs, Pc, h)
            gx, gy, gz = X * inv_vox + cu, Y * inv_vox, Z * inv_vox + cw
            if not (gx > -1.0 and gx < nx and gy > -1.0 and gy < ny and gz > -1.0 and gz < nz):
                continue
            lb = flat[(min(max(int(math.floor(gz + 0.5)), 0), nz - 1) * ny
                       + min(max(int(math.floor(gy + 0.5)), 0), ny - 1)) * nx
                      + min(max(int(math.floor(gx + 0.5)), 0), nx - 1)]
            if echo[lb] == 0.0 or (sparse and not _kept(bits, keep32[lb])):
                continue
            w = _amplitude(bits) * echo[lb]
            cs, sn = _cis(k2 * Y)
            wr, wi = np.float32(w * cs), np.float32(-w * sn)
            u0, bx0, bx1 = _corners(gx, nx)
            v0, by0, by1 = _corners(gy, ny)
            w0, bz0, bz1 = _corners(gz, nz)
            Q[n] = np.uint64(w0 * sz + (v0 + pad) * sy + 2 * u0)
            Wt[n, 0], Wt[n, 1], Wt[n, 2], Wt[n, 3] = bz0 * by0, bz0 * by1, bz1 * by0, bz1 * by1
            Wt[n, 4], Wt[n, 5], Wt[n, 6], Wt[n, 7] = bx0, bx1, wr, wi
            n += 1
        # float32 products and sums: the accumulator's precision, no conversions. A row's two voxels
        # (re, im, re, im) are one 4-wide vector (8 % faster than scalars: the same bits).
        for j in range(n):
            bx0, bx1, wr, wi = Wt[j, 4], Wt[j, 5], Wt[j, 6], Wt[j, 7]
            xx, ww, q = (bx0, bx0, bx1, bx1), (wr, wi, wr, wi), Q[j]
            _add4(out, q, Wt[j, 0], xx, ww)
            _add4(out, q + usy, Wt[j, 1], xx, ww)
            _add4(out, q + usz, Wt[j, 2], xx, ww)
            _add4(out, q + usz + usy, Wt[j, 3], xx, ww)


@njit(cache=True)
def add_axial(iq, pad, u, w, v, amp):
    """Add complex sources ``amp`` on the scan lines (u, w) at sub-voxel depths ``v`` (voxels), linearly between
    the two voxels around each (those in the volume), to ``iq`` as :func:`splat_3d`'s, in order."""
    ny = iq.shape[1] - 2 * pad
    for s in range(len(v)):
        j = math.floor(v[s])
        f = v[s] - j
        j = int(j)
        for dj, b in ((0, 1.0 - f), (1, f)):
            if 0 <= j + dj < ny:
                iq[w[s], j + dj + pad, u[s], 0] += b * amp[s].real
                iq[w[s], j + dj + pad, u[s], 1] += b * amp[s].imag


@njit(cache=True)
def envelope_3d(iq, pad, gain, row_gain):
    """The envelope |IQ| · gain · row_gain of ``iq`` as :func:`splat_3d`'s, written into ``gain``
    (nz, ny, nx) float32 and returned; ``row_gain`` (ny,) float32 by depth (the TGC).

    The float32 operations of numpy's ``sqrt(re² + im²) · gain · row_gain`` in its order (the same
    bits) in one pass: numpy's passes over the strided re and im planes cost ten times as much.

    Examples
    --------
    >>> iq = np.zeros((1, 3, 1, 2), np.float32)
    >>> iq[0, 1, 0] = 3.0, 4.0
    >>> envelope_3d(iq, 1, np.full((1, 1, 1), 2.0, np.float32), np.ones(1, np.float32)).tolist()
    [[[10.0]]]
    """
    nz, ny, nx = gain.shape
    for w in range(nz):
        for v in range(ny):
            src, dst, g = iq[w, v + pad].reshape(-1), gain[w, v], row_gain[v]    # rows: a 2× faster loop
            for u in range(nx):
                re, im = src[2 * u], src[2 * u + 1]
                dst[u] = np.sqrt(re * re + im * im) * dst[u] * g
    return gain


@njit(cache=True)
def sum_down(a):
    """The running sums of ``a`` (n, rows, m) down axis 1, in place and returned: row j becomes
    a[:, 0] + … + a[:, j], added row by row in that order (numpy's ``a[:, j] += a[:, j − 1]`` loop's bits,
    four times faster; integers wrap as numpy's do).

    Examples
    --------
    >>> sum_down(np.ones((1, 3, 2), np.float32))[0].tolist()
    [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]
    """
    n, rows, m = a.shape
    for i in range(n):
        for j in range(1, rows):
            up, row = a[i, j - 1], a[i, j]
            for k in range(m):
                row[k] += up[k]
    return a


@njit(cache=True)
def line_crossings(U, W, gv, F, nu, nw):
    """Where the scan lines (u, w) = integer (column, slice) cross a mesh's faces: u, w (int64), depth v
    (float64) and face index (int64) of each crossing, face by face, then slice by slice and column by
    column within the face's bounding box.

    ``U``, ``W`` (m, 3): each face's vertices' column and slice coordinates (the lines at integers, jittered
    off the vertices by the caller), ``gv`` (n,) the vertices' depths, ``F`` (m, 3) the faces, ``nu``, ``nw``
    the lines a side. A line crosses a face when its barycentric coordinates l1, l2 in the projected
    triangle are ≥ 0 with l1 + l2 ≤ 1 (a face seen edge-on, det = 0, by none); v interpolates the
    vertices' depths. Ten times faster than the numpy passes over every face's bounding box it replaced
    (the same arithmetic, the same arrays).

    Examples
    --------
    >>> U = np.array([[-0.5, 2.5, -0.5]]); W = np.array([[-0.5, -0.5, 2.5]])
    >>> u, w, v, f = line_crossings(U, W, np.array([1.0, 1.0, 4.0]), np.array([[0, 1, 2]]), 8, 8)
    >>> list(zip(u.tolist(), w.tolist()))          # the lines in the triangle u + w ≤ 2
    [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (0, 2)]
    >>> v.tolist()[:2], v.tolist()[-1]             # depth 1 + 3 · l2, l2 = (w + ½)/3
    ([1.5, 1.5], 3.5)
    """
    m = len(F)
    box = np.empty((m, 4), np.int64)                        # first and last line of the bounding box
    total = 0
    for f in range(m):
        lo_u, hi_u = min(min(U[f, 0], U[f, 1]), U[f, 2]), max(max(U[f, 0], U[f, 1]), U[f, 2])
        lo_w, hi_w = min(min(W[f, 0], W[f, 1]), W[f, 2]), max(max(W[f, 0], W[f, 1]), W[f, 2])
        box[f, 0], box[f, 1] = int(min(max(math.ceil(lo_u), 0.0), nu)), int(min(max(math.floor(hi_u), -1.0), nu - 1))
        box[f, 2], box[f, 3] = int(min(max(math.ceil(lo_w), 0.0), nw)), int(min(max(math.floor(hi_w), -1.0), nw - 1))
        total += max(0, box[f, 1] - box[f, 0] + 1) * max(0, box[f, 3] - box[f, 2] + 1)
    u_out, w_out, v_out, f_out = (np.empty(total, np.int64), np.empty(total, np.int64), np.empty(total),
                                  np.empty(total, np.int64))
    n = 0
    for f in range(m):
        e1u, e1w = U[f, 1] - U[f, 0], W[f, 1] - W[f, 0]
        e2u, e2w = U[f, 2] - U[f, 0], W[f, 2] - W[f, 0]
        det = e1u * e2w - e1w * e2u
        if det == 0:
            continue
        g0 = gv[F[f, 0]]
        g1, g2 = gv[F[f, 1]] - g0, gv[F[f, 2]] - g0
        for w in range(box[f, 2], box[f, 3] + 1):
            pw = w - W[f, 0]
            for u in range(box[f, 0], box[f, 1] + 1):
                pu = u - U[f, 0]
                l1 = (pu * e2w - pw * e2u) / det
                l2 = (e1u * pw - e1w * pu) / det
                if l1 >= 0 and l2 >= 0 and l1 + l2 <= 1:
                    u_out[n], w_out[n], v_out[n], f_out[n] = u, w, g0 + l1 * g1 + l2 * g2, f
                    n += 1
    return u_out[:n], w_out[:n], v_out[:n], f_out[:n]
