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
    images : callable, optional
        ``images(frame, name)`` → ``"bscan"`` (uint8, log-compressed reflectivity); made once, cached.
    """

    t: float
    cTo: np.ndarray
    lateral_pixel: float
    axial_pixel: float
    shape: tuple
    sections: list = field(default_factory=list)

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
