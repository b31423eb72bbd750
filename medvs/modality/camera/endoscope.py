"""Perspective endoscope camera: ideal geometric features or rendered images."""
from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from ...geometry.polygon import polygon_moments
from ...registry import register
from ...scenario.base import NonNegFloat, PositiveFloat, StrictModel
from ..base import ImagingParams, Modality
from .model import CameraModel
from .report import draw_view, feature_tracks, fill_pixels, pixel_columns, plot_image_trajectories
from .frame import CameraFrame, Lazy

__all__ = ["Endoscope"]

#: Largest image side (px) and pixel count (a 4K DCI frame, 4096 × 2160): a frame costs
#: ≈ 60 B a pixel to render and track, ≈ 180 B with lens distortion (≈ 1.6 GB at the limit).
MAX_SIDE_PX = 4096
MAX_PIXELS = 4096 * 2160
#: Largest focal length and principal-point offset (px): 10⁵ px is a 2° field of view on the
#: widest image; beyond, normalised coordinates lose the digits pose estimation needs.
MAX_FOCAL_PX = 1e5


class Intrinsics(StrictModel):
    """Pinhole intrinsics in pixels."""

    fx: float = Field(300.0, ge=1.0, le=MAX_FOCAL_PX, description="focal length along u (px), 1 … 10⁵")
    fy: float = Field(300.0, ge=1.0, le=MAX_FOCAL_PX, description="focal length along v (px), 1 … 10⁵")
    cx: float = Field(160.0, ge=-MAX_FOCAL_PX, le=MAX_FOCAL_PX,
                      description="principal point u (px), within ±10⁵")
    cy: float = Field(120.0, ge=-MAX_FOCAL_PX, le=MAX_FOCAL_PX,
                      description="principal point v (px), within ±10⁵")
    width: int = Field(320, gt=0, le=MAX_SIDE_PX, description=f"image width (px), ≤ {MAX_SIDE_PX}")
    height: int = Field(240, gt=0, le=MAX_SIDE_PX, description=f"image height (px), ≤ {MAX_SIDE_PX}; "
                                                              "width × height ≤ 4096 × 2160 (4K)")

    @model_validator(mode="after")
    def _pixels(self):
        if self.width * self.height > MAX_PIXELS:
            raise ValueError(f"width × height ≤ 4096 × 2160 = {MAX_PIXELS} pixels (4K), "
                             f"not {self.width} × {self.height}")
        return self


class CalibrationError(StrictModel):
    """How wrong the user's intrinsics are (the truth is ``intrinsics``)."""

    focal_scale: float = Field(0.0, gt=-0.9, lt=10.0,
                               description="relative focal error: f̂ = f (1 + focal_scale); 0.1 = +10 %")
    principal_point: list[Annotated[float, Field(ge=-1e4, le=1e4)]] = Field(
        default_factory=lambda: [0.0, 0.0], min_length=2, max_length=2,
        description="principal point error (px), each within ±10⁴")


class EndoscopeParams(ImagingParams):
    type: Literal["endoscope"] = "endoscope"
    mode: Literal["ideal", "image"] = Field(
        "ideal", description="ideal: features from projected geometry; image: rendered image + OpenCV")
    intrinsics: Intrinsics = Field(default_factory=Intrinsics)
    distortion: list[Annotated[float, Field(ge=-1000.0, le=1000.0)]] = Field(
        default_factory=lambda: [0.0] * 5, min_length=5, max_length=5,
        description="k1, k2, p1, p2, k3 (OpenCV order), each within ±1000")
    default_rate_hz = 30.0
    pixel_noise: NonNegFloat = Field(0.0, le=1000.0, description="std of the Gaussian noise on marker points "
                                                                 "and patch contour vertices (px), ≤ 1000")
    calibration_error: CalibrationError = Field(default_factory=CalibrationError)
    near_clip: PositiveFloat = Field(0.005, le=10.0, description="closest visible depth (m), ≤ 10 m")
    check_occlusion: bool = Field(True, description="ideal mode: hide markers occluded by the phantom meshes")


@register("modality", "endoscope")
class Endoscope(Modality):
    """Perspective endoscope camera (pinhole + distortion), ideal or rendered-image measurements.

    Parameters
    ----------
    params : EndoscopeParams
    phantom : Phantom
        The observed phantom.
    rng : numpy.random.Generator
        Source of the pixel noise.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> cam = Endoscope(EndoscopeParams(check_occlusion=False), load_phantom("planar_4dots"),
    ...                 np.random.default_rng(0))
    >>> f = cam.acquire(T_from_pose([0, 0, 0.3], [np.pi, 0, 0]), 0.0)
    >>> bool(f.points_visible.all())
    True
    """

    Params = EndoscopeParams
    frame_type = CameraFrame
    solid = True

    def __init__(self, params: EndoscopeParams, phantom, rng):
        super().__init__(params, phantom, rng)
        i = params.intrinsics
        self.camera = CameraModel(i.fx, i.fy, i.cx, i.cy, i.width, i.height, tuple(params.distortion))
        ce = params.calibration_error
        self.camera_hat = self.camera.with_error(ce.focal_scale, tuple(ce.principal_point))
        self._tracker = None

    # -- what the camera adds to the outputs (see endoscope_report) ---------------------
    def log_columns(self, features) -> list[str]:
        """The measured pixel of every point marker: ``px_<marker>_u``, ``px_<marker>_v``."""
        return pixel_columns(self.phantom)

    # Called every tick: the function itself, without a method's extra call.
    log_values = staticmethod(fill_pixels)

    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """``image_trajectories<suffix>.png``: the image paths of what the features measure."""
        path = folder / f"image_trajectories{suffix}.png"
        tracks = feature_tracks(self.camera, self.phantom, features, columns, log.device_poses[name], frame_star)
        plot_image_trajectories(self.camera, tracks, title if not suffix else f"{title} [{name}]", path)
        return [path]

    def view(self, frame, features, frame_star):
        """The image (rendered, or drawn in ideal mode) with measured (green) and desired (red) features."""
        return draw_view(self.camera, self.phantom, features, frame, frame_star)

    def view_scale(self) -> tuple:
        """No mm bar: a pinhole image's mm per pixel is depth / f, different for each depth in the scene;
        the note gives the focal length and the field of view, from which a size at a depth follows."""
        c = self.camera
        fov = [np.degrees(2 * np.arctan(n / (2 * f))) for n, f in ((c.width, c.fx), (c.height, c.fy))]
        return None, f"f = {c.fx:.0f} px, FOV {fov[0]:.0f} x {fov[1]:.0f} deg"

    def arrays(self, frame) -> dict:
        """``image``: the rendered RGB image (image mode only)."""
        return {} if frame.image is None else {"image": frame.image}

    def frame_bytes(self, video: bool = False) -> int:
        """Memory one acquisition (and its drawing for a video) holds: ≈ 60 B a rendered pixel, twice
        that again for a distorted lens's remap tables, ≈ 12 B a drawn pixel (measured)."""
        px = self.camera.width * self.camera.height
        if self.params.mode == "image":
            return px * (60 + (120 if any(self.params.distortion) else 0))
        return px * 12 if video else 0

    def acquire(self, cTo: np.ndarray, t: float, ideal: bool = False) -> CameraFrame:
        """Acquire a frame with the phantom at pose ``cTo`` in the camera frame.

        Parameters
        ----------
        cTo : ndarray, shape (4, 4)
            True pose of the phantom frame in the camera frame.
        t : float
            Time (s).
        ideal : bool
            True for the model's view, whatever the mode: noise-free geometry
            interpreted with the *true* intrinsics, so that features equal
            their model values (normalised coordinates X/Z, the exact pose).
            Desired features computed from a desired pose use it.

        Returns
        -------
        CameraFrame
        """
        if self.params.mode == "image" and not ideal:
            return self._acquire_image(cTo, t)
        return self._acquire_ideal(cTo, t, noise=not ideal)

    def _geometry(self, cTo):
        """Camera-frame markers, depths, in-front mask and ideal pixels (NaN behind)."""
        Xc = self.phantom.points @ cTo[:3, :3].T + cTo[:3, 3]
        Z = Xc[:, 2]
        front = Z > self.params.near_clip
        if front.all():
            return Xc, Z, front, self.camera.project(Xc)
        uv = np.full((len(Z), 2), np.nan)
        uv[front] = self.camera.project(Xc[front])
        return Xc, Z, front, uv

    def _acquire_ideal(self, cTo, t, noise=True):
        cam = self.camera
        Xc, Z, front, uv = self._geometry(cTo)
        visible = front & cam.inside(uv)
        if noise and self.params.pixel_noise > 0:
            uv = uv + self.rng.normal(0.0, self.params.pixel_noise, uv.shape)
        occlusion = None
        if noise and self.params.check_occlusion:
            occlusion = lambda: self.scene().occluded(cTo, Xc, visible)  # noqa: E731 (rays only on demand)
        sigma = self.params.pixel_noise if noise else 0.0
        return CameraFrame(t, cTo, self.camera_hat if noise else self.camera, self.phantom, uv,
                           visible, Z, Lazy(lambda name: self._patch_moments(cTo, name, sigma)),
                           Lazy(lambda name: self._line_px(cTo, name)), occlusion=occlusion)

    def _in_view(self, Vc):
        """Pixels of camera-frame points if all are in front and inside the image, else None."""
        if not np.all(Vc[:, 2] > self.params.near_clip):
            return None
        px = self.camera.project(Vc)
        return px if self.camera.inside(px).all() else None

    def _patch_moments(self, cTo, name, sigma):
        px = self._in_view(self.phantom.patches[name] @ cTo[:3, :3].T + cTo[:3, 3])
        if px is None:
            return None
        if sigma > 0:  # the contour's vertices are located with the same pixel noise as points
            px = px + self.rng.normal(0.0, sigma, px.shape)
        return polygon_moments(px, order=3)

    def _line_px(self, cTo, name):
        a, b, _n = self.phantom.lines[name]
        return self._in_view(np.vstack([a, b]) @ cTo[:3, :3].T + cTo[:3, 3])

    def _acquire_image(self, cTo, t):
        from .extract import MarkerTracker
        from .render import render

        image = render(self.scene(), self.camera, cTo)
        Xc, Z, front, uv_true = self._geometry(cTo)
        if self._tracker is None:
            self._tracker = MarkerTracker(self.phantom, self.params.pixel_noise, self.rng)
        uv, visible, moments = self._tracker.extract(image, uv_true, front)
        return CameraFrame(t, cTo, self.camera_hat, self.phantom, uv, visible, Z, moments,
                           Lazy(lambda name: None), image=image)
