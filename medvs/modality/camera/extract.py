"""Image processing of rendered endoscope images: marker blobs and patch moments.

Two ways to segment a marker of the phantom spec's colour ``c`` (``extraction``):

- ``naive``: the pixels within ±``color_tol`` of ``c`` on every channel (a global colour threshold).
  Exact on the flat-colour image (every pixel is its body's colour), lost as soon as the image is
  shaded: a lit pixel is ``E(u, v) c`` for a smooth illumination ``E``, plus a specular term.
- ``robust``: invariant to the illumination's scale, and blind to highlights:

  * *colour direction*: a pixel ``p`` (RGB) belongs to ``c`` if the angle between ``p`` and ``c`` is
    below ``τ_c`` (shading scales ``p``, not its direction); ``τ_c`` is half the angle to the closest
    other colour of the phantom (tissues, other markers, the flat image's white background), within
    :data:`TAU_DEG`;
  * *relative darkness* for ink marks (point markers at most half as bright as every tissue): a pixel
    is a candidate if ``grey < DARK_RATIO · local mean`` over a box of a quarter of the image's smaller
    side (highlights left out of the mean), a threshold relative to the local brightness, so vignetting and the light's fall-off do not
    lose them; the colour direction is then tested on each blob's *mean* colour (a dark pixel's own
    direction is mostly noise): within ``τ_c`` (half the angle to the other dark marks, at most
    :data:`TAU_DARK_MAX_DEG`); a blob larger than half the box's area is no ink mark (a mark that
    large is not darker than its local mean: it is a dark tissue, e.g. against the flat image's
    white background);
  * *unlit*: pixels whose 3 × 3 median grey is below ``floor_dn`` (the sensor's black level + :data:`FLOOR_OVER_BLACK_DN`) are nobody's (the dark background
    beyond the light's range: black level and read noise; the median keeps its noise from making
    thousands of specks, and on the flat image, whose colours are all brighter, it changes nothing);
  * *highlights*: pixels with every channel ≥ :data:`HIGHLIGHT_DN` (the specular of wet tissue
    saturates), dilated by :data:`HIGHLIGHT_GROW_PX` (the unsaturated fringe), are nobody's and
    *unknown*: a highlight pixel inside the convex hull of a marker's region counts as the marker's
    (a disc bitten by a highlight is filled back; a bite that crosses the outline is lost, and the
    centroid moves away from it: see ``tests/test_robust_extraction.py``); holes inside a patch are filled.

On the flat image both give the same regions (every pixel has exactly one of the phantom's colours),
hence identical centroids and moments.
Pixel coordinates follow :mod:`medvs.modality.camera.model`: u right, v down, origin
at the centre of the top-left pixel (OpenCV's convention for moments).
"""
from __future__ import annotations

import numpy as np

from ...geometry.polygon import shift_moments

__all__ = ["MarkerTracker", "region_moments", "highlight_mask", "local_mean", "local_box"]

#: Bounds (deg) of the colour-direction tolerance τ_c of the robust segmentation.
TAU_DEG = (3.0, 12.0)
#: Largest colour-direction tolerance (deg) of an ink mark's blob (its rivals are the other dark marks).
TAU_DARK_MAX_DEG = 45.0
#: 3 × 3 median grey (DN) over the sensor's black level below which a pixel is unlit background, not a
#: marker, in the robust segmentation: the default sensor's unlit 3 × 3 medians stay ≤ 2 DN over it.
FLOOR_OVER_BLACK_DN = 3.0
#: The unlit floor (DN) of the default sensor (black level 4 DN) and of the flat image.
FLOOR_DN = 4.0 + FLOOR_OVER_BLACK_DN
#: An ink mark is at most this fraction of its surroundings' local mean grey.
DARK_RATIO = 0.6
#: Every channel at least this: a specular highlight (or the flat image's white background).
HIGHLIGHT_DN = 240
#: Growth (px) of the highlight mask over the unsaturated fringe of a highlight.
HIGHLIGHT_GROW_PX = 2
#: A pixel connected to a saturated core and this much brighter than its local mean is the highlight's glow.
GLOW_RATIO = 1.15


def _color_mask(image, color, tol):
    import cv2

    c = np.asarray(color, dtype=int)
    return cv2.inRange(image, np.clip(c - tol, 0, 255).astype(np.uint8),
                       np.clip(c + tol, 0, 255).astype(np.uint8))


def highlight_mask(image):
    """Specular highlights of an RGB image, uint8 mask (255 = highlight), shape (H, W).

    The saturated cores (every channel ≥ :data:`HIGHLIGHT_DN`) and their glow: the pixels connected to a
    core that are more than :data:`GLOW_RATIO` times the local mean grey (over the box of
    :func:`local_box`, the cores left out), where the specular lobe whitens the tissue's colour;
    grown by :data:`HIGHLIGHT_GROW_PX`.

    Examples
    --------
    >>> im = np.full((9, 9, 3), 100, np.uint8); im[4, 4] = 255
    >>> int((highlight_mask(im) > 0).sum())      # the pixel grown by a 5 × 5 ellipse
    17
    >>> im[3:6, 3:6] = 160; im[4, 4] = 255          # with its glow
    >>> int((highlight_mask(im) > 0).sum())
    41
    """
    import cv2

    core = cv2.inRange(image, (HIGHLIGHT_DN,) * 3, (255,) * 3)
    if not core.any():
        return core
    grey = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY).astype(np.float32)
    bright = cv2.compare(grey, local_mean(grey, core) * np.float32(GLOW_RATIO), cv2.CMP_GT) | core
    n, labels = cv2.connectedComponents(bright, connectivity=8)
    lut = np.zeros(n, np.uint8)
    lut[np.unique(labels[core > 0])] = 255
    k = 2 * HIGHLIGHT_GROW_PX + 1
    return cv2.dilate(lut[labels], cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))


def local_box(shape):
    """Side (px, odd) of the box of the local means: a quarter of the image's smaller side."""
    return max(min(shape[:2]) // 4, 3) | 1


def local_mean(grey, excluded=None):
    """Mean of ``grey`` (float32, (H, W)) over the :func:`local_box` around each pixel, the ``excluded``
    pixels (uint8 mask, non-zero) left out.

    Computed at half resolution (``INTER_AREA``, a box of half the side) and brought back bilinearly:
    the mean of a 61 px box is smooth at the pixel scale, and the four times fewer pixels make it 0.1 ms.

    Examples
    --------
    >>> g = np.full((8, 8), 10, np.float32); g[0, 0] = 250
    >>> ex = np.zeros((8, 8), np.uint8); ex[0, 0] = 255
    >>> float(local_mean(g, ex)[1, 1])
    10.0
    """
    import cv2

    H, W = grey.shape
    half = (max(W // 2, 1), max(H // 2, 1))
    k = (max(local_box(grey.shape) // 2, 1) | 1,) * 2
    if excluded is None or not excluded.any():
        mean = cv2.blur(cv2.resize(grey, half, interpolation=cv2.INTER_AREA), k)
    else:
        keep = cv2.compare(excluded, 0, cv2.CMP_EQ).astype(np.float32) / np.float32(255)
        num = cv2.resize(grey * keep, half, interpolation=cv2.INTER_AREA)
        den = cv2.resize(keep, half, interpolation=cv2.INTER_AREA)
        mean = cv2.blur(num, k) / np.maximum(cv2.blur(den, k), np.float32(1e-3))
    return cv2.resize(mean, (W, H), interpolation=cv2.INTER_LINEAR)


def _grey_of(c):
    """BT.601 luma of an RGB colour (cv2's RGB2GRAY weights)."""
    return 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]


def _angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return 0.0
    return float(np.degrees(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0))))


class _Maps:
    """What the robust segmentation computes once per image: float pixels, |p|², grey, its local mean,
    highlights."""

    def __init__(self, image):
        import cv2

        self.image = image
        self.P = image.astype(np.float32)
        self.norm2 = cv2.transform(cv2.multiply(self.P, self.P), np.ones((1, 3), np.float32))
        self.grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        self.grey_f = self.grey.astype(np.float32)
        self.grey_med = cv2.medianBlur(self.grey, 3)
        self.highlight = highlight_mask(image)
        self.regions = {}    # patch colour -> its region (visible_moments reuses extract's)
        self.box = local_box(self.grey.shape)
        self._mean = None

    @property
    def local_mean(self):
        if self._mean is None:
            self._mean = local_mean(self.grey_f, self.highlight)
        return self._mean


def _boxes(contours):
    """Bounding boxes of contours (px, inclusive), vectorised: ``(lo, hi)``, each shape (n, 2)."""
    pts = np.concatenate(contours).reshape(-1, 2)
    starts = np.cumsum([0] + [len(c) for c in contours[:-1]])
    return np.minimum.reduceat(pts, starts), np.maximum.reduceat(pts, starts)


def _fill_highlights(mask, highlight, contours):
    """``mask`` plus the highlight pixels inside the convex hull of each contour (in place)."""
    import cv2

    hulls = np.zeros_like(mask)
    cv2.drawContours(hulls, [cv2.convexHull(c) for c in contours], -1, 255, cv2.FILLED)
    cv2.bitwise_or(mask, cv2.bitwise_and(hulls, highlight), dst=mask)
    return mask


def _moments_array(mom):
    """cv2.moments dict -> 4×4 array ``m[i, j]`` of ``∑ u^i v^j`` (i + j ≤ 3)."""
    m = np.zeros((4, 4))
    for i in range(4):
        for j in range(4 - i):
            m[i, j] = mom[f"m{i}{j}"]
    return m


def region_moments(image, color, tol=10):
    """Moments ``m[i, j]`` (i + j ≤ 3, px) of the pixels of ``color`` (±``tol`` per channel, the naive
    segmentation) in an RGB image, cut by the border or not; None when there are none: the visible part
    of a patch. :meth:`MarkerTracker.visible_moments` is the same with the tracker's segmentation.

    Examples
    --------
    >>> im = np.zeros((10, 10, 3), np.uint8); im[2:4, 5:9] = (40, 120, 40)
    >>> m = region_moments(im, (40, 120, 40))
    >>> m[0, 0], m[1, 0] / m[0, 0], m[0, 1] / m[0, 0]
    (np.float64(8.0), np.float64(6.5), np.float64(2.5))
    """
    return _mask_moments(_color_mask(image, color, tol))


def _mask_moments(mask):
    import cv2

    mom = cv2.moments(mask, binaryImage=True)
    return _moments_array(mom) if mom["m00"] > 0 else None


class MarkerTracker:
    """Finds the point-marker blobs and the patch regions in rendered images, frame after frame.

    Point markers are segmented by colour (``extraction``: naive or robust, see
    :mod:`medvs.modality.camera.extract`); each blob (outer contour) that is
    not too elongated gives a candidate centroid. Markers are associated with
    candidates by nearest neighbour to where they were in the previous frame.
    The true projections ``uv_true`` given to :meth:`extract` are used **only
    on the first call**, to initialise that association (as a user clicking the
    dots once); afterwards the tracker only sees images. A marker is reported
    not visible (and its pixels NaN) when no blob lies within ``gate_px`` of
    its expected position, when its blob touches the image border (cut), or
    when the association is ambiguous (two markers claiming one blob, e.g.
    merged discs).

    Markers lost for a while keep an expected position carried along by the
    image motion of the tracked ones (a 2D similarity fitted on them), so they
    are picked up again when they come back into view. Markers tracked in the
    previous frame have priority over lost ones for a blob. A marker behind
    the camera on the first call has no initial position and is never tracked.

    Parameters
    ----------
    phantom : Phantom
        Marker colours (``spec.markers``): points, and patches to measure.
    pixel_noise : float
        Standard deviation (px) of the Gaussian noise added to each extracted
        centroid, independently on u and v (a model of the detector's
        localisation error; the image itself is noise-free).
    rng : numpy.random.Generator
        The only source of that noise.
    gate_px : float
        Largest frame-to-frame motion of a blob (px) accepted for a marker.
    color_tol : int
        Per-channel tolerance of the naive colour segmentation (0-255); the
        patches' colour clash test uses it in both modes.
    min_area : float
        Smallest blob considered (px², area inside its boundary pixel centres).
    max_elongation : float
        Blobs whose principal-axis ratio exceeds this are ignored (printed
        lines, slivers); 4 keeps discs seen up to ≈ 75° off their normal.
    extraction : {"robust", "naive"}
        The segmentation (module docstring): robust copes with shading and
        highlights; naive is the global colour threshold ±``color_tol``.
    floor_dn : float
        Robust: the 3 × 3 median grey (DN) under which a pixel is unlit background; the
        endoscope passes its sensor's black level + :data:`FLOOR_OVER_BLACK_DN`.

    Notes
    -----
    Each patch is segmented as the set of pixels of its colour, so patches
    need a colour used by no other marker, line, patch or tissue; a patch that
    shares its colour is always reported None.

    Where it fails (robust): a highlight that crosses a marker's outline hides
    the part of the marker beyond the hull of what is left, and the centroid
    moves away from the highlight (measured in ``tests/test_robust_extraction.py``);
    an ink dot wider than about half of the local-mean box (a quarter of the
    image's smaller side: 60 px at 320×240) is no longer darker than its
    surroundings' mean and is lost; an ink dot that touches the unlit
    background merges with it; marker pixels darker than ``floor_dn``
    (beyond the light's range, under-exposed) are not found.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.modality.camera.model import CameraModel
    >>> from medvs.modality.camera.render import render
    >>> from medvs.scene.scene import PhantomScene
    >>> ph = load_phantom("planar_4dots")
    >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
    >>> cTo = T_from_pose([0, 0, 0.3], [np.pi, 0, 0])
    >>> image = render(PhantomScene(ph), cam, cTo)
    >>> uv_true = cam.project(ph.points @ cTo[:3, :3].T + cTo[:3, 3])
    >>> tracker = MarkerTracker(ph, 0.0, np.random.default_rng(0))
    >>> uv, visible, moments = tracker.extract(image, uv_true, np.ones(4, bool))
    >>> bool(visible.all()), bool(np.abs(uv - uv_true).max() < 0.5)
    (True, True)
    """

    def __init__(self, phantom, pixel_noise, rng, gate_px=20.0, color_tol=10, min_area=2.0,
                 max_elongation=4.0, extraction="robust", floor_dn=FLOOR_DN):
        markers = phantom.spec.markers
        self.floor_dn = float(floor_dn)
        self.pixel_noise = float(pixel_noise)
        self.rng = rng
        self.gate_px = float(gate_px)
        self.color_tol = int(color_tol)
        self.min_area = float(min_area)
        self.max_elongation = float(max_elongation)
        self.point_colors = [tuple(p.color) for p in markers.points]
        self.patches = [(q.name, tuple(q.color)) for q in markers.patches]
        others = ([tuple(m.tissue.color) for m in phantom.spec.meshes] + self.point_colors
                  + [tuple(l.color) for l in markers.lines])
        patch_colors = [c for _, c in self.patches]

        def clash(c, pool):
            return sum(max(abs(a - b) for a, b in zip(c, o)) <= 2 * self.color_tol for o in pool)

        self._patch_ok = {name: clash(c, others) == 0 and clash(c, patch_colors) == 1
                          for name, c in self.patches}
        if extraction not in ("robust", "naive"):
            raise ValueError(f"extraction must be 'robust' or 'naive', not {extraction!r}")
        self.extraction = extraction
        tissues = [tuple(m.tissue.color) for m in phantom.spec.meshes]
        self._robust = {c: self._robust_test(c, tissues, others + patch_colors, c in self.point_colors)
                        for c in dict.fromkeys(self.point_colors + patch_colors)}
        # Colours whose direction lies within 2 τ_min of a rival's (a grey, black or white patch against the
        # white background, a patch of a tissue's hue): the colour direction cannot tell them apart, so
        # they keep the flat-colour threshold, which the lit image defeats (docs/devices.md).
        self._by_value = {c for c, r in self._robust.items() if r[4]}
        self._maps = None            # the robust maps of the latest image
        n = len(self.point_colors)
        self._expected = None        # (n, 2) where each marker should be, NaN if unknown
        self._tracked = np.zeros(n, dtype=bool)  # found in the previous frame

    def extract(self, image, uv_true, front):
        """Measure the point markers and patch moments in one image.

        Parameters
        ----------
        image : ndarray, shape (H, W, 3), uint8
            RGB image rendered by :func:`~medvs.modality.camera.render.render`.
        uv_true : ndarray, shape (n, 2)
            Ideal projections of the point markers (NaN rows where ``front`` is
            False). Read on the first call only, to initialise the tracking.
        front : ndarray of bool, shape (n,)
            Markers in front of the camera; read with ``uv_true`` on the first call only.

        Returns
        -------
        uv : ndarray, shape (n, 2)
            Measured centroids (px) plus noise; NaN for markers not visible.
        visible : ndarray of bool, shape (n,)
            Markers found unambiguously and entirely inside the image.
        moments : dict
            Patch name -> 4×4 array ``m[i, j] = ∑ u^i v^j`` over the patch pixels
            (i + j ≤ 3, from ``cv2.moments``), or None when the patch is not
            found or touches the border.

        Examples
        --------
        See :class:`MarkerTracker`.
        """
        image = np.ascontiguousarray(image)
        n = len(self.point_colors)
        if self._expected is None:
            self._expected = np.where(np.asarray(front)[:, None], np.asarray(uv_true, float), np.nan)
            self._tracked[:] = np.isfinite(self._expected[:, 0])
        blobs = self._blobs(image)
        match = self._associate(blobs)
        uv = np.full((n, 2), np.nan)
        visible = np.zeros(n, dtype=bool)
        found = match >= 0
        if found.any():
            centres = np.array([b[1] for b in blobs])
            uv[found] = centres[match[found]]
            visible[found] = ~np.array([blobs[j][2] for j in match[found]])
        self._update_expected(uv, found)
        self._tracked = found
        uv[~visible] = np.nan
        if self.pixel_noise > 0:
            uv = uv + self.rng.normal(0.0, self.pixel_noise, uv.shape)
        return uv, visible, self._patch_moments(image)

    def _blobs(self, image):
        """Candidate blobs: list of (colour, centroid (2,), touches_border)."""
        import cv2

        H, W = image.shape[:2]
        out = []
        for color in dict.fromkeys(self.point_colors):
            mask = self._mask(image, color)
            # Outer contours are ~10x faster than labelling the whole mask; the
            # centroid of the contour polygon (through the boundary pixel
            # centres) is that of the blob to a few hundredths of a pixel. Holes
            # (a highlight inside a dot) do not count: the outer contour encloses them.
            if self.extraction == "naive":
                contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            else:
                contours = self._near_contours(mask, color)
                if self._bitten(contours):
                    contours = self._near_contours(_fill_highlights(mask, self._maps.highlight, contours), color)
            for contour in contours:
                mom = cv2.moments(contour)
                if mom["m00"] < self.min_area:
                    continue
                # Principal-axis ratio from the central second moments.
                a, b, c = mom["mu20"], mom["mu11"], mom["mu02"]
                root = np.hypot(a - c, 2 * b)
                lo, hi = (a + c - root) / 2, (a + c + root) / 2
                if lo <= 0 or hi > self.max_elongation ** 2 * lo:
                    continue
                x, y, w, h = cv2.boundingRect(contour)
                if self._robust[color][2] and self.extraction == "robust" and not self._dark_blob_ok(
                        image, mask, contour, (x, y, w, h), color):
                    continue
                border = x == 0 or y == 0 or x + w == W or y + h == H
                out.append((color, np.array([mom["m10"], mom["m01"]]) / mom["m00"], border))
        return out

    def _near_contours(self, mask, color):
        """Outer contours of ``mask`` that may be associated: a box within ``gate_px`` of where a marker of
        ``color`` is expected (a superset of those the association can pick: a centroid lies in its box).
        A lit image's dark noise and texture make hundreds of specks; the test is vectorised over them."""
        import cv2

        want = [k for k, c in enumerate(self.point_colors) if c == color]
        exp = self._expected[want]
        exp = exp[np.isfinite(exp[:, 0])]
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours or not len(exp):
            return []
        lo, hi = _boxes(contours)
        g = self.gate_px
        near = ((exp[:, None, :] >= lo - g) & (exp[:, None, :] <= hi + g)).all(axis=2).any(axis=0)
        return [contours[i] for i in np.flatnonzero(near)]

    def _dark_blob_ok(self, image, mask, contour, box, color):
        """An ink mark's blob: no larger than half the local-mean box, its mean colour within τ of ``color``?"""
        import cv2

        x, y, w, h = box
        if cv2.contourArea(contour) > 0.5 * self._maps.box ** 2:
            return False
        inside = np.zeros((h, w), np.uint8)
        cv2.drawContours(inside, [contour], -1, 255, cv2.FILLED, offset=(-x, -y))
        mean = np.array(cv2.mean(image[y:y + h, x:x + w], cv2.bitwise_and(inside, mask[y:y + h, x:x + w]))[:3])
        unit, cos2 = self._robust[color][:2]
        return float(mean @ unit[0]) ** 2 >= cos2 * float(mean @ mean)

    def _associate(self, blobs):
        """Blob index of each marker, -1 if none or ambiguous.

        Two rounds: markers tracked in the previous frame claim first, then
        lost markers claim the blobs left; a blob claimed twice in a round
        goes to nobody.
        """
        n = len(self.point_colors)
        match = np.full(n, -1)
        taken = set()
        if not blobs:
            return match
        centres = np.array([b[1] for b in blobs])
        for group in (self._tracked, ~self._tracked):
            claims = {}
            for k in np.flatnonzero(group & np.isfinite(self._expected[:, 0])):
                d = np.linalg.norm(centres - self._expected[k], axis=1)
                for j in np.argsort(d):
                    if d[j] > self.gate_px:
                        break
                    if j not in taken and blobs[j][0] == self.point_colors[k]:
                        claims.setdefault(j, []).append(k)
                        break
            for j, ks in claims.items():
                taken.add(j)
                if len(ks) == 1:
                    match[ks[0]] = j
        return match

    def _update_expected(self, uv, found):
        """Found markers: their centroid. Lost ones: moved like the found ones (2D similarity)."""
        prev = self._expected
        lost = ~found & np.isfinite(prev[:, 0])
        if lost.any() and found.any():
            # Complex numbers: z' = k (z - zs) + zd is a similarity fitted on the found markers.
            zs = prev[found] @ (1, 1j)
            zd = uv[found] @ (1, 1j)
            ms, md = zs.mean(), zd.mean()
            den = np.vdot(zs - ms, zs - ms)
            k = np.vdot(zs - ms, zd - md) / den if den.real > 1.0 else 1.0
            z = k * (prev[lost] @ (1, 1j) - ms) + md
            prev[lost] = np.column_stack([z.real, z.imag])
        prev[found] = uv[found]

    def _patch_moments(self, image):
        import cv2

        H, W = image.shape[:2]
        out = {}
        for name, color in self.patches:
            out[name] = None
            if not self._patch_ok[name]:
                continue
            mask = self._patch_mask(image, color)
            x, y, w, h = cv2.boundingRect(mask)
            if w == 0 or x == 0 or y == 0 or x + w == W or y + h == H:
                continue  # empty, or cut by the border
            # Moments of the bounding box only (10x faster), moved back to image coordinates.
            roi = cv2.moments(mask[y:y + h, x:x + w], binaryImage=True)
            out[name] = shift_moments(_moments_array(roi), x, y)
        return out

    def visible_moments(self, image, name):
        """Moments ``m[i, j]`` (i + j ≤ 3, px) of the visible part of patch ``name`` in ``image``, cut by the
        border or not (this tracker's segmentation); None when none of it is seen.

        Examples
        --------
        >>> from medvs.phantom import load_phantom
        >>> ph = load_phantom("stomach_wall")
        >>> im = np.full((60, 80, 3), (215, 125, 120), np.uint8); im[:10, 30:50] = (125, 30, 40)
        >>> m = MarkerTracker(ph, 0.0, None).visible_moments(im // 2, "lesion")   # dimmed: still found
        >>> float(m[0, 0]), float(m[1, 0] / m[0, 0])
        (200.0, 39.5)
        """
        color = next(c for n, c in self.patches if n == name)
        if self.extraction == "naive":
            return region_moments(image, color, self.color_tol)
        return _mask_moments(self._patch_mask(np.ascontiguousarray(image), color))

    # -- segmentation -------------------------------------------------------------------------
    def _robust_test(self, color, tissues, pool, point):
        """``(unit colour (1, 3) float32, cos² τ, dark, floor DN, by value)`` of the robust test for ``color``
        (by value: no rival lies 2 τ_min away in direction; the flat-colour threshold is used instead)."""
        dark = point and bool(tissues) and _grey_of(color) <= 0.5 * min(_grey_of(t) for t in tissues)
        white = (255, 255, 255)
        rivals = [o for o in dict.fromkeys(pool + tissues + [white]) if o != tuple(color)]
        if dark:  # only other marks can be as dark as an ink mark relative to their surroundings
            top = DARK_RATIO * max(_grey_of(t) for t in tissues)
            rivals = [o for o in rivals if o not in tissues and o != white and _grey_of(o) < top]
        half = min((_angle(color, o) / 2 for o in rivals), default=90.0)
        tau = float(np.clip(half, TAU_DEG[0], TAU_DARK_MAX_DEG if dark else TAU_DEG[1]))
        c = np.asarray(color, np.float32)
        unit = (c / max(np.linalg.norm(c), 1.0)).reshape(1, 3)
        return (unit, float(np.cos(np.radians(tau)) ** 2), dark, min(self.floor_dn, 0.5 * _grey_of(color)),
                not dark and half < TAU_DEG[0])

    def _maps_of(self, image):
        if self._maps is None or self._maps.image is not image:
            self._maps = _Maps(image)
        return self._maps

    def _mask(self, image, color):
        """uint8 mask (255) of the pixels segmented as ``color``: naive or robust (module docstring)."""
        import cv2

        if self.extraction == "naive" or color in self._by_value:
            return _color_mask(image, color, self.color_tol)
        m = self._maps_of(image)
        unit, cos2, dark, floor, _ = self._robust[color]
        mask = cv2.compare(m.grey_med, floor, cv2.CMP_GE)
        if dark:  # the colour direction is tested on each blob (_dark_blob_ok)
            return mask & cv2.compare(m.grey_f, m.local_mean * np.float32(DARK_RATIO), cv2.CMP_LT)
        dot = cv2.transform(m.P, unit)
        # angle(p, c) ≤ τ  ⇔  (p·ĉ)² ≥ cos²τ |p|²  (p·ĉ ≥ 0 for colours)
        return mask & cv2.compare(cv2.multiply(dot, dot), m.norm2 * np.float32(cos2), cv2.CMP_GE)

    def _bitten(self, contours):
        """Robust mode: are there highlights in the image and regions they may have bitten?"""
        return self.extraction == "robust" and bool(contours) and bool(self._maps.highlight.any())

    def _patch_mask(self, image, color):
        """The patch's region: its segmented pixels, without specks (pieces < 2 % of the largest), holes and
        highlight bites inside its hull filled (robust); the naive colour mask as it is."""
        if self.extraction == "naive" or color in self._by_value:
            return self._mask(image, color)
        regions = self._maps_of(image).regions
        if color not in regions:
            regions[color] = self._region(self._mask(image, color))
        return regions[color]

    def _region(self, mask):
        import cv2

        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return mask
        # Specks: pieces under 2 % of the largest. A piece's area is at most its box's, so only pieces whose
        # box reaches 2 % of the area of the piece with the largest box have their area computed.
        lo, hi = _boxes(contours)
        box = np.prod(hi - lo + 1, axis=1)
        least = max(self.min_area, 0.02 * cv2.contourArea(contours[int(np.argmax(box))]))
        big = [contours[i] for i in np.flatnonzero(box >= least)]
        areas = [cv2.contourArea(c) for c in big]
        least = max([least] + [0.02 * a for a in areas])
        keep = [c for c, a in zip(big, areas) if a >= least]
        region = np.zeros_like(mask)
        cv2.drawContours(region, keep, -1, 255, cv2.FILLED)
        return _fill_highlights(region, self._maps.highlight, keep) if self._bitten(keep) else region
