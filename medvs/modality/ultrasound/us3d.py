"""3D ultrasound probe (matrix or motorised array, box or pyramidal field of view): B-mode volumes with
coherent speckle.

Probe frame as the 2D probe: x lateral, y axial (depth, +y into the tissue), z
elevation; the probe face is y = 0 and the volume the box
``|x| ≤ width/2, 0 ≤ y ≤ depth, |z| ≤ elevation/2`` sampled by cubic voxels
(:class:`~medvs.modality.ultrasound.frame3d.Us3dFrame` for the indexing). In a box field
of view every voxel column (u, w) is a scan line along +y; in a pyramid
(``fov_shape``) the lines leave an apex behind the face, only the voxels inside
are imaged, and the transmission runs along the lines (docs/us3d.md, "Field of view").

The volume is made by the 2D probe's convolution model
(:mod:`medvs.modality.ultrasound.speckle`), in 3D and with the same tissue: the same
tissue tables, the same scatterer lattice and hash (a 2D probe and a 3D probe
of the same phantom see the same scatterers), the same specular law and the same
log compression.

1. **Labels** by ray parity along each scan line: every triangle is rasterised
   on the (x, z) grid of the columns, its crossing depth toggles the parity of
   the voxels under it (even-odd, as the 2D scanline fill); meshes are painted
   in file order.
2. **Scatterers** of the lattice cells in and around the box (columns of cells
   along the phantom axis nearest the probe's x, clipped to the box grown by a
   voxel), each added as ``a · E(label) · exp(−2ik y)`` trilinearly to the
   eight voxels around it (sub-voxel: the volume changes continuously with the
   pose), by a compiled kernel (:mod:`medvs.modality.ultrasound.kernels`).
3. **Specular echoes** where a scan line crosses a mesh surface:
   ``R = |Z₂ − Z₁|/(Z₂ + Z₁)`` times cos² of the incidence (|n_y|²), one source
   per column and crossing at its depth (linearly between two voxels), as the
   2D probe's line sources add up at normal incidence.
4. **PSF** separable: axial Gaussian envelope (bandwidth; σ at least
   ``AXIAL_SIGMA_MIN_VOX`` = 0.6 voxel: the voxel bounds the axial resolution),
   lateral Gaussian of FWHM λ·F#, elevation Gaussian of FWHM ``elevation_fwhm``
   (``cv2.sepFilter2D`` on the slices, then along z).
5. **Along each scan line** the round-trip attenuation and the boundary losses
   ``1 − R²`` (a needle or a bone shadows what lies under it), TGC, envelope,
   log compression.
"""
from __future__ import annotations

import math
from functools import partial
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ...errors import FeatureLost
from ...registry import register
from ...figures.views import (DESIRED_BGR, MEASURED_BGR, VIEW_FONT, Shape, draw_shape, fit_line, fit_lines,
                              magnification)
from .frame3d import Us3dFrame
from .probe import UsProbe, UsProbeParams

__all__ = ["Us3d", "Us3dParams", "VolumeModel", "echo_radius", "tube_surface"]

#: Largest volume side and voxel count: a volume costs ≈ 40 B a voxel to synthesise.
MAX_SIDE_VOX = 256
MAX_VOXELS = 160 ** 3
#: Each slice of a view is enlarged by a whole factor until its volume's longest axis is this long (px).
SLICE_MIN_SIDE = 256
#: Narrowest column (px) of a slice in a view: its name on two lines, its axes and a scale bar fit.
SLICE_MIN_COLUMN = 120
#: Height (px) of the band under each slice of a view: its axes and scale bar.
AXES_BAND = 40
#: The probe axes along the columns and the rows of each slice of a view.
SLICE_AXES = {"slice_xy": ("x", "y"), "slice_zy": ("z", "y"), "slice_xz": ("x", "z")}
#: Scatterers per tile of neighbouring lattice columns: the voxels a tile adds to stay in the L2 cache.
SCATTER_CHUNK = 32768
#: Smallest axial σ of the PSF, in voxels: a narrower pulse is undersampled by the voxel grid (its
#: speckle would change by more than 10 % in correlation for a quarter-voxel shift of the probe; at
#: 0.6, with the linear splat, the correlation is exp(−0.25²/(2(0.6² + 1/6))) = 0.94).
AXIAL_SIGMA_MIN_VOX = 0.6
#: Most rays a pyramid's transmission may follow, per voxel column of the box (a fan near 180° with its apex
#: at the face would need billions of ray samples).
MAX_RAYS_PER_COLUMN = 16
#: Off-grid shift of the scan-line positions (in voxels) in the triangle test: a line through a
#: shared edge or vertex of an axis-aligned mesh would otherwise be counted by both triangles or by none.
_LINE_JITTER = (1.234567e-6, 2.345678e-6)


class Us3dParams(UsProbeParams):
    type: Literal["us3d"] = "us3d"
    mode: Literal["ideal", "image"] = Field(
        "ideal", description="ideal: features from the label volume; image: from the B-mode volume")
    width: float = Field(0.032, gt=0.0, le=0.2, description="lateral extent x of the box field of view (m)")
    depth: float = Field(0.032, gt=0.0, le=0.2, description="axial extent y (m), from the probe face")
    elevation: float = Field(0.032, gt=0.0, le=0.2, description="elevation extent z (m)")
    voxel_size: float = Field(0.0005, ge=1e-4, le=0.005, description="cubic voxel side (m), 0.1 … 5 mm")
    f0_mhz: float = Field(2.5, ge=0.5, le=50.0, description="centre frequency f0 (MHz), 0.5 … 50")
    f_number: float = Field(3.0, ge=0.5, le=20.0, description="F# of the lateral focus: lateral FWHM = λ·F#")
    fov_shape: Literal["box", "pyramid"] = Field(
        "box", description="box: every voxel column is a scan line along +y; pyramid: the scan lines fan out from "
                           "an apex behind the face, and the voxels of the box outside the pyramid are not imaged")
    fov_lateral: float = Field(math.radians(60.0), gt=0.0, lt=math.pi,
                               description="pyramid: opening angle in the x-y plane (rad, `fov_lateral_deg` "
                                           "allowed), 0 … 180° exclusive")
    fov_elevation: float = Field(math.radians(60.0), gt=0.0, lt=math.pi,
                                 description="pyramid: opening angle in the z-y plane (rad, `fov_elevation_deg` "
                                             "allowed), 0 … 180° exclusive")
    apex_offset: float = Field(0.0, ge=0.0, le=0.2,
                               description="pyramid: distance of its apex behind the probe face (m), at "
                                           "y = −apex_offset; 0: a phased array's point apex")
    default_rate_hz = 10.0

    @model_validator(mode="after")
    def _voxels(self):
        n = [round(e / self.voxel_size) for e in (self.width, self.depth, self.elevation)]
        if max(n) > MAX_SIDE_VOX or math.prod(n) > MAX_VOXELS or min(n) < 8:
            raise ValueError(f"width, depth and elevation over voxel_size make a volume of 8 … {MAX_SIDE_VOX} "
                             f"voxels a side and ≤ {MAX_VOXELS} voxels, not {n[0]} × {n[1]} × {n[2]}")
        if self.fov_shape == "pyramid":
            nx, ny, nz = n
            a = self.apex_offset / self.voxel_size
            rays = math.prod(len(_ray_slopes(math.tan(f / 2), (m - 1) / 2.0, a, ny)[0])
                             for f, m in ((self.fov_lateral, nx), (self.fov_elevation, nz)))
            if rays > MAX_RAYS_PER_COLUMN * nx * nz:
                raise ValueError(f"a pyramid of at most {MAX_RAYS_PER_COLUMN} rays a voxel column "
                                 f"({MAX_RAYS_PER_COLUMN * nx * nz}), not {rays} "
                                 f"({math.degrees(self.fov_lateral):.0f}° × {math.degrees(self.fov_elevation):.0f}°, "
                                 f"apex {self.apex_offset * 1e3:g} mm behind the face): narrow its opening angles "
                                 "or move its apex back")
        return self


class VolumeModel:
    """The B-mode volume synthesiser of one 3D probe and one phantom (tables and kernels made once).

    Parameters
    ----------
    p : Us3dParams
    meshes : list of (trimesh.Trimesh, Tissue)
        The phantom's meshes (``phantom.meshes()``).
    seed : int
        The speckle seed (the 2D probe's: :func:`~medvs.modality.ultrasound.speckle.phantom_seed`).
    instrument_tissues : list of Tissue
        The tissues of the instruments given to :meth:`labels` and :meth:`synth` (``extra``), in order.

    Attributes
    ----------
    shape : (int, int, int)
        (nz, ny, nx).
    cu, cw : float
        Column of x = 0 and slice of z = 0.
    inside : ndarray (nz, ny, nx) of bool, or None
        The voxels a pyramidal field of view images (None: a box, every voxel).

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> ph = load_phantom("lesion_gel")
    >>> m = VolumeModel(Us3dParams(width=0.01, depth=0.01, elevation=0.01), ph.meshes(), 1)
    >>> lab, hits = m.labels(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]))
    >>> lab.shape, np.unique(lab).tolist()                # a 10 mm box of gel, above the lesion
    ((20, 20, 20), [1])
    >>> [len(h[0]) for h in hits]      # each of the 400 scan lines crosses both meshes twice, beyond the box
    [800, 800]
    >>> fan = VolumeModel(Us3dParams(width=0.01, depth=0.01, elevation=0.01, fov_shape="pyramid",
    ...                              fov_lateral=np.pi / 2, fov_elevation=np.pi / 2), ph.meshes(), 1)
    >>> round(float(fan.inside.mean()), 2)   # 90° × 90° from the face: (2y)² per row, all below half the depth
    0.64
    """

    def __init__(self, p, meshes, seed: int, instrument_tissues=()):
        from .speckle import SPEED_OF_SOUND, TissueTables, _gaussian_kernel, _splat_energy, axial_sigma

        self.p = p
        vox = self.voxel = p.voxel_size
        nx, ny, nz = (int(round(e / vox)) for e in (p.width, p.depth, p.elevation))
        self.shape = (nz, ny, nx)
        self.cu, self.cw = (nx - 1) / 2.0, (nz - 1) / 2.0
        self.meshes = [(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64),
                        np.asarray(m.face_normals, float)) for m, _ in meshes]
        # Instruments are labelled after the meshes, in the order of their tissues here.
        tt = self.tissue = TissueTables([t for _, t in meshes] + list(instrument_tissues), p.f0_mhz, seed)
        self.k2 = 4.0 * np.pi * p.f0_mhz * 1e6 / SPEED_OF_SOUND      # round-trip wavenumber 2k
        self.echo32 = tt.echo.astype(np.float32)
        self.att = (2.0 * tt.alpha_np * vox).astype(np.float32)      # round-trip loss per voxel (Np)
        Z = tt.impedance
        Rb = (Z[:, None] - Z[None, :]) / (Z[:, None] + Z[None, :])
        self.boundary_log = np.log(np.maximum(1.0 - Rb * Rb, 1e-6)).astype(np.float32)
        # −(loss into label l from label l0 above it) at l·L + l0, a cv2.LUT table (L ≤ 16 labels).
        L = len(Z)
        self.pair_loss = np.zeros(256, np.float32)
        self.pair_boundary, self.att_lut = np.zeros(256, np.float32), np.zeros(256, np.float32)
        if L * L <= 256:
            self.pair_loss[:L * L] = -(self.att[:, None] - self.boundary_log).ravel()
            self.pair_boundary[:L * L] = self.boundary_log.ravel()      # its two parts, for an oblique ray
            self.att_lut[:L] = self.att
        self.echo_lut = np.zeros(256, np.float32)               # label → echogenicity, for cv2.LUT
        self.echo_lut[:L] = self.echo32
        lam = SPEED_OF_SOUND / (p.f0_mhz * 1e6)
        # The voxel bounds the axial resolution (AXIAL_SIGMA_MIN_VOX).
        self.k_ax = _gaussian_kernel(max(axial_sigma(p.f0_mhz, p.bandwidth) / vox, AXIAL_SIGMA_MIN_VOX))
        self.k_lat = _gaussian_kernel(lam * p.f_number / 2.3548 / vox)
        self.k_el = _gaussian_kernel(p.elevation_fwhm / 2.3548 / vox)
        # RMS envelope of echogenicity-1 tissue: (voxel / cell)³ unit-variance scatterers per voxel
        # through the trilinear splat and the three kernels; the 0 dB of the log compression sits 20 dB
        # under white.
        self.ref = float(np.sqrt((vox / tt.cell) ** 3 * _splat_energy(self.k_ax) * _splat_energy(self.k_lat)
                                 * _splat_energy(self.k_el)))
        self._iq = None                                         # the IQ buffers, made by the first volume
        y = np.arange(ny) * vox
        self.tgc = (np.exp(2.0 * p.tgc_alpha * p.f0_mhz * 100.0 * np.log(10.0) / 20.0 * y) if p.tgc
                    else np.ones(ny)).astype(np.float32)                # (ny,): by depth
        self.inside = None                                      # the voxels imaged: all of the box
        if p.fov_shape == "pyramid":
            self._pyramid()

    def _pyramid(self):
        """The pyramid's voxels and its rays, made once: ``inside`` (nz, ny, nx) bool; the ray grid's samples
        ``_ray_voxel`` (flat voxel index per ray and row, nv = outside the box), path per row ``_ray_stretch``
        (voxels, (mz, 1, mx)), and ``_voxel_ray`` (flat ray-sample index per voxel, the last = none).

        The rays leave the apex (0, −a, 0) with slopes (x, z)/(y + a) on a grid spaced one voxel at half
        the depth; each row of a ray samples the voxel it crosses, and each voxel reads the nearest ray.
        """
        p, vox = self.p, self.voxel
        nz, ny, nx = self.shape
        a = p.apex_offset / vox                                  # in voxels
        tx, tz = math.tan(p.fov_lateral / 2), math.tan(p.fov_elevation / 2)
        v = np.arange(ny, dtype=float)
        # Voxel centres in voxels: x = u − cu, y = v, z = w − cw; inside when |x| ≤ (y + a) tan(θ/2), same in z.
        x, z = np.arange(nx) - self.cu, np.arange(nz) - self.cw
        r = v + a
        self._slopes = (tx, tz, a)
        self.inside = self._in_pyramid(np.arange(nx)[None, None, :], np.arange(nz)[:, None, None],
                                       v[None, :, None])
        (sz, step), (sx, _) = (_ray_slopes(t, c, a, ny) for t, c in ((tz, self.cw), (tx, self.cu)))
        mz, mx = len(sz), len(sx)
        # Each ray's samples: the voxel it crosses at row v (nearest, or the next one in where that is
        # outside: no false boundary with the unimaged voxels), or nv outside the box.
        u, w = (_inward(s[None, :] * r[:, None], r[:, None] * t, c) for s, t, c in ((sx, tx, self.cu),
                                                                                     (sz, tz, self.cw)))
        nv = nz * ny * nx
        ok = ((w >= 0) & (w < nz)).T[:, :, None] & ((u >= 0) & (u < nx))[None, :, :]
        idx = (w.T[:, :, None] * ny + np.arange(ny)[None, :, None]) * nx + u[None, :, :]
        self._ray_voxel = np.where(ok, idx, nv).reshape(-1)
        self._ray_stretch = np.sqrt(1.0 + sz[:, None, None] ** 2 + sx[None, None, :] ** 2).astype(np.float32)
        # Each voxel's nearest ray at its own row (the rays sample every row), or the one past the last.
        with np.errstate(divide="ignore", invalid="ignore"):
            jx = np.rint((x[None, :] / r[:, None] - sx[0]) / step)      # (ny, nx)
            jz = np.rint((z[None, :] / r[:, None] - sz[0]) / step)      # (ny, nz)
        jx = np.nan_to_num(jx, nan=(mx - 1) / 2).clip(0, mx - 1).astype(np.int64)
        jz = np.nan_to_num(jz, nan=(mz - 1) / 2).clip(0, mz - 1).astype(np.int64)
        ray = (jz.T[:, :, None] * ny + np.arange(ny)[None, :, None]) * mx + jx[None, :, :]
        self._voxel_ray = np.where(self.inside, ray, mz * ny * mx).reshape(-1)
        self._rays = (mz, ny, mx)

    def _in_pyramid(self, u, w, v):
        """Whether the points at column ``u``, slice ``w`` and depth ``v`` (voxels) are inside the pyramid."""
        tx, tz, a = self._slopes
        return (np.abs(u - self.cu) <= (v + a) * tx + 1e-9) & (np.abs(w - self.cw) <= (v + a) * tz + 1e-9)

    # -- labels ------------------------------------------------------------------------------------
    def _crossings(self, V, F, cTo):
        """Where the scan lines cross the mesh surface: column u, slice w, depth v (voxels), face index
        (:func:`~medvs.modality.ultrasound.kernels.line_crossings`)."""
        from .kernels import line_crossings

        R, t = cTo[:3, :3], cTo[:3, 3]
        Vc = V @ R.T + t
        inv = 1.0 / self.voxel
        gu = Vc[:, 0] * inv + self.cu - _LINE_JITTER[0]
        gw = Vc[:, 2] * inv + self.cw - _LINE_JITTER[1]
        gv = Vc[:, 1] * inv
        nz, _, nx = self.shape
        return line_crossings(gu[F], gw[F], gv, F, nx, nz)

    def _surfaces(self, cTo, extra):
        """``(V, F, N, T)`` of each mesh, then of each instrument surface: T maps its vertices to the probe."""
        eye = np.eye(4)
        return [m + (cTo,) for m in self.meshes] + [m + (eye,) for m in extra]

    def labels(self, cTo, extra=()):
        """The label volume (nz, ny, nx) uint8, and the surface crossings ``[(u, w, v, face, outer)]`` per mesh
        (``outer``: the label on the crossing's outer side).

        ``extra``: instrument surfaces ``(V, F, N)`` in the probe frame (:func:`tube_surface`), painted
        after the meshes, the j-th with label ``len(meshes) + 1 + j``. A pyramid's voxels outside it are 0:
        the features see no tissue the probe does not image.
        """
        from .kernels import sum_down

        nz, ny, nx = self.shape
        out = np.zeros(self.shape, np.uint8)
        hits = []
        for i, (V, F, _N, T) in enumerate(self._surfaces(cTo, extra)):
            u, w, v, f = self._crossings(V, F, T)
            # In a pyramid, only the crossings inside it make echoes; all of them count for the parity.
            keep = slice(None) if self.inside is None else self._in_pyramid(u, w, v)
            hits.append((u[keep], w[keep], v[keep], f[keep]))
            if not len(u):
                continue
            # Even-odd along each scan line: a crossing at depth v toggles the voxels from ceil(v) down.
            row = np.clip(np.ceil(v), 0, ny).astype(np.int64)
            w0, w1, u0, u1 = int(w.min()), int(w.max()) + 1, int(u.min()), int(u.max()) + 1
            sw, su = w1 - w0, u1 - u0
            par = np.zeros((sw, ny + 1, su), np.uint8)
            np.bitwise_xor.at(par.reshape(-1), ((w - w0) * (ny + 1) + row) * su + (u - u0), np.uint8(1))
            # The parity down each line: the low bit of the running count (uint8 sums wrap modulo 256).
            sum_down(par)
            np.copyto(out[w0:w1, :, u0:u1], np.uint8(i + 1), where=(par[:, :ny] & np.uint8(1)).view(bool))
        # Each crossing's tissue on its outer side (above it if the normal points up, −y, else below), read
        # before the pyramid's mask: at the fan's edge that voxel may lie outside it, and is not water.
        for k, ((u, w, v, f), (_V, _F, N, T)) in enumerate(zip(hits, self._surfaces(cTo, extra))):
            r_out = np.where(N[f] @ T[1, :3] < 0, np.floor(v), np.ceil(v) + 1).clip(0, ny - 1).astype(np.int64)
            hits[k] = (u, w, v, f, out[w, r_out, u])
        if self.inside is not None:
            out *= self.inside
        return out, hits

    # -- the volume --------------------------------------------------------------------------------
    def _columns(self, cTo):
        """The lattice columns that meet the box grown by a voxel: (m, 2) cell indices along phantom axes
        a, b, the first cell ``k0`` and the count ``cnt`` along axis c, and ``(a, b, c)``, in tiles of
        neighbouring columns (what a tile adds to stays in the cache)."""
        R, t = cTo[:3, :3], cTo[:3, 3]
        h, vox = self.tissue.cell, self.voxel
        nz, ny, nx = self.shape
        # Every scatterer within a voxel of the box adds to it (:func:`~.kernels.splat_3d`).
        lo = np.array([-(self.cu + 1) * vox, -vox, -(self.cw + 1) * vox])
        hi = np.array([(nx - self.cu) * vox, ny * vox, (nz - self.cw) * vox])
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        co = (corners - t) @ R                                    # in the phantom frame
        cmin, cmax = np.floor(co.min(0) / h), np.ceil(co.max(0) / h)
        # Columns along the phantom axis nearest the probe's x (the voxels' contiguous axis), in rows
        # along the one nearest its y: neighbouring cells add to neighbouring voxels, in the cache.
        c = int(np.argmax(np.abs(R[0])))
        a, b = sorted((i for i in range(3) if i != c), key=lambda i: abs(R[1, i]))
        A, B = np.meshgrid(np.arange(cmin[a], cmax[a] + 1), np.arange(cmin[b], cmax[b] + 1), indexing="ij")
        A, B = A.ravel(), B.ravel()
        # The stretch of each column inside the box grown by a cell (the jitter), slab by slab.
        q0 = np.outer((A + 0.5) * h, R[:, a]) + np.outer((B + 0.5) * h, R[:, b]) + t     # (n, 3) at s = 0
        s0 = np.full(len(A), -np.inf)
        s1 = np.full(len(A), np.inf)
        grow = h * np.sqrt(3.0)
        for i in range(3):
            d = R[i, c]
            if abs(d) < 1e-12:
                out = (q0[:, i] < lo[i] - grow) | (q0[:, i] > hi[i] + grow)
                s1[out] = -np.inf
                continue
            ta, tb = (lo[i] - grow - q0[:, i]) / d, (hi[i] + grow - q0[:, i]) / d
            s0 = np.maximum(s0, np.minimum(ta, tb))
            s1 = np.minimum(s1, np.maximum(ta, tb))
        ok = s1 > s0
        k0 = np.floor(s0[ok] / h)
        cnt = (np.floor(s1[ok] / h) - k0 + 1).astype(np.int64)
        # Tiles of T × T neighbouring columns (≤ SCATTER_CHUNK cells): what a tile adds to stays in the
        # cache even when the columns run obliquely through the voxels.
        T = max(1, int(np.sqrt(SCATTER_CHUNK / max(1, cnt.max(initial=1)))))
        tile = ((A[ok] - cmin[a]) // T) * ((cmax[b] - cmin[b]) // T + 1) + (B[ok] - cmin[b]) // T
        order = np.argsort(tile, kind="stable")
        cols = np.column_stack([A[ok][order], B[ok][order]]).astype(np.int64)
        return cols, k0[order].astype(np.int64), cnt[order], np.array([a, b, c], np.int64)

    def _scatterers(self, cTo, lab, iq, pad):
        """Add the lattice scatterers in and around the box to ``iq`` (nz, ny + 2 pad, nx, 2) float32:
        ``a · E(label) · exp(−2ik y)``, trilinearly at each one's sub-voxel position
        (:func:`~medvs.modality.ultrasound.kernels.splat_3d`)."""
        from .kernels import splat_3d

        tt = self.tissue
        splat_3d(iq, pad, *self._columns(cTo), cTo[:3, :3], cTo[:3, 3], tt.cell, np.uint64(tt.seed32), self.cu,
                 self.cw, 1.0 / self.voxel, np.ascontiguousarray(lab), tt.echo, tt.keep32, tt.sparse, self.k2)

    def synth(self, cTo, lab, hits, extra=()):
        """Envelope (float32) and B-mode (uint8) volumes (nz, ny, nx) at pose ``cTo`` from its labels
        (and the ``extra`` instrument surfaces of :meth:`labels`)."""
        import cv2

        from .kernels import add_axial, envelope_3d
        from .speckle import SPECULAR_GAIN, _aligned, log_compress

        tt = self.tissue
        nz, ny, nx = self.shape
        # Lateral and axial: the slices stacked in one image, r zero rows (the axial border) around each;
        # the scatterers and the specular sources are added straight into it (a buffer of the model).
        r = len(self.k_ax) // 2
        if self._iq is None:                    # the accumulator, and the lateral-axial pass's output
            self._iq = [_aligned((nz, ny + 2 * r, nx, 2)) for _ in range(2)]
        iq, lat = self._iq
        iq.fill(0.0)
        self._scatterers(cTo, lab, iq, r)
        # Specular sources where the scan lines cross a surface: R against the tissue on the outer side,
        # after the scatterers, half a voxel above the crossing v (linearly between the two voxels around
        # v − ½: it moves continuously with v). The loss of crossing the boundary applies to the envelope
        # from voxel ceil(v) down; at v itself a share of the echo would be dimmed by its own boundary's
        # 1 − R² (a steel wall's 0.12), and the echo would sit deeper the more of it is lost.
        sp_u, sp_w, sp_v, sp_amp = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0)], [np.zeros(0)]
        gain = SPECULAR_GAIN * self.ref / float(self.k_ax.max())
        for i, ((u, w, v, f, outer), (V, F, N, T)) in enumerate(zip(hits, self._surfaces(cTo, extra))):
            inb = (v >= 0) & (v < ny - 1)
            if not inb.any():
                continue
            u, w, v, f = u[inb], w[inb], v[inb], f[inb]
            ny_c = N[f] @ T[1, :3]                                # the normal's y in the probe frame
            Zo = tt.impedance[outer[inb]]                         # the outer side's tissue (labels)
            Zi = tt.impedance[i + 1]
            sp_u.append(u)
            sp_w.append(w)
            sp_v.append(v)
            sp_amp.append(gain * np.abs(Zi - Zo) / (Zi + Zo) * ny_c * ny_c)
        s_u, s_w, s_v, s_amp = (np.concatenate(q) for q in (sp_u, sp_w, sp_v, sp_amp))
        s_ph = s_v * (self.voxel * self.k2)
        add_axial(iq, r, s_u, s_w, s_v - 0.5, s_amp * np.exp(-1j * s_ph))
        # Into the model's buffers (the elevation pass back into the accumulator): no fresh pages to fault in.
        cv2.sepFilter2D(iq.reshape(-1, nx, 2), -1, self.k_lat, self.k_ax, dst=lat.reshape(-1, nx, 2),
                        borderType=cv2.BORDER_CONSTANT)
        one = np.ones(1, np.float32)
        # Elevation: along the rows of the (nz, rows · nx) view.
        cv2.sepFilter2D(lat.reshape(nz, -1, 2), -1, one, self.k_el, dst=iq.reshape(nz, -1, 2),
                        borderType=cv2.BORDER_CONSTANT)
        env = envelope_3d(iq.reshape(nz, ny + 2 * r, nx, 2), r, self._transmission(lab), self.tgc)
        return env, log_compress(env, self.ref, self.p.dynamic_range_db)

    def _transmission(self, lab):
        """Round-trip amplitude transmission (nz, ny, nx) float32 down the scan lines: attenuation and
        boundary losses; along +y in a box, along the rays from the apex in a pyramid (0 outside it)."""
        if self.inside is None:
            return self._down(lab)
        labr = np.append(lab.reshape(-1), np.uint8(0))[self._ray_voxel].reshape(self._rays)
        T = np.append(self._down(labr, self._ray_stretch).reshape(-1), np.float32(0.0))
        return T[self._voxel_ray].reshape(self.shape)

    def _down(self, lab, stretch=None):
        """``exp`` of the loss summed down axis 1 of ``lab`` (a, rows, b): the attenuation of each sample's
        path (a voxel, times ``stretch`` (a, 1, b) along an oblique ray) and ``log(1 − R²)`` where the label
        changes from the sample above."""
        import cv2

        from .kernels import sum_down

        _, ny, nx = lab.shape
        L = len(self.att)
        if L * L > 256:
            loss = self.att[lab]
            if stretch is not None:
                loss *= stretch
            i, j, k = np.nonzero(lab[:, 1:] != lab[:, :-1])
            loss[i, j + 1, k] -= self.boundary_log[lab[i, j + 1, k], lab[i, j, k]]
            np.negative(loss, out=loss)
        else:
            # The loss into a voxel from the pair (its label, the label above it), one table lookup.
            pair = np.empty(lab.shape, np.uint8)
            np.multiply(lab, np.uint8(L), out=pair)
            pair[:, 1:] += lab[:, :-1]
            pair[:, 0] += lab[:, 0]
            if stretch is None:
                loss = cv2.LUT(pair.reshape(-1, nx), self.pair_loss).reshape(lab.shape)
            else:                                                # the attenuation apart, times the path
                loss = cv2.LUT(pair.reshape(-1, nx), self.pair_boundary).reshape(lab.shape)
                path = cv2.LUT(lab.reshape(-1, nx), self.att_lut).reshape(lab.shape)
                path *= stretch
                loss -= path
        # Down each scan line, row by row (np.cumsum along this axis is slower; the same float32 sums).
        return np.exp(sum_down(loss), out=loss)


def _ray_slopes(t, c, a, ny):
    """``(slopes, step)``: the slopes (voxels across a row) of a pyramid's rays along one axis, spaced by
    ``step``, a voxel at half the depth of ``ny`` rows, up to the half-opening's tangent ``t`` or the steepest
    that enters the box of half-width ``c`` + ½ voxels below the face (the apex ``a`` voxels behind it).

    Examples
    --------
    >>> len(_ray_slopes(math.tan(math.radians(30)), 31.5, 0.0, 64)[0])
    39
    """
    step = 1.0 / ((ny - 1) / 2.0 + a)
    top = min(t, (c + 0.5) / a) if a > 0 else t          # steeper rays leave the box above its face
    k = int(np.ceil(top / step))
    return np.arange(-k, k + 1) * step, step


def _inward(x, edge, c):
    """The voxel index (int64) nearest the offset ``x`` (voxels) from the centre ``c``, one voxel nearer the
    centre where that one lies beyond ``edge`` (≥ 0, the pyramid's half-width at that depth)."""
    i = np.rint(x + c)
    out = np.abs(i - c) > edge + 1e-9
    i[out] -= np.sign(i - c)[out]
    return i.astype(np.int64)


def echo_radius(radius: float, voxel: float) -> float:
    """Radius (m) at which an instrument of ``radius`` is drawn in a volume of ``voxel`` (m): at least a voxel.

    A thinner shaft is crossed by one scan line per voxel row or by none, near its top (a bright
    echo) or grazing its side (none, the normal across the beam): its echo would flicker as it
    moves by a fraction of a voxel. Two scan lines over a two-voxel footprint keep an incidence
    ``n_y² ≥ 3/4`` (within 1.3 dB), as the beam's width does for a real shaft.

    Examples
    --------
    >>> echo_radius(0.0005, 0.001), echo_radius(0.0005, 0.0002)
    (0.001, 0.0005)
    """
    return max(radius, voxel)


def tube_surface(points, radius: float, sides: int = 8):
    """A closed tube around a polyline: ``(V, F, N)`` vertices (m), faces and outward unit face normals.

    Rings of ``sides`` vertices in the planes normal to the line (a parallel-transported frame:
    no twist), capped flat at both ends; the ray parity of :meth:`VolumeModel.labels` needs a
    closed surface.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Centre line (m), n ≥ 2, consecutive points distinct.
    radius : float
        Tube radius (m).
    sides : int
        Vertices per ring.

    Examples
    --------
    >>> V, F, N = tube_surface([[0, 0, 0], [0, 0, 0.01]], 0.001)
    >>> V.shape, F.shape, (np.round(N[-1], 12) + 0.0).tolist()    # the last face caps the tip end (+z)
    ((18, 3), (32, 3), [0.0, 0.0, 1.0])
    """
    P = np.asarray(points, float)
    n, S = len(P), sides
    seg = np.diff(P, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    T = np.vstack([seg[:1], seg[:-1] + seg[1:], seg[-1:]])   # tangents: mean of the adjacent segments
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    a = np.eye(3)[int(np.argmin(np.abs(T[0])))]
    nrm = np.empty_like(P)
    nrm[0] = a - (a @ T[0]) * T[0]
    for i in range(1, n):                                    # parallel transport of the ring's normal
        m = nrm[i - 1] - (nrm[i - 1] @ T[i]) * T[i]
        nrm[i] = m
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    bin_ = np.cross(T, nrm)
    phi = 2 * np.pi * np.arange(S) / S
    ring = P[:, None] + radius * (np.cos(phi)[None, :, None] * nrm[:, None] + np.sin(phi)[None, :, None]
                                  * bin_[:, None])
    V = np.vstack([ring.reshape(-1, 3), P[0], P[-1]])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(S), indexing="ij")
    a0, a1 = i * S + j, i * S + (j + 1) % S
    b0, b1 = a0 + S, a1 + S
    side = np.stack([np.c_[a0.ravel(), a1.ravel(), b1.ravel()], np.c_[a0.ravel(), b1.ravel(), b0.ravel()]], 1)
    c0, c1 = n * S, n * S + 1
    js = np.arange(S)
    F = np.vstack([side.reshape(-1, 3), np.c_[np.full(S, c0), (js + 1) % S, js],
                   np.c_[np.full(S, c1), (n - 1) * S + js, (n - 1) * S + (js + 1) % S]]).astype(np.int64)
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    return V, F, N


@register("modality", "us3d")
class Us3d(UsProbe):
    """3D ultrasound probe, box or pyramidal field of view: label, envelope and B-mode volumes with speckle.

    Parameters
    ----------
    params : Us3dParams
    phantom : Phantom
    rng : numpy.random.Generator
        Unused (the speckle belongs to the tissue: ``speckle_seed``).

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> probe = Us3d(Us3dParams(width=0.016, depth=0.016, elevation=0.016), load_phantom("gel_box"),
    ...              np.random.default_rng(0))
    >>> f = probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0)
    >>> round(f.contact * 1e3, 3), f.image("bmode").shape, f.image("bmode").dtype
    (2.0, (32, 32, 32), dtype('uint8'))
    """

    Params = Us3dParams
    frame_type = Us3dFrame
    sees_instruments = True
    plot_caption = "B-mode slices x-y | z-y | x-z through the first measured point"

    def __init__(self, params: Us3dParams, phantom, rng):
        super().__init__(params, phantom, rng)
        self.model = VolumeModel(params, phantom.meshes(), self.speckle_seed)
        self._models = {(): self.model}      # by the instruments' tissues: their labels follow the meshes'

    def acquire(self, cTo, t: float, ideal: bool = False, instruments=None) -> Us3dFrame:
        """The volume with the phantom at ``cTo`` (4×4, probe frame) at ``t`` (s), and the ``instruments``
        (:class:`~medvs.robot.base.Instrument`, probe frame; None: none told, as in the desired view) as
        thin tubes of their tissue (steel: a bright line with its shadow). Raises StopRun ``contact_lost``
        without contact.
        """
        return self._frame(np.array(cTo, float), t, self.contact(cTo),
                           None if instruments is None else list(instruments))

    def _model_for(self, instruments) -> VolumeModel:
        key = tuple(i.tissue.model_dump_json() for i in instruments)
        if key not in self._models:
            self._models[key] = VolumeModel(self.params, self.phantom.meshes(), self.speckle_seed,
                                            [i.tissue for i in instruments])
        return self._models[key]

    def _frame(self, cTo, t, contact, instruments=None) -> Us3dFrame:
        """The frame of the volume at ``cTo`` with ``instruments``; its volumes are made on demand."""
        model = self.model

        def displace(cTc2):
            c2Tc = np.linalg.inv(np.asarray(cTc2, float))
            return self._frame(c2Tc @ cTo, t, contact, None if instruments is None
                               else [i.moved(c2Tc) for i in instruments])

        return Us3dFrame(t, cTo, model.voxel, model.shape, model.cu, model.cw, contact, instruments=instruments,
                         instrument_label=len(model.meshes) + 1, images=partial(self._images, cTo, instruments),
                         displace=displace)

    def _images(self, cTo, instruments, frame: Us3dFrame, name: str) -> np.ndarray:
        """The volume ``name`` of ``frame`` (:class:`Us3dFrame`) acquired at ``cTo`` with ``instruments``
        in it; the labels and their surface crossings are kept in its cache for the B-mode."""
        ins, cache = instruments or [], frame.cache
        m = self._model_for(ins) if ins else self.model
        extra = [tube_surface(i.points, echo_radius(i.radius, m.voxel)) for i in ins]
        if "labels" not in cache:
            cache["labels"], cache["crossings"] = m.labels(cTo, extra)
        if name == "labels":
            return cache["labels"]
        if name not in ("envelope", "bmode"):
            raise KeyError(f"a 3D ultrasound frame has labels, envelope and bmode volumes, not {name!r}")
        cache["envelope"], cache["bmode"] = m.synth(cTo, cache["labels"], cache["crossings"], extra)
        return cache[name]

    # -- outputs ----------------------------------------------------------------------------------
    def view(self, frame, features, frame_star):
        """The three orthogonal slices of :meth:`views` side by side (:meth:`_beside`): each under its name,
        over its axes and a scale bar."""
        return self._beside(self._slices(frame, features, frame_star))

    def _beside(self, slices) -> np.ndarray:
        """The slices of :meth:`_slices` side by side (RGB uint8), for :meth:`view`: each in a column of its
        own (at least :data:`SLICE_MIN_COLUMN` px, a thin elevation makes a narrow slice), its name centred
        over it on two lines when one is too narrow (a band of two lines in every view, so that a video's
        frames keep one size; a longer name is cut with "..."), under it two arrows named by the probe's axes (the columns'
        to the right, the rows' down) and a bar of a round length in mm. The text is beside the pictures,
        never on them; the columns are 4 px of grey apart."""
        import cv2

        font, size = VIEW_FONT
        white = (235, 235, 235)
        mm_per_px = self.view_scale()[0]
        names = []
        for title, rgb, _ in slices.values():
            room = max(rgb.shape[1], SLICE_MIN_COLUMN) - 8
            lines = fit_lines(title, room, ", ")
            names.append(lines[:1] + [fit_line(", ".join(lines[1:]), room)] if len(lines) > 2 else lines)
        top = 16 * 2 + 6                # two lines whatever the names: every frame of a video has one size
        height = top + max(rgb.shape[0] for _, rgb, _ in slices.values()) + AXES_BAND
        columns = []
        for key, lines, (_, rgb, _) in zip(slices, names, slices.values()):
            h, w = rgb.shape[:2]
            W = max(w, SLICE_MIN_COLUMN)
            col = np.full((height, W, 3), 30, np.uint8)
            for i, line in enumerate(lines, 2 - len(lines)):       # one line sits where the second would
                cv2.putText(col, line, ((W - cv2.getTextSize(line, font, size, 1)[0][0]) // 2, 16 + 16 * i), font,
                            size, white, 1, cv2.LINE_AA)
            x0 = (W - w) // 2
            col[top:top + h, x0:x0 + w] = rgb
            _draw_axes(col, (6, top + h + 8), SLICE_AXES[key], mm_per_px, W)
            columns.append(col)
        return _side_by_side(columns)

    def view_scale(self) -> tuple:
        """The voxel size (mm) over the slices' magnification."""
        return self.model.voxel * 1e3 / magnification(self.model.shape, SLICE_MIN_SIDE), ""

    def views(self, frame, features, frame_star) -> dict:
        """``view`` (:meth:`view`) and ``slice_xy``, ``slice_zy``, ``slice_xz`` (see :meth:`_slices`)."""
        slices = self._slices(frame, features, frame_star)
        return {"view": self._beside(slices), **{key: rgb for key, (_, rgb, _) in slices.items()}}

    def panels(self, frame, features, frame_star) -> list:
        """The three slices of :meth:`_slices` in mm of the probe frame (x lateral, y depth, z elevation)."""
        names = {"slice_xy": ("x lateral (mm)", "y depth (mm)"), "slice_zy": ("z elevation (mm)", "y depth (mm)"),
                 "slice_xz": ("x lateral (mm)", "z elevation (mm)")}
        return [(title, rgb, extent, *names[key])
                for key, (title, rgb, extent) in self._slices(frame, features, frame_star).items()]

    def _slices(self, frame, features, frame_star) -> dict:
        """``slice_xy``, ``slice_zy``, ``slice_xz`` → ``(title, rgb, extent)``: orthogonal B-mode slices
        through the first feature point (or the centre): the x–y plane (as a 2D probe sees), the z–y plane
        and the x–z plane (a C-scan at that depth), with each feature's :meth:`overlay` (voxel coordinates
        u, v, w) projected on them: measured (green), desired (red), a target ring (cyan). RGB uint8, ``extent`` matplotlib's
        ``(left, right, bottom, top)`` in mm."""
        import cv2

        vol = frame.image("bmode")
        nz, ny, nx = vol.shape
        drawn = []
        for fr, colour in ((frame_star, DESIRED_BGR), (frame, MEASURED_BGR)):
            if fr is None:
                continue
            for f in features:
                try:
                    drawn += [(kind, np.asarray(uvw, float).reshape(-1, 3), colour) for kind, uvw in f.overlay(fr)]
                except FeatureLost:  # not measurable in this frame: nothing to draw
                    continue
        mine = [uvw for kind, uvw, c in drawn if c == MEASURED_BGR and kind is Shape.POINTS]
        cu, cv, cw = np.rint(mine[0][0]).astype(int) if mine else (nx // 2, ny // 2, nz // 2)
        cu, cv, cw = int(np.clip(cu, 0, nx - 1)), int(np.clip(cv, 0, ny - 1)), int(np.clip(cw, 0, nz - 1))
        mm = frame.voxel_size * 1e3
        # Each axis' (low, high) edge in mm, half a voxel beyond the first and last centres (Us3dFrame.to_metric).
        u, v, w = ((-0.5 - frame.cu) * mm, (nx - 0.5 - frame.cu) * mm), (-0.5 * mm, (ny - 0.5) * mm), \
            ((-0.5 - frame.cw) * mm, (nz - 0.5 - frame.cw) * mm)
        # Each panel: the slice, which two of (u, v, w) are its (column, row), its extent.
        panels = {"slice_xy": (vol[cw], (0, 1), (*u, v[1], v[0]), f"x-y, z = {(cw - frame.cw) * mm:.1f} mm"),
                  "slice_zy": (vol[:, :, cu].T, (2, 1), (*w, v[1], v[0]), f"z-y, x = {(cu - frame.cu) * mm:.1f} mm"),
                  "slice_xz": (vol[:, cv, :], (0, 2), (*u, w[1], w[0]), f"x-z, y = {cv * mm:.1f} mm")}
        scale = magnification(self.model.shape, SLICE_MIN_SIDE)
        out = {}
        for key, (img, (ic, ir), extent, title) in panels.items():
            rgb = cv2.cvtColor(cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST),
                               cv2.COLOR_GRAY2BGR)
            for kind, uvw, colour in drawn:
                uv = uvw[:, [ic, ir]]
                if kind is Shape.TARGET:   # the rim point in this slice's plane: the ring keeps the 3D radius
                    uv = np.array([uv[0], uv[0] + [np.linalg.norm(uvw[1] - uvw[0]), 0.0]])
                draw_shape(rgb, kind, (uv + 0.5) * scale - 0.5, colour, 10)
            out[key] = (title, cv2.cvtColor(rgb, cv2.COLOR_BGR2RGB), extent)
        return out

    def arrays(self, frame) -> dict:
        """``volume`` (uint8 B-mode), ``envelope`` (float32, linear) and ``labels`` (uint8), each (nz, ny, nx)."""
        return {"volume": frame.image("bmode"), "envelope": frame.image("envelope"),
                "labels": frame.image("labels")}

    def frame_bytes(self, video: bool = False) -> int:
        """≈ 14 B a voxel for one volume (labels, envelope, B-mode, IQ)."""
        return int(np.prod(self.model.shape)) * 14 + (3 * 256 * 800 if video else 0)


def _draw_axes(img, origin, names, mm_per_px, width):
    """Under a slice of ``img`` (RGB, drawn in place): from ``origin`` (px) an arrow to the right named by the
    columns' axis and one down named by the rows', then a scale bar of a round length (1, 2 or 5 × 10ⁿ mm of
    ``mm_per_px``) to their right, within ``width`` px of the picture."""
    import cv2

    from ...figures.views import scale_bar

    font, size = VIEW_FONT
    white = (235, 235, 235)
    x, y = origin
    cv2.arrowedLine(img, (x, y), (x + 24, y), white, 1, cv2.LINE_AA, tipLength=0.3)
    cv2.putText(img, names[0], (x + 28, y + 4), font, size, white, 1, cv2.LINE_AA)
    cv2.arrowedLine(img, (x, y), (x, y + 22), white, 1, cv2.LINE_AA, tipLength=0.3)
    cv2.putText(img, names[1], (x + 6, y + 26), font, size, white, 1, cv2.LINE_AA)
    left = x + 48                                               # the bar, clear of the arrows' names
    mm, n = scale_bar(mm_per_px, max(min(width - left - 6, width / 2 - 6), 4))
    label = f"{mm:g} mm"
    cv2.putText(img, label, (left, y + 4), font, size, white, 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, y + 14), (left + n - 1, y + 15), white, -1)   # 2 px high, its length exact


def _side_by_side(images):
    """RGB images in a row, bottom-padded to one height with the grey of the 4 pixels between them."""
    H = max(p.shape[0] for p in images)
    gap = np.full((H, 4, 3), 64, np.uint8)
    row = []
    for p in images:
        row += [np.pad(p, ((0, H - p.shape[0]), (0, 0), (0, 0)), constant_values=64), gap]   # not black: no shadow
    return np.hstack(row[:-1])
