"""Reference case of the B-mode synthesiser: fully developed speckle, Rayleigh envelope, SNR = 1.91."""
from __future__ import annotations

import math

import numpy as np

from .base import reference

#: A homogeneous gel block (100 × 80 × 60 mm, skin z = 0): no attenuation, so the envelope's
#: statistics are the same at every depth. 37 scatterers per mm³ is the densest the lattice holds
#: (one per cell of side MIN_CELL = 0.3 mm); 25 per resolution cell.
SPECKLE_BLOCK = {"name": "speckle_block", "meshes": [{
    "name": "gel", "primitive": {"type": "box", "extents": [0.1, 0.08, 0.06]}, "pose": {"t": [0, 0, -0.03]},
    "tissue": {"name": "gel", "echogenicity": 1.0, "scatterer_density": 37.0, "attenuation": 0.0}}]}
#: Slices 10 mm apart in elevation (the speckle of each is its own: the slab is ±1.7 mm).
ELEVATIONS_MM = (-15.0, -5.0, 5.0, 15.0)
#: Pixels left out at the skin (its specular echo) and at the other edges (the PSF's half-width).
SKIN_ROWS, EDGE = 16, 8


def rayleigh_snr():
    """Mean over standard deviation of a Rayleigh amplitude: √(π / (4 − π)) ≈ 1.913.

    Examples
    --------
    >>> round(rayleigh_snr(), 4)
    1.9131
    """
    return math.sqrt(math.pi / (4 - math.pi))


def nakagami_snr(m):
    """SNR of a Nakagami-m amplitude (m = 1 is Rayleigh): g / √(1 − g²), g = Γ(m + ½) / (Γ(m) √m).

    Examples
    --------
    >>> round(nakagami_snr(1.0), 4)
    1.9131
    """
    g = math.exp(math.lgamma(m + 0.5) - math.lgamma(m)) / math.sqrt(m)
    return g / math.sqrt(1 - g * g)


def snr_spread(n_cells):
    """Standard deviation of the estimate mean/std over ``n_cells`` independent Rayleigh samples.

    The delta method on the sample moments (m1, m2) with the Rayleigh moments
    E[A^k] (unit scale): √(π/2), 2, 3√(π/2), 8.

    Examples
    --------
    >>> round(snr_spread(1) ** 2, 3)
    1.847
    """
    mu1, mu2, mu3, mu4 = math.sqrt(math.pi / 2), 2.0, 3 * math.sqrt(math.pi / 2), 8.0
    var = mu2 - mu1 ** 2
    d1, d2 = mu2 / var ** 1.5, -mu1 / (2 * var ** 1.5)
    c11, c12, c22 = var, mu3 - mu1 * mu2, mu4 - mu2 ** 2
    return math.sqrt((d1 * d1 * c11 + 2 * d1 * d2 * c12 + d2 * d2 * c22) / n_cells)


@reference("speckle_snr", "fully developed speckle, Rayleigh", "")
def speckle_snr():
    """Mean / std of the linear envelope over 4 slices of a homogeneous block, against 1.913."""
    from ..geometry import T_from_pose
    from ..modality.ultrasound.speckle import SPEED_OF_SOUND, axial_sigma
    from ..modality.ultrasound.us2d import Us2d, Us2dParams
    from ..phantom.phantom import Phantom, PhantomSpec

    # The case's set-up, explicit: no TGC and, so that the pooled envelope is one Rayleigh law (a
    # depth-dependent beam pools Rayleighs of different means, whose SNR is under 1.91), an
    # unfocused beam without side lobes, reverberation or electronic noise.
    p = Us2dParams(tgc=False, focal_depth=None, side_lobe_db=None, face_reflection=None, noise_floor_db=None)
    probe = Us2d(p, Phantom(PhantomSpec(**SPECKLE_BLOCK), "."), np.random.default_rng(0))
    env = np.concatenate([
        probe.acquire(T_from_pose([0, -0.002, y * 1e-3], [math.pi / 2, 0, 0]), 0.0).image("envelope")
        [SKIN_ROWS:-EDGE, EDGE:-EDGE].astype(float).ravel() for y in ELEVATIONS_MM])
    measured = float(env.mean() / env.std())
    # Independent speckle cells: the intensity decorrelates over 2π σ_ax σ_lat of the image, the
    # PSF's σ (and the bilinear splat's 1/6 px² each way) in pixels.
    px, ax = p.pixel_size, axial_sigma(p.f0_mhz, p.bandwidth)
    lat = SPEED_OF_SOUND / (p.f0_mhz * 1e6) * p.f_number / 2.3548     # σ of the lateral FWHM λ F#
    splat = math.sqrt(1 / 6)
    n_cells = env.size / (2 * math.pi * math.hypot(ax / px, splat) * math.hypot(lat / px, splat))
    # Scatterers per resolution cell, N = ρ (2π)^(3/2) σ_ax σ_lat σ_e: a Poisson sum of N uniform
    # amplitudes (E a⁴ / (E a²)² = 9/5) has E I² / (E I)² = 2 + 1.8/N, a Nakagami m = 1/(1 + 1.8/N)
    # whose SNR bounds the bias (the lattice is less clumped than Poisson: less bias).
    density = SPECKLE_BLOCK["meshes"][0]["tissue"]["scatterer_density"] * 1e9
    sigma_e = p.elevation_fwhm / 2.3548
    N = density * (2 * math.pi) ** 1.5 * ax * lat * sigma_e
    bias = rayleigh_snr() - nakagami_snr(1 / (1 + 1.8 / N))
    return rayleigh_snr(), measured, 3 * snr_spread(n_cells) + bias
