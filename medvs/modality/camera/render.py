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

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from ...scenario.base import StrictModel
from .model import CameraModel
from .optics import TipLight, blinn_phong_exponent, shade
from .sensor import AutoExposure, Sensor, SensorParams, Vignetting

__all__ = ["render", "render_buffers", "RenderBuffers", "lens_of", "Appearance", "LitView", "BACKGROUND"]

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
        self.float_maps = mx, my

    def apply(self, rgb):
        if self.maps is None:
            return rgb
        import cv2

        return cv2.remap(rgb, self.maps[0], self.maps[1], cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND)

    def apply_linear(self, image):
        """A float image of the canvas seen through the lens (bilinear; 0 where no ray reaches)."""
        import cv2

        return cv2.remap(image, *self.float_maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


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
    import cv2

    lens = lens_of(camera)
    rgba = _draw(scene, lens.pinhole, cTo, near, far, segmentation=False)[2]
    return lens.apply(cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB))   # 0.01 ms, against 0.5 for a numpy copy


def lens_of(camera: CameraModel) -> "_Lens":
    """The (cached) lens of ``camera``: its pinhole canvas ``.pinhole`` and remap to the lens ``.apply``.

    Examples
    --------
    >>> lens_of(CameraModel(300, 300, 160, 120, 320, 240)).pinhole.width                 # no distortion
    320
    >>> lens_of(CameraModel(300, 300, 160, 120, 320, 240, (-0.3, 0, 0, 0, 0))).pinhole.width > 320
    True
    """
    key = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height, tuple(camera.dist))
    lens = _LENSES.get(key)
    if lens is None:
        lens = _LENSES[key] = _Lens(camera)
    return lens


def _draw(scene, cam, cTo, near, far, segmentation):
    """pybullet's TinyRenderer output for the pinhole ``cam``: (width, height, RGBA (h, w, 4) uint8,
    GL depth (h, w) float32, segmentation (h, w) int32 or None), ambient light only."""
    pb = scene.pb
    view = (_GL_FROM_CV @ np.asarray(cTo, dtype=float)).T.ravel().tolist()  # column-major
    proj = _gl_projection(cam, near, far).T.ravel().tolist()
    w, h, rgba, depth, seg = pb.getCameraImage(
        cam.width, cam.height, viewMatrix=view, projectionMatrix=proj,
        renderer=pb.ER_TINY_RENDERER, flags=0 if segmentation else pb.ER_NO_SEGMENTATION_MASK, shadow=0,
        lightAmbientCoeff=1.0, lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0,
        physicsClientId=scene.client)
    shape = (cam.height, cam.width)
    return (w, h, np.asarray(rgba, dtype=np.uint8).reshape(*shape, 4),
            np.asarray(depth, dtype=np.float32).reshape(shape),
            np.asarray(seg, dtype=np.int32).reshape(shape) if segmentation else None)


class RenderBuffers(NamedTuple):
    """What one render gives on the pinhole canvas ``camera`` (its pixel ``[v, u]``).

    Attributes
    ----------
    rgb : ndarray, shape (h, w, 3), uint8
        The flat colour of the surface each pixel sees.
    Z : ndarray, shape (h, w), float32
        Depth along the optical axis (m); the far clip where nothing is seen.
    seg : ndarray, shape (h, w), int32
        The seen body's unique id (a key of ``scene.materials``), −1 for nothing.
    camera : CameraModel
        The undistorted canvas the buffers are on (the camera itself when it has no distortion).
    """

    rgb: np.ndarray
    Z: np.ndarray
    seg: np.ndarray
    camera: CameraModel


def render_buffers(scene, camera: CameraModel, cTo: np.ndarray, near: float = NEAR,
                   far: float = FAR) -> RenderBuffers:
    """Colour, depth and body id of every pixel of ``camera``'s pinhole canvas (one TinyRenderer call).

    The GL depth buffer is ``d = f/(f − n) (1 − n/Z)`` (near n, far f), so
    ``Z = f n / (f − (f − n) d)`` exactly; the segmentation mask comes free with the render.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.scene.scene import PhantomScene
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> b = render_buffers(PhantomScene(load_phantom("planar_4dots")), cam, T_from_pose([0, 0, 0.3], [np.pi, 0, 0]))
    >>> round(float(b.Z[165, 160]), 5), int(b.seg[165, 160]), int(b.seg[0, 0])   # the pad (top face z = −0.05 mm), nothing
    (0.30005, 2, -1)
    """
    cam = lens_of(camera).pinhole
    _, _, rgba, d, seg = _draw(scene, cam, cTo, near, far, segmentation=True)
    Z = np.float32(far * near) / (np.float32(far) - np.float32(far - near) * d)
    return RenderBuffers(rgba[..., :3], Z, seg, cam)


class Appearance(StrictModel):
    """How the rendered endoscope image looks: the flat segmentation colours, or lit by the tip light
    (docs/devices.md, "Tip light, tissue optics and sensor")."""

    model: Literal["flat", "lit"] = Field(
        "lit", description="flat: every pixel the exact colour of its surface, white where nothing is seen; "
                            "lit: tip light(s) with 1/r² fall-off, Lambert and wet Blinn–Phong highlights, "
                            "texture, vignetting and a noisy Bayer sensor, dark where nothing is seen")
    lights: list[TipLight] = Field(default_factory=lambda: [TipLight()], min_length=1, max_length=8,
                                   description="the tip's point lights (1 … 8), camera frame")
    exposure_ms: float = Field(10.0, gt=0.0, le=1000.0,
                               description="exposure time (ms), the first frame's with auto_exposure, ≤ 1000")
    auto_exposure: AutoExposure = Field(default_factory=AutoExposure,
                                        description="true, false or its settings")
    sensor: SensorParams = Field(default_factory=SensorParams)
    vignetting: Vignetting = Field(default_factory=Vignetting)
    motion_blur: bool = Field(False, description="blur along the image motion of the centre pixel during the "
                                                 "exposure (from the tip's velocity since the last frame)")
    texture: bool = Field(True, description="the tissues' procedural texture (off: flat albedo)")


def _material_maps(scene, seg):
    """F0 and the Blinn–Phong exponent of every pixel's body, float32 maps (0 where nothing is seen)."""
    ids = sorted(scene.materials)
    F0, m = np.zeros(max(ids, default=-1) + 2, np.float32), np.zeros(max(ids, default=-1) + 2, np.float32)
    for body in ids:
        optics = scene.materials[body][1]
        F0[body + 1], m[body + 1] = optics.specular, blinn_phong_exponent(optics.roughness)
    return F0[seg + 1], m[seg + 1]


def _half(b):
    """Depth, body id and pinhole camera of the 2×2 blocks of the render ``b``: the shading's grid.

    A block's ``W = 1/Z`` is the mean of its four (exact on a plane, where W is affine in the pixel), at
    the block's centre; a block whose pixels do not all see the same body (an outline: a silhouette, a
    marker's 0.3 mm step) counts as seeing nothing, and takes its neighbours' shading (:func:`_upsample`).
    """
    import cv2

    c = b.camera
    h, w = 2 * (c.height // 2), 2 * (c.width // 2)
    W = cv2.resize(np.float32(1.0) / b.Z[:h, :w], (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    seg = b.seg[:h, :w]
    corners = seg[0::2, 0::2], seg[0::2, 1::2], seg[1::2, 0::2], seg[1::2, 1::2]
    mixed = (corners[0] != corners[1]) | (corners[0] != corners[2]) | (corners[0] != corners[3])
    segh = np.where(mixed, -1, corners[0])
    half = CameraModel(c.fx / 2, c.fy / 2, (c.cx - 0.5) / 2, (c.cy - 0.5) / 2, w // 2, h // 2)
    return np.float32(1.0) / W, segh, half


def _upsample(a, seg, canvas):
    """A map of :func:`_half`'s blocks back on the ``canvas`` pixels (bilinear: block centres are at the
    pixels' 2i + ½), blocks that see nothing first given the mean of their neighbours that do, so that
    outlines get no rim."""
    import cv2

    total = cv2.blur(a, (3, 3))        # a is 0 where nothing is seen
    count = cv2.blur((seg >= 0).astype(np.float32), (3, 3))
    np.copyto(a, total / np.maximum(count, np.float32(1e-6)), where=seg < 0)
    h, w = a.shape
    up = cv2.resize(a, (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)
    if up.shape != (canvas.height, canvas.width):   # an odd side: repeat the last row or column
        up = cv2.copyMakeBorder(up, 0, canvas.height - 2 * h, 0, canvas.width - 2 * w, cv2.BORDER_REPLICATE)
    return up


class LitView:
    """The lit endoscope image: render, shade by the tip lights, texture, then the sensor (with its state).

    Parameters
    ----------
    appearance : Appearance
    camera : CameraModel
        The true camera.
    seed : int
        Base seed of the sensor noise.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.scene.scene import PhantomScene
    >>> view = LitView(Appearance(model="lit"), CameraModel(300, 300, 160, 120, 320, 240), seed=0)
    >>> img = view(PhantomScene(load_phantom("stomach_wall")), T_from_pose([0, 0, 0.04], [np.pi, 0, 0]), 0.0)
    >>> img.shape, bool(img[110:130, 50:70].mean() > 1.8 * img[:20, :20].mean())   # mucosa: brighter centre
    ((240, 320, 3), True)
    """

    def __init__(self, appearance, camera, seed):
        self.appearance = appearance
        self.camera = camera
        self.sensor = Sensor(appearance, camera, seed)
        self._last = None   # (t, cTo) of the previous frame, for the motion blur

    def radiance(self, scene, cTo):
        """Radiance in each pixel's Bayer colour on the camera's pixels (h, w) float32, and the render's buffers.

        The shading (smooth: 1/r², cos, the highlight's lobe) is computed on every other pixel of every
        other row and interpolated back; the albedo and its texture at every pixel.
        """
        b = render_buffers(scene, self.camera, cTo)
        Zh, segh, half = _half(b)
        F0, m = _material_maps(scene, segh)
        s = shade(Zh, segh, half, self.appearance.lights, F0, m)
        diffuse, specular = (_upsample(a, segh, b.camera) for a in (s.diffuse, s.specular))
        lens = lens_of(self.camera)

        def colour(channel):
            from .texture import albedo

            rho = albedo(scene, b.Z, b.seg, b.camera, cTo, channel, self.appearance.texture)
            rho *= diffuse
            rho += specular
            return rho

        if lens.maps is None:
            return colour(None), b      # the Bayer mosaic directly
        # A distorted lens: shade the three colours on the pinhole canvas, remap, then take the mosaic.
        import cv2

        rgb = lens.apply_linear(cv2.merge([colour(c) for c in range(3)]))
        return np.take_along_axis(rgb, self.sensor.sites[..., None], 2)[..., 0], b

    def __call__(self, scene, cTo, t):
        """The RGB image (h, w, 3) uint8 with the phantom at pose ``cTo`` at time ``t`` (s)."""
        radiance, b = self.radiance(scene, cTo)
        shift = self._image_motion(b, cTo, t) if self.appearance.motion_blur else None
        self._last = (t, cTo)
        return self.sensor.capture(radiance, t, shift)

    def _image_motion(self, b, cTo, t):
        """Image motion (px) of the surface point on the principal ray during this frame's exposure, or None."""
        if self._last is None or t <= self._last[0]:
            return None
        cam = b.camera
        v, u = int(round(cam.cy)), int(round(cam.cx))
        if not (0 <= v < cam.height and 0 <= u < cam.width) or b.seg[v, u] < 0:
            return None
        t0, cTo0 = self._last
        P = np.array([0.0, 0.0, float(b.Z[v, u])])
        X_o = np.linalg.solve(cTo, np.append(P, 1.0))
        P0 = (cTo0 @ X_o)[:3]
        if P0[2] <= 0:
            return None
        du = self.camera.project(P[None])[0] - self.camera.project(P0[None])[0]
        return du * (self.sensor.exposure_ms * 1e-3) / (t - t0)
