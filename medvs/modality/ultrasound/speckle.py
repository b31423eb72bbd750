"""B-mode image formation by the convolution model: tissue-fixed scatterers, coherent IQ sum, separable PSF.

The recipe of ../shared/design/references.md (Ultrasound), after COLE (Gao et
al. 2009):

1. **Label map.** The image plane cuts each closed mesh (vectorised plane–
   triangle crossings); an even-odd fill of the crossing segments gives the
   tissue label of every pixel (0 outside every mesh, i + 1 inside mesh i; a
   later mesh is painted over an earlier one, so list nested meshes outside-in).
2. **Scatterers fixed in the tissue frame.** The phantom frame is tiled by a
   lattice of cubic cells of side ``h``; each cell holds one scatterer whose
   jitter, amplitude and presence come from a hash of the cell index and a
   seed: nothing is stored, and the same cell always gives the same
   scatterer. Only the cells within a few elevation beam widths of the plane
   are visited (columns along the phantom axis most normal to the plane).
   A tissue of density ρ keeps a cell with probability ρ h³.
3. **Coherent sum.** Each scatterer adds the complex amplitude
   ``a · E(label) · exp(−z²/2σe²) · exp(−2ik r)`` (r its depth along its scan
   line, z its elevation) to the baseband IQ grid, splatted bilinearly into a
   complex128 grid by one compiled loop (:mod:`.kernels`); boundaries add specular
   echoes along the cut segments, ``R = (Z₂ − Z₁)/(Z₂ + Z₁)`` times
   ``|cos θ|²`` of the incidence angle. One
   2-channel ``cv2.sepFilter2D`` applies the PSF: axial Gaussian envelope of
   the pulse (its width from the fractional bandwidth), lateral Gaussian of
   FWHM λ·F#.
4. **Along each scan line**: round-trip attenuation ``exp(−2 Σ α f0 dr)``
   through the tissues met, and transmission losses ``(1 − R²)`` at every
   boundary crossed (hence the shadow behind a bone or a calcification).
5. **Envelope** ``|IQ|``, time-gain compensation of a nominal attenuation,
   log compression to the dynamic range, 8 bits.

A convex probe is synthesised on its fan grid (columns = scan lines, rows =
depth along them) and scan-converted to the Cartesian image with
``cv2.remap``.
"""
from __future__ import annotations

import zlib

import numpy as np

from ...sections.cut import MeshCut
from ...sections.labels import label_map

__all__ = ["SPEED_OF_SOUND", "SpeckleModel", "TissueTables", "axial_sigma", "cell_hash", "log_compress",
           "phantom_seed"]

#: Speed of sound (m/s) assumed by the scan conversion and the phase.
SPEED_OF_SOUND = 1540.0
#: Half-thickness of the visited slab, in elevation σ: the two-way amplitude profile is 14 % there,
#: and the slab holds erf(2) = 99.5 % of the echo energy.
ELEVATION_REACH = 2.0
#: Smallest lattice cell (m): it bounds the number of scatterers a frame visits.
MIN_CELL = 3.0e-4
#: Specular echo of a boundary of reflection coefficient 1 at normal incidence, relative to
#: the RMS speckle of a tissue of echogenicity 1 (an R = 0.05 capsule stands ≈ 13 dB out).
SPECULAR_GAIN = 90.0
#: Relative σ step between the lateral kernels of two depth bands (the beam's width is quantised to it).
BAND_STEP = 0.02
#: Side lobes of a rectangular aperture's two-way sinc²(x/λF#): first lobes at ±1.43 λF#, modelled
#: as Gaussians of σ 0.2 λF#; in units of the main lobe's σ (FWHM λF# = 2.3548 σ).
SIDE_LOBE_AT, SIDE_LOBE_SIGMA = 1.43 * 2.3548, 0.2 * 2.3548
#: A pixel's excess one-way log-loss that makes its columns cast a soft shadow (Np, ≈ 0.1 dB).
SHADOW_MIN = 0.0115
#: Reverberation replicas weaker than this (re the RMS speckle of echogenicity-1 tissue, dB) are
#: dropped: under the speckle of any tissue brighter than echogenicity 0.3.
REVERB_MIN_DB = -10.0
#: dB → nepers for amplitudes.
_DB_NP = np.log(10.0) / 20.0
#: Multipliers of the cell hash, one per phantom axis, and the salt of a scatterer's presence draw.
HASH_PRIMES = (0x9E3779B1, 0x85EBCA77, 0xC2B2AE3D)
KEEP_SALT = 0x5BD1E995

def _mix32(x: np.ndarray, out=None, tmp=None) -> np.ndarray:
    """A 32-bit integer finaliser (lowbias32): well-mixed bits for each uint32 of ``x``.

    ``out`` (may be ``x``: in place) and ``tmp`` (a scratch array of its size) spare the allocations.
    """
    with np.errstate(over="ignore"):
        t = np.right_shift(x, np.uint32(16), out=tmp)
        x = np.bitwise_xor(x, t, out=out)
        x *= np.uint32(0x7FEB352D)
        x ^= np.right_shift(x, np.uint32(15), out=t)    # one scratch for the shifts
        x *= np.uint32(0x846CA68B)
        x ^= np.right_shift(x, np.uint32(16), out=t)
    return x


def cell_hash(I0: np.ndarray, I1: np.ndarray, I2: np.ndarray, seed32: int) -> np.ndarray:
    """The 32 hash bits of lattice cells (I0, I1, I2): the scatterer every probe sees in that cell of the tissue.

    Bits 8i … 8i + 7 (i = 0, 1, 2) place the scatterer in its cell along phantom axis i,
    at ``(I_i + (byte + 0.5)/256)·h``; bits 24–31 set its amplitude (uniform, unit variance);
    ``_mix32(bits ^ KEEP_SALT)`` against :attr:`TissueTables.keep32` its presence.
    :meth:`SpeckleModel.scatterers` computes the same bits column by column.

    Parameters
    ----------
    I0, I1, I2 : ndarray of int32 (broadcastable)
        Cell indices along the phantom axes.
    seed32 : int
        The 32-bit seed (:attr:`TissueTables.seed32`).

    Examples
    --------
    >>> b = cell_hash(np.array([0, 0], np.int32), np.int32(1), np.int32(-2), 7)
    >>> b.dtype, bool(b[0] == b[1])
    (dtype('uint32'), True)
    """
    u = [np.asarray(i, np.int32).view(np.uint32) for i in (I0, I1, I2)]
    with np.errstate(over="ignore"):
        x = u[0] * np.uint32(HASH_PRIMES[0])
        x ^= u[1] * np.uint32(HASH_PRIMES[1])
        x ^= u[2] * np.uint32(HASH_PRIMES[2])
        x ^= np.uint32(seed32)
    return _mix32(x)


class TissueTables:
    """The tissue properties a synthesiser needs, by label (0 outside, i + 1 mesh i), and the scatterer lattice.

    Parameters
    ----------
    tissues : list of Tissue
        The phantom's tissues in mesh order.
    f0_mhz : float
        Centre frequency (MHz) of the attenuation.
    seed : int
        The speckle seed (:func:`phantom_seed`).

    Attributes
    ----------
    echo, impedance, alpha_np : ndarray (n + 1,)
        Echogenicity, impedance (MRayl; outside: water coupling) and attenuation at f0 (Np/m, amplitude).
    cell : float
        Lattice side h (m): one cell per scatterer of the densest tissue, no smaller than ``MIN_CELL``.
    keep, keep32 : ndarray (n + 1,)
        Presence probability ρ h³, and as a 32-bit threshold of the presence hash.
    sparse : bool
        Whether some tissue keeps only a share of the cells.
    seed32 : int
        The 32-bit seed of :func:`cell_hash`.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> tt = TissueTables([t for _, t in load_phantom("lesion_gel").meshes()], 3.5, 1)
    >>> round(float(tt.cell) * 1e3, 3), tt.echo.tolist()
    (0.464, [0.0, 1.0, 0.4])
    """

    def __init__(self, tissues, f0_mhz: float, seed: int):
        self.seed32 = (seed ^ (seed >> 32)) & 0xFFFFFFFF     # the hash is 32-bit
        self.echo = np.array([0.0] + [t.echogenicity for t in tissues])
        dens = np.array([0.0] + [t.scatterer_density for t in tissues]) * 1e9  # per m³
        dmax = max(dens.max(), 1.0)
        self.cell = max(MIN_CELL, dmax ** (-1 / 3))
        self.keep = np.minimum(1.0, dens * self.cell ** 3)
        self.sparse = bool(np.any(self.keep[1:] < 1.0))
        self.keep32 = np.minimum(self.keep * 2.0 ** 32, 2.0 ** 32 - 1).astype(np.uint32)
        self.impedance = np.array([1.48] + [t.impedance for t in tissues])
        self.alpha_np = np.array([0.0] + [t.attenuation for t in tissues]) * f0_mhz * 100.0 * _DB_NP


def axial_sigma(f0_mhz: float, bandwidth: float) -> float:
    """σ (m) of the Gaussian axial envelope of the two-way pulse, from f0 and the −6 dB fractional bandwidth.

    Examples
    --------
    >>> round(float(axial_sigma(3.5, 0.6)) * 1e6, 1)
    137.4
    """
    sigma_f = bandwidth * f0_mhz * 1e6 / (2.0 * np.sqrt(2.0 * np.log(2.0)))
    return SPEED_OF_SOUND / (2.0 * np.pi * sigma_f) / 2.0


def log_compress(env: np.ndarray, ref: float, dynamic_range_db: float) -> np.ndarray:
    """Log compression of an envelope (float32, any shape) to uint8: 0 dB at ``ref`` sits 20 dB under white.

    ``u8 = round(255/DR · (20 log10(env/ref) + DR − 20))`` clipped to 0 … 255, in three OpenCV passes.

    Examples
    --------
    >>> log_compress(np.array([1.0, 10.0, 1e-9], np.float32), 1.0, 60.0).tolist()
    [170, 255, 0]
    """
    import cv2

    # 20 log10(e / ref) = ln(e) · 20/ln 10 − 20 log10(ref); white at +20 dB, black at 20 − DR dB.
    gain = 255.0 / dynamic_range_db * 20.0 / np.log(10.0)
    black = 255.0 * (dynamic_range_db - 20.0) / dynamic_range_db
    flat = np.ascontiguousarray(env, np.float32).reshape(-1, env.shape[-1] if env.ndim else 1)
    # Floored at the black level first, so that convertScaleAbs's |·| never folds a negative value up.
    lg = cv2.max(flat, float(ref * np.exp(-black / gain)))
    cv2.log(lg, dst=lg)
    return cv2.convertScaleAbs(lg, alpha=gain, beta=black - gain * np.log(ref)).reshape(np.shape(env))


def _aligned(shape, dtype=np.float32, align=64):
    """A zeroed array whose data starts on an ``align``-byte boundary."""
    n = int(np.prod(shape)) * np.dtype(dtype).itemsize
    raw = np.zeros(n + align, np.uint8)
    off = (-raw.ctypes.data) % align
    return raw[off:off + n].view(dtype).reshape(shape)


def _splat_energy(k):
    """Mean over a uniform sub-sample offset f of Σ_j ((1 − f) k_j + f k_{j−1})²: the energy of the kernel ``k``
    after a linear splat, (2/3) Σ k² + (1/3) Σ k_j k_{j+1} (Σ k² for a kernel wide against a sample, 2/3 for a
    delta).

    Examples
    --------
    >>> _splat_energy(np.array([1.0]))
    0.6666666666666666
    """
    k = np.asarray(k, float)
    return float(2.0 / 3.0 * (k * k).sum() + 1.0 / 3.0 * (k[1:] * k[:-1]).sum())


def _gaussian_kernel(sigma_px: float) -> np.ndarray:
    half = max(1, int(np.ceil(3.0 * sigma_px)))
    x = np.arange(-half, half + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / max(sigma_px, 1e-3)) ** 2)
    return (k / k.sum()).astype(np.float32)


def lateral_sigma(z, sigma_focus: float, focal_depth, wavelength: float):
    """Two-way lateral σ (m) of the beam at depth ``z`` (m): transmit focus at ``focal_depth``, dynamic receive.

    The receive beam keeps its F# at every depth (dynamic focusing): σ_rx = √2·σ_f.
    The transmit beam is a Gaussian beam of waist σ0 = σ_rx focused at z_f,
    ``σ_tx(z) = σ0 √(1 + ((z − z_f)/z_R)²)``, ``z_R = 2π σ0²/λ`` (the Rayleigh
    range of its 1/e² intensity radius w0 = √2 σ0), and the two-way profile is
    their product: ``1/σ² = 1/σ_tx² + 1/σ_rx²``. At the focus σ = σ_f (FWHM λ·F#),
    far from it √2 σ_f. ``focal_depth`` None: σ_f everywhere.

    Examples
    --------
    >>> s = lateral_sigma(np.array([0.025, 0.5]), 3.7e-4, 0.025, 4.4e-4)
    >>> np.round(s / 3.7e-4, 3).tolist()
    [1.0, 1.414]
    """
    z = np.asarray(z, float)
    if focal_depth is None:
        return np.full(z.shape, sigma_focus)
    s0 = np.sqrt(2.0) * sigma_focus
    z_r = 2.0 * np.pi * s0 ** 2 / wavelength
    s_tx2 = s0 ** 2 * (1.0 + ((z - focal_depth) / z_r) ** 2)
    return 1.0 / np.sqrt(1.0 / s_tx2 + 1.0 / s0 ** 2)


def lateral_kernel(sigma_px: float, side_lobe_db=None) -> np.ndarray:
    """Unit-sum lateral kernel (float32): a Gaussian main lobe of σ ``sigma_px`` and, unless None, two side
    lobes of peak ``10^(side_lobe_db/20)`` at ±3.37 σ (1.43 λF#) of σ 0.47 σ (0.2 λF#).

    Examples
    --------
    >>> k = lateral_kernel(2.0, -26.5)
    >>> len(k), round(float(k.sum()), 6), round(float(20 * np.log10(k[len(k) // 2 + 7] / k.max())), 1)
    (21, 1.0, -26.4)
    """
    if side_lobe_db is None:
        return _gaussian_kernel(sigma_px)
    xs, ss = SIDE_LOBE_AT * sigma_px, SIDE_LOBE_SIGMA * sigma_px
    half = max(1, int(np.ceil(max(3.0 * sigma_px, xs + 3.0 * ss))))
    x = np.arange(-half, half + 1, dtype=np.float64)
    a = 10.0 ** (side_lobe_db / 20.0)
    k = np.exp(-0.5 * (x / sigma_px) ** 2) \
        + a * (np.exp(-0.5 * ((x - xs) / ss) ** 2) + np.exp(-0.5 * ((x + xs) / ss) ** 2))
    return (k / k.sum()).astype(np.float32)


class SpeckleModel:
    """The B-mode synthesiser of one probe and one phantom (buffers and tables made once).

    Parameters
    ----------
    p : Us2dParams
        The probe.
    meshes : list of (trimesh.Trimesh, Tissue)
        The phantom's meshes in the phantom frame (``phantom.meshes()``).
    seed : int
        Seeds the scatterer hash: the same seed and cell, the same scatterer.

    Attributes
    ----------
    shape : (int, int)
        Cartesian image (H, W).
    cu : float
        Column of x = 0.
    """

    def __init__(self, p, meshes, seed: int):
        self.p = p
        px = self.pixel = p.pixel_size
        H = int(round(p.depth / px))
        self.convex = p.geometry == "convex"
        if self.convex:
            half = (p.radius + p.depth) * np.sin(p.fov / 2)
            W = 2 * int(np.ceil(half / px)) + 1
        else:
            W = int(round(p.width / px))
        self.shape = (H, W)
        self.cu = (W - 1) / 2.0
        # All the meshes as one (vertices, faces with their indices offset, normals), cut at once by
        # :meth:`mesh_cut`; tissue tables indexed by label (0 = outside).
        none = [(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3)))]   # vstack needs one
        V, F, N = zip(*[(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64),
                         np.asarray(m.face_normals, float)) for m, _ in meshes] + none)
        offsets = np.cumsum([0] + [len(v) for v in V])
        F = np.vstack([f + o for f, o in zip(F, offsets)])
        self._all = (np.vstack(V), F, np.vstack(N))
        self._all_cols = tuple(np.ascontiguousarray(F[:, k]) for k in range(3))
        self._all_parts = np.cumsum([0] + [len(m.faces) for m, _ in meshes])
        tt = self.tissue = TissueTables([t for _, t in meshes], p.f0_mhz, seed)
        self.seed, self.echo, self.cell, self.keep, self.sparse, self.keep32, self.impedance = \
            tt.seed32, tt.echo, tt.cell, tt.keep, tt.sparse, tt.keep32, tt.impedance
        f0 = p.f0_mhz * 1e6
        lam = SPEED_OF_SOUND / f0
        self.k2 = 4.0 * np.pi / lam                                # round-trip wavenumber 2k
        alpha_np = tt.alpha_np
        # Scan grid: the Cartesian grid (linear) or the fan (columns = lines, rows = depth).
        if self.convex:
            self.n_lines, self.n_samples = W, H
            self.dtheta = p.fov / (W - 1)
            self.dr = p.depth / H
            self._fan_maps()
        else:
            self.n_lines, self.n_samples = W, H
            self.dr = px
        dr = self.dr
        # Round-trip amplitude loss per sample (Np) by label, a table for cv2.LUT.
        self.att_lut = np.zeros(256, np.float32)
        self.att_lut[:len(alpha_np)] = 2.0 * alpha_np * dr
        # log of the transmission 1 − R² into label l from label l0 above it: boundary_log[l, l0].
        Z = self.impedance
        Rb = (Z[:, None] - Z[None, :]) / (Z[:, None] + Z[None, :])
        self.boundary_log = np.log(np.maximum(1.0 - Rb * Rb, 1e-6)).astype(np.float32)
        # PSF, in scan-grid samples.
        sigma_r = axial_sigma(p.f0_mhz, p.bandwidth)
        self.k_ax = _gaussian_kernel(sigma_r / dr)
        self.sigma_lat = lam * p.f_number / 2.3548          # two-way lateral σ at the focus (m)
        self.wavelength = lam
        self.sigma_e = p.elevation_fwhm / 2.3548
        self.reach = ELEVATION_REACH * self.sigma_e
        self._lateral_bands()
        # RMS envelope of echogenicity-1 tissue at the focus (the speckle is brightest there: unit-sum
        # kernels), each scatterer splatted bilinearly then filtered (_splat_energy of each kernel): the
        # 0 dB of the log compression sits 20 dB under white.
        e_w2 = self.sigma_e * np.sqrt(np.pi)     # ∫ exp(−z²/σe²) dz
        area = (px * dr) if not self.convex else dr * self._line_spacing(self._ref_depth)
        var = area * e_w2 / self.cell ** 3 * _splat_energy(self.k_ax) * _splat_energy(self.k_lat)
        self.ref = np.sqrt(var)
        r = (np.arange(self.n_samples) * dr).astype(np.float32)
        self.tgc = np.exp(2.0 * p.tgc_alpha * p.f0_mhz * 100.0 * _DB_NP * r).astype(np.float32)[:, None] \
            if p.tgc else np.ones((self.n_samples, 1), np.float32)
        ns, nl = self.n_samples, self.n_lines
        # 64-byte aligned: OpenCV's vector paths round differently at another alignment, and the
        # same pose must give the same image bit for bit whatever device instance made it.
        self._iq = _aligned((ns, nl, 2))
        self._acc = np.zeros(ns * nl, np.complex128)
        self._loss = np.empty((ns, nl), np.float32)
        self._loss_rows = list(self._loss)
        self._iq2 = _aligned((ns, nl, 2))
        self._sources = None
        # Electronic noise: one bank of 2 frames of unit complex Gaussian samples (E|n|² = 1), read
        # from an offset that a hash of the seed, the time and the pose picks (white noise shifted
        # by any offset is uncorrelated with itself).
        self.sigma_n = None if p.noise_floor_db is None else float(self.ref * 10.0 ** (p.noise_floor_db / 20.0))
        if self.sigma_n is not None:
            rng = np.random.default_rng([self.seed, 0x4E4F4953])
            self._noise = _aligned((2 * ns * nl, 2))
            self._noise[:] = rng.standard_normal((2 * ns * nl, 2), np.float32) * np.float32(np.sqrt(0.5))
            self._noise_tmp = _aligned((ns, nl, 2))

    # -- beam ---------------------------------------------------------------------------------
    def _line_spacing(self, r):
        """Lateral distance (m) between neighbouring scan lines at depth ``r`` (m) along them."""
        return self.pixel if not self.convex else (self.p.radius + r) * self.dtheta

    def _lateral_bands(self):
        """The lateral kernels by depth: ``bands`` [(row0, row1, kernel)] or None (one kernel ``k_lat``).

        With a focal depth the beam's σ(r) (:func:`lateral_sigma`), in scan lines, is quantised to
        steps of ``BAND_STEP``; each run of rows with one step is a band filtered by its own kernel.
        Without one, a linear probe has one kernel; a convex one's lines fan out, and its σ in lines is
        then taken at mid-depth.
        """
        p = self.p
        r = (np.arange(self.n_samples) + 0.5) * self.dr
        self._ref_depth = p.focal_depth if p.focal_depth is not None else (p.depth / 2 if self.convex else 0.0)
        self.k_lat = lateral_kernel(self.sigma_lat / self._line_spacing(self._ref_depth), p.side_lobe_db)
        self.bands = None
        if p.focal_depth is None:
            return
        sig = lateral_sigma(r, self.sigma_lat, p.focal_depth, self.wavelength) / self._line_spacing(r)
        q = np.rint(np.log(sig) / np.log1p(BAND_STEP)).astype(int)
        edges = np.concatenate([[0], np.flatnonzero(np.diff(q)) + 1, [len(q)]])
        self.bands = [(int(a), int(b), lateral_kernel(float(np.exp(q[a] * np.log1p(BAND_STEP))), p.side_lobe_db)
                       .reshape(1, -1)) for a, b in zip(edges[:-1], edges[1:])]

    def lateral_kernel_at(self, row: int) -> np.ndarray:
        """The lateral kernel (float32, unit sum, in scan lines) applied at scan-grid row ``row``."""
        if self.bands is None:
            return self.k_lat
        return next(k.ravel() for a, b, k in self.bands if a <= row < b)

    def _psf(self, iq, dst, row0=0):
        """The PSF applied to ``iq`` (rows, lines, 2) float32 whose first row is scan row ``row0``, into ``dst``:
        the axial pulse, then the lateral beam of each depth band (rows filtered independently)."""
        import cv2

        if self.bands is None:
            return cv2.sepFilter2D(iq, -1, self.k_lat, self.k_ax, dst=dst, borderType=cv2.BORDER_CONSTANT)
        ax = cv2.sepFilter2D(iq, -1, np.ones(1, np.float32), self.k_ax, borderType=cv2.BORDER_CONSTANT)
        n = len(iq)
        for a, b, k in self.bands:      # a 1 × n filter2D: twice as fast as sepFilter2D with ky = [1]
            a, b = max(a - row0, 0), min(b - row0, n)
            if a < b:
                cv2.filter2D(ax[a:b], -1, k, dst=dst[a:b], borderType=cv2.BORDER_CONSTANT)
        return dst

    # -- geometry ---------------------------------------------------------------------------
    def _fan_maps(self):
        """cv2.remap tables: fan → Cartesian (for the image) and Cartesian → fan (for the labels)."""
        p, (H, W), px = self.p, self.shape, self.pixel
        u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
        x, y = (u - self.cu) * px, v * px
        th = np.arctan2(x, y + p.radius)
        r = np.hypot(x, y + p.radius) - p.radius
        self.map_to_cart = (((th + p.fov / 2) / self.dtheta).astype(np.float32),
                            (r / self.dr).astype(np.float32))
        col, row = np.meshgrid(np.arange(self.n_lines, dtype=np.float64),
                               np.arange(self.n_samples, dtype=np.float64))
        th = col * self.dtheta - p.fov / 2
        rr = p.radius + row * self.dr
        self.map_to_fan = ((rr * np.sin(th) / px + self.cu).astype(np.float32),
                           ((rr * np.cos(th) - p.radius) / px).astype(np.float32))

    def to_scan(self, x, y):
        """Probe-frame (x, y) → scan-grid (column, row) and depth r along the line."""
        if not self.convex:
            return x * (1 / self.pixel) + self.cu, y * (1 / self.dr), y
        yc = y + self.p.radius                  # depth from the centre of the array's arc
        th = np.arctan2(x, yc)
        r = np.hypot(x, yc)
        r -= self.p.radius
        return (th + self.p.fov / 2) / self.dtheta, r / self.dr, r

    def mesh_cut(self, cTo):
        """The :class:`~medvs.sections.cut.MeshCut` of all the meshes by the image plane at pose ``cTo``."""
        return MeshCut(*self._all, cTo, self._all_cols, self._all_parts)

    def cuts(self, cTo, mesh_cut=None):
        """Per mesh, its plane segments (P, Q, normals), from ``mesh_cut`` if given (:meth:`mesh_cut`)."""
        return (mesh_cut if mesh_cut is not None else self.mesh_cut(cTo)).segments()

    def labels(self, cuts) -> np.ndarray:
        """The Cartesian label map (H, W) uint8 from the cuts (a new array)."""
        return label_map(self.shape, cuts, self.pixel, self.cu)

    # -- scatterers ---------------------------------------------------------------------------
    def _columns(self, cTo):
        """The lattice columns near the plane: (m, 2) cell indices along phantom axes a, b, the first cell
        ``k0`` and the count ``cnt`` along axis c (the one most normal to the plane), and ``(a, b, c)``.

        The rectangle the columns are taken from is a few pixels wider than the scan grid; each column
        spans the cells that may reach the slab ``|z| < reach``, which the kernels test per scatterer.
        """
        R, t = cTo[:3, :3], cTo[:3, 3]
        h = self.cell
        nrm = R[2]                                # the plane normal in the phantom frame
        c = int(np.argmax(np.abs(nrm)))
        a, b = [i for i in range(3) if i != c]
        H, W = self.shape
        m = 4 * self.pixel
        x0, x1 = -self.cu * self.pixel - m, (W - 1 - self.cu) * self.pixel + m
        y0, y1 = -m - (self.p.radius * (1 - np.cos(self.p.fov / 2)) if self.convex else 0.0), H * self.pixel + m
        corners = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (-self.reach, self.reach)])
        co = (corners - t) @ R                    # in the phantom frame
        ia = np.arange(np.floor(co[:, a].min() / h), np.ceil(co[:, a].max() / h) + 1)
        ib = np.arange(np.floor(co[:, b].min() / h), np.ceil(co[:, b].max() / h) + 1)
        # Where each lattice column (ia × ib, broadcast) meets the plane z = 0, and whether that is
        # near the image.
        ma, mb = (ia * h + h / 2)[:, None], (ib * h + h / 2)[None, :]
        pc = -(nrm[a] * ma + nrm[b] * mb + t[2]) / nrm[c]
        xc = ma * R[0, a] + mb * R[0, b] + pc * R[0, c] + t[0]
        yc = ma * R[1, a] + mb * R[1, b] + pc * R[1, c] + t[1]
        ok = (xc > x0 - 2 * h) & (xc < x1 + 2 * h) & (yc > y0 - 2 * h) & (yc < y1 + 2 * h)
        # The columns in the order of the image rows (the inner index the phantom axis nearest the
        # lateral x): the splat then walks the accumulator row by row, as the cache prefetches it.
        if abs(R[0, a]) > abs(R[0, b]):
            kb, ka = np.nonzero(ok.T)
            pc = pc.T[ok.T]
        else:
            ka, kb = np.nonzero(ok)
            pc = pc[ok]
        half = (self.reach + h * (abs(nrm[a]) + abs(nrm[b]))) / abs(nrm[c])  # cells that may reach the slab
        k0 = np.floor((pc - half) / h)
        cnt = (np.floor((pc + half) / h) - k0 + 1).astype(np.int64)
        cols = np.column_stack([ia[ka], ib[kb]]).astype(np.int64)
        return cols, k0.astype(np.int64), cnt, np.array([a, b, c], np.int64)

    def scatterers(self, cTo):
        """The scatterers near the plane, in the order :meth:`synth` adds them: probe-frame x, y, z (m, n
        each), their 32 hash bits (:func:`cell_hash`) and ``inside``, whether each lies within the slab.

        Bits 0–23 of the hash are the jitter of the scatterer in its cell (8 bits per phantom axis),
        bits 24–31 its amplitude.
        """
        from .kernels import lattice_points

        P, bits = lattice_points(*self._columns(cTo), cTo[:3, :3], cTo[:3, 3], self.cell, np.uint64(self.seed))
        return P[:, 0], P[:, 1], P[:, 2], bits, np.abs(P[:, 2]) < self.reach

    # -- the image ------------------------------------------------------------------------------
    def synth(self, cTo, cuts, labels_cart, t: float = 0.0):
        """Envelope (H, W float32, linear, before log compression) and B-mode (uint8) at pose ``cTo`` and
        time ``t`` (s; it seeds the electronic noise with the pose)."""
        import cv2

        from .kernels import add_bilinear, splat_2d

        ns, nl = self.n_samples, self.n_lines
        if self.convex:
            lab = cv2.remap(labels_cart, *self.map_to_fan, cv2.INTER_NEAREST,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        else:
            lab = labels_cart
        # The scatterers, then the specular sources, added in order to a complex128 accumulator (one
        # compiled loop: hash, position, weight, bilinear splat); rounded to float32 once, below.
        acc = self._acc
        acc.fill(0.0)
        accf = acc.view(np.float64)
        p = self.p
        grid = np.array([float(self.convex), 1.0 / self.pixel, self.cu, 1.0 / self.dr, p.radius if self.convex else 0.0,
                         p.fov / 2 if self.convex else 0.0, 1.0 / self.dtheta if self.convex else 0.0])
        splat_2d(accf, *self._columns(cTo), cTo[:3, :3], cTo[:3, 3], self.cell, np.uint64(self.seed), grid,
                 np.ascontiguousarray(lab), self.echo, self.keep32, self.sparse, self.reach,
                 -0.5 / self.sigma_e ** 2, self.k2)
        s_amp, s_base, s_corners = self._specular(cuts, lab)
        add_bilinear(accf, nl, s_base, *s_corners, s_amp)
        iq = self._iq
        iq.view(np.complex64)[..., 0] = acc.reshape(ns, nl)
        iq = self._psf(iq, self._iq2)
        # IQ, not the envelope, is attenuated: the reverberation and the noise added after it are
        # neither shadowed nor enhanced by the tissue above where they appear.
        T = self._transmission(lab)
        gain = T * self.tgc                                  # (T·IQ + reverberation)·TGC
        iq.view(np.complex64)[..., 0] *= gain
        self._reverberate(iq, T)
        if self.sigma_n is not None:
            self._add_noise(iq, cTo, t)
        # numpy, not cv2.magnitude: OpenCV's vector and scalar paths round differently and which
        # one a pixel takes depends on the alignment of a temporary: not reproducible bit for bit.
        iq *= iq
        env = iq[..., 0] + iq[..., 1]
        np.sqrt(env, out=env)
        if self.convex:
            env = cv2.remap(env, *self.map_to_cart, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                            borderValue=0.0)
        return env, self.compress(env)

    def _add_noise(self, iq, cTo, t):
        """Add the electronic noise, complex Gaussian of E|n|² = σ_n², to ``iq`` in place: a window of the
        noise bank at an offset hashed from the seed, the time and the pose (a displaced slice of the
        same instant has its own noise; the same pose and time, the same noise)."""
        n = iq.shape[0] * iq.shape[1]
        key = np.concatenate([[float(self.seed), float(t)], np.asarray(cTo, float).ravel()])
        off = zlib.crc32(key.tobytes()) % n
        tmp = self._noise_tmp
        np.multiply(self._noise[off:off + n].reshape(iq.shape), np.float32(self.sigma_n), out=tmp)
        iq += tmp

    def _reverberate(self, iq, T):
        """Add to ``iq`` (after the transmission ``T``) the replicas of the strong specular echoes that
        bounce between their boundary and the probe face.

        A source at depth d whose echo came back with amplitude A₁ = a·T(d) (T(d) the round trip above
        the boundary) reflects off the face
        (``face_reflection`` R_f) and off its boundary again (R): replica n lies at n·d with
        ``A_n = A₁ (R R_f T(d))^(n−1)`` (n − 1 more round trips to d) and phase ``exp(−2ik n d)``.
        Replicas under ``REVERB_MIN_DB`` re the speckle, or beyond the image, are dropped. They are
        splatted into a second accumulator, filtered by the PSF over the rows they reach, and added
        with the TGC of their depth (``iq`` has it already).
        """
        from .kernels import add_bilinear

        rf = self.p.face_reflection
        if not rf or self._sources is None:
            return
        amp, r, col, row, Rc = self._sources
        ns, nl = self.n_samples, self.n_lines
        line = amp * (float(self.k_ax.max()) * 2.0)        # the line's peak: sources every half pixel
        floor = self.ref * 10.0 ** (REVERB_MIN_DB / 20.0)
        strong = line * Rc * rf >= floor                   # the first replica's bound (T ≤ 1)
        if not strong.any():
            return
        amp, r, col, row, Rc, line = amp[strong], r[strong], col[strong], row[strong], Rc[strong], line[strong]
        # T(d) of the path above the boundary (the row over the source's: not its own 1 − R² loss).
        ti = T[np.clip(np.floor(row).astype(np.intp) - 1, 0, ns - 1), np.clip(np.rint(col).astype(np.intp), 0, nl - 1)]
        a1 = amp * ti
        g = Rc * rf * ti
        parts = []
        n = 2
        while True:
            a1 = a1 * g
            ok = (line * ti * g ** (n - 1) >= floor) & (n * row < ns - 1.0)
            if not ok.any():
                break
            rn = n * row[ok]
            parts.append((a1[ok], n * r[ok], col[ok], rn))
            n += 1
        if not parts:
            return
        a, rr, c, rw = (np.concatenate(x) for x in zip(*parts))
        c0, r0 = np.floor(c), np.floor(rw)
        fc, fr = c - c0, rw - r0
        sa = a * np.exp(-1j * (self.k2 * rr))
        # The rows the replicas and the axial pulse reach: an accumulator of those only.
        h = len(self.k_ax) // 2
        lo, hi = max(int(r0.min()) - h, 0), min(int(r0.max()) + 2 + h, ns)
        idx = ((r0 - lo) * nl + c0).astype(np.intp)
        acc = np.zeros((hi - lo) * nl + nl + 1, np.complex128)
        b11 = fc * fr
        add_bilinear(acc.view(np.float64), nl, idx, 1 - fc - fr + b11, fc - b11, fr - b11, b11, sa)
        blk = np.empty((hi - lo, nl, 2), np.float32)
        blk.view(np.complex64)[..., 0] = acc[:(hi - lo) * nl].reshape(hi - lo, nl)
        out = self._psf(blk, np.empty_like(blk), lo)
        out *= self.tgc[lo:hi, :, None]
        iq[lo:hi] += out

    def compress(self, env):
        """Log compression of an envelope to the dynamic range, uint8 (0 dB of tissue 20 dB under white)."""
        return log_compress(env, self.ref, self.p.dynamic_range_db)

    def _transmission(self, lab):
        """Round-trip amplitude transmission (ns, nl) float32: attenuation and boundary losses, cumulative
        down each scan line and, with ``soft_shadows``, averaged over the apertures' rays (in a buffer of
        the model, which the next call overwrites).

        One ray per line: ``T_col(x, z) = exp(−Σ_{z'≤z} ℓ)``, ℓ the round-trip log-loss of a sample
        (``2 α dr``, and ``−log(1 − R²)`` where the label changes). Soft: the amplitude received at
        (x, z) is the mean over the transmit and the receive rays of their one-way transmission; with
        the loss at depth z', those rays cross it uniformly over windows centred on x of widths
        ``w_tx = |z_f − z'|/F#`` (the transmit aperture z_f/F#) and ``w_rx = (z − z')/F#`` (dynamic
        receive, aperture z/F#), so ``T = ⟨√T_col⟩_{w_tx} · ⟨√T_col⟩_{w_rx}`` (box means along the
        row, at least one line wide). z' is the mean depth of the row's excess losses (over the row's
        least) above z, weighted by them: exact for one thin obstacle. Only the columns that such
        losses reach, widened by the widest cone, are averaged.
        """
        import cv2

        loss = cv2.LUT(lab, self.att_lut, dst=self._loss if lab.shape == self._loss.shape else None)
        # Boundary losses where the label changes down a scan line, from a table of label pairs
        # (elsewhere the loss is log 1 = 0); flat indices: a 2-D nonzero costs more than the rest.
        above = np.flatnonzero(lab[1:] != lab[:-1])
        below = above + lab.shape[1]
        flat = lab.reshape(-1)
        loss.reshape(-1)[below] -= self.boundary_log[flat[below], flat[above]]
        soft = self.p.soft_shadows
        if soft:        # each row's losses over its least: where the columns differ
            lo = loss.min(axis=1)
            spread = loss.max(axis=1) - lo
            e_row = loss.sum(axis=1, dtype=np.float64) - loss.shape[1] * lo.astype(np.float64)
            rows_ex = np.flatnonzero(spread > 2 * SHADOW_MIN)
            col_ex = (loss[rows_ex] - lo[rows_ex, None]).max(axis=0) if len(rows_ex) else None
        # The cumulative sum down the lines row after row (np.cumsum along axis 0 walks each column
        # with a long stride: 3 times slower), in the same order.
        rows = self._loss_rows if loss is self._loss else list(loss)    # another shape: a new array
        for prev, row in zip(rows[:-1], rows[1:]):
            np.add(prev, row, out=row)
        np.negative(loss, out=loss)
        if soft and len(rows_ex):
            return self._soften(loss, e_row, int(rows_ex[0]), np.flatnonzero(col_ex > 2 * SHADOW_MIN))
        return np.exp(loss, out=loss)

    def _soften(self, loss, e_row, r0, cols):
        """The soft transmission from ``loss`` (−cumulative round-trip log-loss, (ns, nl), overwritten),
        ``e_row`` the row sums of the per-sample excess losses, ``r0`` the first row and ``cols`` the
        columns with one-way excess losses over ``SHADOW_MIN`` (:meth:`_transmission`)."""
        import cv2

        ns, nl = loss.shape
        z = (np.arange(ns) + 0.5) * self.dr
        c1 = np.cumsum(e_row)
        zbar = np.cumsum(e_row * z) / np.maximum(c1, 1e-30)   # loss-weighted depth of the excess above
        F = self.p.f_number
        spacing = self._line_spacing(zbar)
        w_rx = np.maximum((z - zbar) / F / spacing, 1.0)
        zf = self.p.focal_depth
        w_tx = np.maximum(np.abs(zf - zbar) / F / spacing, 1.0) if zf is not None else None
        wmax = float(max(w_rx[r0:].max(), w_tx[r0:].max() if w_tx is not None else 1.0))
        P = int(np.ceil(wmax / 2)) + 1                    # margin: the rays beyond the image's edges
        c0, c1_ = max(int(cols[0]) - P, 0), min(int(cols[-1]) + P + 1, nl)
        # One-way transmission of each ray, its edge columns repeated into the margins, and its
        # running integral along the row (S[:, j]: columns 0 … j − 1 of the padded row), as one
        # complex array S + i v so that one gather reads both.
        n, m = ns - r0, nl + 2 * P + 1
        v = np.empty((n, m), np.float32)
        np.exp(loss[r0:] * np.float32(0.5), out=v[:, P:P + nl])
        v[:, :P] = v[:, P:P + 1]
        v[:, P + nl:] = v[:, P + nl - 1:P + nl]
        sv = np.empty((n, m), np.complex64)
        I = cv2.integral(v[:, :-1], sdepth=cv2.CV_64F)       # 3 times faster than a cumsum along rows
        np.subtract(I[1:], I[:-1], out=sv.real)
        sv.imag[:] = v
        svf = sv.reshape(-1)
        base = (np.arange(n) * m)[:, None] + np.arange(c0, c1_)

        def box_mean(w):
            # A window of w lines centred on column c spans edges c + P + ½ ± w/2: per row, a whole
            # offset k and a fraction f, the same for every column.
            ends = []
            for e in (P + 0.5 - w[r0:] / 2, P + 0.5 + w[r0:] / 2):
                k = np.floor(e)
                g = np.take(svf, base + k.astype(np.intp)[:, None])
                f = (e - k).astype(np.float32)[:, None]
                ends.append(np.multiply(g.imag, f, out=g.imag) + g.real)
            out = ends[1] - ends[0]
            out *= (1.0 / w[r0:, None]).astype(np.float32)
            return out

        soft = box_mean(w_rx)
        soft *= box_mean(w_tx) if w_tx is not None else v[:, P + c0:P + c1_]
        T = np.exp(loss, out=loss)
        T[r0:, c0:c1_] = soft
        return T

    def _specular(self, cuts, lab):
        """Specular boundary sources: complex amplitudes, flat index of the top-left pixel and the
        four bilinear weights (top-left, top-right, bottom-left, bottom-right)."""
        ns, nl = self.n_samples, self.n_lines
        have = [(i, c) for i, c in enumerate(cuts) if len(c[0])]
        self._sources = None
        if not have:
            return np.zeros(0, np.complex128), np.zeros(0, np.intp), [np.zeros(0)] * 4
        P = np.concatenate([c[0] for _, c in have])
        Q = np.concatenate([c[1] for _, c in have])
        nrm = np.concatenate([c[2] for _, c in have])
        Zi = np.repeat(self.impedance[[i + 1 for i, _ in have]], [len(c[0]) for _, c in have])
        # A segment whose two ends lie a pixel or more beyond the same side of the scan grid lies
        # wholly beyond it, since the region beyond a side is convex (not so beyond the far arc of
        # a fan, which is not tested): none of its sources would be kept.
        (cP, rP, _), (cQ, rQ, _) = self.to_scan(P[:, 0], P[:, 1]), self.to_scan(Q[:, 0], Q[:, 1])
        out = ((cP < -1) & (cQ < -1)) | ((cP > nl) & (cQ > nl)) | ((rP < -1) & (rQ < -1))
        if not self.convex:
            out |= (rP > ns) & (rQ > ns)
        keep = ~out
        P, Q, nrm, Zi = P[keep], Q[keep], nrm[keep], Zi[keep]
        step = 0.5 * self.pixel
        D = Q - P
        cnt = np.maximum(1, np.ceil(np.hypot(D[:, 0], D[:, 1]) / step)).astype(np.int64)
        # Sources at the middles of cnt equal parts of each segment; per-segment values are
        # spread by np.repeat.
        s = (np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + 0.5) / np.repeat(cnt, cnt)
        x = np.repeat(P[:, 0], cnt) + s * np.repeat(D[:, 0], cnt)
        y = np.repeat(P[:, 1], cnt) + s * np.repeat(D[:, 1], cnt)
        col, row, r = self.to_scan(x, y)
        nx, ny = np.repeat(nrm[:, 0], cnt), np.repeat(nrm[:, 1], cnt)
        # |cos| of the incidence: the beam runs along +y (linear) or radially (convex).
        if self.convex:
            cos = np.abs(nx * x + ny * (y + self.p.radius)) / (r + self.p.radius)
        else:
            cos = np.abs(ny)
        # The tissue outside: the label two pixels out along the in-plane normal.
        k = 2 * self.pixel / np.maximum(np.hypot(nx, ny), 1e-12)
        oc, orow, _ = self.to_scan(x + nx * k, y + ny * k)
        oc = np.clip(np.rint(oc), 0, nl - 1).astype(np.intp)
        orow = np.clip(np.rint(orow), 0, ns - 1).astype(np.intp)
        Zo = self.impedance[lab[orow, oc]]
        Zs = np.repeat(Zi, cnt)
        Rc = np.abs(Zs - Zo) / (Zs + Zo)
        c0, r0 = np.floor(col), np.floor(row)
        fc, fr = col - c0, row - r0
        ok = (c0 >= 0) & (c0 < nl - 1) & (r0 >= 0) & (r0 < ns - 1)
        # Strength per unit length of boundary: a line at normal incidence peaks at
        # SPECULAR_GAIN · R times the RMS speckle of echogenicity-1 tissue.
        amp = (SPECULAR_GAIN * self.ref / float(self.k_ax.max()) * step / self.pixel) * Rc * cos * cos
        amp, r, fc, fr = amp[ok], r[ok], fc[ok], fr[ok]
        self._sources = (amp, r, col[ok], row[ok], Rc[ok])      # for the reverberation
        ph = self.k2 * r
        bidx = (r0[ok] * nl + c0[ok]).astype(np.intp)
        b11 = fc * fr
        sa = np.empty(len(amp), np.complex128)             # amp · exp(−i ph)
        np.multiply(amp, np.cos(ph), out=sa.real)
        np.multiply(amp, np.sin(ph), out=sa.imag)
        np.negative(sa.imag, out=sa.imag)
        return sa, bidx, [1 - fc - fr + b11, fc - b11, fr - b11, b11]


def phantom_seed(phantom_name: str) -> int:
    """The default speckle seed of a phantom: its scatterers belong to the tissue, not to a probe.

    Examples
    --------
    >>> phantom_seed("abdomen") == phantom_seed("abdomen")
    True
    """
    return zlib.crc32(phantom_name.encode("utf-8"))
