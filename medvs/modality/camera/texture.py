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
    """Periodic vessel mask (0 … 1): ``count`` smooth random walks of random width, each with a few thinner
    branches, drawn wrapped onto an n×n chart; half of them lie deeper: fainter and more blurred."""
    import cv2

    deep, superficial = np.zeros((n, n), np.uint8), np.zeros((n, n), np.uint8)

    def walk(start, heading, steps, width, shade):
        heading = heading + np.cumsum(rng.normal(0, 0.25, steps))
        pts = start + np.cumsum(step_px * np.column_stack([np.cos(heading), np.sin(heading)]), 0)
        for dx in (-n, 0, n):        # the copies shifted by a period make the chart wrap
            for dy in (-n, 0, n):
                poly = np.round((pts + (dx, dy)) * 16).astype(np.int32)   # 4 fractional bits
                cv2.polylines(canvas, [poly], False, shade, max(1, int(round(width))), cv2.LINE_AA, shift=4)
        return pts, heading

    for k in range(count):
        canvas = deep if k % 2 else superficial
        width, shade = rng.uniform(0.4, 1.5) * width_px * (2 if canvas is deep else 1), int(rng.uniform(120, 255))
        pts, heading = walk(rng.uniform(0, n, 2), rng.uniform(0, 2 * np.pi), int(rng.integers(20, 60)), width, shade)
        for i in rng.integers(0, len(pts), 4):
            walk(pts[i], heading[i] + rng.choice([-1, 1]) * rng.uniform(0.5, 1.2), int(rng.integers(5, 25)),
                 0.5 * width, shade)

    def blurred(canvas, sigma):   # GaussianBlur has no wrapping border: pad by a period's edge first
        pad = int(3 * sigma) + 1
        wrapped = cv2.copyMakeBorder(canvas.astype(np.float32) / 255.0, pad, pad, pad, pad, cv2.BORDER_WRAP)
        return cv2.GaussianBlur(wrapped, (0, 0), sigma)[pad:-pad, pad:-pad]

    return np.maximum(blurred(superficial, 0.8), 0.6 * blurred(deep, 4.0))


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
        width = 2.0
    else:                            # parenchyma: fine lobules, few large vessels
        mottle = _band_noise(rng, n, cell, 2.0)
        width = 6.0
    area_cm2 = (n * PITCH * 100) ** 2
    count = int(round(texture.vessel_density * area_cm2 * (0.5 if texture.kind == "mucosa" else 0.15)))
    T = 1.0 + texture.contrast * np.clip(mottle / 2.5, -1.0, 1.0)
    V = 0.7 * _vessels(rng, n, count, width, 8.0) if count else np.zeros((n, n))
    levels = [cv2.merge([T.astype(np.float32), V.astype(np.float32)])]
    while levels[-1].shape[0] > SMALLEST:
        levels.append(cv2.resize(levels[-1], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))
    return levels


#: Charts made in this process, by (texture JSON, seed): every run of a study builds its scene anew.
_MADE = {}
#: Most charts kept (≈ 11 MB each).
MAX_CHARTS = 16


def _charts(scene):
    """The scene's charts, body id → pyramid, made on first use (textured bodies only)."""
    charts = scene.cache.get("texture")
    if charts is None:
        charts = {}
        for body, (_, optics) in scene.materials.items():
            if optics.texture.kind == "none":
                continue
            key = (optics.texture.model_dump_json(), body)
            if key not in _MADE:
                if len(_MADE) >= MAX_CHARTS:
                    _MADE.pop(next(iter(_MADE)))
                _MADE[key] = chart(optics.texture, body)
            charts[body] = _MADE[key]
        scene.cache["texture"] = charts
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

    table, vessel = _tables(scene)
    flat = seg * 3
    flat += sites                                      # table row 0 is nothing seen (seg −1)
    flat += 3
    rho = np.take(table, flat)
    if not texture:
        return rho
    oTc = np.linalg.inv(cTo)
    R, t = oTc[:3, :3], oTc[:3, 3]
    xu = (np.arange(camera.width) - camera.cx) / camera.fx
    yv = (np.arange(camera.height) - camera.cy) / camera.fy
    for body, levels in _charts(scene).items():
        mine = seg == body
        if not mine.any():
            continue
        sample = mine[::4, ::4]
        Zs = Z[::4, ::4][sample] if sample.any() else Z[mine]
        footprint = float(np.median(Zs)) / min(camera.fx, camera.fy)
        level = int(np.clip(np.round(np.log2(max(footprint / PITCH, 1.0))), 0, len(levels) - 1))
        k = 1.0 / (PITCH * 2 ** level)
        maps = []
        for row in (0, 1):                                # X_o, Y_o of the seen point P = Z (x, y, 1), in texels
            m = np.add.outer(k * (R[row, 1] * yv + R[row, 2]), k * R[row, 0] * xu).astype(np.float32)
            m *= Z
            m += np.float32(k * t[row])
            size = np.float32(levels[level].shape[1 - row])
            m -= np.floor(m * (1 / size)) * size          # into the chart: remap's fast path, 3× the wrap's
            maps.append(m)
        T, V = cv2.split(cv2.remap(levels[level], maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP))
        T *= rho                                          # ρ T (1 − V) + ρ_v V = ρ T + V (ρ_v − ρ T)
        V *= np.take(vessel, flat) - T
        T += V
        np.copyto(rho, T, where=mine)
    return rho


def _tables(scene):
    """Each body's colour and vessel colour (0 … 1) as flat float32 tables indexed by 3 (seg + 1) + channel."""
    tables = scene.cache.get("albedo")
    if tables is None:
        ids = sorted(scene.materials)
        table = np.zeros((max(ids) + 2, 3), np.float32)
        vessel = np.zeros_like(table)
        for body in ids:
            color, optics = scene.materials[body]
            table[body + 1] = np.asarray(color) / 255.0
            vessel[body + 1] = np.asarray(optics.texture.vessel_color) / 255.0
        tables = scene.cache["albedo"] = table.ravel(), vessel.ravel()
    return tables
