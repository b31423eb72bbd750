"""Contact of a probe with the tissue: a spring along the probe axis, F = k δ.

The probe face is the plane y = 0 of the probe frame and presses along +y
(into the tissue). Its penetration δ is measured along the probe axis: a ray
through the probe origin, cast from well above the face, finds the first
tissue surface (pybullet ray test on the phantom meshes). δ > 0 is contact;
the stiffness k is that of the tissue first met. Why a spring and not
pybullet's contact dynamics: the servo needs a force that is a smooth,
known function of the pose (its interaction is then 1/k along y), and a
rigid-body contact solver gives impulses, not tissue compliance.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Contact", "probe_contact", "REACH"]

#: Half-length of the ray along the probe axis (m): the surface must lie within ±REACH of the face.
REACH = 0.5


class Contact:
    """The probe's contact: penetration ``depth`` (m, > 0 in contact), ``stiffness`` k (N/m), force k δ (N)."""

    __slots__ = ("depth", "stiffness", "mesh")

    def __init__(self, depth, stiffness, mesh):
        self.depth, self.stiffness, self.mesh = depth, stiffness, mesh

    @property
    def force(self) -> float:
        """Contact force along +y of the probe (N): k δ in contact, 0 otherwise."""
        return self.stiffness * self.depth if self.depth > 0 else 0.0


def probe_contact(scene, tissues, cTo: np.ndarray) -> Contact:
    """The contact of the probe at pose ``cTo`` (phantom in probe frame) with the phantom of ``scene``.

    Parameters
    ----------
    scene : PhantomScene
        The phantom's pybullet scene (:meth:`~medvs.scene.scene.PhantomScene.first_hit`).
    tissues : list of Tissue
        The tissue of each mesh, in ``phantom.meshes()`` order.
    cTo : ndarray, shape (4, 4)

    Returns
    -------
    Contact
        ``depth`` is −inf when the axis meets no tissue within :data:`REACH`.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.scene.scene import PhantomScene
    >>> ph = load_phantom("planar_4dots")                       # a pad whose top face is z = −0.05 mm
    >>> cTo = T_from_pose([0, -0.00205, 0], [np.pi / 2, 0, 0])  # probe y along the phantom's −z, 2 mm in
    >>> c = probe_contact(PhantomScene(ph), [t for _, t in ph.meshes()], cTo)
    >>> round(c.depth * 1e3, 6)
    2.0
    """
    R, t = cTo[:3, :3], cTo[:3, 3]
    ends = np.array([[0.0, -REACH, 0.0], [0.0, REACH, 0.0]])
    start, end = (ends - t) @ R  # R^T (p − t), row-wise: the ray in the phantom frame
    hit = scene.first_hit(start, end)
    if hit is None:
        return Contact(-np.inf, 0.0, -1)
    fraction, mesh = hit
    return Contact(REACH - 2.0 * REACH * fraction, tissues[mesh].stiffness, mesh)
