"""The tissue's microscopic texture: a band-passed noise tile, made once from the device's seed."""
from __future__ import annotations

import numpy as np

__all__ = ["cell_texture"]


def cell_texture(n: int, cell_px: float, rng) -> np.ndarray:
    """A square tile of cell-like texture: white noise band-passed by a difference of Gaussians.

    The band keeps blobs of about ``cell_px`` across (σ₁ = cell_px / 4 removes
    the pixel noise, σ₂ = cell_px / 1.5 the slow shading), the scale of the
    cells a confocal endomicroscope resolves (10–20 µm). Phase correlation
    needs such a broadband, non-periodic pattern: a periodic one would match at
    several shifts.

    Parameters
    ----------
    n : int
        Side (px).
    cell_px : float
        Cell size (px), ≥ 2.
    rng : numpy.random.Generator
        Source of the noise (the device's stream: same seed, same tissue).

    Returns
    -------
    ndarray of float32, shape (n, n)
        Intensities in [0, 1], mean 0.5; 4 n² bytes.

    Examples
    --------
    >>> t = cell_texture(64, 6.0, np.random.default_rng(0))
    >>> t.shape, t.dtype.name, bool(0.0 <= t.min() and t.max() <= 1.0), round(float(t.mean()), 1)
    ((64, 64), 'float32', True, 0.5)
    """
    import cv2

    noise = rng.standard_normal((n, n), dtype=np.float32)
    band = cv2.GaussianBlur(noise, (0, 0), cell_px / 4.0) - cv2.GaussianBlur(noise, (0, 0), cell_px / 1.5)
    band /= max(float(band.std()), 1e-12)
    return np.clip(0.5 + 0.18 * band, 0.0, 1.0).astype(np.float32)
