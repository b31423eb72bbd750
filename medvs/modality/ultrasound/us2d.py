"""2D ultrasound probe (linear or convex): section geometry, contact and B-mode slices with coherent speckle.

Probe frame: x lateral, y axial (depth, +y into the tissue), z elevation; the
image plane is z = 0 and the probe face is y = 0 (for a convex probe, the apex
of its arc). Each acquisition gives a :class:`~medvs.modality.ultrasound.frame.UsFrame`:
the sections of every mesh (truth, :mod:`medvs.sections.cut`), the
contact of the probe (:mod:`medvs.scene.contact`) and, on demand, the label
map, the envelope and the B-mode image (:mod:`medvs.modality.ultrasound.speckle`).
Without contact there is no image: the acquisition ends the run with status
``contact_lost``.
"""
from __future__ import annotations

import math
from functools import partial
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ...errors import FeatureLost
from ...registry import register
from ...sections.coverage import polygon_coverage
from ...figures.views import DESIRED_BGR, MEASURED_BGR, Shape, draw_shape
from .frame import UsFrame
from .probe import UsProbe, UsProbeParams

__all__ = ["Us2d", "Us2dParams"]

#: Largest image side (px) and pixel count: a slice costs ≈ 40 B a pixel to synthesise.
MAX_SIDE_PX = 2048
MAX_PIXELS = 1024 * 1024


class Us2dParams(UsProbeParams):
    type: Literal["us2d"] = "us2d"
    mode: Literal["ideal", "image"] = Field(
        "ideal", description="ideal: features from the section geometry; image: from the B-mode image")
    geometry: Literal["linear", "convex"] = Field("linear", description="linear array or convex (curved) array")
    radius: float = Field(0.04, gt=0.0, le=0.2, description="convex probe: radius of the array (m), ≤ 0.2 m")
    fov: float = Field(math.radians(60.0), gt=0.0, lt=math.pi,
                       description="convex probe: field-of-view angle of the fan (rad, `fov_deg` allowed), < 180°")
    depth: float = Field(0.0512, gt=0.0, le=0.3, description="image depth (m), ≤ 0.3 m")
    width: float = Field(0.0512, gt=0.0, le=0.3,
                         description="linear probe: image width (m), ≤ 0.3 m; a convex probe's is set by its fan")
    pixel_size: float = Field(0.0002, ge=2e-5, le=0.005, description="square pixel side (m), 0.02 … 5 mm")
    focal_depth: Optional[float] = Field(
        0.025, gt=0.0, le=0.3,
        description="transmit focus depth (m) along the scan lines, with dynamic receive focus at f_number: the lateral "
                    "PSF is narrowest there (FWHM λ·F#) and √2 wider far from it; null: the same PSF at every depth, "
                    "and shadows behind the receive cone only")
    side_lobe_db: Optional[float] = Field(
        -26.5, ge=-80.0, le=-6.0,
        description="level of the first lateral side lobes re the main lobe (dB, two-way amplitude; a rectangular "
                    "aperture's sinc² gives −26.5); null: none")
    soft_shadows: bool = Field(True, description="shadows averaged over the transmit and receive apertures' rays "
                                                 "(soft edges); false: one ray per scan line (razor edges)")
    face_reflection: Optional[float] = Field(
        0.3, ge=0.0, lt=1.0,
        description="amplitude reflection coefficient of the probe face (a lens with matching layers): strong "
                    "near-field interfaces reverberate between it and themselves (replicas at 2d, 3d, …); null: none")
    noise_floor_db: Optional[float] = Field(
        -45.0, ge=-120.0, le=0.0,
        description="electronic noise after the TGC (dB re the RMS speckle of echogenicity-1 tissue; the display's "
                    "black sits at 20 − dynamic_range_db); null: noise-free")
    default_rate_hz = 30.0

    @model_validator(mode="after")
    def _pixels(self):
        px = self.pixel_size
        if self.geometry == "convex":
            w = 2 * (self.radius + self.depth) * np.sin(self.fov / 2)
        else:
            w = self.width
        H, W = self.depth / px, w / px
        if max(H, W) > MAX_SIDE_PX or H * W > MAX_PIXELS or min(H, W) < 8:
            raise ValueError(f"depth and width over pixel_size make an image of 8 … {MAX_SIDE_PX} px a side "
                             f"and ≤ {MAX_PIXELS} pixels, not {H:.0f} × {W:.0f}")
        return self


@register("modality", "us2d")
class Us2d(UsProbe):
    """2D ultrasound probe, linear or convex: sections, contact and B-mode slices with coherent speckle.

    Parameters
    ----------
    params : Us2dParams
    phantom : Phantom
    rng : numpy.random.Generator
        Unused by the image (the speckle belongs to the tissue: ``speckle_seed``).

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> probe = Us2d(Us2dParams(depth=0.02, width=0.02), load_phantom("gel_box"), np.random.default_rng(0))
    >>> f = probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0)
    >>> round(f.contact * 1e3, 3), f.image("bmode").shape, f.image("bmode").dtype
    (2.0, (100, 100), dtype('uint8'))
    """

    Params = Us2dParams
    frame_type = UsFrame

    def __init__(self, params: Us2dParams, phantom, rng):
        from .speckle import SpeckleModel

        super().__init__(params, phantom, rng)
        self.model = SpeckleModel(params, phantom.meshes(), self.speckle_seed)

    def _frame(self, cTo: np.ndarray, t: float, contact: float) -> UsFrame:
        """The frame of the slice at ``cTo``; its images and its displaced slices are made on demand."""
        model = self.model
        # One pass over the meshes' faces for the sections now and the image's segments later.
        mesh_cut = model.mesh_cut(cTo)
        sections = {name: s for name, s in zip(self.mesh_names, mesh_cut.sections()) if s}
        p = self.params
        convex = p.geometry == "convex"
        # A displaced slice of the same tissue at the same time (no contact check): what a probe
        # sweeping its elevation, or a 3D probe, would see beside this plane.
        return UsFrame(t, cTo, model.pixel, model.shape, model.cu, sections, contact, p.geometry,
                       p.radius if convex else 0.0, p.fov if convex else 0.0,
                       images=partial(self._images, cTo, mesh_cut),
                       displace=lambda cTc2: self._frame(np.linalg.solve(np.asarray(cTc2, float), cTo), t, contact))

    def _images(self, cTo, mesh_cut, frame: UsFrame, name: str) -> np.ndarray:
        """The image ``name`` of ``frame`` (:class:`UsFrame`) acquired at ``cTo`` and cut by ``mesh_cut``;
        the label map and the image's segments are kept in its cache for its other images."""
        model, cache = self.model, frame.cache
        if name == "coverage":
            return Coverage(frame, self.mesh_names)
        if "cuts" not in cache:
            cache["cuts"] = model.cuts(cTo, mesh_cut)
        if "labels" not in cache:
            cache["labels"] = model.labels(cache["cuts"])
        if name == "labels":
            return cache["labels"]
        if name not in ("envelope", "bmode"):
            raise KeyError(f"a 2D ultrasound frame has labels, coverage, envelope and bmode images, not {name!r}")
        cache["envelope"], cache["bmode"] = model.synth(cTo, cache["cuts"], cache["labels"], frame.t)
        return cache[name]

    # -- outputs ----------------------------------------------------------------------------------
    def panels(self, frame, features, frame_star) -> list:
        """The B-mode :meth:`view`, in mm of the probe frame (x lateral, y depth)."""
        H, W = self.model.shape
        px = self.model.pixel * 1e3
        extent = (-self.model.cu * px, (W - self.model.cu) * px, H * px, 0.0)
        return [("", self.view(frame, features, frame_star), extent, "x lateral (mm)", "y depth (mm)")]

    def view_scale(self) -> tuple:
        """The probe's pixel size (mm): the view is the B-mode image, pixel for pixel."""
        return self.model.pixel * 1e3, ""

    def view(self, frame, features, frame_star):
        """The B-mode image with the sections the features use and each feature's
        :meth:`~medvs.feature.base.Feature.overlay`: measured (green), desired (red)."""
        import cv2

        img = cv2.cvtColor(frame.image("bmode"), cv2.COLOR_GRAY2BGR)
        used = {m for f in features for m in f.markers()} & set(self.mesh_names)
        for fr, colour in ((frame_star, DESIRED_BGR), (frame, MEASURED_BGR)):
            if fr is None:
                continue
            shapes = [(Shape.POLYGON, frame.to_pixels(sec.xy)) for name in sorted(used)
                      for sec in fr.sections.get(name, [])]
            shapes += [(Shape.POINTS, frame.to_pixels(sec.xy).mean(0, keepdims=True)) for name in sorted(used)
                       for sec in fr.sections.get(name, [])]
            for f in features:
                try:
                    shapes += f.overlay(fr)
                except FeatureLost:  # not measurable in this frame: nothing to draw
                    continue
            for kind, uv in shapes:
                draw_shape(img, kind, uv, colour)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def arrays(self, frame) -> dict:
        """``bmode`` (uint8), ``envelope`` (float32, linear amplitude) and ``labels`` (uint8 tissue map)."""
        return {"bmode": frame.image("bmode"), "envelope": frame.image("envelope").astype(np.float32),
                "labels": frame.image("labels")}

    def frame_bytes(self, video: bool = False) -> int:
        """≈ 14 B a pixel for one slice (labels, envelope, B-mode, IQ), 3 more for a drawn view."""
        H, W = self.model.shape
        return H * W * (14 + (3 if video else 0))


class Coverage:
    """The partial-area label map: ``cov[i]``, (H, W) float32, the fraction of each pixel's area
    whose tissue is mesh ``i``; made on first access, as a feature needs one mesh of many.

    The sub-pixel counterpart of the label map: a mesh's own covered fraction
    (:func:`~medvs.sections.coverage.polygon_coverage` of its section) less
    that of the meshes painted after it (which the label map paints over it)
    whose sections come near it. Exact for the nested meshes of the phantoms (a
    later mesh inside an earlier one, or apart from it); two later meshes
    overlapping each other inside a pixel would be subtracted twice there
    (clipped at 0).

    Parameters
    ----------
    frame : UsFrame
        The slice: its sections (m), grid and pixel size.
    mesh_names : list of str
        The meshes in painting order.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> sq = lambda a: SimpleNamespace(xy=np.array([[-a, 0.0], [a, 0.0], [a, 2 * a], [-a, 2 * a]]))
    >>> f = SimpleNamespace(shape=(20, 20), pixel_size=1e-3, cu=9.5,
    ...                     sections={"outer": [sq(6e-3)], "inner": [sq(2e-3)]})
    >>> cov = Coverage(f, ["outer", "inner"])
    >>> round(float(cov[0].sum()) * 1e-6, 9), round(float(cov[1].sum()) * 1e-6, 9)   # m²: 12×12 − 4×4, 4×4 mm
    (0.000128, 1.6e-05)
    """

    def __init__(self, frame, mesh_names):
        self.frame, self.names, self._own = frame, list(mesh_names), {}
        self._boxes = {}
        for i, name in enumerate(self.names):
            loops = frame.sections.get(name, [])
            if loops:
                xy = np.concatenate([s.xy for s in loops])
                self._boxes[i] = (xy.min(axis=0), xy.max(axis=0))

    def _own_of(self, i):
        if i not in self._own:
            f = self.frame
            self._own[i] = polygon_coverage([s.xy for s in f.sections[self.names[i]]], f.shape, f.pixel_size, f.cu)
        return self._own[i]

    def __getitem__(self, i):
        i = int(i)
        if i not in self._boxes:
            return np.zeros(tuple(self.frame.shape), np.float32)
        lo, hi = self._boxes[i]
        pad = self.frame.pixel_size  # a pixel shared across the gap between two sections
        out = self._own_of(i).copy()
        for j in range(i + 1, len(self.names)):
            if j in self._boxes and np.all(self._boxes[j][0] <= hi + pad) and np.all(self._boxes[j][1] >= lo - pad):
                out -= self._own_of(j)
        return np.clip(out, 0.0, 1.0).astype(np.float32)
