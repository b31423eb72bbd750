"""What a CT/MRI slice acquisition hands to the features.

Slice frame (the scanner's device frame, docs/slice.md): the slice plane is
z = 0, x runs along the image columns (u), y along the rows (v, downwards in
the picture), z = x × y is the slice normal. The image is centred on the
origin: pixel (u, v) ↔ metric (x, y) in metres,
``x = (u − cu) · pixel_size``, ``y = (v − cv) · pixel_size``, pixel centres at
integer (u, v) and ``cu = (W − 1) / 2``, ``cv = (H − 1) / 2``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import FeatureLost
from ...sections.moments import section_moments
from ...sections.rods import identify_rods
from ..lazy_images import LazyImages

__all__ = ["SliceFrame", "MIN_DZ", "rod_crossing"]

#: Smallest |d_z| (sine of the rod's angle to the slice plane) for which a crossing is measured.
MIN_DZ = 0.1


def rod_crossing(cTo, p0, d):
    """Where the axis of a rod crosses the plane z = 0: point (2,) and direction (3,), slice frame.

    Parameters
    ----------
    cTo : ndarray, shape (4, 4)
        Pose of the phantom frame in the slice frame.
    p0, d : ndarray, shape (3,)
        A point of the axis and its unit direction, phantom frame (m).

    Returns
    -------
    xy : ndarray, shape (2,)
        The crossing (m); ``nan`` when the axis is parallel to the plane.
    d : ndarray, shape (3,)
        The axis direction in the slice frame.

    Examples
    --------
    >>> xy, d = rod_crossing(np.eye(4), np.array([0.0, 0.0, 0.01]), np.array([1.0, 0.0, 1.0]) / np.sqrt(2))
    >>> np.round(xy * 1e3, 9).tolist()
    [-10.0, 0.0]
    """
    R, t = cTo[:3, :3], cTo[:3, 3]
    p, d = R @ p0 + t, R @ d
    with np.errstate(divide="ignore", invalid="ignore"):
        return p[:2] - p[2] / d[2] * d[:2] if d[2] != 0 else np.full(2, np.nan), d


@dataclass
class SliceFrame(LazyImages):
    """One slice: the section geometry (truth), the rods' axes and the rendered image (lazy).

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom (fiducial) frame in the slice frame.
    pixel_size : float
        Side of a square pixel (m).
    shape : (int, int)
        Image (height, width) in pixels.
    sections : dict
        Mesh name → list of :class:`~medvs.sections.cut.Section` where the
        mid-plane z = 0 cuts it (absent when it misses it).
    axes : dict
        Rod mesh name → ``(p0, d, radius)``: a point and the unit direction of
        its axis and its radius, phantom frame (m) (:func:`medvs.sections.crossings.rod_axis`).
    threshold : float
        Image level (the image's unit) above which a pixel belongs to a blob.
    gate : float
        Largest distance (m) from a rod's prediction to its blob's centroid, and largest RMS
        residual of the labelling of the blobs (:meth:`labelled`).
    up : ndarray, shape (3,)
        A phantom-frame direction that faces the slice frame's +z (how the fiducial frame is
        mounted): it tells apart the labellings of a symmetric frame.
    images : callable, optional
        ``images(frame, name)`` (:class:`~medvs.modality.lazy_images.LazyImages`) →
        ``"slice"`` (float32, the intensity: CT number, HU),
        ``"display"`` (uint8, windowed) or ``"labels"`` (uint8, 0 outside every
        mesh, i + 1 inside mesh i, at the mid-plane); computed once, cached.
    """

    t: float
    cTo: np.ndarray
    pixel_size: float
    shape: tuple
    sections: dict = field(default_factory=dict)
    axes: dict = field(default_factory=dict)
    threshold: float = 0.0
    gate: float = 0.003
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    @property
    def cu(self) -> float:
        """Column of x = 0 (pixels)."""
        return (self.shape[1] - 1) / 2

    @property
    def cv(self) -> float:
        """Row of y = 0 (pixels)."""
        return (self.shape[0] - 1) / 2

    def to_metric(self, uv: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) → slice-frame (x, y) in metres (n, 2).

        Examples
        --------
        >>> f = SliceFrame(0.0, np.eye(4), 0.0005, (101, 201))
        >>> f.to_metric(np.array([[100.0, 50.0], [110.0, 40.0]])).tolist()
        [[0.0, 0.0], [0.005, -0.005]]
        """
        uv = np.asarray(uv, float)
        return np.column_stack([(uv[:, 0] - self.cu) * self.pixel_size, (uv[:, 1] - self.cv) * self.pixel_size])

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Slice-frame (x, y) in metres (n, 2) → pixels (n, 2).

        Examples
        --------
        >>> f = SliceFrame(0.0, np.eye(4), 0.0005, (101, 201))
        >>> f.to_pixels(np.array([[0.005, -0.005]])).tolist()
        [[110.0, 40.0]]
        """
        xy = np.asarray(xy, float)
        return np.column_stack([xy[:, 0] / self.pixel_size + self.cu, xy[:, 1] / self.pixel_size + self.cv])

    def model_points(self, names):
        """The model crossings (n, 2) (m) and directions (n, 3) of rods ``names`` at the true pose :attr:`cTo`.

        Raises
        ------
        FeatureLost
            When a rod's axis lies (nearly) in the slice plane (``|d_z| <`` :data:`MIN_DZ`).

        Examples
        --------
        >>> f = SliceFrame(0.0, np.eye(4), 0.0005, (64, 64),
        ...                axes={"r": (np.zeros(3), np.array([0.0, 1.0, 0.0]), 0.001)})
        >>> f.model_points(["r"])
        Traceback (most recent call last):
        ...
        medvs.errors.FeatureLost: rod r: its axis lies (nearly) in the slice plane
        """
        xy, dirs = np.empty((len(names), 2)), np.empty((len(names), 3))
        for i, name in enumerate(names):
            if name not in self.axes:
                raise KeyError(f"{name!r} is not a rod of this phantom ({', '.join(self.axes) or 'none'})")
            p0, d, _r = self.axes[name]
            xy[i], dirs[i] = rod_crossing(self.cTo, p0, d)
            if abs(dirs[i, 2]) < MIN_DZ:
                raise FeatureLost(f"rod {name}", "its axis lies (nearly) in the slice plane")
        return xy, dirs

    def rod_points(self, names, source: str = "image", previous=None) -> np.ndarray:
        """Where the rods ``names`` cross the slice: (n, 2) metric points (x, y), slice frame.

        Parameters
        ----------
        names : list of str
            Rod meshes (keys of :attr:`axes`).
        source : {"ideal", "image"}
            ``ideal``: the centroid of the rod's section by the mid-plane (the
            exact axis crossing for a prism: an affine image of its
            cross-section). ``image``: the blobs of the rendered slice
            (threshold, connected components, intensity-weighted centroid
            above :attr:`threshold`): without ``previous``, labelled by the
            frame's pattern (:meth:`labelled`, no pose assumed); with it, each
            rod given the blob nearest its previous detection, within
            :attr:`gate`.
        previous : ndarray, shape (n, 2), optional
            A tracker's previous detections of the rods ``names`` (m).

        Raises
        ------
        FeatureLost
            A rod not cut by the slice; for ``image``, blobs the frame's pattern
            does not label, or a rod with no blob within the gate of its previous
            detection, or whose blob another rod takes (merged).

        Examples
        --------
        >>> from medvs.modality.slice.scanner import Slice, SliceParams
        >>> from medvs.phantom import load_phantom
        >>> from medvs.geometry import T_from_pose
        >>> ph = load_phantom("z_frame")
        >>> scanner = Slice(SliceParams(), ph, np.random.default_rng(0))
        >>> f = scanner.acquire(T_from_pose([0, 0, 0.002], [0, 0, 0]), 0.0)
        >>> d = f.rod_points(["z1", "z2", "z3"], "image") - f.rod_points(["z1", "z2", "z3"], "ideal")
        >>> bool(np.abs(d).max() < 0.3 * f.pixel_size)
        True
        """
        if source == "ideal":
            self.model_points(names)         # a rod (nearly) in the plane has no crossing
            out = np.empty((len(names), 2))
            for i, name in enumerate(names):
                sections = self.sections.get(name)
                if not sections:
                    raise FeatureLost(f"rod {name}", "not cut by the slice")
                m = section_moments(sections, order=1)
                out[i] = m[1, 0] / m[0, 0], m[0, 1] / m[0, 0]
            return out
        if source != "image":
            raise ValueError(f"source is 'ideal' or 'image', not {source!r}")
        if previous is None:
            every = list(self.axes)
            for name in names:
                if name not in self.axes:
                    raise KeyError(f"{name!r} is not a rod of this phantom ({', '.join(every) or 'none'})")
            return self.labelled()[[every.index(n) for n in names]]
        blobs = self.blobs()
        if len(blobs) == 0:
            raise FeatureLost(f"rod {names[0]}", "not seen in the slice")
        dist = np.linalg.norm(np.asarray(previous, float).reshape(-1, 2)[:, None, :] - blobs[None, :, :], axis=2)
        k = np.argmin(dist, axis=1)
        for i, name in enumerate(names):
            if dist[i, k[i]] > self.gate:
                raise FeatureLost(f"rod {name}", "not seen in the slice")
        for i, name in enumerate(names):
            if np.count_nonzero(k == k[i]) > 1:
                raise FeatureLost(f"rod {name}", "its blob is another rod's too (merged)")
        return blobs[k]

    def labelled(self) -> np.ndarray:
        """The blob of every rod of the phantom (in :attr:`axes` order), (n, 2) m, labelled by the
        frame's pattern alone (:func:`~medvs.sections.rods.identify_rods` within :attr:`gate`, with
        :attr:`up`): what an operator labelling a first scan does, with no pose assumed.

        Raises
        ------
        FeatureLost
            Not one blob per rod, or no single labelling that a pose fits.
        """
        if "labelled" not in self.cache:
            blobs = self.blobs()
            if len(blobs) != len(self.axes):
                raise FeatureLost("rods", f"{len(blobs)} blobs in the slice for the frame's {len(self.axes)} rods")
            p0 = np.array([a[0] for a in self.axes.values()])
            d = np.array([a[1] for a in self.axes.values()])
            order, fit = identify_rods(blobs, p0, d, self.gate, self.up)
            if order is None:
                raise FeatureLost("rods", fit)
            self.cache["labelled"] = blobs[order]
        return self.cache["labelled"]

    def blobs(self) -> np.ndarray:
        """Centroids (m, (k, 2)) of the bright blobs of the slice image, cached.

        A blob is a connected component (8-connected) of the pixels above
        :attr:`threshold`; its centroid weighs each pixel of the component by
        its level above the threshold, so the partial-volume tails count less
        than the core.
        """
        if "blobs" not in self.cache:
            import cv2

            img = self.image("slice")
            w = np.maximum(img.astype(np.float64) - self.threshold, 0.0)
            n, lab = cv2.connectedComponents((w > 0).astype(np.uint8), connectivity=8)
            idx = lab.ravel()
            vv, uu = np.indices(img.shape)
            m00 = np.bincount(idx, w.ravel(), n)[1:]
            m10 = np.bincount(idx, (w * uu).ravel(), n)[1:]
            m01 = np.bincount(idx, (w * vv).ravel(), n)[1:]
            self.cache["blobs"] = self.to_metric(np.column_stack([m10 / m00, m01 / m00]))
        return self.cache["blobs"]
