"""What an OCT acquisition hands to the features: the B-scan's section geometry and its image.

OCT frame (docs/devices.md, "OCT"): the B-scan plane is z = 0, x lateral (across the
A-lines), y depth along the A-lines (away from the scanner), z = x × y the plane normal.
Pixel (u, v) ↔ metric (x, y): ``x = (u − cu) · lateral_pixel``, ``y = v · axial_pixel``,
A-line ``u`` at lateral position x, ``cu = (W − 1) / 2``; depth 0 is the top row.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...sections.profile import surface_profile
from ..lazy_images import LazyImages

__all__ = ["OctFrame"]


@dataclass
class OctFrame(LazyImages):
    """One B-scan: the section of every mesh by the scan plane (truth) and the image (lazy).

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom frame in the OCT frame.
    lateral_pixel, axial_pixel : float
        Spacing of the A-lines and of the depth samples (m).
    shape : (int, int)
        Image (height, width): depth samples by A-lines.
    sections : list
        The :class:`~medvs.sections.cut.Section` contours of every mesh the plane cuts.
    mode : str
        ``"ideal"``: the features read the sections; ``"image"``: the surface detected in the image
        (:meth:`surface`).
    surface_level : float
        Image mode: the fraction of the surface's reflection that an A-line's first sample above it marks.
    images : callable, optional
        ``images(frame, name)`` → ``"reflectivity"`` (float32, linear, 1 at the surface's reflection) or
        ``"bscan"`` (uint8, log-compressed); made once, cached.
    """

    t: float
    cTo: np.ndarray
    lateral_pixel: float
    axial_pixel: float
    shape: tuple
    sections: list = field(default_factory=list)
    mode: str = "ideal"
    surface_level: float = 0.5

    @property
    def cu(self) -> float:
        """Column of x = 0 (pixels)."""
        return (self.shape[1] - 1) / 2

    @property
    def half_width(self) -> float:
        """Lateral position (m) of the last A-line: the scan spans ±half_width."""
        return self.cu * self.lateral_pixel

    def a_lines(self) -> np.ndarray:
        """Lateral positions (m) of the A-lines, shape (W,)."""
        return (np.arange(self.shape[1]) - self.cu) * self.lateral_pixel

    def profile(self, x=None):
        """Depth (m) and normal of the first surface along the A-lines (or at lateral positions ``x``, m).

        Examples
        --------
        >>> from medvs.sections.cut import Section
        >>> flat = Section(np.array([[-1e-2, 1e-3], [1e-2, 1e-3], [1e-2, 2e-3], [-1e-2, 2e-3]]), np.zeros((4, 3)))
        >>> f = OctFrame(0.0, np.eye(4), 1e-3, 1e-5, (200, 5), [flat])
        >>> np.round(f.profile()[0] * 1e3, 6).tolist()      # 1 mm deep under every A-line
        [1.0, 1.0, 1.0, 1.0, 1.0]
        """
        return surface_profile(self.sections, self.a_lines() if x is None else x)

    def surface(self):
        """Depth (m) of the surface under each A-line, shape (W,), and where it was found, bool (W,).

        Ideal mode: the section's :meth:`profile`. Image mode: detected in the ``reflectivity`` image, the
        first sample above :attr:`surface_level` refined to the peak of the surface's reflection (a
        parabola through the log of the three samples around it: exact for the Gaussian line alone).
        """
        if self.mode != "image":
            y = self.profile()[0]
            return y, np.isfinite(y)
        if "surface" not in self.cache:
            r = self.image("reflectivity")
            above = r >= self.surface_level
            found = above.any(axis=0)
            cols = np.arange(r.shape[1])
            v = np.argmax(above, axis=0)
            nxt = np.minimum(v + 1, r.shape[0] - 1)
            v = np.where(r[nxt, cols] > r[v, cols], nxt, v)             # the line's peak: at v or just below
            lo, mid, hi = (np.log(r[np.clip(v + k, 0, r.shape[0] - 1), cols].astype(float)) for k in (-1, 0, 1))
            curv = lo - 2.0 * mid + hi
            off = np.where(curv < 0.0, 0.5 * (lo - hi) / np.where(curv < 0.0, curv, -1.0), 0.0)
            self.cache["surface"] = (np.where(found, (v + off) * self.axial_pixel, np.nan), found)
        return self.cache["surface"]

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """OCT-frame (x, y) in metres (n, 2) → pixels (n, 2).

        Examples
        --------
        >>> f = OctFrame(0.0, np.eye(4), 1e-3, 1e-5, (200, 5), [])
        >>> f.to_pixels(np.array([[0.001, 0.0005]])).round(9).tolist()
        [[3.0, 50.0]]
        """
        xy = np.asarray(xy, float)
        return np.column_stack([xy[:, 0] / self.lateral_pixel + self.cu, xy[:, 1] / self.axial_pixel])
