"""Pinhole camera model with radial-tangential (Brown–Conrady) distortion.

Pixel coordinates ``(u, v)``: u to the right, v down, origin at the top-left
pixel centre. Normalised coordinates ``x = X/Z, y = Y/Z`` in the camera frame
(x right, y down, z along the optical axis).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["CameraModel"]


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics ``fx, fy, cx, cy`` (px), image size (px) and distortion.

    Parameters
    ----------
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels.
    width, height : int
        Image size in pixels.
    dist : tuple of 5 floats
        OpenCV order ``(k1, k2, p1, p2, k3)``; all zero for an ideal pinhole.

    Examples
    --------
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> cam.project(np.array([[0.0, 0.0, 0.5]]))
    array([[160., 120.]])
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    dist: tuple = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    @property
    def K(self) -> np.ndarray:
        """3×3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def distorted(self) -> bool:
        return any(d != 0.0 for d in self.dist)

    def with_error(self, focal_scale=0.0, principal_point=(0.0, 0.0)) -> "CameraModel":
        """The model a miscalibrated user believes in: ``f̂ = f (1 + focal_scale)``."""
        return replace(self, fx=self.fx * (1 + focal_scale), fy=self.fy * (1 + focal_scale),
                       cx=self.cx + principal_point[0], cy=self.cy + principal_point[1])

    def distort(self, xy: np.ndarray) -> np.ndarray:
        """Apply the distortion to normalised coordinates, shape (n, 2) → (n, 2)."""
        if not self.distorted:
            return xy
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.column_stack([xd, yd])

    def project(self, Xc: np.ndarray) -> np.ndarray:
        """Pixels of camera-frame points, shape (n, 3) → (n, 2). Points need Z > 0."""
        xy = Xc[:, :2] / Xc[:, 2:3]
        xy = self.distort(xy)
        return xy * (self.fx, self.fy) + (self.cx, self.cy)

    def normalize(self, uv: np.ndarray) -> np.ndarray:
        """Normalised, undistorted coordinates of pixels, shape (n, 2) → (n, 2)."""
        if self.distorted:
            import cv2

            pts = np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 1, 2)
            return cv2.undistortPoints(pts, self.K, np.array(self.dist)).reshape(-1, 2)
        return (uv - (self.cx, self.cy)) / (self.fx, self.fy)

    def inside(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean mask of pixels inside the image, shape (n, 2) → (n,)."""
        hi = (self.width - 1 - margin, self.height - 1 - margin)
        return ((uv >= margin) & (uv <= hi)).all(axis=1)  # NaN (behind the camera) compares False
