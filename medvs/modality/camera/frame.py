"""What an endoscope acquisition hands to the features."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .laser import LaserSpot
from .model import CameraModel

__all__ = ["CameraFrame", "Lazy"]


class Lazy(dict):
    """Mapping whose values are computed on first access, by ``fn(key)``.

    Frames hold patch moments and line endpoints this way, so that a frame
    costs nothing for the markers no feature uses.

    Examples
    --------
    >>> d = Lazy(lambda k: k * 2)
    >>> d[21]
    42
    """

    def __init__(self, fn):
        super().__init__()
        self.fn = fn

    def __missing__(self, key):
        value = self[key] = self.fn(key)
        return value


@dataclass
class CameraFrame:
    """One camera acquisition: measured image quantities plus the geometry behind them.

    Features read the measured quantities (pixels, moments) and convert them
    with :attr:`camera`, the intrinsics the user *believes* (calibration errors
    live there). Ground truth (:attr:`cTo`, :attr:`points_depth`) is available
    for the ``ideal`` depth / pose options and for metrics.

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom frame in the camera frame.
    camera : CameraModel
        Estimated intrinsics used to interpret pixels.
    phantom : Phantom
        The target model (marker geometry in the phantom frame).
    points_px : ndarray, shape (n, 2)
        Measured pixel positions of the point markers (noise, distortion).
    points_in_view : ndarray of bool, shape (n,)
        False for markers outside the image or behind the camera (ideal
        mode), or not found by image processing (image mode).
    occlusion : callable or None
        ``occlusion()`` → bool mask of the in-view markers hidden by the
        phantom, evaluated only if a feature asks for :attr:`points_visible`.
    points_depth : ndarray, shape (n,)
        True depth Z (m) of the point markers in the camera frame.
    patch_moments_px : mapping
        Patch name → 4×4 array ``m[i, j]`` of spatial moments in pixels
        (i + j ≤ 3), or None when the patch is not fully visible.
    visible_moments_px : mapping
        Patch name → 4×4 moments (px) of the part of the patch inside the image, or
        None when none of it is (or a part is behind the camera).
    lines_px : mapping
        Line name → (2, 2) array of endpoint pixels, or None when not visible.
    image : ndarray or None
        The rendered RGB image (``image`` mode) or None (``ideal`` mode).
    laser : LaserSpot or None
        The laser pointer's spot, for an endoscope with a ``laser``; None without one.
    """

    t: float
    cTo: np.ndarray
    camera: CameraModel
    phantom: object
    points_px: np.ndarray
    points_in_view: np.ndarray
    points_depth: np.ndarray
    patch_moments_px: dict = field(default_factory=dict)
    lines_px: dict = field(default_factory=dict)
    image: Optional[np.ndarray] = None
    occlusion: Optional[Callable[[], np.ndarray]] = None
    laser: Optional[LaserSpot] = None
    visible_moments_px: dict = field(default_factory=dict)
    #: memo of quantities several features derive from this frame (e.g. a patch's moments)
    cache: dict = field(default_factory=dict, repr=False)
    _poses: dict = field(default_factory=dict, repr=False)
    _pose_failures: dict = field(default_factory=dict, repr=False)
    _visible: Optional[np.ndarray] = field(default=None, repr=False)

    @property
    def points_visible(self) -> np.ndarray:
        """Markers usable by features: in view and not occluded, shape (n,) bool."""
        if self._visible is None:
            vis = self.points_in_view
            if self.occlusion is not None and vis.any():
                vis = vis & ~self.occlusion()
            self._visible = vis
        return self._visible

    def laser_depth(self) -> Optional[float]:
        """Depth Z (m) of the laser spot triangulated from its measured pixel, the believed intrinsics and
        the believed pointer (:meth:`~medvs.modality.camera.laser.Laser.depth`); None when it is not seen."""
        spot = self.laser
        if spot is None or spot.px is None:
            return None
        Z = float(spot.beam.depth(self.camera.normalize(spot.px[None])[:, 0])[0])
        return Z if Z > 0.0 else None   # NaN (no crossing in front of the camera) compares False

    def pose(self, method: str = "ideal") -> Optional[np.ndarray]:
        """Pose ``cTo`` of the phantom in the camera frame.

        Parameters
        ----------
        method : {"ideal", "pnp", "homography"}
            ``ideal``: the true pose. ``pnp``: estimated from the measured point
            markers with ``cv2.solvePnP`` and the estimated intrinsics, so noise
            and calibration errors reach pose-based features. ``homography``:
            from the same points and intrinsics by the normalised DLT of the
            target plane's homography (:mod:`medvs.geometry.homography`).

        Returns
        -------
        ndarray, shape (4, 4), or None when the pose cannot be estimated
        (:meth:`pose_failure` says why).
        """
        if method == "ideal":
            return self.cTo
        if method not in self._poses:
            self._poses[method] = self._solve_homography() if method == "homography" else self._solve_pnp()
        return self._poses[method]

    def pose_failure(self, method: str) -> str:
        """Why :meth:`pose` returned None for ``method`` (one phrase)."""
        return self._pose_failures.get(method, "not estimable (fewer than 4 points or PnP failed)")

    def _solve_homography(self):
        from ...geometry.homography import DegenerateHomography, dlt_homography, pose_from_homography

        vis = self.points_visible
        obj = self.phantom.points[vis]
        try:
            if len(obj) and np.abs(obj[:, 2]).max() > 1e-9:   # 1 nm: off the plane, not rounding
                raise DegenerateHomography("the markers are not coplanar on the target plane z_o = 0 "
                                           f"(|z_o| up to {np.abs(obj[:, 2]).max() * 1e3:.3g} mm); use pose: pnp")
            # The image side in normalised, undistorted coordinates (believed intrinsics): H = [r1 r2 t] up to
            # scale, i.e. K = I in K⁻¹H.
            xy = self.camera.normalize(self.points_px[vis])
            return pose_from_homography(dlt_homography(obj[:, :2], xy), np.eye(3))
        except DegenerateHomography as exc:
            self._pose_failures["homography"] = f"not estimable by homography: {exc.reason}"
            return None

    def _solve_pnp(self):
        import cv2

        from ...geometry import homogeneous, rotation_from_thetau

        vis = self.points_visible
        if vis.sum() < 4:
            return None
        obj = np.ascontiguousarray(self.phantom.points[vis], dtype=np.float64)
        img = np.ascontiguousarray(self.points_px[vis], dtype=np.float64)
        dist = np.array(self.camera.dist, dtype=np.float64)
        # SQPnP needs no initial guess (no coupling between frames); a
        # Levenberg-Marquardt refinement then minimises the reprojection error.
        try:
            ok, rvec, tvec = cv2.solvePnP(obj, img, self.camera.K, dist, flags=cv2.SOLVEPNP_SQPNP)
            if not ok:
                return None
            ok, rvec, tvec = cv2.solvePnP(obj, img, self.camera.K, dist, rvec, tvec,
                                          useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
            if ok:
                rvec, tvec = _gauss_newton(obj, img, self.camera.K, dist, rvec, tvec)
        except cv2.error:  # degenerate points (e.g. all on one pixel): no pose, not a crash
            return None
        if not ok or not np.all(np.isfinite(tvec)):
            return None
        return homogeneous(rotation_from_thetau(rvec.ravel()), tvec.ravel())


def _gauss_newton(obj, img, K, dist, rvec, tvec, steps=2):
    """``steps`` Gauss-Newton steps on the reprojection error, from OpenCV's pose.

    OpenCV's Levenberg-Marquardt stops at a float32 tolerance: a square seen
    face-on (a PBVS goal) came out about 1e-8 m and 1e-8 rad off, a noise that
    no law can servo below and whose stopping tick then followed the CPU's
    rounding. From there the steps, with the Jacobian of ``cv2.projectPoints``,
    converge quadratically to the least-squares pose (1e-15 on exact points).

    Parameters
    ----------
    obj : ndarray, shape (n, 3)
        Points in the object frame (m).
    img : ndarray, shape (n, 2)
        Their measured pixels.
    K, dist : ndarray
        Intrinsics (3, 3) and distortion coefficients.
    rvec, tvec : ndarray, shape (3, 1)
        The pose to refine: θu (rad) and translation (m) of the object in the camera frame.

    Returns
    -------
    (ndarray, ndarray)
        The refined ``rvec``, ``tvec``, shape (3, 1) each.

    Examples
    --------
    >>> import cv2
    >>> obj = np.array([[-.1, -.1, 0], [.1, -.1, 0], [.1, .1, 0], [-.1, .1, 0]])
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> r, t = np.array([[3.1], [0.01], [0.0]]), np.array([[0.001], [0.0], [0.3]])
    >>> img = cv2.projectPoints(obj, r, t, K, None)[0].reshape(-1, 2)
    >>> r2, t2 = _gauss_newton(obj, img, K, np.zeros(5), r + 1e-6, t - 1e-7)
    >>> bool(np.abs(r2 - r).max() < 1e-13 and np.abs(t2 - t).max() < 1e-14)
    True
    """
    import cv2

    for _ in range(steps):
        px, J = cv2.projectPoints(obj, rvec, tvec, K, dist)
        step = np.linalg.lstsq(J[:, :6], (img - px.reshape(-1, 2)).ravel(), rcond=None)[0]
        rvec, tvec = rvec + step[:3, None], tvec + step[3:, None]
    return rvec, tvec
