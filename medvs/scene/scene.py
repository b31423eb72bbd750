"""The phantom as a pybullet scene shared by the devices: rays for occlusion and contact, bodies to render.

The phantom stays in the phantom frame, which is the pybullet world frame; the
devices move. Below every modality: the endoscope renders it
(:mod:`medvs.modality.camera.render`) and asks it which markers the tissue
hides (:meth:`PhantomScene.occluded`); a probe and a force sensor find the
tissue along their axis (:mod:`medvs.scene.contact`).
"""
from __future__ import annotations

import numpy as np

from ..geometry.polygon import newell_normal
from ..imports import import_pybullet
from ..phantom.phantom import Optics

__all__ = ["PhantomScene", "RAY_STOP"]

#: Thickness of the marker prisms (m): thin enough not to stand out, thick
#: enough to be a closed solid visible from any side.
MARKER_THICKNESS = 3e-4
#: Segments of the polygon approximating a point-marker disc.
DISC_SEGMENTS = 48
#: The occlusion ray stops this far (m) before the marker so that the surface
#: the marker is glued on does not count as an occluder.
RAY_STOP = 5e-4


def _prism(top, normal, thickness):
    """Closed prism under a planar polygon, as (vertices (k, 3), triangle indices (t, 3)).

    ``top`` (m, 3) must be star-shaped around its vertex mean and counter-
    clockwise seen from the ``normal`` side; the prism extends ``thickness``
    along ``-normal``. Triangles wind counter-clockwise seen from outside,
    which the renderer needs (it culls back faces).
    """
    m = len(top)
    bottom = top - thickness * np.asarray(normal)
    verts = np.vstack([top, bottom, top.mean(0), bottom.mean(0)])
    ct, cb = 2 * m, 2 * m + 1
    i = np.arange(m)
    j = (i + 1) % m
    faces = np.vstack([
        np.column_stack([np.full(m, ct), i, j]),            # top fan
        np.column_stack([np.full(m, cb), m + j, m + i]),    # bottom fan, reversed
        np.column_stack([i, m + i, m + j]),                  # sides
        np.column_stack([i, m + j, j]),
    ])
    return verts, faces


def _marker_solids(spec):
    """Marker prisms grouped by look: dict (RGB tuple, optics JSON) -> list of (vertices, faces)."""
    z = np.array([0.0, 0.0, 1.0])
    ex, ey = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    ang = 2 * np.pi * np.arange(DISC_SEGMENTS) / DISC_SEGMENTS
    groups = {}
    for p in spec.markers.points:
        # Disc facing +z of the phantom, top face through the marker point.
        disc = np.asarray(p.position) + p.radius * (np.cos(ang)[:, None] * ex + np.sin(ang)[:, None] * ey)
        groups.setdefault(_look(p), []).append(_prism(disc, z, MARKER_THICKNESS))
    for l in spec.markers.lines:
        a, b, n = (np.asarray(v, dtype=float) for v in (l.start, l.end, l.normal))
        n = n / np.linalg.norm(n)
        side = np.cross(n, b - a)
        side *= 0.5 * l.width / np.linalg.norm(side)
        strip = np.array([a - side, b - side, b + side, a + side])
        groups.setdefault(_look(l), []).append(_prism(strip, n, MARKER_THICKNESS))
    for q in spec.markers.patches:
        poly = np.asarray(q.vertices, dtype=float)
        n = newell_normal(poly)
        if n[2] < 0:  # face +z of the phantom whatever the vertex order
            poly, n = poly[::-1], -n
        groups.setdefault(_look(q), []).append(_prism(poly, n, MARKER_THICKNESS))
    return groups


def _look(marker):
    """What a marker's body is drawn with: its colour and its optics (markers alike share one body)."""
    return tuple(marker.color), marker.optics.model_dump_json()


def _merge(solids):
    """Concatenate (vertices, faces) pairs into one mesh."""
    verts, faces, base = [], [], 0
    for v, f in solids:
        verts.append(v)
        faces.append(f + base)
        base += len(v)
    return np.vstack(verts), np.vstack(faces)


class PhantomScene:
    """The phantom in its own pybullet DIRECT client: the bodies that devices see, render and touch.

    Meshes are static concave collision shapes (exact for the rays of
    :meth:`first_hit` and :meth:`occluded`) drawn in their tissue colour;
    markers are thin coloured prisms on the surface (visual only): discs for
    the points, strips for the lines, polygons for the patches. An endoscope
    renders the client (:func:`medvs.modality.camera.render.render`); a probe
    or a force sensor casts its contact ray (:func:`medvs.scene.contact.probe_contact`).

    Parameters
    ----------
    phantom : Phantom
        Its meshes and markers, in the phantom frame (the pybullet world frame).

    Attributes
    ----------
    pb : module
        pybullet.
    client : int
        The DIRECT client's id (None once :meth:`close` ran).
    materials : dict
        Body unique id (the renderer's segmentation value) → ``(RGB tuple, Optics)``.
    cache : dict
        What the devices derive from the scene once (e.g. the endoscope's texture charts).

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> scene = PhantomScene(load_phantom("planar_4dots"))   # a pad whose top face is z = −0.05 mm
    >>> fraction, mesh = scene.first_hit([0, 0, 0.1], [0, 0, -0.1])   # down from 10 cm above
    >>> round((0.1 - 0.2 * fraction) * 1e3, 3), mesh                 # the hit's z (mm), the pad
    (-0.05, 0)
    """

    def __init__(self, phantom):
        self.client = None  # set first: __del__ runs even if the constructor fails
        pybullet = import_pybullet()

        self.pb = pybullet
        self.client = pybullet.connect(pybullet.DIRECT)
        self._mesh_bodies = []
        self.materials = {}
        self.cache = {}
        # Markers first: the pad pixels they cover then fail the depth test
        # before shading, the expensive part of TinyRenderer.
        for (color, optics), solids in _marker_solids(phantom.spec).items():
            verts, faces = _merge(solids)
            vis = self._visual(verts, faces, color)
            body = pybullet.createMultiBody(0, -1, vis, physicsClientId=self.client)
            self.materials[body] = (color, Optics.model_validate_json(optics))
        for mesh, tissue in phantom.surfaces():  # arrays: pybullet needs no trimesh
            verts, faces = mesh.vertices, mesh.faces
            vis = self._visual(verts, faces, tissue.color)
            # A static concave triangle mesh, exact for the rays (no convex hull).
            col = pybullet.createCollisionShape(pybullet.GEOM_MESH, vertices=verts.tolist(),
                                                indices=faces.ravel().tolist(),
                                                flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH,
                                                physicsClientId=self.client)
            self._mesh_bodies.append(pybullet.createMultiBody(0, col, vis, physicsClientId=self.client))
            self.materials[self._mesh_bodies[-1]] = (tuple(tissue.color), tissue.optics)

    def _visual(self, verts, faces, color):
        rgba = [c / 255.0 for c in color] + [1.0]
        return self.pb.createVisualShape(self.pb.GEOM_MESH, vertices=verts.tolist(),
                                         indices=faces.ravel().tolist(), rgbaColor=rgba,
                                         physicsClientId=self.client)

    def close(self):
        """Disconnect the pybullet client (also done when the scene is garbage-collected)."""
        if self.client is not None:
            try:
                self.pb.disconnect(physicsClientId=self.client)
            except Exception:  # interpreter shutdown: pybullet may already be gone
                pass
            self.client = None

    def __del__(self):
        self.close()

    def first_hit(self, start, end):
        """The first mesh the segment ``start`` → ``end`` (phantom frame, m) hits.

        Returns
        -------
        (float, int) or None
            The fraction of the segment where it hits, and the index of the
            mesh (in ``phantom.meshes()`` order); None when it hits nothing.
        """
        body, _link, fraction = self.pb.rayTest(list(start), list(end), physicsClientId=self.client)[0][:3]
        if body < 0 or body not in self._mesh_bodies:
            return None
        return float(fraction), self._mesh_bodies.index(body)

    def ray_hit(self, start, end):
        """Where the segment ``start`` → ``end`` (phantom frame, m) first meets a mesh, and the normal there.

        Returns
        -------
        (ndarray (3,), ndarray (3,)) or None
            The hit point (m) and the unit surface normal (pybullet's, facing the
            ray's side), both in the phantom frame; None when it hits nothing.

        Examples
        --------
        >>> from medvs.phantom import load_phantom
        >>> scene = PhantomScene(load_phantom("planar_4dots"))
        >>> P, n = scene.ray_hit([0.01, 0, 0.1], [0.01, 0, -0.1])
        >>> (P * 1e3).round(3).tolist(), n.round(6).tolist()
        ([10.0, 0.0, -0.05], [0.0, 0.0, 1.0])
        """
        body, _link, _fraction, position, normal = self.pb.rayTest(list(start), list(end),
                                                                    physicsClientId=self.client)[0][:5]
        if body < 0 or body not in self._mesh_bodies:
            return None
        return np.array(position), np.array(normal)

    def occluded(self, cTo: np.ndarray, Xc: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """Whether the phantom meshes hide point markers from the camera.

        A marker is occluded when the segment from the camera centre to it,
        stopped :data:`RAY_STOP` short of it, hits a mesh. Marker solids are
        not obstacles (they have no collision shape).

        Parameters
        ----------
        cTo : ndarray, shape (4, 4)
            Pose of the phantom frame in the camera frame (m).
        Xc : ndarray, shape (n, 3)
            Markers in the camera frame (m).
        candidates : ndarray of bool, shape (n,)
            Markers to test; the others are reported not occluded.

        Returns
        -------
        ndarray of bool, shape (n,)

        Examples
        --------
        >>> from medvs.phantom import load_phantom
        >>> from medvs.geometry import T_from_pose
        >>> ph = load_phantom("liver")
        >>> scene = PhantomScene(ph)
        >>> below = T_from_pose([0, 0, 0.3], [0, 0, 0])   # camera under the organ, looking up
        >>> Xc = ph.points @ below[:3, :3].T + below[:3, 3]
        >>> bool(scene.occluded(below, Xc, np.ones(len(Xc), bool)).all())
        True
        """
        out = np.zeros(len(Xc), dtype=bool)
        idx = np.flatnonzero(candidates)
        if idx.size == 0 or not self._mesh_bodies:
            return out
        R, t = cTo[:3, :3], cTo[:3, 3]
        eye = -R.T @ t
        target = (Xc[idx] - t) @ R  # R^T (Xc - t), row-wise: markers in the phantom frame
        d = target - eye
        length = np.linalg.norm(d, axis=1)
        keep = np.maximum(length - RAY_STOP, 0.0) / np.where(length > 0, length, 1.0)
        ends = eye + d * keep[:, None]
        hits = self.pb.rayTestBatch([eye.tolist()] * idx.size, ends.tolist(), physicsClientId=self.client)
        out[idx] = [h[0] >= 0 and k > 0 for h, k in zip(hits, keep)]
        return out
