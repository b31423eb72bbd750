"""Features of a 3D ultrasound volume: a target's centroid, a needle's tip and axis, the intensities of a region.

Frames and units: the probe frame of :mod:`medvs.modality.ultrasound.us3d` (x lateral,
y depth, z elevation), metres; a volume is indexed ``[w, v, u]``
(:class:`~medvs.modality.ultrasound.frame3d.Us3dFrame`). The tissue is static and the
probe moves with the twist ``(v, ω)`` in its own frame, so a tissue point at
``p`` moves as ``ṗ = −v − ω × p``: a point feature has ``L = [−I₃ | [p]×]``, a
direction ``u`` of the tissue ``L = [0 | [u]×]``, and the volume at a fixed
voxel changes as ``İ = ∇I · (v + ω × p)`` (the 3D form of
:mod:`medvs.feature.ultrasound.intensity`): ``L = [∇Iᵀ | (p × ∇I)ᵀ]``.
"""
from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...geometry import skew
from ...figures.views import Shape
from ...modality.ultrasound.frame3d import Us3dFrame
from ...registry import register
from ...scenario.base import Vec3
from ..base import Feature, FeatureParams, MarkerParams

__all__ = ["Us3dTargetFeature", "Us3dNeedleFeature", "Us3dIntensityFeature", "fit_line_ransac"]

#: Fewest voxels of a region or a needle worth a measurement.
MIN_VOXELS = 8
#: Length (m) of the chord of the fitted shaft whose direction is the needle's axis at its tip: the
#: tangent of a parabola at its end is noisy; the chord lags the tangent by TIP_CHORD / 2R (2.3° at R = 10 cm).
TIP_CHORD = 0.008


def _mesh_label(feature, marker):
    names = [m.name for m in feature.phantom.spec.meshes]
    feature._check_names([marker], names, "mesh", field="marker")
    return names.index(marker) + 1


def _point_L(p):
    """``[−I₃ | [p]×]`` (3, 6) of a tissue point at ``p`` (m, probe frame)."""
    return np.hstack([-np.eye(3), skew(p)])


class Us3dTargetParams(MarkerParams):
    type: Literal["us3d_target"] = "us3d_target"
    marker: str = Field(description="the mesh whose region is measured (its 'name' in the phantom's 'meshes')")
    source: Literal["labels", "image"] = Field(
        "labels", description="'labels': the voxels of the mesh's label (ideal segmentation); 'image': the "
                              "B-mode volume smoothed by a box of `smooth` voxels and thresholded, the "
                              "connected region nearest the volume's centre")
    polarity: Literal["dark", "bright"] = Field("dark", description="image: a hypoechoic (dark) or "
                                                                    "hyperechoic (bright) target")
    threshold: int = Field(110, ge=1, le=254, description="image: grey level (0 … 255) of the smoothed "
                                                          "B-mode that separates the target")
    smooth: int = Field(5, ge=1, le=15, description="image: side (voxels, odd or even) of the box filter")


@register("feature", "us3d_target")
class Us3dTargetFeature(Feature):
    """The centroid ``p = (x, y, z)`` (m, probe frame) of a mesh's region in the volume; ``L = [−I₃ | [p]×]``.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> f = Us3dTargetFeature(Us3dTargetFeature.Params(marker="lesion"), load_phantom("lesion_gel"))
    >>> f.dim, f.labels
    (3, ['lesion_x', 'lesion_y', 'lesion_z'])
    """

    Params = Us3dTargetParams
    frame_type = Us3dFrame
    dim = 3
    units = ("m", "m", "m")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.label = _mesh_label(self, params.marker)
        self.labels = [f"{params.marker}_{c}" for c in "xyz"]

    def _region(self, frame):
        p = self.params
        if p.source == "labels":
            return frame.image("labels") == self.label
        from scipy import ndimage

        vol = ndimage.uniform_filter(frame.image("bmode").astype(np.float32), p.smooth, mode="nearest")
        mask = vol < p.threshold if p.polarity == "dark" else vol > p.threshold
        lab, n = ndimage.label(mask)
        if n == 0:
            return mask
        # The region whose centroid lies nearest the volume's centre.
        c = np.array(ndimage.center_of_mass(mask, lab, range(1, n + 1)))
        sizes = ndimage.sum_labels(mask, lab, range(1, n + 1))
        d = np.linalg.norm(c - (np.array(mask.shape) - 1) / 2.0, axis=1)
        d[sizes < MIN_VOXELS] = np.inf
        return lab == (int(np.argmin(d)) + 1)

    def measure(self, frame):
        """``s`` = centroid (3,) in metres; FeatureLost when the region is empty or touches the volume's border."""
        p, _ = self.sphere(frame)
        return p, p

    def sphere(self, frame):
        """``(p, r)``: the region's centroid (3,) and the radius (m) of a sphere of its volume (for a picture).

        Raises FeatureLost as :meth:`measure`.
        """
        m = self._region(frame)
        w, v, u = np.nonzero(m)
        if len(u) < MIN_VOXELS:
            raise FeatureLost(f"mesh {self.params.marker}", "outside the image")
        nz, ny, nx = m.shape
        if u.min() == 0 or v.min() == 0 or w.min() == 0 or u.max() == nx - 1 or v.max() == ny - 1 \
                or w.max() == nz - 1:
            raise FeatureLost(f"mesh {self.params.marker}", "outside the image")
        p = frame.to_metric(np.array([[u.mean(), v.mean(), w.mean()]]))[0]
        return p, (3.0 * len(u) / (4.0 * np.pi)) ** (1.0 / 3.0) * frame.voxel_size

    def interaction(self, p):
        return _point_L(p)

    def overlay(self, frame):
        p, _ = self.measure(frame)
        return [(Shape.POINTS, frame.to_voxels(p[None]))]


def fit_line_ransac(X: np.ndarray, tol: float, iterations: int, rng: np.random.Generator):
    """A 3D line through points ``X`` (n, 3) by RANSAC, refined by least squares on its inliers.

    Returns
    -------
    c : ndarray (3,)
        A point of the line (the inliers' mean).
    d : ndarray (3,)
        Unit direction.
    inliers : ndarray (n,) of bool
        Points within ``tol`` of the refined line.

    Examples
    --------
    >>> t = np.linspace(0, 1, 50)[:, None]
    >>> X = np.vstack([t * [1.0, 2.0, 2.0], [[5.0, 0, 0], [0, 5.0, 0]]])
    >>> c, d, inl = fit_line_ransac(X, 0.01, 50, np.random.default_rng(0))
    >>> np.round(np.abs(d), 6).tolist(), int(inl.sum())
    ([0.333333, 0.666667, 0.666667], 50)
    """
    n = len(X)
    i, j = rng.integers(0, n, (2, iterations))
    keep = i != j
    i, j = i[keep], j[keep]
    D = X[j] - X[i]
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    best, best_count = None, -1
    for a, d in zip(i, D):                        # a few hundred hypotheses, each vectorised over the points
        r = X - X[a]
        dist2 = np.einsum("ij,ij->i", r, r) - (r @ d) ** 2
        count = int((dist2 < tol * tol).sum())
        if count > best_count:
            best, best_count = dist2 < tol * tol, count
    for _ in range(2):                            # least squares on the inliers, then their new set
        c = X[best].mean(0)
        d = np.linalg.svd(X[best] - c, full_matrices=False)[2][0]
        r = X - c
        best = np.einsum("ij,ij->i", r, r) - (r @ d) ** 2 < tol * tol
    return c, d, best


class Us3dNeedleParams(MarkerParams):
    type: Literal["us3d_needle"] = "us3d_needle"
    marker: str = Field(description="the needle's mesh (its 'name' in the phantom's 'meshes'): the truth "
                                    "of the tests, and the label of the ideal segmentation")
    source: Literal["labels", "image"] = Field(
        "image", description="the voxels fitted: 'image': the B-mode voxels of grey level ≥ `threshold`; "
                             "'labels': the needle's label")
    threshold: int = Field(230, ge=1, le=255, description="image: grey level (0 … 255) of a needle voxel "
                                                             "(+14 dB over the RMS speckle of echogenicity-1 "
                                                             "tissue, which Rayleigh speckle reaches once in 10¹⁰)")
    inlier_tol: float = Field(0.0008, gt=0.0, le=0.01, description="RANSAC inlier distance to the line "
                                                                   "(m, `inlier_tol_mm` allowed)")
    iterations: int = Field(200, ge=10, le=5000, description="RANSAC hypotheses")
    radius: float = Field(0.0005, ge=0.0, le=0.005, description="image: the needle's radius (m, `radius_mm` "
                                                                 "allowed): the echo of its upper wall lies "
                                                                 "this far above its axis")
    entry: Vec3 = Field([0.0, -1.0, 0.0], description="probe-frame direction from which the needle enters: "
                                                      "the tip is the line's end the farthest along −entry")


@register("feature", "us3d_needle")
class Us3dNeedleFeature(Feature):
    """The needle tip ``p`` (m) and unit axis ``d`` (from the shaft to the tip), probe frame: ``s = (p, d)``.

    Bright voxels are fitted by a RANSAC line (:func:`fit_line_ransac`); the tip is the inlier
    farthest along the axis, the axis oriented away from ``entry``.
    ``L = [[−I₃, [p]×], [0, [d]×]]`` (6, 6): the rows of ``d`` have rank 2 (a unit vector).

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> f = Us3dNeedleFeature(Us3dNeedleFeature.Params(marker="jaw_a"), load_phantom("us_instrument"))
    >>> f.labels
    ['jaw_a_tip_x', 'jaw_a_tip_y', 'jaw_a_tip_z', 'jaw_a_dir_x', 'jaw_a_dir_y', 'jaw_a_dir_z']
    """

    Params = Us3dNeedleParams
    frame_type = Us3dFrame
    dim = 6
    units = ("m", "m", "m", "", "", "")  # tip, unit axis

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.label = _mesh_label(self, params.marker)
        self.labels = [f"{params.marker}_{k}_{c}" for k in ("tip", "dir") for c in "xyz"]

    def measure(self, frame):
        """``s`` = (tip (3,) m, axis (3,)); FeatureLost with fewer than MIN_VOXELS voxels on the line."""
        p = self.params
        return self.fit(frame, frame.image("labels") == self.label if p.source == "labels" else None, p.radius,
                        p.marker)

    def fit(self, frame, mask, radius, name, window=None):
        """``(s, s)`` of the needle whose voxels are ``mask`` (None: the B-mode voxels ≥ ``threshold``), of
        shaft ``radius`` (m); ``name`` for FeatureLost.

        ``window`` (m): for a curved shaft, straight only over a short length. The voxels within
        ``window`` of the tip found are fitted by a parabola ``r(t) = a + b t + q t²`` of their offsets
        from the line (t along it); the line is moved onto the parabola's chord over its last
        :data:`TIP_CHORD`, through its far end; twice, the window centred on the new tip. A long
        window averages the voxel noise of the slope.
        """
        p = self.params
        m = frame.image("bmode") >= p.threshold if mask is None else mask
        w, v, u = np.nonzero(m)
        if len(u) < MIN_VOXELS:
            raise FeatureLost(f"needle {name}", "occluded or not detected")
        X = frame.to_metric(np.column_stack([u, v, w]))
        # Seeded by the frame time: the same volume, the same fit.
        rng = np.random.default_rng(int(round(frame.t * 1e6)) & 0xFFFFFFFF)
        c, d, inl = fit_line_ransac(X, p.inlier_tol, p.iterations, rng)
        if inl.sum() < MIN_VOXELS:
            raise FeatureLost(f"needle {name}", "occluded or not detected")
        if d @ np.asarray(p.entry, float) > 0:
            d = -d
        t1 = float(((X[inl] - c) @ d).max())
        if window is not None:
            Xall = X
            for _ in range(2):
                tip = c + d * t1
                X = Xall[np.einsum("ij,ij->i", Xall - tip, Xall - tip) < window * window]
                keep = np.ones(len(X), bool)
                for _ in range(2):                  # least squares, then without the voxels 2 tol off it
                    t = (X - c) @ d
                    r = X - c - np.outer(t, d)
                    A = np.column_stack([np.ones_like(t), t, t * t])
                    coef, *_ = np.linalg.lstsq(A[keep], r[keep], rcond=None)
                    keep = np.linalg.norm(r - A @ coef, axis=1) < 2 * p.inlier_tol
                if keep.sum() < MIN_VOXELS:
                    raise FeatureLost(f"needle {name}", "occluded or not detected")
                a, b, q = coef
                t1 = float(t[keep].max())
                P1 = c + t1 * d + a + b * t1 + q * t1 * t1
                t0 = t1 - TIP_CHORD
                d = P1 - (c + t0 * d + a + b * t0 + q * t0 * t0)
                d /= np.linalg.norm(d)
                c, t1, inl = P1 - t1 * d, t1, keep
            if mask is not None:
                t1 += frame.voxel_size / 2   # the tip lies in the last labelled voxel, half a voxel on average
        if mask is None:
            t1 = self._end(frame, c, d, float(((X[inl] - c) @ d).min()), t1)
        tip = c + d * t1
        if mask is None:
            # The echoes come from the upper wall, in the voxel above it: the axis is radius + ½ voxel deeper.
            y = np.array([0.0, 1.0, 0.0]) - d[1] * d
            tip += (radius + frame.voxel_size / 2) * y / max(np.linalg.norm(y), 1e-12)
        s = np.concatenate([tip, d])
        return s, s

    @staticmethod
    def _end(frame, c, d, t0, t1):
        """Where the envelope along the axis falls to half its plateau: the end of a line of echoes seen
        through a symmetric PSF (a threshold near the plateau would stop a PSF width short of it)."""
        from scipy import ndimage

        h = frame.voxel_size
        t = np.arange(t0, t1 + 4 * h, h / 4)
        # The brightest of a 3 × 3 voxel cross-section around the axis at each t: the fitted axis runs
        # through the voxel centres of the echo, up to a voxel off its crest.
        e1 = np.linalg.svd(d[None])[2][1:]                # two unit vectors normal to d
        off = np.array([(i * e1[0] + j * e1[1]) * h for i in (-1, 0, 1) for j in (-1, 0, 1)])
        pts = (c + t[:, None] * d)[:, None, :] + off[None]
        uvw = frame.to_voxels(pts.reshape(-1, 3))
        e = ndimage.map_coordinates(frame.image("envelope"), uvw[:, ::-1].T, order=1, mode="nearest")
        e = e.reshape(len(t), len(off)).max(1)
        on = t <= t1
        half = 0.5 * float(np.median(e[on]))
        k = np.nonzero(on & (e >= half))[0][-1]          # the last sample of the plateau above half …
        beyond = np.nonzero((np.arange(len(t)) > k) & (e < half))[0]
        if not len(beyond):
            return float(t[-1])
        j = beyond[0]                                    # … and the first one under it: interpolate
        return float(t[j - 1] + (t[j] - t[j - 1]) * (e[j - 1] - half) / (e[j - 1] - e[j]))

    def interaction(self, s):
        L = np.zeros((6, 6))
        L[:3] = _point_L(s[:3])
        L[3:, 3:] = skew(s[3:])
        return L

    def overlay(self, frame):
        s, _ = self.measure(frame)
        tip = s[:3]
        return [(Shape.POLYLINE, frame.to_voxels(np.array([tip - 0.02 * s[3:], tip]))),
                (Shape.POINTS, frame.to_voxels(tip[None]))]


_Half = Annotated[int, Field(ge=0, le=20)]


class Us3dIntensityParams(FeatureParams):
    type: Literal["us3d_intensity"] = "us3d_intensity"
    center: Vec3 = Field([0.0, 0.016, 0.0], description="ROI centre in the probe frame (m, `center_mm` allowed)")
    half: list[_Half] = Field([3, 3, 3], min_length=3, max_length=3, description="samples on each side of the centre along x, y, "
                                                             "z (0 … 20): 2·half + 1 samples per axis")
    step: int = Field(2, ge=1, le=8, description="one sample every `step` voxels along each axis")
    sigma: float = Field(1.5, ge=0.0, le=5.0, description="σ (voxels) of the Gaussian smoothing of the B-mode")
    image: Literal["bmode", "envelope"] = Field("bmode", description="the volume whose intensities are used")


@register("feature", "us3d_intensity")
class Us3dIntensityFeature(Feature):
    """Intensities of a box of voxels fixed in the probe frame; row ``[∇Iᵀ, (p × ∇I)ᵀ]`` per sample.

    ``∇I`` (grey level per metre) is the central difference of the Gaussian-smoothed volume,
    divided by the voxel size. The lever-arm correction of the smoothing
    (:mod:`medvs.feature.ultrasound.intensity`) is left out: it is σ²/|p|² small here, with the samples
    deep under the probe face.

    Examples
    --------
    >>> f = Us3dIntensityFeature(Us3dIntensityFeature.Params(half=[1, 1, 1]), None)
    >>> f.dim
    27
    """

    Params = Us3dIntensityParams
    frame_type = Us3dFrame
    units = ("grey level",)

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.dim = int(np.prod([2 * k + 1 for k in params.half]))
        self.labels = [f"I{k}" for k in range(self.dim)]

    def _samples(self, frame):
        """Voxel indices (w, v, u) of the samples: a grid of ``step`` voxels around the centre's voxel."""
        p = self.params
        c = np.rint(frame.to_voxels(np.array([p.center]))[0]).astype(int)
        axes = [c[i] + p.step * np.arange(-k, k + 1) for i, k in enumerate(p.half)]
        U, V, W = np.meshgrid(*axes, indexing="ij")
        return W.ravel(), V.ravel(), U.ravel()

    def measure(self, frame):
        """``s`` = smoothed intensities (dim,); FeatureLost if the ROI leaves the volume."""
        from scipy import ndimage

        w, v, u = self._samples(frame)
        nz, ny, nx = frame.shape
        if min(w.min(), v.min(), u.min()) < 1 or w.max() > nz - 2 or v.max() > ny - 2 or u.max() > nx - 2:
            raise FeatureLost("ROI", "outside the image")
        vol = ndimage.gaussian_filter(frame.image(self.params.image).astype(np.float32), self.params.sigma,
                                      mode="nearest")
        h = frame.voxel_size
        g = np.column_stack([(vol[w, v, u + 1] - vol[w, v, u - 1]) / (2 * h),
                             (vol[w, v + 1, u] - vol[w, v - 1, u]) / (2 * h),
                             (vol[w + 1, v, u] - vol[w - 1, v, u]) / (2 * h)])
        P = frame.to_metric(np.column_stack([u, v, w]))
        return vol[w, v, u].astype(float), (P, g)

    def interaction(self, data):
        P, g = data
        return np.hstack([g, np.cross(P, g)])
