"""Perspective endoscope camera: ideal geometric features or rendered images."""
from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ...geometry.polygon import polygon_moments
from ...registry import register
from ...scenario.base import NonNegFloat, PositiveFloat, StrictModel
from ..base import ImagingParams, Modality
from .model import CameraModel
from .report import draw_view, feature_tracks, fill_pixels, pixel_columns, plot_image_trajectories
from .frame import CameraFrame, Lazy
from .laser import LaserParams, LaserSpot, beam_line, draw_spot, find_spot
from .render import Appearance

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


Distortion = list[Annotated[float, Field(ge=-1000.0, le=1000.0)]]


class BelievedCamera(StrictModel):
    """The intrinsics and distortion the user believes (a calibration's output); each field left out is the truth."""

    fx: Optional[float] = Field(None, ge=1.0, le=MAX_FOCAL_PX, description="believed focal length along u (px)")
    fy: Optional[float] = Field(None, ge=1.0, le=MAX_FOCAL_PX, description="believed focal length along v (px)")
    cx: Optional[float] = Field(None, ge=-MAX_FOCAL_PX, le=MAX_FOCAL_PX, description="believed principal point u (px)")
    cy: Optional[float] = Field(None, ge=-MAX_FOCAL_PX, le=MAX_FOCAL_PX, description="believed principal point v (px)")
    distortion: Optional[Distortion] = Field(
        None, min_length=5, max_length=5,
        description="believed k1, k2, p1, p2, k3: features are undistorted with these")

    def camera(self, true: CameraModel) -> CameraModel:
        """``true`` with the believed values in place of the true ones.

        Examples
        --------
        >>> b = BelievedCamera(fx=301.5, distortion=[-0.2, 0, 0, 0, 0])
        >>> b.camera(CameraModel(300, 300, 160, 120, 320, 240, (-0.25, 0.0, 0.0, 0.0, 0.0)))
        CameraModel(fx=301.5, fy=300, cx=160, cy=120, width=320, height=240, dist=(-0.2, 0.0, 0.0, 0.0, 0.0))
        """
        given = {k: v for k, v in self.model_dump(exclude_none=True).items() if k != "distortion"}
        if self.distortion is not None:
            given["dist"] = tuple(self.distortion)
        return replace(true, **given)


class EndoscopeParams(ImagingParams):
    type: Literal["endoscope"] = "endoscope"
    mode: Literal["ideal", "image"] = Field(
        "ideal", description="ideal: features from projected geometry; image: rendered image + OpenCV")
    intrinsics: Intrinsics = Field(default_factory=Intrinsics)
    distortion: Distortion = Field(
        default_factory=lambda: [0.0] * 5, min_length=5, max_length=5,
        description="true k1, k2, p1, p2, k3 (OpenCV order), each within ±1000")
    default_rate_hz = 30.0
    pixel_noise: NonNegFloat = Field(0.0, le=1000.0, description="std of the Gaussian noise on marker points "
                                                                 "and patch contour vertices (px), ≤ 1000")
    calibration_error: CalibrationError = Field(default_factory=CalibrationError)
    believed: BelievedCamera = Field(default_factory=BelievedCamera,
                                     description="what the user believes of the camera (e.g. from medvs calibrate); "
                                                 "calibration_error applies on top of it")
    near_clip: PositiveFloat = Field(0.005, le=10.0, description="closest visible depth (m), ≤ 10 m")
    check_occlusion: bool = Field(True, description="ideal mode: hide markers occluded by the phantom meshes")
    laser: Optional[LaserParams] = Field(None, description="a laser pointer beside the camera (paper 004): its "
                                                           "spot is measured in every frame")
    appearance: Appearance = Field(default_factory=Appearance,
                                   description="image mode: the flat segmentation colours or the lit, textured, "
                                               "noisy image of the tip light (docs/devices.md)")
    extraction: Literal["robust", "naive"] = Field(
        "robust", description="image mode: robust: markers segmented by colour direction and local darkness, "
                              "highlights masked (copes with the tip light); naive: global colour threshold ±10")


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
        self.camera_hat = params.believed.camera(self.camera).with_error(ce.focal_scale, tuple(ce.principal_point))
        self._tracker = None
        self._lit = None
        lp = params.laser
        self._beam, self._beam_hat = (None, None) if lp is None else (lp.laser(), lp.laser_hat())

    # -- what the camera adds to the outputs (see endoscope_report) ---------------------
    def log_columns(self, features) -> list[str]:
        """The measured pixel of every point marker: ``px_<marker>_u``, ``px_<marker>_v``; with a laser also
        its spot's pixel ``px_spot_u``, ``px_spot_v``, its triangulated depth ``laser_Z_hat`` and the true
        depth of the beam's hit ``laser_Z`` (m; NaN when not seen / no hit)."""
        laser = [] if self._beam is None else ["px_spot_u", "px_spot_v", "laser_Z_hat", "laser_Z"]
        return pixel_columns(self.phantom) + laser

    def log_values(self, frame, features, out):
        """The row of :meth:`log_columns` for ``frame``."""
        if self._beam is None:
            fill_pixels(frame, features, out)
            return
        fill_pixels(frame, features, out[:-4])
        spot = frame.laser
        if spot.px is not None:
            out[-4:-2] = spot.px
            Z = frame.laser_depth()
            out[-2] = np.nan if Z is None else Z
        out[-1] = np.nan if spot.P is None else spot.P[2]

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
        that again for a distorted lens's remap tables, ≈ 12 B a drawn pixel (measured); a lit image adds
        its float32 shading, texture and sensor maps, ≈ 60 B a pixel, ≈ 120 B on a distorted lens's larger
        canvas (tracemalloc's peak over one acquisition: 52 and 91 B)."""
        px = self.camera.width * self.camera.height
        if self.params.mode == "image":
            distorted = any(self.params.distortion)
            lit = 0 if self.params.appearance.model == "flat" else (120 if distorted else 60)
            return px * (60 + (120 if distorted else 0) + lit)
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
        spot = None
        if self._beam is not None:
            spot, uv_spot = self._spot(cTo, occluding=self.params.check_occlusion)
            if uv_spot is not None:
                px = uv_spot + (self.rng.normal(0.0, sigma, 2) if sigma > 0 else 0.0)
                spot = LaserSpot(px, "", spot.P, spot.normal, spot.beam)
        return CameraFrame(t, cTo, self.camera_hat if noise else self.camera, self.phantom, uv,
                           visible, Z, Lazy(lambda name: self._patch_moments(cTo, name, sigma)),
                           Lazy(lambda name: self._line_px(cTo, name)), occlusion=occlusion, laser=spot,
                           visible_moments_px=Lazy(lambda name: self._visible_moments(cTo, name)))

    def _spot(self, cTo, occluding=True):
        """The laser spot as the camera sees it: ``(LaserSpot without a pixel, its true pixel or None)``.

        Lost when the beam hits nothing, when the spot is behind the near clip or
        outside the image, or (``occluding``) when the phantom hides it from the camera.
        """
        hit = self._beam.hit(self.scene(), cTo)
        if hit is None:
            return LaserSpot(None, "the beam hits nothing", None, None, self._beam_hat), None
        P, n = hit
        lost = ""
        if P[2] <= self.params.near_clip:
            lost = "in front of the near clip"
        else:
            uv = self.camera.project(P[None])
            if not self.camera.inside(uv)[0]:
                lost = "outside the image"
            elif occluding and self.scene().occluded(cTo, P[None], np.ones(1, bool))[0]:
                lost = "hidden from the camera by the phantom"
        spot = LaserSpot(None, lost, P, n, self._beam_hat)
        return spot, (None if lost else uv[0])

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

    def _visible_moments(self, cTo, name):
        """Moments of the patch's projection clipped to the image (cv2.intersectConvexConvex), or None."""
        import cv2

        V = self.phantom.patches[name] @ cTo[:3, :3].T + cTo[:3, 3]
        if not np.all(V[:, 2] > self.params.near_clip):
            return None
        c = self.camera
        rect = np.array([[0, 0], [c.width - 1, 0], [c.width - 1, c.height - 1], [0, c.height - 1]], np.float32)
        area, poly = cv2.intersectConvexConvex(c.project(V).astype(np.float32), rect)
        if poly is None or area <= 0.0:
            return None
        return polygon_moments(poly.reshape(-1, 2).astype(float), order=3)

    def _line_px(self, cTo, name):
        a, b, _n = self.phantom.lines[name]
        return self._in_view(np.vstack([a, b]) @ cTo[:3, :3].T + cTo[:3, 3])

    def _picture(self, cTo, t):
        """The rendered RGB image: flat colours, or lit by the tip light (its sensor keeps the exposure)."""
        from .render import LitView, render

        if self.params.appearance.model == "flat":
            return render(self.scene(), self.camera, cTo)
        if self._lit is None:  # the noise's base seed: one draw, only in a lit run
            self._lit = LitView(self.params.appearance, self.camera, int(self.rng.integers(2 ** 31)))
        return self._lit(self.scene(), cTo, t)

    def _acquire_image(self, cTo, t):
        from .extract import FLOOR_DN, FLOOR_OVER_BLACK_DN, MarkerTracker

        image = self._picture(cTo, t)
        spot = None
        if self._beam is not None:  # drawn before the markers are tracked: it may hide one
            spot, uv_spot = self._spot(cTo)
            if uv_spot is not None:
                lp = self.params.laser
                draw_spot(image, uv_spot, lp.spot_radius_px, lp.blur_px)
            px = find_spot(image, beam_line(self._beam_hat, self.camera_hat))
            spot = LaserSpot(px, "" if px is not None else (spot.lost or "no saturated spot in the image"),
                             spot.P, spot.normal, spot.beam)
        Xc, Z, front, uv_true = self._geometry(cTo)
        if self._tracker is None:
            app = self.params.appearance
            floor = FLOOR_DN if app.model == "flat" else app.sensor.offset_dn + FLOOR_OVER_BLACK_DN
            self._tracker = MarkerTracker(self.phantom, self.params.pixel_noise, self.rng,
                                          extraction=self.params.extraction, floor_dn=floor)
        uv, visible, moments = self._tracker.extract(image, uv_true, front)
        return CameraFrame(t, cTo, self.camera_hat, self.phantom, uv, visible, Z, moments,
                           Lazy(lambda name: None), image=image, laser=spot,
                           visible_moments_px=Lazy(lambda name: self._tracker.visible_moments(image, name)))
