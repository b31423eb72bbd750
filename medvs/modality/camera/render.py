"""Rendered endoscope images of a phantom, and occlusion rays, with pybullet.

The phantom stays in the phantom frame, which is the pybullet world frame; the
camera moves. Meshes are loaded with their tissue colour (and as collision
shapes, for the occlusion rays); markers are thin coloured prisms on the
surface: discs for the points, strips for the lines, polygons for the patches.
Rendering uses the CPU TinyRenderer with flat colours (ambient light only, no
shadow), so every pixel is exactly the colour of the surface it sees: the
image processing of :mod:`medvs.modality.camera.extract` segments by colour.
"""
from __future__ import annotations

import numpy as np

from ...geometry.polygon import newell_normal
from .model import CameraModel

__all__ = ["PhantomScene"]

#: Thickness of the marker prisms (m): thin enough not to stand out, thick
#: enough to be a closed solid visible from any side.
MARKER_THICKNESS = 3e-4
#: Segments of the polygon approximating a point-marker disc.
DISC_SEGMENTS = 48
#: The occlusion ray stops this far (m) before the marker so that the surface
#: the marker is glued on does not count as an occluder.
RAY_STOP = 5e-4
#: OpenGL camera (x right, y up, looking along -z) from ours (y down, +z).
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def _import_pybullet():
    """Import pybullet without the build banner it prints to stderr (fd 2) from C."""
    import os
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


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
    """Marker prisms grouped by colour: dict RGB tuple -> list of (vertices, faces)."""
    z = np.array([0.0, 0.0, 1.0])
    ex, ey = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    ang = 2 * np.pi * np.arange(DISC_SEGMENTS) / DISC_SEGMENTS
    groups = {}
    for p in spec.markers.points:
        # Disc facing +z of the phantom, top face through the marker point.
        disc = np.asarray(p.position) + p.radius * (np.cos(ang)[:, None] * ex + np.sin(ang)[:, None] * ey)
        groups.setdefault(tuple(p.color), []).append(_prism(disc, z, MARKER_THICKNESS))
    for l in spec.markers.lines:
        a, b, n = (np.asarray(v, dtype=float) for v in (l.start, l.end, l.normal))
        n = n / np.linalg.norm(n)
        side = np.cross(n, b - a)
        side *= 0.5 * l.width / np.linalg.norm(side)
        strip = np.array([a - side, b - side, b + side, a + side])
        groups.setdefault(tuple(l.color), []).append(_prism(strip, n, MARKER_THICKNESS))
    for q in spec.markers.patches:
        poly = np.asarray(q.vertices, dtype=float)
        n = newell_normal(poly)
        if n[2] < 0:  # face +z of the phantom whatever the vertex order
            poly, n = poly[::-1], -n
        groups.setdefault(tuple(q.color), []).append(_prism(poly, n, MARKER_THICKNESS))
    return groups


def _merge(solids):
    """Concatenate (vertices, faces) pairs into one mesh."""
    verts, faces, base = [], [], 0
    for v, f in solids:
        verts.append(v)
        faces.append(f + base)
        base += len(v)
    return np.vstack(verts), np.vstack(faces)


def _gl_projection(cam: CameraModel, near: float, far: float) -> np.ndarray:
    """OpenGL projection matrix (4×4, row-major) reproducing the pinhole ``cam`` in TinyRenderer.

    TinyRenderer samples pixel column ``i`` at window x = i and row ``j`` at
    window y = height - 1 - j (measured, see the tests), hence the ``+ 1`` on
    ``cy``; with it pixel centres land exactly on ``cam.project``.
    """
    W, H = cam.width, cam.height
    P = np.zeros((4, 4))
    P[0, 0] = 2 * cam.fx / W
    P[0, 2] = 1 - 2 * cam.cx / W
    P[1, 1] = 2 * cam.fy / H
    P[1, 2] = 2 * (cam.cy + 1) / H - 1
    P[2, 2] = -(far + near) / (far - near)
    P[2, 3] = -2 * far * near / (far - near)
    P[3, 2] = -1.0
    return P


class _Lens:
    """How to render a (possibly distorted) camera: a pinhole canvas and a remap to the lens.

    Undistorted cameras render directly. A distorted one renders a pinhole
    image with the same focal lengths on a canvas covering every ray the lens
    sees, then ``cv2.remap`` samples it at the undistorted position of each
    output pixel (nearest neighbour, so the image keeps exact surface colours).
    """

    def __init__(self, cam: CameraModel):
        self.maps = None
        if not cam.distorted:
            self.pinhole = cam
            return
        import cv2

        W, H = cam.width, cam.height
        u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
        uv = np.column_stack([u.ravel(), v.ravel()])
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, np.array(cam.dist), None, None, None,
                                 crit).reshape(-1, 2)
        # The iterative inversion fails where the distortion polynomial folds
        # over (far corners of strong lenses): those pixels stay background.
        ok = np.abs(cam.distort(xy) * (cam.fx, cam.fy) + (cam.cx, cam.cy) - uv).max(1) < 1e-2
        ideal = xy * (cam.fx, cam.fy)  # pinhole pixels relative to the principal point
        # Cap the canvas at 3× the image so that a wild lens cannot blow up the render cost.
        lo = np.maximum(np.floor(ideal[ok].min(0)) - 1, -1.5 * np.array([W, H]))
        hi = np.minimum(np.ceil(ideal[ok].max(0)) + 1, 1.5 * np.array([W, H]))
        ok &= np.all((ideal >= lo) & (ideal <= hi), axis=1)
        size = (hi - lo + 1).astype(int)
        self.pinhole = CameraModel(cam.fx, cam.fy, -lo[0], -lo[1], int(size[0]), int(size[1]))
        mx = np.where(ok, ideal[:, 0] - lo[0], -1.0).reshape(H, W).astype(np.float32)
        my = np.where(ok, ideal[:, 1] - lo[1], -1.0).reshape(H, W).astype(np.float32)
        self.maps = cv2.convertMaps(mx, my, cv2.CV_16SC2, nninterpolation=True)

    def apply(self, rgb):
        if self.maps is None:
            return rgb
        import cv2

        return cv2.remap(rgb, self.maps[0], self.maps[1], cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=PhantomScene.BACKGROUND)


class PhantomScene:
    """The phantom in its own pybullet DIRECT client, for images and occlusion rays.

    Parameters
    ----------
    phantom : Phantom
        Meshes (rendered in their tissue colour, and collision shapes for
        :meth:`occluded`) and markers (visual only, colour from the spec).
    near, far : float
        Clipping depths of the rendered images (m).

    Notes
    -----
    Render time is TinyRenderer's (single-threaded, CPU): about 0.03 µs per
    empty pixel, 0.2 µs per pixel covered by the phantom and 0.5 µs per mesh
    triangle, so a 320×240 image costs ≈ 2 ms empty and ≈ 15 ms when the
    phantom fills it; a distorted camera renders a larger pinhole canvas.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> scene = PhantomScene(load_phantom("planar_4dots"))
    >>> img = scene.render(CameraModel(300, 300, 160, 120, 320, 240),
    ...                    T_from_pose([0, 0, 0.3], [np.pi, 0, 0]))
    >>> img.shape, img.dtype
    ((240, 320, 3), dtype('uint8'))
    """

    #: RGB of pixels that see nothing (TinyRenderer clears to white).
    BACKGROUND = (255, 255, 255)

    def __init__(self, phantom, near: float = 0.005, far: float = 2.0):
        self._cid = None  # set first: __del__ runs even if the constructor fails
        pybullet = _import_pybullet()

        self._pb = pybullet
        self.near, self.far = near, far
        self._cid = pybullet.connect(pybullet.DIRECT)
        self._lenses = {}
        self._mesh_bodies = []
        # Markers first: the pad pixels they cover then fail the depth test
        # before shading, the expensive part of TinyRenderer.
        for color, solids in _marker_solids(phantom.spec).items():
            verts, faces = _merge(solids)
            vis = self._visual(verts, faces, color)
            pybullet.createMultiBody(0, -1, vis, physicsClientId=self._cid)
        for mesh, tissue in phantom.meshes():
            verts, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
            vis = self._visual(verts, faces, tissue.color)
            # A static concave triangle mesh, exact for the rays (no convex hull).
            col = pybullet.createCollisionShape(pybullet.GEOM_MESH, vertices=verts.tolist(),
                                                indices=faces.ravel().tolist(),
                                                flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH,
                                                physicsClientId=self._cid)
            self._mesh_bodies.append(pybullet.createMultiBody(0, col, vis, physicsClientId=self._cid))

    def _visual(self, verts, faces, color):
        rgba = [c / 255.0 for c in color] + [1.0]
        return self._pb.createVisualShape(self._pb.GEOM_MESH, vertices=verts.tolist(),
                                          indices=faces.ravel().tolist(), rgbaColor=rgba,
                                          physicsClientId=self._cid)

    def close(self):
        """Disconnect the pybullet client (also done when the scene is garbage-collected)."""
        if self._cid is not None:
            try:
                self._pb.disconnect(physicsClientId=self._cid)
            except Exception:  # interpreter shutdown: pybullet may already be gone
                pass
            self._cid = None

    def __del__(self):
        self.close()

    def render(self, camera: CameraModel, cTo: np.ndarray) -> np.ndarray:
        """RGB image of the phantom seen by ``camera`` with the phantom at pose ``cTo``.

        Parameters
        ----------
        camera : CameraModel
            True intrinsics; a non-zero ``dist`` is applied to the rendered
            pinhole image with ``cv2.remap`` (maps cached per camera model).
        cTo : ndarray, shape (4, 4)
            Pose of the phantom frame in the camera frame (m).

        Returns
        -------
        ndarray, shape (height, width, 3), uint8
            RGB, pixel ``[v, u]``; a point at ``Xc`` in the camera frame is
            imaged at ``camera.project(Xc)``.

        Examples
        --------
        >>> from medvs.phantom import load_phantom
        >>> from medvs.geometry import T_from_pose
        >>> cam = CameraModel(300, 300, 160, 120, 320, 240)
        >>> img = PhantomScene(load_phantom("planar_4dots")).render(
        ...     cam, T_from_pose([0, 0, 0.3], [np.pi, 0, 0]))
        >>> img[120, 160].tolist(), img[165, 160].tolist()   # the patch, the pad
        ([30, 30, 160], [225, 215, 200])
        """
        key = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height,
               tuple(camera.dist))
        lens = self._lenses.get(key)
        if lens is None:
            lens = self._lenses[key] = _Lens(camera)
        cam = lens.pinhole
        pb = self._pb
        view = (_GL_FROM_CV @ np.asarray(cTo, dtype=float)).T.ravel().tolist()  # column-major
        proj = _gl_projection(cam, self.near, self.far).T.ravel().tolist()
        _, _, rgba, _, _ = pb.getCameraImage(
            cam.width, cam.height, viewMatrix=view, projectionMatrix=proj,
            renderer=pb.ER_TINY_RENDERER, flags=pb.ER_NO_SEGMENTATION_MASK, shadow=0,
            lightAmbientCoeff=1.0, lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0,
            physicsClientId=self._cid)
        rgb = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[..., :3])
        return lens.apply(rgb)

    def first_hit(self, start, end):
        """The first mesh the segment ``start`` → ``end`` (phantom frame, m) hits.

        Returns
        -------
        (float, int) or None
            The fraction of the segment where it hits, and the index of the
            mesh (in ``phantom.meshes()`` order); None when it hits nothing.
        """
        body, _link, fraction = self._pb.rayTest(list(start), list(end), physicsClientId=self._cid)[0][:3]
        if body < 0 or body not in self._mesh_bodies:
            return None
        return float(fraction), self._mesh_bodies.index(body)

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
        hits = self._pb.rayTestBatch([eye.tolist()] * idx.size, ends.tolist(),
                                     physicsClientId=self._cid)
        out[idx] = [h[0] >= 0 and k > 0 for h, k in zip(hits, keep)]
        return out
