"""Procedural tissue texture fixed in the phantom frame: mucosal mottling, vessels, colour variation.

Each textured body gets a periodic chart of ``CHART_PX``² texels of ``PITCH``
(≈ 10 cm a period), made once per scene from its :class:`~medvs.phantom.phantom.Texture`
and seeded (its ``seed`` and the body id), with two channels: the mottling
``T = 1 + contrast · fBm`` and the vessel mask ``V`` (0 … 1). The chart lies in
the phantom's x–y plane: the pixel seeing the camera-frame point ``P`` samples
it at ``X_o = oTc P`` (``cv2.remap``, bilinear, wrapping), so the pattern moves
with the tissue when the phantom moves and is the same seen from any pose. The
albedo is ``colour · T · (1 − V) + vessel_color · V``.

Anti-aliasing: the charts are kept as a pyramid (2× area averages, still
periodic) and each frame samples the level whose texel matches the pixel
footprint ``Z/f`` at the textured pixels' median depth.
"""
from __future__ import annotations

import numpy as np

__all__ = ["chart", "albedo", "CHART_PX", "PITCH"]

#: Side of a chart (texels) and its texel (m): one period covers 102.4 mm.
CHART_PX = 1024
PITCH = 1e-4
#: Smallest pyramid level (texels a side).
SMALLEST = 32


def _band_noise(rng, n, period_px, slope):
    """Periodic noise of unit std: white noise shaped by a ring at ``1/period_px`` plus a 1/f^slope tail."""
    k = np.fft.fftfreq(n)
    kr = np.hypot(k[:, None], k[None, :])
    kr[0, 0] = 1.0
    k0 = 1.0 / period_px
    spectrum = np.exp(-0.5 * ((kr - k0) / (0.5 * k0)) ** 2) + 0.3 * np.minimum(kr / k0, 1e3) ** -slope
    spectrum[0, 0] = 0.0
    field = np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * spectrum).real
    return field / field.std()


def _vessels(rng, n, count, width_px, step_px):
    """Periodic vessel mask (0 … 1): ``count`` smooth random walks, drawn wrapped onto an n×n chart."""
    import cv2

    canvas = np.zeros((n, n), np.uint8)
    for _ in range(count):
        steps = rng.integers(20, 60)
        heading = rng.uniform(0, 2 * np.pi) + np.cumsum(rng.normal(0, 0.25, steps))
        pts = rng.uniform(0, n, 2) + np.cumsum(step_px * np.column_stack([np.cos(heading), np.sin(heading)]), 0)
        width = max(1, int(round(rng.uniform(0.5, 1.5) * width_px)))
        for dx in (-n, 0, n):        # the copies shifted by a period make the chart wrap
            for dy in (-n, 0, n):
                poly = np.round((pts + (dx, dy)) * 16).astype(np.int32)   # 4 fractional bits
                cv2.polylines(canvas, [poly], False, 255, width, cv2.LINE_AA, shift=4)
    wrapped = cv2.copyMakeBorder(canvas.astype(np.float32) / 255.0, 4, 4, 4, 4, cv2.BORDER_WRAP)
    return cv2.GaussianBlur(wrapped, (0, 0), 1.0)[4:-4, 4:-4]   # GaussianBlur has no wrapping border


def chart(texture, seed):
    """The pyramid of a tissue's texture chart: list of float32 arrays (s, s, 2) of (T, V), level 0 first.

    Level ``k`` has texels of ``PITCH · 2^k``.

    Examples
    --------
    >>> from medvs.phantom.phantom import Texture
    >>> levels = chart(Texture(), 0)
    >>> levels[0].shape, len(levels), round(float(levels[0][..., 0].mean()), 1)
    ((1024, 1024, 2), 6, 1.0)
    """
    import cv2

    rng = np.random.default_rng([texture.seed, seed])
    n = CHART_PX
    cell = texture.scale / PITCH
    if texture.kind == "mucosa":     # polygonal areae between grooves, and a finer pit pattern
        areae = _band_noise(rng, n, cell, 1.0)
        mottle = 0.6 * (1.0 - 2.0 * np.abs(np.tanh(areae))) + 0.4 * _band_noise(rng, n, cell / 4, 1.5)
        width = 2.5
    else:                            # parenchyma: fine lobules, few large vessels
        mottle = _band_noise(rng, n, cell, 2.0)
        width = 6.0
    area_cm2 = (n * PITCH * 100) ** 2
    count = int(round(texture.vessel_density * area_cm2 * (1.0 if texture.kind == "mucosa" else 0.3)))
    T = 1.0 + texture.contrast * np.clip(mottle / 2.5, -1.0, 1.0)
    V = 0.8 * _vessels(rng, n, count, width, 8.0) if count else np.zeros((n, n))
    levels = [cv2.merge([T.astype(np.float32), V.astype(np.float32)])]
    while levels[-1].shape[0] > SMALLEST:
        levels.append(cv2.resize(levels[-1], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))
    return levels


def _charts(scene):
    """The scene's charts, body id → pyramid, made on first use (textured bodies only)."""
    charts = scene.cache.get("texture")
    if charts is None:
        charts = scene.cache["texture"] = {body: chart(optics.texture, body)
                                           for body, (_, optics) in scene.materials.items()
                                           if optics.texture.kind != "none"}
    return charts


def albedo(scene, Z, seg, camera, cTo, sites, texture=True):
    """Diffuse albedo (0 … 1) of every pixel in its colour channel ``sites`` (0 R, 1 G, 2 B), float32 (h, w).

    Parameters
    ----------
    scene : PhantomScene
        Its ``materials`` give each body's colour and texture.
    Z, seg : ndarray, shape (h, w)
        Depth (m) and body id of each pixel on the pinhole ``camera``.
    cTo : ndarray, shape (4, 4)
        Pose of the phantom frame in the camera frame (the texture's frame).
    sites : ndarray, shape (h, w), uint8
        Which colour each pixel records (a Bayer mosaic, or one channel everywhere).
    texture : bool
        False: each body's flat colour.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.scene.scene import PhantomScene
    >>> from medvs.modality.camera.model import CameraModel
    >>> from medvs.modality.camera.render import render_buffers
    >>> scene, cam = PhantomScene(load_phantom("stomach_wall")), CameraModel(300, 300, 160, 120, 320, 240)
    >>> cTo = T_from_pose([0, 0, 0.04], [np.pi, 0, 0])
    >>> b = render_buffers(scene, cam, cTo)
    >>> red = albedo(scene, b.Z, b.seg, cam, cTo, np.zeros((240, 320), np.uint8))
    >>> round(float(np.median(red[b.seg == 2])), 1), round(215 / 255, 1)   # mottled around the mucosa's red
    (0.8, 0.8)
    """
    import cv2

    ids = sorted(scene.materials)
    table = np.zeros((max(ids) + 2, 3), np.float32)   # row 0: nothing seen (seg −1)
    vessel = np.zeros_like(table)
    for body in ids:
        color, optics = scene.materials[body]
        table[body + 1] = np.asarray(color) / 255.0
        vessel[body + 1] = np.asarray(optics.texture.vessel_color) / 255.0
    index = seg + 1
    rho = table[index, sites]
    if not texture:
        return rho
    charts = _charts(scene)
    for body, levels in charts.items():
        mine = seg == body
        if not mine.any():
            continue
        footprint = float(np.median(Z[mine])) / min(camera.fx, camera.fy)
        level = int(np.clip(np.round(np.log2(max(footprint / PITCH, 1.0))), 0, len(levels) - 1))
        oTc = np.linalg.inv(cTo)
        R, t = oTc[:3, :3].astype(np.float32), oTc[:3, 3].astype(np.float32)
        from .optics import pixel_rays

        x, y = pixel_rays(camera)
        s = np.float32(1.0 / (PITCH * 2 ** level))
        mx = (Z * (R[0, 0] * x + R[0, 1] * y + R[0, 2]) + t[0]) * s   # X_o, Y_o of the seen point, in texels
        my = (Z * (R[1, 0] * x + R[1, 1] * y + R[1, 2]) + t[1]) * s
        TV = cv2.remap(levels[level], mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        T, V = TV[..., 0], TV[..., 1]
        textured = rho * T * (1 - V) + vessel[index, sites] * V
        rho = np.where(mine, textured, rho)
    return rho
