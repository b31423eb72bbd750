"""The compiled scatterer kernel of the 2D probe against a brute-force numpy reference (issue 19)."""
import numpy as np
import pytest

from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.kernels import splat_2d
from medvs.modality.ultrasound.speckle import cell_hash
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.phantom import load_phantom


@pytest.mark.parametrize("geometry", ["linear", "convex"])
def test_the_2d_kernel_adds_what_numpy_adds_scatterer_by_scatterer(geometry):
    """A few hundred cells of the lattice (80 columns of a small probe's slab): their hash from
    cell_hash, positions, echogenicity, elevation profile, phase and bilinear weights in float64 numpy, summed
    by np.add.at; the kernel's accumulator equals it to rounding. A label per sample that differs (a half-gel,
    half-lesion grid) checks that each scatterer takes the label of its top-left sample."""
    extra = {"geometry": "convex", "radius": 0.02, "fov": 0.6} if geometry == "convex" else {}
    m = Us2d(Us2dParams(depth=0.008, width=0.008, **extra), load_phantom("lesion_gel"), None).model
    cTo = T_from_pose([0.0004, -0.002, 0.0003], [1.5, 0.1, -0.2])
    cols, k0, cnt, axes = m._columns(cTo)
    mid = slice(len(cnt) // 2 - 40, len(cnt) // 2 + 40)                 # columns through the image
    cols, k0, cnt = cols[mid], k0[mid], cnt[mid]
    ns, nl = m.n_samples, m.n_lines
    lab = np.ones((ns, nl), np.uint8)
    lab[:, nl // 2:] = 2
    acc = np.zeros(ns * nl, complex)
    p = m.p
    grid = np.array([float(m.convex), 1 / m.pixel, m.cu, 1 / m.dr, p.radius if m.convex else 0.0,
                     p.fov / 2 if m.convex else 0.0, 1 / m.dtheta if m.convex else 0.0])
    splat_2d(acc.view(np.float64), cols, k0, cnt, axes, cTo[:3, :3], cTo[:3, 3], m.cell, np.uint64(m.seed),
             grid, lab, m.echo, m.keep32, m.sparse, m.reach, -0.5 / m.sigma_e ** 2, m.k2)
    # The cells of the columns, and their scatterers, by numpy alone.
    I = np.zeros((3, int(cnt.sum())), np.int64)
    I[axes[0]] = np.repeat(cols[:, 0], cnt)
    I[axes[1]] = np.repeat(cols[:, 1], cnt)
    I[axes[2]] = np.concatenate([np.arange(a, a + n) for a, n in zip(k0, cnt)])
    bits = cell_hash(*(I.astype(np.int32)), m.seed)
    P = np.stack([(I[j] + (((bits >> np.uint32(8 * j)) & np.uint32(255)) + 0.5) / 256) * m.cell for j in range(3)])
    X, Y, Z = cTo[:3, :3] @ P + cTo[:3, 3:]
    col, row, r = m.to_scan(X, Y)
    c0, r0 = np.floor(col), np.floor(row)
    ok = (np.abs(Z) < m.reach) & (c0 >= 0) & (c0 <= nl - 2) & (r0 >= 0) & (r0 <= ns - 2)
    assert ok.sum() > 100
    c0, r0, fc, fr = c0[ok].astype(int), r0[ok].astype(int), (col - c0)[ok], (row - r0)[ok]
    amp = ((bits[ok] >> np.uint32(24)) * (2 * np.sqrt(3.0) / 255) - np.sqrt(3.0)) * m.echo[lab[r0 + (fr >= 0.5), c0 + (fc >= 0.5)]]
    a = amp * np.exp(-Z[ok] ** 2 / (2 * m.sigma_e ** 2)) * np.exp(-1j * m.k2 * r[ok])
    ref = np.zeros((ns, nl), complex)
    for dr, dc, w in ((0, 0, (1 - fc) * (1 - fr)), (0, 1, fc * (1 - fr)), (1, 0, (1 - fc) * fr), (1, 1, fc * fr)):
        np.add.at(ref, (r0 + dr, c0 + dc), w * a)
    assert np.abs(acc - ref.ravel()).max() < 1e-12 * np.abs(ref).max()
    assert np.abs(ref).max() > 0.5


_IMAGES = """
import zlib, numpy as np
from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.modality.ultrasound.us3d import Us3d, Us3dParams
from medvs.phantom import load_phantom
ph = load_phantom("lesion_gel")
cTo = T_from_pose([0.0003, -0.002, 0.0001], [1.5, 0.05, 0.1])
a = Us2d(Us2dParams(depth=0.01, width=0.01), ph, None).acquire(cTo, 0.0).image("envelope")
b = Us3d(Us3dParams(width=0.008, depth=0.008, elevation=0.008), ph, None)._frame(cTo, 0.0, 0.002).image("envelope")
print(zlib.crc32(a.tobytes()), zlib.crc32(b.tobytes()))
"""


def test_another_process_makes_the_same_images_bit_for_bit():
    """The kernels' sums run in a fixed order, without threads or fast-math: a slice and a volume made in a
    new process (which loads the compiled kernels from numba's cache) equal this process's, bit for bit."""
    import subprocess
    import sys

    ns = {}
    exec(compile(_IMAGES.replace("print(", "out = ("), "images", "exec"), ns)
    other = subprocess.run([sys.executable, "-c", _IMAGES], capture_output=True, text=True, check=True)
    assert other.stdout.split() == [str(v) for v in ns["out"]]
