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


def _colour_levels(levels, color, vessel_color):
    """Each level's albedo in R, G and B: ``colour · T (1 − V) + vessel_color · V``, three (s, s) float32 arrays."""
    out = []
    for TV in levels:
        T, V = TV[..., 0], TV[..., 1]
        out.append([np.ascontiguousarray((c / 255.0 * T * (1 - V) + cv / 255.0 * V).astype(np.float32))
                    for c, cv in zip(color, vessel_color)])
    return out


#: Albedo charts made in this process, by (colour, texture JSON, body): every run of a study builds its
#: scene anew.
_MADE = {}
#: Most charts kept (≈ 17 MB each).
MAX_CHARTS = 12


def _charts(scene):
    """The scene's albedo charts, body id → pyramid of (R, G, B) levels, made on first use (textured bodies)."""
    charts = scene.cache.get("texture")
    if charts is None:
        charts = {}
        for body, (color, optics) in scene.materials.items():
            if optics.texture.kind == "none":
                continue
            key = (tuple(color), optics.texture.model_dump_json(), body)
            if key not in _MADE:
                if len(_MADE) >= MAX_CHARTS:
                    _MADE.pop(next(iter(_MADE)))
                _MADE[key] = _colour_levels(chart(optics.texture, body), color, optics.texture.vessel_color)
            charts[body] = _MADE[key]
        scene.cache["texture"] = charts
    return charts


def _sites(shape, channel):
    """The pixels that record each colour: list of (channel, (row slice, column slice)) — an RGGB Bayer
    mosaic when ``channel`` is None, else that channel at every pixel."""
    if channel is not None:
        return [(channel, (slice(None), slice(None)))]
    even, odd = slice(0, None, 2), slice(1, None, 2)
    return [(0, (even, even)), (1, (even, odd)), (1, (odd, even)), (2, (odd, odd))]


def albedo(scene, Z, seg, camera, cTo, channel=None, texture=True):
    """Diffuse albedo (0 … 1) of every pixel in the colour it records, float32 (h, w).

    Parameters
    ----------
    scene : PhantomScene
        Its ``materials`` give each body's colour and texture.
    Z, seg : ndarray, shape (h, w)
        Depth (m) and body id of each pixel on the pinhole ``camera``.
    cTo : ndarray, shape (4, 4)
        Pose of the phantom frame in the camera frame (the texture's frame).
    channel : int or None
        None: each pixel's colour in the RGGB Bayer mosaic (:func:`~medvs.modality.camera.sensor.bayer_sites`);
        0, 1 or 2: red, green or blue at every pixel.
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
    >>> red = albedo(scene, b.Z, b.seg, cam, cTo, channel=0)
    >>> round(float(np.median(red[b.seg == 2])), 1), round(215 / 255, 1)   # mottled around the mucosa's red
    (0.8, 0.8)
    """
    import cv2

    from .sensor import bayer_sites

    table = _table(scene)
    flat = seg * 3
    flat += 3                                          # table row 0 is nothing seen (seg −1)
    flat += bayer_sites(*seg.shape) if channel is None else channel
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
        size = np.float32(len(levels[level][0]))        # square charts
        maps = []
        for axis in (0, 1):                             # X_o, Y_o of the seen point P = Z (x, y, 1), in texels
            m = np.add.outer(k * (R[axis, 1] * yv + R[axis, 2]), k * R[axis, 0] * xu).astype(np.float32)
            m *= Z
            m += np.float32(k * t[axis])
            m -= np.floor(m * (1 / size)) * size        # into the chart: remap's fast path, 3× the wrap's
            maps.append(m)
        textured = np.empty_like(rho)
        for c, sites in _sites(seg.shape, channel):    # each colour's chart at the pixels recording it
            mx, my = (np.ascontiguousarray(m[sites]) for m in maps)
            textured[sites] = cv2.remap(levels[level][c], mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        np.copyto(rho, textured, where=mine)
    return rho


def _table(scene):
    """Each body's colour (0 … 1) as a flat float32 table indexed by 3 (seg + 1) + channel."""
    table = scene.cache.get("albedo")
    if table is None:
        ids = sorted(scene.materials)
        rows = np.zeros((max(ids, default=-1) + 2, 3), np.float32)
        for body in ids:
            rows[body + 1] = np.asarray(scene.materials[body][0]) / 255.0
        table = scene.cache["albedo"] = rows.ravel()
    return table
