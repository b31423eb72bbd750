"""The annulus of Palmieri et al. (2012): ``s = (u, v, d)``, the centre and major axis (px) of a circle's image.

A circle of known diameter ``D`` (a patch marker: the annulus's outer edge, a
polygon of many sides) images as an ellipse. Its centre ``(u, v)`` and
major axis ``d`` are those of the ellipse with the region's moments up to
order 2 (for a filled ellipse, that ellipse itself): ``(u, v) = K (xg, yg)``
and ``d = 4 f √λ``, λ the largest eigenvalue of the centred second moments
over the area, in normalised coordinates, and ``f = fx`` (the paper's square
pixels). Its interaction matrix is the chain rule on the moments' own
(Chaumette 2004), so it holds at any pose and for any robot. On a circle seen
face-on, parallel to the image at depth ``z``, it is

``L = [[−f/z, 0, ū/z, ...], [0, −f/z, v̄/z, ...], [0, 0, d/z, ...]]``,

``ū = u − cx``, ``v̄ = v − cy``: the paper's eq. 10 with the opposite sign,
since the paper's ``ẋ`` is the target's velocity seen from the camera and
medvs's twist is the camera's. Its depth comes, by default, from ``d`` itself
(``plane: diameter``): ``z = f D / d`` (eq. 12), the plane taken parallel to
the image; ``ideal``, ``desired``, ``pnp`` and ``homography`` give the plane as the other
moment features do.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...registry import register
from ...scenario.base import PositiveFloat
from ...sections.moments import central_moments, centroid, unit_moment
from .moments import PatchParams, _MomentFeature

__all__ = ["AnnulusFeature", "ellipse_axis"]


def ellipse_axis(m):
    """Major axis ``4 √λ`` of the ellipse of the moments ``m`` (same units as the coordinates) and its gradient.

    Where the ellipse is a circle (λ is a double eigenvalue), the largest
    eigenvalue has no gradient: a tilt either way lengthens one axis or the
    other. The gradient there is that of the mean eigenvalue, the average of
    the two one-sided ones, which is also the gradient along every motion that
    keeps the circle a circle (a translation of a circle parallel to the image).

    Parameters
    ----------
    m : ndarray, shape (k + 1, k + 1)
        Moments, k ≥ 2.

    Returns
    -------
    d : float
    G : ndarray, shape (k + 1, k + 1)
        ``∂d/∂m``.

    Examples
    --------
    >>> from medvs.geometry.polygon import polygon_moments
    >>> t = np.linspace(0, 2 * np.pi, 721)[:-1]
    >>> m = polygon_moments(np.c_[3 * np.cos(t), np.sin(t)], 2)    # an ellipse of semi-axes 3 and 1
    >>> round(ellipse_axis(m)[0], 4)                               # its major axis
    6.0
    """
    k = m.shape[0] - 1
    a = m[0, 0]
    mu, Gmu = central_moments(m)
    ga = unit_moment(0, 0, k)
    c20, c02, c11 = mu[2, 0] / a, mu[0, 2] / a, mu[1, 1] / a
    g20, g02, g11 = ((Gmu[p, q] - c * ga) / a for (p, q), c in (((2, 0), c20), ((0, 2), c02), ((1, 1), c11)))
    half = 0.5 * (c20 - c02)
    r = float(np.hypot(half, c11))
    lam = 0.5 * (c20 + c02) + r
    g = 0.5 * (g20 + g02)
    if r > 1e-9 * lam:
        g = g + (half * 0.5 * (g20 - g02) + c11 * g11) / r
    root = float(np.sqrt(lam))
    return 4.0 * root, (2.0 / root) * g


class AnnulusParams(PatchParams):
    type: Literal["annulus"] = "annulus"
    marker: str = Field(description="the patch marker of the phantom: the annulus's outer circle")
    diameter: PositiveFloat = Field(le=10.0, description="D, the circle's metric diameter (m), for the depth "
                                                         "z = f D / d of plane: diameter")
    plane: Literal["diameter", "ideal", "desired", "pnp", "homography"] = Field(
        "diameter", description="where the plane in L comes from: 'diameter' (the paper's: parallel to the "
                                "image at z = f D / d), or 'ideal', 'desired', 'pnp', 'homography' as for moment "
                                "features")


@register("feature", "annulus")
class AnnulusFeature(_MomentFeature):
    """Centre and major axis ``(u, v, d)`` (px) of the ellipse a circle images to (Palmieri et al. 2012).

    Where it fails (image mode): as the moment features; in the lit image the
    ring's segmented edge sits up to 1 px inside its flat one (demosaicing blurs
    it), so ``d`` reads up to 2 px short (icaro_target at 0.2 m: 93.9 px for 96).
    """

    Params = AnnulusParams
    dim = 3
    suffixes = ("u", "v", "d")
    units = ("px", "px", "px")

    def _plane(self, frame, m):
        if self.params.plane != "diameter":
            return super()._plane(frame, m)
        return 0.0, 0.0, ellipse_axis(m)[0] / self.params.diameter  # 1/z = d / (f D), in normalised units

    def _features(self, m):
        c, gc = centroid(m)
        d, gd = ellipse_axis(m)
        return np.append(c, d), np.concatenate([gc, gd[None]])

    def measure(self, frame):
        s, (G, m, plane) = super().measure(frame)
        cam = frame.camera
        scale = np.array([cam.fx, cam.fy, cam.fx])  # normalised → pixels
        return s * scale + np.array([cam.cx, cam.cy, 0.0]), (G * scale[:, None, None], m, plane)
