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
#: Closest a surface point counts as being to a light (m): a light placed on the tissue stays finite.
MIN_RANGE = 1e-4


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


def _edge_pixels(Z, seg, tol):
    """Rows and columns of the pixels whose 4-neighbours are not all the same surface (another body,
    a depth step over ``tol``): where central differences are not taken."""
    import cv2

    segf = seg.astype(np.float32)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    edge = cv2.dilate(segf, cross) != cv2.erode(segf, cross)
    for du, dv in ((1, 0), (0, 1)):
        edge |= np.abs(cv2.Sobel(Z, cv2.CV_32F, du, dv, ksize=1, borderType=cv2.BORDER_REPLICATE)) > 2 * tol
    return np.nonzero(edge)


def _one_sided(d, W, Z, seg, tol, v, u, axis):
    """Redo ``d`` = ∂W along ``axis`` (1: u, 0: v) at the pixels ``(v, u)``: central where both neighbours
    are the same surface (same body, depth within ``tol``), else one-sided, else 0."""
    h, w = W.shape
    i, n, step = (u, w, 1) if axis == 1 else (v, h, w)
    at = v * w + u                                   # flat indices: one gather per array
    lo, hi = at - step * (i > 0), at + step * (i < n - 1)
    Wf, Zf, sf = W.ravel(), Z.ravel(), seg.ravel()
    Wc, Zc, sc, tc = Wf[at], Zf[at], sf[at], tol.ravel()[at]
    ok_l = (i > 0) & (sf[lo] == sc) & (np.abs(Zf[lo] - Zc) < tc)
    ok_r = (i < n - 1) & (sf[hi] == sc) & (np.abs(Zf[hi] - Zc) < tc)
    Wl, Wr = Wf[lo], Wf[hi]
    d.ravel()[at] = np.where(ok_l & ok_r, 0.5 * (Wr - Wl), np.where(ok_r, Wr - Wc, np.where(ok_l, Wc - Wl, 0.0)))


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
    import cv2

    W = np.float32(1.0) / Z
    # A surface at EDGE_INCIDENCE_DEG moves Z by footprint·tan(incidence) a pixel: a larger step is an edge.
    tol = Z * np.float32(3.0 * np.tan(np.radians(EDGE_INCIDENCE_DEG)) / min(camera.fx, camera.fy))
    v, u = _edge_pixels(Z, seg, tol)
    A, B = (cv2.Sobel(W, cv2.CV_32F, du, 1 - du, ksize=1, scale=0.5, borderType=cv2.BORDER_REPLICATE)
            for du in (1, 0))
    A[:, [0, -1]] *= 2   # the replicated border made these half the one-sided difference
    B[[0, -1], :] *= 2
    _one_sided(A, W, Z, seg, tol, v, u, 1)
    _one_sided(B, W, Z, seg, tol, v, u, 0)
    A *= np.float32(camera.fx)
    B *= np.float32(camera.fy)
    x, y = pixel_rays(camera)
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
    import cv2

    x, y = pixel_rays(camera)
    A, B, C = normals_from_depth(Z, seg, camera)
    norm_N = cv2.magnitude(cv2.magnitude(A, B), C)
    P2 = x * x
    P2 += y * y
    P2 += 1.0
    P2 *= Z
    P2 *= Z                                              # |P|² = Z² ρ²
    norm_P = np.sqrt(P2)
    n_v = norm_N * norm_P
    np.reciprocal(n_v, out=n_v)                          # n·v = 1/(|N| |P|)
    seen = seg >= 0
    spec_scale = m + np.float32(8)
    spec_scale *= F0
    spec_scale *= np.float32(1 / (8 * np.pi))
    diffuse, specular = np.zeros_like(Z), np.zeros_like(Z)
    lobe = None
    for light in lights:
        L = np.asarray(light.position, dtype=np.float32)
        if not L.any():      # at the optical centre: l = v, so n·l = n·h = n·v, r = |P|
            r2, n_l, n_h, cos_psi = P2, n_v, n_v, Z / norm_P
        else:
            L_P = Z * (L[0] * x + L[1] * y + L[2])          # L·P
            r2 = np.maximum(P2 - 2 * L_P + np.float32(L @ L), np.float32(MIN_RANGE ** 2))
            r = np.sqrt(r2)
            n_l = np.maximum((np.float32(1.0) - (A * L[0] + B * L[1] + C * L[2])) / (norm_N * r), 0.0)
            l_v = (P2 - L_P) / (r * norm_P)
            n_h = (n_l + n_v) / np.sqrt(np.maximum(2 + 2 * l_v, np.float32(1e-12)))
            cos_psi = np.maximum((Z - L[2]) / r, 0.0)
        emit = np.float32(light.intensity) / r2
        if light.lobe:
            emit *= cos_psi if light.lobe == 1 else cos_psi ** np.float32(light.lobe)
        emit *= n_l
        lobe_k = np.log(np.maximum(n_h, np.float32(1e-6)))
        lobe_k *= m
        np.exp(lobe_k, out=lobe_k)                           # max(0, n·h)^m
        diffuse += emit * np.float32(1 / np.pi)
        specular += emit * spec_scale * lobe_k
        if lobe is None:
            lobe = lobe_k
    diffuse *= seen
    specular *= seen
    lobe *= seen
    return Shading(diffuse, specular, lobe)
