"""What a 2D ultrasound acquisition hands to the features.

Probe frame (docs/conventions.md): x lateral, y axial (depth, into the tissue),
z elevation; the image plane is z = 0. Image pixel (u, v) ↔ metric (x, y):
``x = (u − cu) · pixel_size``, ``y = v · pixel_size`` (v = 0 at the probe face).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..lazy_images import LazyImages

__all__ = ["UsFrame"]


@dataclass
class UsFrame(LazyImages):
    """One B-mode acquisition: the section geometry (truth) and the images (lazy).

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom frame in the probe frame.
    pixel_size : float
        Size of a square pixel (m).
    shape : (int, int)
        Image (height, width) in pixels; row v is depth v · pixel_size.
    cu : float
        Column of the probe axis (x = 0), in pixels.
    sections : dict
        Mesh name → list of :class:`~medvs.sections.cut.Section` (several contours if the plane
        cuts the mesh several times); absent when the plane misses it.
    contact : float
        Penetration of the probe face into the tissue along +y (m), ≥ 0 in contact.
    geometry : str
        The scan lines: ``"linear"`` (the image columns) or ``"convex"`` (a fan
        of angle :attr:`fov` (rad) from the centre of an array of radius
        :attr:`radius` (m), at y = −radius).
    images : callable, optional
        ``images(frame, name)`` (:class:`~medvs.modality.lazy_images.LazyImages`) →
        the array ``"bmode"`` (uint8), ``"envelope"``
        (float32, linear amplitude before log compression), ``"labels"``
        (uint8 tissue label map: 0 outside every mesh, i + 1 inside mesh i)
        or ``"coverage"`` (indexed by mesh i, each (H, W) float32: the
        fraction of each pixel's area whose tissue is mesh i, the label map's
        partial-area counterpart); computed on first access and cached.
    displace : callable, optional
        ``displace(cTc2)`` → the :class:`UsFrame` of the same tissue at the same
        time seen by the probe displaced to pose ``cTc2`` (4×4, the displaced
        probe frame in this one): the neighbouring slices of an elevation
        sweep, for out-of-plane gradients and decorrelation curves.
    """

    t: float
    cTo: np.ndarray
    pixel_size: float
    shape: tuple
    cu: float
    sections: dict = field(default_factory=dict)
    contact: float = 0.0
    geometry: str = "linear"
    radius: float = 0.0
    fov: float = 0.0

    def to_metric(self, uv: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) → probe-frame (x, y) in metres (n, 2).

        Examples
        --------
        >>> f = UsFrame(0.0, np.eye(4), 0.0002, (256, 256), 128.0)
        >>> f.to_metric(np.array([[128.0, 50.0]])).tolist()
        [[0.0, 0.01]]
        """
        uv = np.asarray(uv, float)
        return np.column_stack([(uv[:, 0] - self.cu) * self.pixel_size, uv[:, 1] * self.pixel_size])

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Probe-frame (x, y) in metres (n, 2) → pixels (n, 2)."""
        xy = np.asarray(xy, float)
        return np.column_stack([xy[:, 0] / self.pixel_size + self.cu, xy[:, 1] / self.pixel_size])
