"""What a 3D ultrasound acquisition hands to the features: a volume of voxels.

Probe frame (as the 2D probe, docs/conventions.md): x lateral, y axial (depth,
+y into the tissue), z elevation; the probe face is the plane y = 0. The
volume arrays are indexed ``[w, v, u]`` (shape ``(nz, ny, nx)``): ``vol[w]`` is
a slice parallel to the 2D probe's image plane, rows = depth, columns =
lateral. Voxel (u, v, w) ↔ metric ``x = (u − cu)·voxel``, ``y = v·voxel``,
``z = (w − cw)·voxel``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..lazy_images import LazyImages

__all__ = ["Us3dFrame"]


@dataclass
class Us3dFrame(LazyImages):
    """One volume acquisition: the truth pose and the volumes (lazy).

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom frame in the probe frame.
    voxel_size : float
        Side of a cubic voxel (m).
    shape : (int, int, int)
        Volume (nz, ny, nx) in voxels.
    cu, cw : float
        Voxel column of x = 0 and slice of z = 0.
    contact : float
        Penetration of the probe face into the tissue along +y (m), > 0 in contact.
    images : callable, optional
        ``images(frame, name)`` (:class:`~medvs.modality.lazy_images.LazyImages`) →
        the volume ``"bmode"`` (uint8), ``"envelope"`` (float32,
        linear) or ``"labels"`` (uint8: 0 outside every mesh, i + 1 inside mesh i),
        each of shape :attr:`shape`; computed on first access and cached.
    displace : callable, optional
        ``displace(cTc2)`` → the frame of the same tissue at the same time seen
        from the probe displaced to ``cTc2`` (4×4, in this probe's frame).
    instruments : list of Instrument, optional
        The robots' instruments in the probe frame, imaged in the volumes
        (:class:`~medvs.robot.base.Instrument`); None when the acquisition was
        not told about them (the desired view, made before the run).
    instrument_label : int
        Label of the first instrument in the ``"labels"`` volume (the next ones follow).
    """

    t: float
    cTo: np.ndarray
    voxel_size: float
    shape: tuple
    cu: float
    cw: float
    contact: float = 0.0
    instruments: Optional[list] = field(default=None, repr=False)
    instrument_label: int = 0

    def to_metric(self, uvw: np.ndarray) -> np.ndarray:
        """Voxel coordinates (n, 3) as (u, v, w) → probe-frame (x, y, z) in metres (n, 3).

        Examples
        --------
        >>> f = Us3dFrame(0.0, np.eye(4), 0.0005, (64, 64, 64), 31.5, 31.5)
        >>> f.to_metric(np.array([[31.5, 20.0, 33.5]])).tolist()
        [[0.0, 0.01, 0.001]]
        """
        uvw = np.asarray(uvw, float)
        return np.column_stack([(uvw[:, 0] - self.cu) * self.voxel_size, uvw[:, 1] * self.voxel_size,
                                (uvw[:, 2] - self.cw) * self.voxel_size])

    def to_voxels(self, xyz: np.ndarray) -> np.ndarray:
        """Probe-frame (x, y, z) in metres (n, 3) → voxel coordinates (u, v, w) (n, 3).

        Examples
        --------
        >>> f = Us3dFrame(0.0, np.eye(4), 0.0005, (64, 64, 64), 31.5, 31.5)
        >>> f.to_voxels(np.array([[0.0, 0.01, 0.001]])).tolist()
        [[31.5, 20.0, 33.5]]
        """
        xyz = np.asarray(xyz, float)
        return np.column_stack([xyz[:, 0] / self.voxel_size + self.cu, xyz[:, 1] / self.voxel_size,
                                xyz[:, 2] / self.voxel_size + self.cw])
