"""A target patch tracked in the image by template matching (Ott et al. 2011).

The feature is the image position ``s = (x, y)`` (normalised coordinates) of
a reference point of a patch: its image centroid when the template is
grabbed, then that point moved by the template's displacement, found by
normalised cross-correlation (``cv2.matchTemplate``, ``TM_CCOEFF_NORMED``)
in a window around its previous location, with a parabolic sub-pixel peak.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...registry import register
from ...sections.moments import centroid
from ...modality.camera.extract import highlight_mask
from ..base import parabola_peak
from .line import plane_in_camera
from .moments import PatchParams, _MomentFeature
from .point import point_interaction
from .pose_source import geometry_pose
from .relative_depth import relative_depth, track_homography

__all__ = ["TemplateFeature"]

#: Templates at least this many pixels on each side are first searched at half
#: resolution; smaller ones are cheap enough at full resolution.
COARSE_MIN = 32
#: Half-size (px) of the full-resolution refinement around the coarse match.
REFINE = 3
#: Growth (px) of the highlight mask the template leaves out: a wet patch's whitened rim around a highlight
#: is no brighter than the tissue around it, so highlight_mask's glow misses it (flexible_endoscope, lit:
#: the score stays ≥ 0.89 over the first 2 s with 8 px, falls to 0.6 without; 16 px leaves too little).
GLARE_GROW_PX = 8


class TemplateParams(PatchParams):
    type: Literal["template"] = "template"
    marker: str = Field(description="the patch marker of the phantom whose image is tracked")
    margin: int = Field(6, ge=0, le=200, description="surroundings included in the template around "
                                                     "the patch's box (px), ≤ 200")
    search_radius: int = Field(40, ge=REFINE, le=1000,
                               description=f"largest frame-to-frame motion searched (px), {REFINE} … 1000")
    min_score: float = Field(0.6, gt=-1.0, le=1.0, description="lowest correlation of a match; below it "
                                                               "the target is lost")
    highpass_px: float = Field(0.0, ge=0.0, le=50.0,
                               description="std (px) of the Gaussian blur taken off the grey image before "
                                           "matching, 0 (off) … 50: the lit image's shading and a highlight's "
                                           "glow; 8 for translation, 24 for ECC, whose basin of convergence "
                                           "needs the lower frequencies (docs/devices.md)")
    warp: Literal["translation", "homography"] = Field(
        "translation", description="translation: template matching; homography: ECC on the 8 parameters of "
                                   "a plane's homography, which also gives the relative depth Z/Z* (Ott et al.)")


def _pixel_centroid(m):
    """Centroid ``(m10, m01)/m00`` (px) of 4×4 pixel moments, shape (2,)."""
    return np.array([m[1, 0], m[0, 1]]) / m[0, 0]


def _gray(rgb):
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def masked_ncc(image, valid, template, tmask):
    """Normalised cross-correlation (``TM_CCOEFF_NORMED``) over the pixels valid in both the image and
    the template (Padfield 2012: six correlations of masked sums), shape (H − h + 1, W − w + 1).

    ``valid`` and ``tmask`` are uint8 masks (non-zero: used). Where the overlap has fewer than a quarter
    of the template's pixels, or no contrast, the score is −1.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> im = rng.integers(0, 255, (40, 40)).astype(np.uint8)
    >>> t = im[10:30, 12:32].copy()
    >>> valid = np.full(im.shape, 255, np.uint8); valid[15:20, 15:25] = 0; im[15:20, 15:25] = 255
    >>> R = masked_ncc(im, valid, t, np.full(t.shape, 255, np.uint8))
    >>> np.unravel_index(np.argmax(R), R.shape), round(float(R.max()), 6)
    ((np.int64(10), np.int64(12)), 1.0)
    """
    import cv2

    I = image.astype(np.float32) / np.float32(255)
    Mi = (valid > 0).astype(np.float32)
    T = template.astype(np.float32) / np.float32(255)
    Mt = (tmask > 0).astype(np.float32)
    I, T = I * Mi, T * Mt

    def corr(a, b):
        return cv2.matchTemplate(a, b, cv2.TM_CCORR).astype(np.float64)

    n = corr(Mi, Mt)
    sT, sI = corr(Mi, T), corr(I, Mt)
    sTT, sII, sTI = corr(Mi, T * T), corr(I * I, Mt), corr(I, T)
    with np.errstate(divide="ignore", invalid="ignore"):
        num = sTI - sT * sI / n
        den = np.sqrt(np.maximum(sTT - sT * sT / n, 0.0) * np.maximum(sII - sI * sI / n, 0.0))
        R = num / den
    R[~(n >= 0.25 * Mt.sum()) | ~(den > 1e-9) | ~np.isfinite(R)] = -1.0
    return np.clip(R, -1.0, 1.0).astype(np.float32)


def _ncc(image, valid, template, tmask):
    """``TM_CCOEFF_NORMED`` of the template (masked by ``tmask`` or None) over the image, the image's
    invalid pixels (``valid`` == 0) left out when there are any."""
    import cv2

    if valid is None or valid.all():
        return cv2.matchTemplate(image, template, cv2.TM_CCOEFF_NORMED, mask=tmask)
    return masked_ncc(image, valid, template, np.full(template.shape, 255, np.uint8) if tmask is None else tmask)


def _gray_without_glare(rgb, highpass=0.0):
    """The grey image the template is matched on, and the highlight mask (uint8, grown by
    :data:`GLARE_GROW_PX`): highlights set to the median grey of the rest, then, if ``highpass`` (px)
    is not 0, high-passed (minus its Gaussian blur of that std, plus 128)."""
    import cv2

    rgb = np.ascontiguousarray(rgb)
    g, glare = _gray(rgb), highlight_mask(rgb)
    if glare.any():
        k = 2 * GLARE_GROW_PX + 1
        glare = cv2.dilate(glare, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    if glare.any() and (glare == 0).any():
        g[glare > 0] = np.median(g[glare == 0])
    if not highpass:
        return g, glare
    # High-pass: the tip light's shading and a highlight's glow are smooth, the patch's outline and texture not.
    f = g.astype(np.float32)
    g = np.clip(f - cv2.GaussianBlur(f, (0, 0), highpass) + 128, 0, 255).astype(np.uint8)
    return g, glare


@register("feature", "template")
class TemplateFeature(_MomentFeature):
    """Position (x, y) of a patch tracked by template matching, in normalised coordinates.

    **Image frames** (``frame.image`` set): the template (grey levels) is
    grabbed from the *first* image frame :meth:`measure` sees, around the
    patch: the box of its ellipse of inertia (the ellipse with the patch's
    second-order moments) grown by ``margin``. The reference point is the
    patch centroid ``(m10, m01)/m00`` of ``frame.patch_moments_px`` in that
    frame. In teach-by-showing runs that first frame is the *desired* one:
    this is intended (the surgeon shows the target once, as in Ott et al.), so
    ``search_radius`` must then cover the image motion between the desired and
    the start views. Afterwards ``s`` is the reference point plus the
    template's displacement, searched within ±``search_radius`` px of its
    previous location; the template is never updated (no drift), so large
    rotations about the optical axis or scale changes lower the score. The
    tracked point then follows a fixed point of the surface (to the matching's
    accuracy, a few hundredths of a pixel to a few tenths), and ``L`` is
    :func:`~medvs.feature.camera.point.point_interaction` at ``(x, y)`` with ``Z``
    the depth of the patch plane along that ray (the pose that ``plane`` names: true, desired or PnP).

    **Ideal frames** (``frame.image`` None, e.g. ``ideal`` mode or the
    desired frame of a ``pose`` reference): ``s`` is the patch centroid, so
    the same scenario runs in both modes. An image centroid does not move
    like an image point (perspective: the rotation columns differ by
    ``4 μ11/m00`` and ``4 μ20/m00`` terms), so ``L`` is then the exact
    centroid interaction of :class:`~medvs.feature.camera.moments.MomentCentroidFeature`
    (exact for an undistorted camera).

    **Homography tracking** (``warp: homography``): instead of a translation,
    the template is registered by the 8 parameters of a homography (ECC,
    :func:`~medvs.feature.camera.relative_depth.track_homography`, started from
    the previous frame's), so the patch may grow, shrink and tilt (the depth
    changes of Ott et al.); ``s`` is the reference point mapped by it, and
    :attr:`depth_ratio` is ``Z/Z*`` of that point
    (:func:`~medvs.feature.camera.relative_depth.relative_depth`, exact for a
    planar patch and the believed intrinsics, without lens distortion).

    Raises :class:`FeatureLost` when the patch is not visible in the grab
    frame, the best correlation is below ``min_score`` (occluded, out of the
    window, changed appearance), or the peak lies on the edge of the search
    window (moved by more than ``search_radius`` px, or reaching the image
    border).

    **Highlights** (every channel ≥ :data:`~medvs.modality.camera.extract.HIGHLIGHT_DN`,
    :func:`~medvs.modality.camera.extract.highlight_mask`): the template's
    highlight pixels at grab time are left out of the correlation
    (``cv2.matchTemplate``'s ``mask``), so a reflection present then is not
    locked into the template; in the search window, highlight pixels are left
    out of the correlation too (:func:`masked_ncc`, over the pixels valid in
    both; set to the window's median grey for ECC). The patch's box comes
    from ``frame.patch_moments_px``, i.e. the device's (robust) segmentation.

    Notes
    -----
    Templates of at least :data:`COARSE_MIN` px a side are searched at half
    resolution (``cv2.pyrDown``) then refined at full resolution within
    ±:data:`REFINE` px: about 0.3-0.6 ms a frame at 320×240 with the default
    40 px radius, for templates of 50-110 px.

    Where it fails: a highlight covering most of the patch leaves too few
    pixels of texture to correlate (the score falls below ``min_score``: the
    target is lost, never mistaken); under the tip light the patch's shading
    changes as the tip moves, which ``TM_CCOEFF_NORMED`` absorbs only as a gain
    and an offset over the template; a patch grabbed under a highlight and
    seen without it correlates on its unmasked pixels only. Measured on
    ``flexible_endoscope`` with the lit image and the coaxial tip light: the
    breathing slides the wet lesion under the highlight (fixed in the image),
    whose glow beyond the detected mask changes what the template sees; the
    score falls from 0.99 to 0.6 within 1.6 s and the target is lost, while
    with the light 12 mm off axis (the highlight off the lesion) it stays
    above 0.93 over the same motion, and with ``highpass_px: 8`` (the light's
    smooth shading and glow taken off) above 0.89, the run completing its 30 s;
    ``flexible_endoscope_depth_change`` (ECC) loses the lesion at 0.12 s
    (homography correlation 0.34) without it, completes its 20 s with 24.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
    >>> ph = load_phantom("planar_4dots")
    >>> cam = Endoscope(EndoscopeParams(mode="image"), ph, np.random.default_rng(0))
    >>> f = TemplateFeature(TemplateFeature.Params(marker="Q"), ph)
    >>> cTo = T_from_pose([0, 0, 0.3], [np.pi, 0, 0])
    >>> s0, _ = f.measure(cam.acquire(cTo, 0.0))          # grabs the template
    >>> s1, _ = f.measure(cam.acquire(T_from_pose([0.003, 0, 0], [0, 0, 0]) @ cTo, 0.1))
    >>> abs(float((s1 - s0)[0] * 300) - 3.0) < 0.5         # 3 mm at 0.3 m: 3 px to the right, to ½ px
    True
    """

    Params = TemplateParams
    dim = 2
    suffixes = ("x", "y")
    units = ("", "")  # normalised image coordinates

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._template = None  # grey template (h, w), uint8
        self._ref = None       # (2,) px: patch centroid in the grab frame
        self._grab_at = None   # (2,) px: template top-left corner in the grab frame
        self._at = None        # (2,) px: template top-left corner at the latest match
        self._coarse = None    # half-resolution template, for large templates
        self._mask = None      # 255 where the template is not a highlight; None without highlights
        self._coarse_mask = None
        self._H = None         # (3, 3): template pixels → image pixels, latest (warp: homography)
        self.estimates_depth = params.warp == "homography"

    def measure(self, frame):
        if frame.image is None:
            m, plane = self._moments(frame)
            uv = _pixel_centroid(frame.patch_moments_px[self.params.marker])
            xy = frame.camera.normalize(uv[None, :])[0]
            return xy, ("centroid", (centroid(m)[1], m, plane))
        if self._template is None:
            self._grab(frame)
        if self.estimates_depth:
            xy = self._track(frame)
        else:
            uv = self._ref + self._match(frame.image) - self._grab_at
            xy = frame.camera.normalize(uv[None, :])[0]
        n, d = plane_in_camera(geometry_pose(self.params.plane, frame, self.cTo_star), self.normal, self.point,
                               self.what)
        Z = d / (n[0] * xy[0] + n[1] * xy[1] + n[2])
        if not Z > 0.0:
            raise FeatureLost(self.what, "tracked point not in front of the camera")
        return xy, ("point", (xy[:1], xy[1:], np.array([Z])))

    def interaction(self, data):
        kind, payload = data
        return point_interaction(*payload) if kind == "point" else super().interaction(payload)

    def _grab(self, frame):
        """Take the template around the patch and its centroid as the reference point."""
        import cv2

        m = frame.patch_moments_px[self.params.marker]
        if m is None:
            raise FeatureLost(self.what, "not visible in the frame the template is grabbed from")
        a, c = m[0, 0], _pixel_centroid(m)
        # Half-sizes of the ellipse of inertia's box: 2 σ per axis (exact for an ellipse).
        half = 2.0 * np.sqrt(np.maximum([m[2, 0] / a - c[0] ** 2, m[0, 2] / a - c[1] ** 2], 0.0))
        half += self.params.margin
        lo = np.floor(c - half).astype(int)
        hi = np.ceil(c + half).astype(int) + 1
        H, W = frame.image.shape[:2]
        if lo.min() < 0 or hi[0] > W or hi[1] > H:
            raise FeatureLost(self.what, "too close to the image border to grab the template")
        # The whole frame's grey, then the box: the high-pass sees around the box as it does around the
        # match in a search window (a crop's own blur would shade its border otherwise).
        g, glare = _gray_without_glare(frame.image, self.params.highpass_px)
        template, glare = g[lo[1]:hi[1], lo[0]:hi[0]].copy(), glare[lo[1]:hi[1], lo[0]:hi[0]].copy()
        if glare.any():
            self._mask = cv2.bitwise_not(glare)
        if template.min() == template.max():
            # Correlation is undefined on a uniform template (the patch's grey matches the tissue's).
            raise FeatureLost(self.what, "template without contrast "
                                         "(patch and surroundings share a grey level)")
        self._template, self._ref, self._grab_at, self._at = template, c, lo.astype(float), lo.astype(float)
        self._coarse = cv2.pyrDown(template) if min(template.shape) >= COARSE_MIN else None
        if self._mask is not None and self._coarse is not None:
            self._coarse_mask = cv2.resize(self._mask, self._coarse.shape[::-1], interpolation=cv2.INTER_NEAREST)
        self._H = np.array([[1.0, 0.0, lo[0]], [0.0, 1.0, lo[1]], [0.0, 0.0, 1.0]])

    def _track(self, frame):
        """``s`` from the homography of the patch, and :attr:`depth_ratio` ``Z/Z*`` of the tracked point."""
        import cv2

        p = self.params
        g, glare = _gray_without_glare(frame.image, p.highpass_px)
        self._H = track_homography(self._template, g, self._H, self.what, p.min_score, mask=self._mask,
                                   image_mask=cv2.bitwise_not(glare) if glare.any() else None)
        K, Kinv = frame.camera.K, np.linalg.inv(frame.camera.K)
        # Reference image pixels → current image pixels.
        shift = np.array([[1.0, 0.0, -self._grab_at[0]], [0.0, 1.0, -self._grab_at[1]], [0.0, 0.0, 1.0]])
        H_px = self._H @ shift
        Hn = Kinv @ H_px @ K
        self.depth_ratio = relative_depth(Hn, (Kinv @ (*self._ref, 1.0))[:2])
        # s through camera.normalize, as s* is: K⁻¹ H_px K x* would skip the undistortion of a lens.
        h = H_px @ (*self._ref, 1.0)
        return frame.camera.normalize((h[:2] / h[2])[None, :])[0]

    def _match(self, image):
        """Top-left corner (px, sub-pixel) of the best match within ±search_radius of the last one."""
        import cv2

        r = self.params.search_radius
        h, w = self._template.shape
        H, W = image.shape[:2]
        x0, y0 = (int(round(v)) - r for v in self._at)
        u0, v0 = max(x0, 0), max(y0, 0)
        u1, v1 = min(x0 + w + 2 * r, W), min(y0 + h + 2 * r, H)
        if u1 - u0 < w + 2 * REFINE or v1 - v0 < h + 2 * REFINE:
            raise FeatureLost(self.what, "search window outside the image")
        g, glare = _gray_without_glare(image[v0:v1, u0:u1], self.params.highpass_px)
        valid = cv2.bitwise_not(glare) if glare.any() else None
        if self._coarse is not None:
            # Search at half resolution (a quarter of the pixels, a quarter of the
            # template), then refine at full resolution within ±REFINE px.
            small = cv2.pyrDown(g)
            half = None if valid is None else cv2.resize(valid, small.shape[::-1], interpolation=cv2.INTER_NEAREST)
            i, j = self._best(_ncc(small, half, self._coarse, self._coarse_mask))
            a0, b0 = max(2 * i - REFINE, 0), max(2 * j - REFINE, 0)
            u0, v0 = u0 + a0, v0 + b0
            g = g[b0:2 * j + h + REFINE, a0:2 * i + w + REFINE]
            valid = None if valid is None else valid[b0:2 * j + h + REFINE, a0:2 * i + w + REFINE]
        R = _ncc(g, valid, self._template, self._mask)
        i, j = self._best(R)
        self._at = np.array([u0 + i + parabola_peak(*R[j, i - 1:i + 2].tolist()),
                             v0 + j + parabola_peak(*R[j - 1:j + 2, i].tolist())])
        return self._at

    def _best(self, R):
        """Integer peak ``(i, j)`` (column, row) of the map R; FeatureLost if weak or on its edge."""
        import cv2

        _, score, _, (i, j) = cv2.minMaxLoc(R)
        if not score >= self.params.min_score:
            raise FeatureLost(self.what, f"template correlation {score:.2f} < min_score "
                                         f"{self.params.min_score:g} (occluded or out of the window)")
        if i in (0, R.shape[1] - 1) or j in (0, R.shape[0] - 1):
            raise FeatureLost(self.what, f"match on the edge of the search window (moved by more than "
                                         f"{self.params.search_radius} px, or reaching the image border)")
        return i, j
