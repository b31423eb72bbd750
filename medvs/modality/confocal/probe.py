"""Confocal endomicroscope: a probe in contact images a small disc of the tissue's cells (Rosa et al. 2013)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ...geometry import inverse
from ...registry import register
from ..base import DeviceParams, Modality
from .texture import cell_texture

__all__ = ["Confocal", "ConfocalParams", "ConfocalFrame"]

#: Largest side of the tissue tile (px): 8192² float32 is 256 MiB.
MAX_TILE_PX = 8192


@dataclass
class ConfocalFrame:
    """One confocal image.

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the tissue frame in the probe frame.
    image : ndarray of float32, shape (n, n)
        Intensities (about 0 … 1), 0 outside the circular field of view.
    pixel_size : float
        Side of one image pixel on the tissue (m).
    lost : str
        Why nothing of the tissue is imaged ("" when it is): off the surface, off the textured tile.
    """

    t: float
    cTo: np.ndarray
    image: np.ndarray
    pixel_size: float
    lost: str = ""


class ConfocalParams(DeviceParams):
    type: Literal["confocal"] = "confocal"
    default_rate_hz = 30.0
    fov: float = Field(0.0005, ge=1e-4, le=0.002, description="diameter of the circular field of view on the "
                                                               "tissue (m, `fov_mm` allowed), 0.1 … 2 mm")
    image_px: int = Field(240, ge=64, le=512, description="image side (px), the field of view's diameter")
    cell_size: float = Field(1.5e-5, ge=2e-6, le=1e-4, description="size of the texture's cells (m), 2 … 100 µm")
    tissue_size: float = Field(0.006, ge=0.001, le=0.02,
                               description="side of the textured tissue tile, centred on the tissue frame's "
                                           f"origin (m), 1 … 20 mm; at most {MAX_TILE_PX} image pixels "
                                           "(4 B each)")
    noise: float = Field(0.02, ge=0.0, le=1.0, description="std of the additive Gaussian image noise "
                                                           "(intensity units, the texture spans 0 … 1)")
    depth_of_field: float = Field(5e-5, gt=0.0, le=1e-3,
                                  description="the tissue surface is imaged within this distance of the probe's "
                                              "tip (m), beyond it the image is lost")
    mosaic_radius: float = Field(0.0012, gt=0.0, le=0.01,
                                 description="radius of the planned mosaic around the first image (m): its "
                                             "coverage and holes are counted inside")

    @model_validator(mode="after")
    def _tile(self):
        side = round(self.tissue_size * self.image_px / self.fov)
        if side > MAX_TILE_PX:
            raise ValueError(f"tissue_size / (fov / image_px) ≤ {MAX_TILE_PX} px (4 B each), not {side}: a "
                             "smaller tile, a wider field of view or fewer pixels")
        return self


@register("modality", "confocal")
class Confocal(Modality):
    """Confocal endomicroscope: the tissue's cell texture sampled in a disc at the probe's tip.

    The tissue frame's plane ``z = 0`` is its surface and holds a texture tile
    (:func:`~medvs.modality.confocal.texture.cell_texture`) of side
    ``tissue_size``, at the image's pixel size. Image pixel ``(u, v)`` sees the
    tissue point under ``((u − c) δ, (v − c) δ, 0)`` of the probe frame
    (``c = (n − 1)/2``, ``δ = fov / n``): its x, y in the tissue frame, through
    ``oTc = cTo⁻¹``, index the tile, sampled bilinearly by ``cv2.warpAffine``.
    A contact probe is perpendicular to the surface, so the tilt is left out.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> probe = Confocal(ConfocalParams(tissue_size=0.002), load_phantom("stomach_wall"), np.random.default_rng(0))
    >>> f = probe.acquire(T_from_pose([0, 0, 0], [np.pi, 0, 0]), 0.0)
    >>> f.image.shape, f.lost, round(f.pixel_size * 1e6, 3)
    ((240, 240), '', 2.083)
    """

    Params = ConfocalParams
    frame_type = ConfocalFrame

    def __init__(self, params: ConfocalParams, phantom, rng):
        super().__init__(params, phantom, rng)
        n = params.image_px
        self.pixel_size = params.fov / n
        side = int(round(params.tissue_size / self.pixel_size))
        self.tile = cell_texture(side, params.cell_size / self.pixel_size, rng)
        c = (n - 1) / 2.0
        yy, xx = np.mgrid[:n, :n]
        self.mask = ((xx - c) ** 2 + (yy - c) ** 2 <= (n / 2.0) ** 2).astype(np.float32)

    def frame_bytes(self, video: bool = False) -> int:
        """An image, its noise and the warp's buffers: ≈ 16 B a pixel (the tile is held once)."""
        return 16 * self.params.image_px ** 2

    def acquire(self, cTo, t, ideal=False) -> ConfocalFrame:
        """The image of the tissue at pose ``cTo`` (probe frame), noise-free when ``ideal``."""
        import cv2

        p, n, d = self.params, self.params.image_px, self.pixel_size
        oTc = inverse(cTo)
        N = len(self.tile)
        lost = ""
        if abs(oTc[2, 3]) > p.depth_of_field:
            lost = f"the probe's tip is {abs(oTc[2, 3]) * 1e3:.2f} mm from the tissue surface"
        elif np.any(np.abs(oTc[:2, 3]) + p.fov / 2 > N * d / 2):
            lost = "the field of view leaves the textured tissue tile"
        if lost:
            return ConfocalFrame(t, cTo, np.zeros((n, n), np.float32), d, lost)
        # Texture index (col, row) = A (u, v) + b: pixel → probe frame → tissue frame → tile.
        A = oTc[:2, :2]
        b = (oTc[:2, 3] - A @ np.full(2, (n - 1) / 2.0 * d)) / d + (N - 1) / 2.0
        M = np.hstack([A, b[:, None]])
        img = cv2.warpAffine(self.tile, M, (n, n), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        if p.noise > 0 and not ideal:
            # OpenCV's generator, seeded from the device's stream (same seed, same images): 4 times
            # numpy's standard_normal on 240² pixels, half the step's budget.
            cv2.setRNGSeed(int(self.rng.integers(2 ** 31)))
            img += cv2.randn(np.empty((n, n), np.float32), 0.0, p.noise)
        img *= self.mask
        return ConfocalFrame(t, cTo, img, d)

    def view(self, frame, features, frame_star):
        """The image in grey levels, black outside the field of view."""
        g = np.clip(frame.image * 255.0, 0, 255).astype(np.uint8)
        return np.repeat(g[:, :, None], 3, axis=2)

    def view_scale(self) -> tuple:
        """``(mm per px, note)``: the image is orthographic, one scale for the whole disc."""
        return self.pixel_size * 1e3, f"FOV {self.params.fov * 1e3:.2f} mm"

    def arrays(self, frame) -> dict:
        """``image``: the float32 intensities."""
        return {"image": frame.image}

    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """``mosaic<suffix>.png``: the mosaic at the measured positions beside the true coverage and its holes
        (their numbers in ``mosaic<suffix>.json``); ``scan_path<suffix>.png``: the measured and the true
        paths of the probe on the tissue. Needs a ``confocal_position`` feature."""
        from .mosaic import plot_mosaic, plot_paths, scan, write_metrics

        if "confocal_x" not in log.labels:   # no position measured: nothing to paste the frames at
            return []
        sc = scan(self, log, name, frame_star, frame_at)
        write_metrics(sc, folder / f"mosaic{suffix}.json")
        scans = [("probe", sc)]
        return [plot_mosaic(scans, title, folder / f"mosaic{suffix}.png"),
                plot_paths(scans, title, folder / f"scan_path{suffix}.png")]
