"""Camera and hand-eye calibration of a scenario's endoscope from rendered checkerboard views.

The endoscope (its true intrinsics, distortion and mount ``eMc``) images the
shipped ``checkerboard`` phantom from N robot poses; what the user would do
with a real endoscope then follows, with OpenCV:

1. ``cv2.findChessboardCorners`` + ``cv2.cornerSubPix`` in each rendered image;
2. ``cv2.calibrateCamera``: K and the distortion (k1, k2, p1, p2, k3);
3. ``cv2.solvePnP`` with the *estimated* K and distortion: the board pose
   ``cTo`` of each view (target2cam);
4. ``cv2.calibrateHandEye`` from the robot's effector poses ``wTe``
   (gripper2base) and those board poses: the camera in the effector frame,
   ``eMc`` (cam2gripper), by Tsai–Lenz and by Park–Martin.

The robot reports its effector poses exactly (an ideal robot, no kinematic
error): the hand-eye error comes from the camera side only.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..geometry import T_from_pose, homogeneous, inverse, thetau_from_rotation
from .board import BOARD

__all__ = ["Calibration", "BoardNotFound", "board_views", "fill_scale", "supersampled", "render_view", "calibrate_camera", "hand_eye", "calibrate", "HAND_EYE_METHODS"]

#: The hand-eye methods compared, by their name in the outputs; the first gives the result.
HAND_EYE_METHODS = ("tsai", "park")
#: Pixels kept free around the board's outer corners in every view (cornerSubPix needs a border).
VIEW_MARGIN_PX = 8
#: Sub-pixels per pixel side of the calibration views: a sensor pixel integrates the light over its area.
#: The renderer samples one ray a pixel, whose staircase edges put the corners 0.2 px (RMS) off;
#: 3 × 3 sub-pixels averaged (cv2.INTER_AREA) bring that to 0.06 px, 0.11 px with a distorted lens.
SUPERSAMPLE = 3
#: Views a calibration keeps, with their corners, for its picture.
EXAMPLES = 4
#: Nearest and farthest views (m) of the default endoscope (300 px, 320 × 240), where the board, facing it,
#: spans 83 and 47 % of the image's width; :func:`fill_scale` scales them for another camera.
VIEW_DISTANCE = (0.17, 0.3)


class BoardNotFound(ValueError):
    """The board was found in fewer than 3 views (``found`` of ``rendered``): too few to calibrate."""

    def __init__(self, found: int, rendered: int):
        super().__init__(f"the board was found in {found} of {rendered} views; calibration needs 3")
        self.found, self.rendered = found, rendered


@dataclass(frozen=True)
class Calibration:
    """What a calibration estimated, and the truth it is compared with.

    Attributes
    ----------
    K, dist : ndarray
        Estimated intrinsics (3, 3) (px) and distortion (5,) (OpenCV order).
    rms_px : float
        Re-projection RMS of ``cv2.calibrateCamera`` (px).
    eMc : dict
        Hand-eye method → estimated pose of the camera in the effector frame (4, 4) (m).
    views : int
        Views whose corners were found (of those rendered).
    K_true, dist_true, eMc_true : ndarray
        The truth.
    examples : tuple
        Up to :data:`EXAMPLES` views as ``(image, corners found (n, 2), corners re-projected (n, 2))``:
        re-projected through the estimated K, distortion and the view's solvePnP pose.
    std : ndarray, shape (9,)
        OpenCV's standard deviations of fx, fy, cx, cy (px), k1, k2, p1, p2, k3 (:func:`calibrate_camera`).
    """

    K: np.ndarray
    dist: np.ndarray
    rms_px: float
    eMc: dict
    views: int
    K_true: np.ndarray
    dist_true: np.ndarray
    eMc_true: np.ndarray
    examples: tuple = ()
    std: np.ndarray = field(default_factory=lambda: np.zeros(9))

    def intrinsics_error(self) -> dict:
        """Relative errors of fx and fy, absolute errors of cx and cy (px), error of each distortion coefficient."""
        K, T = self.K, self.K_true
        out = {"fx_rel": K[0, 0] / T[0, 0] - 1, "fy_rel": K[1, 1] / T[1, 1] - 1,
               "cx_px": K[0, 2] - T[0, 2], "cy_px": K[1, 2] - T[1, 2]}
        out.update({f"{n}_abs": float(a - b) for n, a, b in zip(("k1", "k2", "p1", "p2", "k3"), self.dist,
                                                                  self.dist_true)})
        return {k: float(v) for k, v in out.items()}

    def hand_eye_error(self, method: str = HAND_EYE_METHODS[0]) -> tuple:
        """``(rotation error (deg), translation error (mm))`` of a method's ``eMc``."""
        E = inverse(self.eMc_true) @ self.eMc[method]
        return float(np.degrees(np.linalg.norm(thetau_from_rotation(E[:3, :3])))), float(1e3 * np.linalg.norm(E[:3, 3]))


def _fill_distance(fx, fy, width, height) -> float:
    """The distance (m) at which the board, facing the camera, spans the image's width or its height."""
    return max(fx * BOARD.cols * BOARD.square / width, fy * BOARD.rows * BOARD.square / height)


def fill_scale(camera) -> float:
    """How many times farther than the default endoscope ``camera`` sees the board span as much of its image.

    The field of view decides, not the focal alone: f / width across, f / height down.

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> fill_scale(CameraModel(300, 300, 160, 120, 320, 240)), fill_scale(CameraModel(120, 120, 160, 120, 320, 240))
    (1.0, 0.4)
    """
    return _fill_distance(camera.fx, camera.fy, camera.width, camera.height) / _fill_distance(300, 300, 320, 240)


def board_views(camera, n: int, rng) -> list:
    """``n`` board poses ``cTo`` (4, 4) from which ``camera`` sees the whole board, tilted 15–45°.

    The camera stands :data:`VIEW_DISTANCE` from a point near the board's
    centre, both scaled by :func:`fill_scale` so that the board spans 47–83 %
    of the image whatever the focal length, tilted about a random axis, rolled
    ±30° about its optical axis; a pose is kept when the board's outer corners
    project inside the image with a margin of :data:`VIEW_MARGIN_PX`. Fewer
    than ``n`` poses come back when too few are found in ``1000 n`` draws.

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> views = board_views(cam, 3, np.random.default_rng(0))
    >>> len(views), bool(all(0.17 < np.linalg.norm(T[:3, 3]) < 0.31 for T in views))
    (3, True)
    >>> tele = CameraModel(1000, 1000, 160, 120, 320, 240)   # 3.3 × the focal: 3.3 × as far
    >>> k = fill_scale(tele)
    >>> bool(all(0.17 * k < np.linalg.norm(T[:3, 3]) < 0.31 * k for T in board_views(tele, 3, np.random.default_rng(0))))
    True
    """
    half = np.array([BOARD.cols, BOARD.rows]) * BOARD.square / 2
    outline = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]) * np.append(half, 0)
    # Distances and offsets of the default camera's views, scaled: the board looks the same in the image.
    k = fill_scale(camera)
    near, far = k * np.array(VIEW_DISTANCE)
    views = []
    for _ in range(1000 * n):
        if len(views) == n:
            break
        tilt, azimuth = np.radians(rng.uniform(15, 45)), rng.uniform(0, 2 * np.pi)
        look = np.append(k * rng.uniform(-0.08, 0.08, 2), 0.0)
        z = -np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
        x = np.cross([0.0, 1.0, 0.0], z)   # then rolled about z below
        x /= np.linalg.norm(x)
        roll = np.radians(rng.uniform(-30, 30))
        x = np.cos(roll) * x + np.sin(roll) * np.cross(z, x)
        oRc = np.column_stack([x, np.cross(z, x), z])
        cTo = inverse(homogeneous(oRc, look - rng.uniform(near, far) * z))
        uv = camera.project(outline @ cTo[:3, :3].T + cTo[:3, 3])
        if camera.inside(uv, VIEW_MARGIN_PX).all():
            views.append(cTo)
    return views


def supersampled(camera, s: int):
    """``camera`` with ``s × s`` sub-pixels a pixel: pixel ``u`` of ``camera`` covers sub-pixels ``s u … s u + s - 1``.

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> big = supersampled(CameraModel(300, 300, 160, 120, 320, 240), 3)
    >>> big.project(np.array([[0.1, 0.05, 1.0]])), (big.width, big.height)
    (array([[571., 406.]]), (960, 720))
    """
    return replace(camera, fx=s * camera.fx, fy=s * camera.fy, cx=s * camera.cx + (s - 1) / 2,
                   cy=s * camera.cy + (s - 1) / 2, width=s * camera.width, height=s * camera.height)


def render_view(scene, camera, cTo) -> np.ndarray:
    """The RGB image (h, w, 3) of the board at ``cTo``, each pixel the mean of :data:`SUPERSAMPLE`² rays."""
    import cv2

    from ..modality.camera.render import render

    image = render(scene, supersampled(camera, SUPERSAMPLE), cTo)
    return cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_AREA)


def calibrate_camera(corners: list, size: tuple):
    """``cv2.calibrateCameraExtended`` on the board's corners: ``(rms (px), K (3, 3), dist (5,), std (9,))``.

    ``std`` holds the standard deviations OpenCV estimates for fx, fy, cx, cy
    (px), k1, k2, p1, p2, k3 (k3's 0, held): how well the views pin each one down.

    k3 is held at 0 (``CALIB_FIX_K3``): views of a board that covers the image
    only partly leave it traded against k2 (free, k2 and k3 both come out
    off by tenths while their sum of effects stays right).

    Parameters
    ----------
    corners : list of ndarray, shape (n, 2)
        The board's inner corners found in each view (px).
    size : tuple
        Image ``(width, height)`` (px).
    """
    import cv2

    obj = BOARD.object_points().astype(np.float32)
    rms, K, dist, _, _, std, _, _ = cv2.calibrateCameraExtended(
        [obj] * len(corners), [c.astype(np.float32) for c in corners], size, None, None, flags=cv2.CALIB_FIX_K3)
    return float(rms), K, dist.ravel()[:5], std.ravel()[:9]


def hand_eye(wTe: list, cTo: list, method: str) -> np.ndarray:
    """``cv2.calibrateHandEye``: the camera's pose in the effector frame ``eMc`` (4, 4) from paired poses.

    Parameters
    ----------
    wTe : list of ndarray (4, 4)
        Effector poses in the robot base frame (gripper2base).
    cTo : list of ndarray (4, 4)
        The board's poses in the camera frame (target2cam).
    method : {"tsai", "park"}
        Tsai–Lenz (1989) or Park–Martin (1994).

    Examples
    --------
    >>> eMc = T_from_pose([0.01, -0.02, 0.05], [0.1, -0.2, 0.3])
    >>> wTo = T_from_pose([0.4, 0.0, 0.0], [np.pi, 0, 0])
    >>> rng = np.random.default_rng(1)
    >>> cTo = [T_from_pose(rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.3], rng.uniform(-0.4, 0.4, 3)) for _ in range(6)]
    >>> wTe = [wTo @ inverse(c) @ inverse(eMc) for c in cTo]
    >>> bool(np.abs(hand_eye(wTe, cTo, "park") - eMc).max() < 1e-9)
    True
    """
    import cv2

    flags = {"tsai": cv2.CALIB_HAND_EYE_TSAI, "park": cv2.CALIB_HAND_EYE_PARK}
    R, t = cv2.calibrateHandEye([T[:3, :3] for T in wTe], [T[:3, 3] for T in wTe],
                                [T[:3, :3] for T in cTo], [T[:3, 3] for T in cTo], method=flags[method])
    return homogeneous(R, t.ravel())


def _solve_pnp(uv, K, dist):
    import cv2

    ok, rvec, tvec = cv2.solvePnP(BOARD.object_points(), uv, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    return T_from_pose(tvec.ravel(), rvec.ravel())


def calibrate(camera, eMc: np.ndarray, n_views: int = 15, seed: int = 0) -> Calibration:
    """Calibrate ``camera`` (its intrinsics and distortion) and its mount ``eMc`` from rendered views.

    Parameters
    ----------
    camera : CameraModel
        The true camera (renders the views).
    eMc : ndarray, shape (4, 4)
        The true pose of the camera in the effector frame (m).
    n_views : int
        Views rendered (≥ 3; robot motions for the hand-eye: ``n_views - 1``).
    seed : int
        Seed of the view poses.

    Returns
    -------
    Calibration

    Raises
    ------
    BoardNotFound
        When the board is found in fewer than 3 views.

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> cal = calibrate(CameraModel(300, 300, 160, 120, 320, 240), np.eye(4), n_views=6)
    >>> cal.views, bool(abs(cal.intrinsics_error()["fx_rel"]) < 0.01)
    (6, True)
    """
    from ..phantom import load_phantom
    from ..scene.scene import PhantomScene

    scene = PhantomScene(load_phantom("checkerboard"))
    wTo = np.eye(4)   # the board at the robot's base: any fixed place gives the same eMc
    found, wTe, images = [], [], []
    for cTo in board_views(camera, n_views, np.random.default_rng(seed)):
        image = render_view(scene, camera, cTo)
        uv = BOARD.find_corners(image)
        if uv is not None:
            found.append(uv)
            wTe.append(wTo @ inverse(cTo) @ inverse(eMc))
            images += [image][:EXAMPLES - len(images)]
    if len(found) < 3:
        raise BoardNotFound(len(found), n_views)
    rms, K, dist, std = calibrate_camera(found, (camera.width, camera.height))
    cTo_hat = [_solve_pnp(uv, K, dist) for uv in found]
    believed = replace(camera, fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], dist=tuple(dist))
    examples = tuple((im, uv, believed.project(BOARD.object_points() @ T[:3, :3].T + T[:3, 3]))
                     for im, uv, T in zip(images, found, cTo_hat))
    return Calibration(K, dist, rms, {m: hand_eye(wTe, cTo_hat, m) for m in HAND_EYE_METHODS}, len(found),
                       camera.K, np.array(camera.dist, dtype=float), np.asarray(eMc, dtype=float), examples, std)
