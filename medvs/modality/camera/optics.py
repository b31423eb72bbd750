"""The endoscope's tip light on the rendered surface: normals from depth, inverse-square fall-off, wet highlights.

Everything is in the camera frame (x right, y down, z forward, m). A pixel
``(u, v)`` with ``x = (u − cx)/fx``, ``y = (v − cy)/fy`` sees ``P = Z (x, y, 1)``.

Normals from depth. With ``W = 1/Z``, a plane ``n·P = δ`` has
``W = n·(x, y, 1)/δ``, affine in the pixel, so central differences of ``W``
are exact on every planar facet (TinyRenderer interpolates depth linearly in
screen space). Hence::

    A = fx ∂W/∂u,  B = fy ∂W/∂v,  C = W − x A − y B,   N = (A, B, C) = n/δ,   N·P = 1

and the unit normal towards the camera is ``n = −N/|N|``. Differences are only
taken between pixels of the same body whose depths differ by less than a
surface at 80° incidence would give (one-sided at an edge), so silhouettes and
markers get no rims.

Light ``k`` at ``L`` (camera frame), radiant intensity ``I`` on its axis ``+z``,
emission lobe ``cos^me ψ``; ``l = (L − P)/r``, ``v = −P/|P|``, ``h = (l + v)/|l + v|``::

    L_o = Σ_k I cos^me ψ / r² [ρ_d max(0, n·l)/π + F0 (m + 8)/(8π) max(0, n·h)^m max(0, n·l)]

with the Blinn–Phong exponent ``m = 2/α² − 2`` of the roughness ``α`` (Walter et
al. 2007). Every term is a scalar map from ``N·P = 1``: ``n·l = (1 − N·L)/(|N| r)``,
``n·v = 1/(|N| |P|)``, ``l·v = (|P|² − L·P)/(r |P|)``, ``cos ψ = (Z − L_z)/r``.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydantic import Field

from ...scenario.base import NonNegFloat, StrictModel, Vec3

__all__ = ["TipLight", "Shading", "normals_from_depth", "shade", "pixel_rays", "blinn_phong_exponent"]

#: Steepest incidence (deg) at which neighbouring pixels still count as one surface (the edge rule).
EDGE_INCIDENCE_DEG = 80.0


class TipLight(StrictModel):
    """A point light at the endoscope's tip (a fibre bundle or an LED), shining along the optical axis."""

    position: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                           description="position in the camera frame (m); flexible scopes: 1–2 bundles "
                                       "2–4 mm off axis")
    intensity: float = Field(1.0, gt=0.0, le=1e6,
                             description="radiant intensity on its axis (relative units: 1 lights a white "
                                         "wall at 40 mm to about half the sensor's full well, docs/devices.md), "
                                         "≤ 10⁶")
    lobe: NonNegFloat = Field(1.0, le=100.0, description="emission profile exponent m_e of cos^m_e ψ: 0 "
                                                         "isotropic, 1 a Lambertian LED, ≤ 100")


def blinn_phong_exponent(roughness):
    """Blinn–Phong exponent ``m = 2/α² − 2`` of the roughness ``α`` (Walter et al. 2007).

    Examples
    --------
    >>> float(np.round(blinn_phong_exponent(0.1), 9)), float(blinn_phong_exponent(1.0))
    (198.0, 0.0)
    """
    return 2.0 / np.square(roughness) - 2.0


def pixel_rays(camera):
    """Normalised coordinates ``x, y`` of every pixel of ``camera`` (pinhole), float32 maps (h, w).

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> x, y = pixel_rays(CameraModel(300, 300, 160, 120, 320, 240))
    >>> float(x[120, 160]), round(float(y[0, 160]), 6), x.shape
    (0.0, -0.4, (240, 320))
    """
    u = (np.arange(camera.width, dtype=np.float32) - np.float32(camera.cx)) / np.float32(camera.fx)
    v = (np.arange(camera.height, dtype=np.float32) - np.float32(camera.cy)) / np.float32(camera.fy)
    return np.broadcast_to(u, (camera.height, camera.width)), np.broadcast_to(v[:, None], (camera.height,
                                                                                          camera.width))


def _derivative(W, Z, seg, axis, tol):
    """∂W along ``axis`` (per pixel), central where both neighbours are the same surface, else one-sided, else 0."""
    pad = [(1, 1) if a == axis else (0, 0) for a in range(2)]
    Wp, Zp = np.pad(W, pad, mode="edge"), np.pad(Z, pad, mode="edge")
    sp = np.pad(seg, pad, constant_values=-2)   # beyond the image: no neighbour
    sl = [slice(None)] * 2

    def at(a, k):
        sl[axis] = slice(k, a.shape[axis] - 2 + k)
        return a[tuple(sl)]

    Wl, Wr = at(Wp, 0), at(Wp, 2)
    ok_l = (at(sp, 0) == seg) & (np.abs(at(Zp, 0) - Z) < tol)
    ok_r = (at(sp, 2) == seg) & (np.abs(at(Zp, 2) - Z) < tol)
    return np.where(ok_l & ok_r, np.float32(0.5) * (Wr - Wl),
                    np.where(ok_r, Wr - W, np.where(ok_l, W - Wl, np.float32(0.0))))


def normals_from_depth(Z, seg, camera):
    """``N = (A, B, C) = n/δ`` of every pixel's facet ``n·P = δ`` from the depth map, such that ``N·P = 1``.

    Parameters
    ----------
    Z : ndarray, shape (h, w), float32
        Depth along the optical axis (m).
    seg : ndarray, shape (h, w), int32
        Body id per pixel: differences never cross two bodies.
    camera : CameraModel
        The pinhole the maps are on.

    Returns
    -------
    (A, B, C) : three float32 maps (h, w), 1/m
        The unit normal towards the camera is ``−N/|N|``.

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> x, y = pixel_rays(cam)
    >>> n, delta = np.array([0.0, 0.5, -np.sqrt(0.75)]), -0.04      # a wall tilted 30°, 40 mm away
    >>> Z = (delta / (n[0] * x + n[1] * y + n[2])).astype(np.float32)
    >>> A, B, C = normals_from_depth(Z, np.zeros(Z.shape, np.int32), cam)
    >>> N = np.array([A[60, 80], B[60, 80], C[60, 80]])
    >>> bool(np.allclose(-N / np.linalg.norm(N), n, atol=1e-4))
    True
    """
    W = np.float32(1.0) / Z
    # A surface at EDGE_INCIDENCE_DEG moves Z by footprint·tan(incidence) a pixel: a larger step is an edge.
    tol = Z * np.float32(3.0 * np.tan(np.radians(EDGE_INCIDENCE_DEG)) / min(camera.fx, camera.fy))
    x, y = pixel_rays(camera)
    A = np.float32(camera.fx) * _derivative(W, Z, seg, 1, tol)
    B = np.float32(camera.fy) * _derivative(W, Z, seg, 0, tol)
    return A, B, W - x * A - y * B


class Shading(NamedTuple):
    """Colour-independent factors of the radiance, float32 maps (h, w), 0 where nothing is seen.

    The radiance of a surface of diffuse albedo ρ_d is ``rho_d · diffuse + specular``.

    Attributes
    ----------
    diffuse : ndarray
        ``Σ I cos^me ψ max(0, n·l)/(π r²)``.
    specular : ndarray
        ``Σ I cos^me ψ F0 (m + 8)/(8π) max(0, n·h)^m max(0, n·l)/r²``.
    lobe : ndarray
        ``max(0, n·h)^m`` of the first light (where its highlight is).
    """

    diffuse: np.ndarray
    specular: np.ndarray
    lobe: np.ndarray


def shade(Z, seg, camera, lights, F0, m):
    """The tip lights' :class:`Shading` of the surface each pixel sees.

    Parameters
    ----------
    Z, seg : ndarray, shape (h, w)
        Depth (m, float32) and body id (int32, −1 nothing), as :func:`~medvs.modality.camera.render.render_buffers` gives.
    camera : CameraModel
        The pinhole canvas of the maps.
    lights : list of TipLight
    F0, m : ndarray, shape (h, w), float32
        Specular reflectance at normal incidence and Blinn–Phong exponent of each pixel's material.

    Returns
    -------
    Shading

    Examples
    --------
    >>> from medvs.modality.camera.model import CameraModel
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> Z = np.full((240, 320), 0.04, np.float32)           # a wall facing the tip at 40 mm
    >>> zero = np.zeros(Z.shape, np.float32)
    >>> s = shade(Z, np.zeros(Z.shape, np.int32), cam, [TipLight()], zero, zero)
    >>> round(float(s.diffuse[120, 160] * np.pi * 0.04 ** 2), 6)     # I/(π D²) at the centre
    1.0
    """
    x, y = pixel_rays(camera)
    A, B, C = normals_from_depth(Z, seg, camera)
    norm_N = np.sqrt(A * A + B * B + C * C)
    rho2 = np.float32(1.0) + x * x + y * y
    P2 = Z * Z * rho2                                    # |P|²
    norm_P = np.sqrt(P2)
    n_v = np.float32(1.0) / (norm_N * norm_P)
    seen = seg >= 0
    diffuse, specular = np.zeros_like(Z), np.zeros_like(Z)
    lobe = None
    for light in lights:
        L = np.asarray(light.position, dtype=np.float32)
        L_P = Z * (L[0] * x + L[1] * y + L[2])          # L·P
        r2 = P2 - 2 * L_P + np.float32(L @ L)
        r = np.sqrt(r2)
        n_l = np.maximum((np.float32(1.0) - (A * L[0] + B * L[1] + C * L[2])) / (norm_N * r), 0.0)
        l_v = (P2 - L_P) / (r * norm_P)
        n_h = np.maximum((n_l + n_v) / np.sqrt(np.maximum(2 + 2 * l_v, 1e-12)), 1e-6)
        emit = np.float32(light.intensity) * np.maximum((Z - L[2]) / r, 0.0) ** np.float32(light.lobe) / r2
        emit = np.where(seen, emit, np.float32(0.0)).astype(np.float32)
        lobe_k = np.exp(m * np.log(np.minimum(n_h, 1.0)))
        diffuse += emit * n_l / np.float32(np.pi)
        specular += emit * F0 * (m + 8) / np.float32(8 * np.pi) * lobe_k * n_l
        if lobe is None:
            lobe = np.where(seen, lobe_k, np.float32(0.0))
    return Shading(diffuse, specular, lobe)
