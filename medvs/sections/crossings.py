"""Where straight thin objects (rods, strings, jaws, a needle shaft) cross a plane, and how the crossing moves.

A thin straight object crosses the plane z = 0 of a device frame (a 2D probe's
image, a CT/MRI slice) in one small section; its axis crosses it in a point
``(x, y)`` (m, device frame). The axis comes from the mesh (:func:`rod_axis`);
the crossing's interaction with the device twist is :func:`crossing_interaction`
(docs/ultrasound.md, docs/slice.md).
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = ["MIN_ELONGATION", "rod_axis", "crossing_interaction", "thin_axes"]

#: Least length-to-radius ratio of a "thin" mesh, from its inertia (a rod of length ℓ, radius r: ℓ/r).
MIN_ELONGATION = 5.0


def rod_axis(mesh):
    """The axis of a thin mesh: centre of mass, unit direction and radius (phantom frame, m).

    The direction is the principal axis of least inertia; the radius is that of
    the solid cylinder with the same inertia about it, ``r = sqrt(2 I_axis / V)``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh (unit density: its mass is its volume).

    Returns
    -------
    p0 : ndarray, shape (3,)
    d : ndarray, shape (3,)
    radius : float
    elongation : float
        Length over radius of the cylinder of the same inertia (∞-like for a string).

    Examples
    --------
    >>> import trimesh
    >>> rod = trimesh.creation.cylinder(radius=0.001, height=0.04, sections=64)
    >>> p0, d, r, k = rod_axis(rod)
    >>> np.round(np.abs(d), 6).tolist(), round(r * 1e3, 2), round(k)
    ([0.0, 0.0, 1.0], 1.0, 40)
    """
    w, V = np.linalg.eigh(mesh.moment_inertia)
    m = mesh.volume
    r2 = 2.0 * w[0] / m
    length2 = max(12.0 * w[2:].mean() / m - 3.0 * r2, 0.0)        # I_perp = m (3 r² + ℓ²) / 12
    return np.asarray(mesh.center_mass, float), V[:, 0], float(np.sqrt(r2)), float(np.sqrt(length2 / r2))


def crossing_interaction(x, y, d):
    """Interaction matrix (2, 6) of the crossing point ``(x, y)`` (m) of an axis of direction ``d``.

    Parameters
    ----------
    x, y : float
        The crossing point in the probe frame (m).
    d : array_like, shape (3,)
        The axis direction in the probe frame (any length, ``d_z ≠ 0``).

    Examples
    --------
    An axis along the elevation z: only the in-plane motion moves the point.

    >>> crossing_interaction(0.01, 0.03, [0, 0, 1]).tolist()
    [[-1.0, 0.0, 0.0, 0.0, -0.0, 0.03], [0.0, -1.0, 0.0, 0.0, -0.0, -0.01]]
    """
    a, b = d[0] / d[2], d[1] / d[2]
    return np.array([[-1.0, 0.0, a, a * y, -a * x, y],
                     [0.0, -1.0, b, b * y, -b * x, -x]])


def thin_axes(phantom, markers, what="a thin mesh (a rod, a string, a jaw)"):
    """The axes ``(p0, d, r)`` (phantom frame, m) of the named thin meshes of ``phantom`` (see :func:`rod_axis`).

    ``markers`` must be mesh names of the phantom (:meth:`Feature._check_names
    <medvs.feature.base.Feature._check_names>` first).

    Raises
    ------
    ConfigError
        At ``markers.i`` for a mesh whose length over radius is under :data:`MIN_ELONGATION`.
    """
    names = [m.name for m in phantom.spec.meshes]
    meshes = phantom.meshes()
    axes = []
    for i, name in enumerate(markers):
        p0, d, r, k = rod_axis(meshes[names.index(name)][0])
        if k < MIN_ELONGATION:
            raise ConfigError(phantom.file, f"markers.{i}", f"{what}: length over radius ≥ {MIN_ELONGATION:g}",
                              f"{name} ({k:.1f})")
        axes.append((p0, d, r))
    return axes
