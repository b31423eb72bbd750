"""Rendered endoscope images of the phantom's pybullet scene (:class:`medvs.scene.scene.PhantomScene`).

Rendering uses the CPU TinyRenderer with flat colours (ambient light only, no
shadow), so every pixel is exactly the colour of the surface it sees: the
image processing of :mod:`medvs.modality.camera.extract` segments by colour.

Render time is TinyRenderer's (single-threaded, CPU): about 0.03 µs per empty
pixel, 0.2 µs per pixel covered by the phantom and 0.5 µs per mesh triangle,
so a 320×240 image costs ≈ 2 ms empty and ≈ 15 ms when the phantom fills it;
a distorted camera renders a larger pinhole canvas.
"""
from __future__ import annotations

import numpy as np

from .model import CameraModel

__all__ = ["render", "BACKGROUND"]

#: RGB of pixels that see nothing (TinyRenderer clears to white).
BACKGROUND = (255, 255, 255)
#: Default clipping depths of the rendered images (m).
NEAR, FAR = 0.005, 2.0
#: OpenGL camera (x right, y up, looking along -z) from ours (y down, +z).
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])
#: The lens of each camera model rendered so far (its canvas and remap maps).
_LENSES = {}


def _gl_projection(cam: CameraModel, near: float, far: float) -> np.ndarray:
    """OpenGL projection matrix (4×4, row-major) reproducing the pinhole ``cam`` in TinyRenderer.

    TinyRenderer samples pixel column ``i`` at window x = i and row ``j`` at
    window y = height - 1 - j (measured, see the tests), hence the ``+ 1`` on
    ``cy``; with it pixel centres land exactly on ``cam.project``.
    """
    W, H = cam.width, cam.height
    P = np.zeros((4, 4))
    P[0, 0] = 2 * cam.fx / W
    P[0, 2] = 1 - 2 * cam.cx / W
    P[1, 1] = 2 * cam.fy / H
    P[1, 2] = 2 * (cam.cy + 1) / H - 1
    P[2, 2] = -(far + near) / (far - near)
    P[2, 3] = -2 * far * near / (far - near)
    P[3, 2] = -1.0
    return P


class _Lens:
    """How to render a (possibly distorted) camera: a pinhole canvas and a remap to the lens.

    Undistorted cameras render directly. A distorted one renders a pinhole
    image with the same focal lengths on a canvas covering every ray the lens
    sees, then ``cv2.remap`` samples it at the undistorted position of each
    output pixel (nearest neighbour, so the image keeps exact surface colours).
    """

    def __init__(self, cam: CameraModel):
        self.maps = None
        if not cam.distorted:
            self.pinhole = cam
            return
        import cv2

        W, H = cam.width, cam.height
        u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
        uv = np.column_stack([u.ravel(), v.ravel()])
        xy = cam.normalize(uv)   # dst(u_d) = src(undistort(u_d)): each lens pixel looks up its ray
        # No ray reaches the pixels beyond the fold of the distortion polynomial
        # (far corners of strong barrel lenses): those stay background.
        ok = np.abs(cam.distort(xy) * (cam.fx, cam.fy) + (cam.cx, cam.cy) - uv).max(1) < 1e-2
        ideal = xy * (cam.fx, cam.fy)  # pinhole pixels relative to the principal point
        # Cap the canvas at 3× the image so that a wild lens cannot blow up the render cost.
        lo = np.maximum(np.floor(ideal[ok].min(0)) - 1, -1.5 * np.array([W, H]))
        hi = np.minimum(np.ceil(ideal[ok].max(0)) + 1, 1.5 * np.array([W, H]))
        ok &= np.all((ideal >= lo) & (ideal <= hi), axis=1)
        size = (hi - lo + 1).astype(int)
        self.pinhole = CameraModel(cam.fx, cam.fy, -lo[0], -lo[1], int(size[0]), int(size[1]))
        mx = np.where(ok, ideal[:, 0] - lo[0], -1.0).reshape(H, W).astype(np.float32)
        my = np.where(ok, ideal[:, 1] - lo[1], -1.0).reshape(H, W).astype(np.float32)
        self.maps = cv2.convertMaps(mx, my, cv2.CV_16SC2, nninterpolation=True)

    def apply(self, rgb):
        if self.maps is None:
            return rgb
        import cv2

        return cv2.remap(rgb, self.maps[0], self.maps[1], cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND)


def render(scene, camera: CameraModel, cTo: np.ndarray, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """RGB image of the phantom of ``scene`` seen by ``camera`` with the phantom at pose ``cTo``.

    Parameters
    ----------
    scene : PhantomScene
        The phantom's pybullet scene.
    camera : CameraModel
        True intrinsics; a non-zero ``dist`` is applied to the rendered
        pinhole image with ``cv2.remap`` (maps cached per camera model).
    cTo : ndarray, shape (4, 4)
        Pose of the phantom frame in the camera frame (m).
    near, far : float
        Clipping depths (m).

    Returns
    -------
    ndarray, shape (height, width, 3), uint8
        RGB, pixel ``[v, u]``; a point at ``Xc`` in the camera frame is
        imaged at ``camera.project(Xc)``.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.scene.scene import PhantomScene
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> img = render(PhantomScene(load_phantom("planar_4dots")), cam, T_from_pose([0, 0, 0.3], [np.pi, 0, 0]))
    >>> img.shape, img.dtype
    ((240, 320, 3), dtype('uint8'))
    >>> img[120, 160].tolist(), img[165, 160].tolist()   # the patch, the pad
    ([30, 30, 160], [225, 215, 200])
    """
    key = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height,
           tuple(camera.dist))
    lens = _LENSES.get(key)
    if lens is None:
        lens = _LENSES[key] = _Lens(camera)
    cam = lens.pinhole
    pb = scene.pb
    view = (_GL_FROM_CV @ np.asarray(cTo, dtype=float)).T.ravel().tolist()  # column-major
    proj = _gl_projection(cam, near, far).T.ravel().tolist()
    _, _, rgba, _, _ = pb.getCameraImage(
        cam.width, cam.height, viewMatrix=view, projectionMatrix=proj,
        renderer=pb.ER_TINY_RENDERER, flags=pb.ER_NO_SEGMENTATION_MASK, shadow=0,
        lightAmbientCoeff=1.0, lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0,
        physicsClientId=scene.client)
    rgb = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[..., :3])
    return lens.apply(rgb)
