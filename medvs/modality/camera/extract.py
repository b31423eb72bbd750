"""Image processing of rendered endoscope images: marker blobs and patch moments.

Images come from :func:`medvs.modality.camera.render.render`, rendered with
flat colours, so markers are segmented by their colour in the phantom spec.
Pixel coordinates follow :mod:`medvs.modality.camera.model`: u right, v down, origin
at the centre of the top-left pixel (OpenCV's convention for moments).
"""
from __future__ import annotations

import numpy as np

from ...geometry.polygon import shift_moments

__all__ = ["MarkerTracker", "region_moments"]


def _color_mask(image, color, tol):
    import cv2

    c = np.asarray(color, dtype=int)
    return cv2.inRange(image, np.clip(c - tol, 0, 255).astype(np.uint8),
                       np.clip(c + tol, 0, 255).astype(np.uint8))


def _moments_array(mom):
    """cv2.moments dict -> 4×4 array ``m[i, j]`` of ``∑ u^i v^j`` (i + j ≤ 3)."""
    m = np.zeros((4, 4))
    for i in range(4):
        for j in range(4 - i):
            m[i, j] = mom[f"m{i}{j}"]
    return m


def region_moments(image, color, tol=10):
    """Moments ``m[i, j]`` (i + j ≤ 3, px) of the pixels of ``color`` in an RGB image, cut by the border or
    not; None when there are none: the visible part of a patch.

    Examples
    --------
    >>> im = np.zeros((10, 10, 3), np.uint8); im[2:4, 5:9] = (40, 120, 40)
    >>> m = region_moments(im, (40, 120, 40))
    >>> m[0, 0], m[1, 0] / m[0, 0], m[0, 1] / m[0, 0]
    (np.float64(8.0), np.float64(6.5), np.float64(2.5))
    """
    import cv2

    mom = cv2.moments(_color_mask(image, color, tol), binaryImage=True)
    return _moments_array(mom) if mom["m00"] > 0 else None


class MarkerTracker:
    """Finds the point-marker blobs and the patch regions in rendered images, frame after frame.

    Point markers are segmented by colour; each blob (outer contour) that is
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
        Per-channel tolerance of the colour segmentation (0-255).
    min_area : float
        Smallest blob considered (px², area inside its boundary pixel centres).
    max_elongation : float
        Blobs whose principal-axis ratio exceeds this are ignored (printed
        lines, slivers); 4 keeps discs seen up to ≈ 75° off their normal.

    Notes
    -----
    Each patch is segmented as the set of pixels of its colour, so patches
    need a colour used by no other marker, line, patch or tissue; a patch that
    shares its colour is always reported None.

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
                 max_elongation=4.0):
        markers = phantom.spec.markers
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
            mask = _color_mask(image, color, self.color_tol)
            # Outer contours are ~10x faster than labelling the whole mask; the
            # centroid of the contour polygon (through the boundary pixel
            # centres) is that of the blob to a few hundredths of a pixel.
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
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
                border = x == 0 or y == 0 or x + w == W or y + h == H
                out.append((color, np.array([mom["m10"], mom["m01"]]) / mom["m00"], border))
        return out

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
            mask = _color_mask(image, color, self.color_tol)
            x, y, w, h = cv2.boundingRect(mask)
            if w == 0 or x == 0 or y == 0 or x + w == W or y + h == H:
                continue  # empty, or cut by the border
            # Moments of the bounding box only (10x faster), moved back to image coordinates.
            roi = cv2.moments(mask[y:y + h, x:x + w], binaryImage=True)
            out[name] = shift_moments(_moments_array(roi), x, y)
        return out
