"""A CT/MRI slice scanner: the slab of one slice thickness rendered with partial volume, plus noise.

Slice frame (:mod:`medvs.modality.slice.frame`): the slice plane is z = 0 of
the device frame, x along the image columns, y along the rows, the image
centred on the origin. The scanner is usually fixed in the world (``on:
world``) and the fiducial frame rides on a robot (RCM-PAKY, docs/slice.md).

The image. A pixel's intensity is the CT number of what fills its voxel — the
pixel square times the slice thickness — averaged over the voxel (partial
volume): the slab is sampled by ``n_z`` planes at the midpoints of equal
slices of the thickness, and each plane's label map
(:func:`~medvs.sections.cut.plane_segments`, :func:`~medvs.sections.labels.fill_labels`) is filled on a grid
:data:`SUPERSAMPLE` times finer than the pixels, then block-averaged. A rod
crossing the slab obliquely thus gives its section smeared along its
projection by ``thickness · |d_xy| / |d_z|``; the samples are symmetric about
z = 0, so the smear's centroid stays the axis crossing. Gaussian noise
(``noise`` HU, the device's seeded stream) is added, none for ``ideal``
acquisitions. Where meshes overlap, the later mesh of the phantom wins.
"""
from __future__ import annotations

from functools import partial
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ...registry import register
from ...scenario.base import Vec3
from ...sections.crossings import MIN_ELONGATION, rod_axis
from ...sections.cut import plane_sections, plane_segments
from ...sections.labels import fill_labels
from ..base import ImagingParams, Modality
from ...figures.views import DESIRED_BGR, MEASURED_BGR, draw_shape, magnification
from .frame import SliceFrame

__all__ = ["Slice", "SliceParams", "SUPERSAMPLE"]

#: In-plane supersampling of the partial-volume fill (odd: the fine grid keeps the pixel centres).
SUPERSAMPLE = 3
#: Largest image side (px), and most planes sampled across the thickness.
MAX_SIDE_PX = 1024
MAX_PLANES = 32


class SliceParams(ImagingParams):
    type: Literal["slice"] = "slice"
    mode: Literal["ideal", "image"] = Field(
        "image", description="ideal: the slice has no noise; image: Gaussian noise of 'noise' HU")
    thickness: float = Field(0.002, gt=0.0, le=0.02, description="slice thickness (m, `thickness_mm` allowed), "
                                                                  "≤ 20 mm")
    pixel_size: float = Field(0.0005, ge=5e-5, le=0.005, description="square pixel side (m), 0.05 … 5 mm")
    width: float = Field(0.08, gt=0.0, le=0.6, description="field of view along x, the image columns (m), ≤ 0.6 m")
    height: float = Field(0.08, gt=0.0, le=0.6, description="field of view along y, the image rows (m), ≤ 0.6 m")
    default_rate_hz = 5.0
    background: float = Field(-1000.0, ge=-1024.0, le=30000.0,
                              description="CT number outside every mesh (HU): air −1000, water 0; −1024 … 30000")
    noise: float = Field(10.0, ge=0.0, le=1000.0, description="standard deviation of the image noise (HU), ≤ 1000")
    threshold: float = Field(500.0, ge=-1024.0, le=30000.0,
                             description="rod points from the image: level (HU) above which a pixel is "
                                         "part of a rod's blob, −1024 … 30000")
    gate: float = Field(0.003, gt=0.0, le=0.05,
                        description="rod points from the image: largest distance (m, `gate_mm` allowed) from "
                                    "a rod's prediction to its blob, and largest RMS residual of the labelling "
                                    "of a first slice, ≤ 50 mm")
    fiducial_up: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 1.0],
                              description="a direction of the fiducial (phantom) frame that faces the scanner's "
                                          "+z within 90°, how the frame is mounted: it tells apart the two "
                                          "labellings of the blobs of a symmetric frame (a U of N's or Z's)")
    window: list[float] = Field(default_factory=lambda: [-1000.0, 1500.0], min_length=2, max_length=2,
                                description="display window [black, white] (HU)")

    @field_validator("fiducial_up")
    @classmethod
    def _a_direction(cls, v):
        if not np.linalg.norm(v) > 0:
            raise ValueError("a direction: a vector of non-zero length")
        return v

    @model_validator(mode="after")
    def _sizes(self):
        H, W = self.height / self.pixel_size, self.width / self.pixel_size
        if max(H, W) > MAX_SIDE_PX or min(H, W) < 8:
            raise ValueError(f"width and height over pixel_size make an image of 8 … {MAX_SIDE_PX} px a "
                             f"side, not {H:.0f} × {W:.0f}")
        if not self.window[0] < self.window[1]:
            raise ValueError("window is [black, white] with black < white")
        return self


@register("modality", "slice")
class Slice(Modality):
    """CT/MRI slice scanner: a slab of one slice thickness, partial volume and noise (module docstring).

    Parameters
    ----------
    params : SliceParams
    phantom : Phantom
        Its thin meshes (length ≥ 5 radii) are the rods whose axes the frames carry.
    rng : numpy.random.Generator
        The image noise.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> scanner = Slice(SliceParams(), load_phantom("z_frame"), np.random.default_rng(0))
    >>> f = scanner.acquire(np.eye(4), 0.0)
    >>> f.image("slice").shape, f.image("slice").dtype, sorted(scanner.axes)[:3], len(f.sections)
    ((160, 160), dtype('float32'), ['z1', 'z2', 'z3'], 10)
    """

    Params = SliceParams
    frame_type = SliceFrame
    look_axis = 2

    def __init__(self, params: SliceParams, phantom, rng):
        super().__init__(params, phantom, rng)
        p = params
        self.shape = (int(round(p.height / p.pixel_size)), int(round(p.width / p.pixel_size)))
        self.mesh_names = [m.name for m in phantom.spec.meshes]
        meshes = phantom.meshes()
        self.meshes = [(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64),
                        np.asarray(m.face_normals, float)) for m, _ in meshes]
        self.lut = np.array([p.background] + [t.ct_number for _, t in meshes], np.float32)
        self.axes = {}
        for name, (mesh, _t) in zip(self.mesh_names, meshes):
            p0, d, r, k = rod_axis(mesh)
            if k >= MIN_ELONGATION:
                self.axes[name] = (p0, d, r)
        n = int(np.clip(np.ceil(2 * p.thickness / p.pixel_size), 1, MAX_PLANES))
        self.z = ((np.arange(n) + 0.5) / n - 0.5) * p.thickness     # midpoints of n equal slices

    def acquire(self, cTo: np.ndarray, t: float, ideal: bool = False) -> SliceFrame:
        """The slice with the phantom at pose ``cTo`` in the slice frame, at time ``t`` (never fails)."""
        cTo = np.array(cTo, float)
        p = self.params
        sections = {}
        for name, (mesh, _tis) in zip(self.mesh_names, self.phantom.meshes()):
            s = plane_sections(mesh, cTo)
            if s:
                sections[name] = s
        noisy = not ideal and p.mode == "image" and p.noise > 0
        noise = self.rng.standard_normal(self.shape, dtype=np.float32) * np.float32(p.noise) if noisy else None
        return SliceFrame(t, cTo, p.pixel_size, self.shape, sections, self.axes, p.threshold, p.gate,
                          np.asarray(p.fiducial_up, float), images=partial(self._images, cTo, noise))

    def _images(self, cTo, noise, frame: SliceFrame, name: str) -> np.ndarray:
        """The image ``name`` of ``frame`` (:class:`SliceFrame`) acquired at ``cTo``: its ``slice`` plus
        ``noise`` (HU, or None)."""
        if name == "slice":
            img = self.render(cTo)
            return img if noise is None else img + noise
        if name == "labels":
            return self.labels(cTo, 1)
        if name == "display":
            lo, hi = self.params.window
            return np.clip((frame.image("slice") - lo) * (255 / (hi - lo)), 0, 255).round().astype(np.uint8)
        raise KeyError(f"a slice frame has slice, display and labels images, not {name!r}")

    def labels(self, cTo: np.ndarray, s: int) -> np.ndarray:
        """The label map (H·s, W·s) uint8 of the plane z = 0 at pose ``cTo``, on a grid ``s`` times finer."""
        H, W = self.shape
        fine = self.params.pixel_size / s
        cu, cv = s * (W - 1) / 2 + (s - 1) / 2, s * (H - 1) / 2 + (s - 1) / 2
        out = np.zeros((H * s, W * s), np.uint8)
        for i, (V, F, N) in enumerate(self.meshes):
            P, Q, _n = plane_segments(V, F, N, cTo)
            if len(P):
                # fill_labels puts y = 0 at row 0: shift the rows so that y = 0 is the image centre.
                P[:, 1] += cv * fine
                Q[:, 1] += cv * fine
                fill_labels(out, P, Q, i + 1, fine, cu)
        return out

    def render(self, cTo: np.ndarray) -> np.ndarray:
        """The noise-free slice (H, W) float32 (HU): the slab's CT numbers averaged over each voxel.

        Examples
        --------
        A rod (CT 2000) of radius 1 mm across the slice, in an acrylic plate (CT 120): its
        blob holds the contrast times the area of the rod mesh's section (a 32-gon, 0.9936 π r²),
        whatever the thickness, to the sampling of the fine grid.

        >>> from medvs.phantom import load_phantom
        >>> scanner = Slice(SliceParams(), load_phantom("z_frame"), np.random.default_rng(0))
        >>> img = scanner.render(np.eye(4))
        >>> plate = img[14:26, 14:26]          # rod z1 at (−30, −30) mm, pixel (19.5, 19.5), ±3 mm
        >>> area = float((plate - 120.0).sum()) * 0.0005 ** 2 / (2000.0 - 120.0)
        >>> round(area / (np.pi * 0.001 ** 2), 2)
        0.99
        """
        import cv2

        H, W = self.shape
        s = SUPERSAMPLE
        acc = np.zeros((H * s, W * s), np.float32)
        lut = np.zeros(256, np.float32)
        lut[:len(self.lut)] = self.lut - self.lut[0]
        for z in self.z:
            Tz = cTo.copy()
            Tz[2, 3] -= z                 # the plane z = z_k of the slice frame as the z = 0 of a shifted one
            lab = self.labels(Tz, s)
            acc += lut[lab]
        acc *= 1.0 / len(self.z)
        return cv2.resize(acc, (W, H), interpolation=cv2.INTER_AREA) + self.lut[0]

    # -- outputs ----------------------------------------------------------------------------------
    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """``slice<suffix>.png``: the slice at the first and at the last tick, features drawn, and the
        paths of the measured points (the logged ``s`` of the point features, yellow)."""
        from ...figures.mpl import figure, save_figure, view_legend

        n = log.n
        if n == 0:
            return []
        H, W = self.shape
        px = self.params.pixel_size * 1e3
        extent = (-W / 2 * px, W / 2 * px, H / 2 * px, -H / 2 * px)
        fig = figure(figsize=(9.6, 5.0))
        axes = fig.subplots(1, 2, squeeze=False)
        pictures = []
        for ax, k, what in zip(axes[0], (0, n - 1), ("start", "end")):
            pictures.append(self.view(frame_at(k), features, frame_star))
            ax.imshow(pictures[-1], extent=extent, interpolation="nearest")
            ax.set_title(f"{what}: t = {log.t[k]:.2f} s", fontsize=10)
            ax.set_xlabel("x (mm)")
            ax.set_ylabel("y (mm)")
        drew_paths = False
        for f in features:
            if f.labels and all(lab.endswith(("_x", "_y")) for lab in f.labels) and set(f.labels) <= set(log.labels):
                drew_paths = True
                idx = [log.labels.index(lab) for lab in f.labels]
                paths = log.s[:n, idx].reshape(n, -1, 2) * 1e3
                for j in range(paths.shape[1]):
                    axes[0][1].plot(paths[:, j, 0], paths[:, j, 1], color="gold", lw=1.0)
        view_legend(axes[0][1], pictures, [("measured path", "gold")] if drew_paths else [])
        fig.suptitle(f"{title}: slice" + (f" [{name}]" if suffix else ""), fontsize=10)
        return [save_figure(fig, folder / f"slice{suffix}.png")]

    def view_scale(self) -> tuple:
        """The slice's pixel size (mm) over the view's magnification."""
        return self.params.pixel_size * 1e3 / magnification(self.shape), ""

    def view(self, frame, features, frame_star):
        """The windowed slice, magnified to ≥ :data:`~medvs.figures.views.VIEW_MIN_SIDE` px, with each feature's
        :meth:`~medvs.feature.base.Feature.overlay`: measured (green), desired (red)."""
        import cv2

        from ...errors import FeatureLost

        H, W = frame.shape
        k = magnification(self.shape)
        img = cv2.cvtColor(cv2.resize(frame.image("display"), (W * k, H * k), interpolation=cv2.INTER_NEAREST),
                           cv2.COLOR_GRAY2BGR)
        for fr, colour, size in ((frame_star, DESIRED_BGR, 14), (frame, MEASURED_BGR, 10)):
            if fr is None:
                continue
            for f in features:
                try:
                    shapes = f.overlay(fr)
                except FeatureLost:  # not measurable in this frame: nothing to draw
                    continue
                for kind, uv in shapes:
                    draw_shape(img, kind, (np.asarray(uv, float).reshape(-1, 2) + 0.5) * k - 0.5, colour, size)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def arrays(self, frame) -> dict:
        """``slice`` (float32, HU) and ``labels`` (uint8 tissue map of the mid-plane)."""
        return {"slice": frame.image("slice").astype(np.float32), "labels": frame.image("labels")}

    def frame_bytes(self, video: bool = False) -> int:
        """≈ 10 B a pixel (slice, noise, display, labels) and the fine fill, 3 more a pixel for a drawn view."""
        H, W = self.shape
        return H * W * (10 + 5 * SUPERSAMPLE ** 2 + (3 if video else 0))
