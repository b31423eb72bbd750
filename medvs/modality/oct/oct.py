"""OCT scanner: a B-scan, the cross-section of the tissue surface along the scan line.

Optical coherence tomography measures, along each A-line, the depth of the light's
echoes; a B-scan is a row of A-lines across the scan line, so it images the plane that
the line and the depth span. Here that plane is z = 0 of the OCT frame (x lateral, y
depth, :mod:`medvs.modality.oct.frame`), cut through the phantom's meshes by
:func:`~medvs.sections.cut.plane_sections` (the cut the 2D ultrasound probe and the
CT/MRI slice make), and each A-line sees the first surface it meets
(:func:`~medvs.sections.profile.surface_profile`). The image is a model, not an optics
simulation: under the surface a bright line (the surface's reflection, one axial
resolution thick), then a reflectivity decaying as ``exp(−2 μ d)`` with the depth d
under the surface, times speckle that belongs to the tissue's depth below its surface.
The scanner does not touch the tissue: it sits above it and images it through air.
"""
from __future__ import annotations

from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ...figures.views import DESIRED_BGR, MEASURED_BGR, draw_shape
from ...registry import register
from ...sections.cut import plane_sections
from ...errors import FeatureLost
from ..base import ImagingParams, Modality
from .frame import OctFrame

__all__ = ["Oct", "OctParams"]

#: Largest image side (px).
MAX_SIDE_PX = 2048


class OctParams(ImagingParams):
    type: Literal["oct"] = "oct"
    mode: Literal["ideal", "image"] = Field(
        "ideal", description="ideal: features from the section geometry; image: from the surface detected in "
                             "the B-scan, A-line by A-line")
    surface_level: float = Field(0.5, gt=0.0, lt=1.0,
                                 description="image mode: an A-line's surface is the first sample above this "
                                             "fraction of the surface's reflection (0 … 1), refined to its peak")
    width: float = Field(0.006, gt=0.0, le=0.05, description="lateral extent of the B-scan (m, `width_mm` "
                                                             "allowed), centred on the OCT axis, ≤ 50 mm")
    depth: float = Field(0.003, gt=0.0, le=0.02, description="depth range imaged from the OCT frame's origin "
                                                             "(m, `depth_mm` allowed), ≤ 20 mm")
    a_lines: int = Field(601, ge=8, le=MAX_SIDE_PX, description=f"A-lines in a B-scan, 8 … {MAX_SIDE_PX}")
    axial_pixel: float = Field(1e-5, ge=1e-6, le=1e-3, description="depth sampling of an A-line (m), 1 µm … 1 mm")
    axial_resolution: float = Field(1e-5, ge=1e-6, le=1e-3,
                                    description="thickness (m, FWHM) of the surface's bright line: the coherence "
                                                "length of the source")
    attenuation: float = Field(3000.0, ge=0.0, le=1e5, description="μ (1/m) of the tissue's reflectivity "
                                                                   "exp(−2 μ d) at depth d under its surface")
    dynamic_range_db: float = Field(50.0, ge=10.0, le=120.0, description="displayed dynamic range (dB)")
    speckle_seed: Optional[int] = Field(None, ge=0, le=2**63 - 1, description="seed of the speckle (default 0)")
    default_rate_hz = 30.0

    @model_validator(mode="after")
    def _pixels(self):
        H = self.depth / self.axial_pixel
        if not 8 <= H <= MAX_SIDE_PX:
            raise ValueError(f"depth over axial_pixel makes A-lines of 8 … {MAX_SIDE_PX} samples, not {H:.0f}")
        return self


@register("modality", "oct")
class Oct(Modality):
    """OCT scanner: the B-scan plane's section of the phantom and its depth image.

    Parameters
    ----------
    params : OctParams
    phantom : Phantom
    rng : numpy.random.Generator
        Unused (the speckle belongs to the tissue: ``speckle_seed``).

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import homogeneous
    >>> oct_ = Oct(OctParams(), load_phantom("oct_ridge"), np.random.default_rng(0))
    >>> cRo = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0.0]])    # the crest along the plane normal z
    >>> f = oct_.acquire(homogeneous(cRo, [0, 0.001, 0]), 0.0)  # the flat top 1 mm deep
    >>> y, _ = f.profile([-0.002, 0.0])        # 1 mm under the flat top, 0.42 mm less on the ridge's crest
    >>> np.round(y * 1e3, 6).tolist(), f.image("bscan").shape
    ([1.0, 0.575736], (300, 601))
    """

    Params = OctParams
    frame_type = OctFrame
    look_axis = 1
    solid = True

    def __init__(self, params: OctParams, phantom, rng):
        super().__init__(params, phantom, rng)
        p = params
        self.shape = (int(round(p.depth / p.axial_pixel)), p.a_lines)
        self.lateral_pixel = p.width / (p.a_lines - 1)
        # Speckle in (depth under the surface, A-line): it moves with the surface, as the tissue does.
        seed = np.random.default_rng(0 if p.speckle_seed is None else p.speckle_seed)
        self.speckle = seed.exponential(1.0, (2 * self.shape[0], self.shape[1])).astype(np.float32)

    def acquire(self, cTo: np.ndarray, t: float, ideal: bool = False) -> OctFrame:
        """The B-scan with the phantom at pose ``cTo`` in the OCT frame, at time ``t`` (never fails)."""
        cTo = np.array(cTo, float)
        sections = [s for mesh, _tis in self.phantom.meshes() for s in plane_sections(mesh, cTo)]
        p = self.params
        return OctFrame(t, cTo, self.lateral_pixel, p.axial_pixel, self.shape, sections,
                        "ideal" if ideal else p.mode, p.surface_level, images=self._images)

    def _images(self, frame: OctFrame, name: str) -> np.ndarray:
        if name == "bscan":
            p = self.params
            db = 10.0 * np.log10(frame.image("reflectivity"))
            return np.clip((db + p.dynamic_range_db) * (255.0 / p.dynamic_range_db), 0, 255).astype(np.uint8)
        if name != "reflectivity":
            raise KeyError(f"an OCT frame has reflectivity and bscan images, not {name!r}")
        p = self.params
        H, W = self.shape
        y0, _ = frame.profile()
        d = (np.arange(H) * p.axial_pixel)[:, None] - y0[None, :]          # depth under the surface (m)
        under = np.nan_to_num(d, nan=-1.0) >= 0.0
        sigma = p.axial_resolution / 2.3548
        k = np.clip(np.nan_to_num(d / p.axial_pixel, nan=0.0), 0, 2 * H - 1).astype(int)
        spk = self.speckle[k, np.arange(W)[None, :]]
        with np.errstate(invalid="ignore"):
            line = np.nan_to_num(np.exp(-0.5 * (d / sigma) ** 2))
            body = np.where(under, np.exp(-2.0 * p.attenuation * np.nan_to_num(d)), 0.0)
        return (line + 0.1 * body * spk + 1e-5 * self.speckle[:H]).astype(np.float32)   # 0, −10, −50 dB

    def view(self, frame, features, frame_star):
        """The B-scan with each feature's :meth:`~medvs.feature.base.Feature.overlay`: measured (green),
        desired (red)."""
        import cv2

        img = cv2.cvtColor(frame.image("bscan"), cv2.COLOR_GRAY2BGR)
        for fr, colour in ((frame_star, DESIRED_BGR), (frame, MEASURED_BGR)):
            if fr is None:
                continue
            for f in features:
                try:
                    shapes = f.overlay(fr)
                except FeatureLost:  # not measurable in this frame: nothing to draw
                    continue
                for kind, uv in shapes:
                    draw_shape(img, kind, uv, colour)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """``bscan<suffix>.png``: the B-scan at the first and at the last tick, features drawn, in mm of
        the OCT frame (x lateral, y depth)."""
        from ...figures.mpl import figure, save_figure, view_legend

        if log.n == 0:
            return []
        H, W = self.shape
        half = self.lateral_pixel * (W - 1) / 2 * 1e3
        extent = (-half, half, H * self.params.axial_pixel * 1e3, 0.0)
        fig = figure(figsize=(10.0, 3.4))
        axes = fig.subplots(1, 2, squeeze=False)[0]
        pictures = []
        for ax, k, what in zip(axes, (0, log.n - 1), ("start", "end")):
            pictures.append(self.view(frame_at(k), features, frame_star))
            ax.imshow(pictures[-1], extent=extent, interpolation="nearest")
            ax.set_title(f"{what}: t = {log.t[k]:.2f} s", fontsize=9)
            ax.set_xlabel("x lateral (mm)", fontsize=8)
            ax.set_ylabel("y depth (mm)", fontsize=8)
            ax.tick_params(labelsize=7)
        view_legend(axes[1], pictures)
        fig.suptitle(f"{title}: OCT B-scan" + (f" [{name}]" if suffix else ""), fontsize=9)
        return [save_figure(fig, folder / f"bscan{suffix}.png")]

    def view_scale(self) -> tuple:
        """The A-line spacing (mm); the depth is sampled ``axial_pixel`` apart (stretched when they differ)."""
        return self.lateral_pixel * 1e3, "" if np.isclose(self.lateral_pixel, self.params.axial_pixel) \
            else f"depth × {self.lateral_pixel / self.params.axial_pixel:.2g}"

    def arrays(self, frame) -> dict:
        """``bscan`` (uint8), ``reflectivity`` (float32, linear) and ``profile_mm`` (the surface depth under each
        A-line, NaN: none; detected in the image in image mode)."""
        return {"bscan": frame.image("bscan"), "reflectivity": frame.image("reflectivity"),
                "profile_mm": frame.surface()[0] * 1e3}

    def frame_bytes(self, video: bool = False) -> int:
        """≈ 20 B a pixel to synthesise a B-scan, 3 more for a drawn view."""
        H, W = self.shape
        return H * W * (20 + (3 if video else 0))
