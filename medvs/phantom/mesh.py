"""A phantom's mesh as arrays, its trimesh made on first use, and meshes kept between runs.

trimesh parses the mesh files and builds the primitives; what it makes of them
is kept as arrays, in a cache folder keyed by what went in (the file's bytes, the
scale and pose, trimesh's version). A run whose meshes are in the cache then
needs trimesh only where a device or a check really works on a mesh (a
section, a ray, a point-inside test), not to know a mesh's bounds or whether it
is closed: importing trimesh takes most of a second on a 2-core machine, more
than ``medvs validate`` takes without it.

The cache folder is ``$MEDVS_CACHE_DIR`` if set (``off``, or a relative path,
turns the cache off), else ``$XDG_CACHE_HOME/medvs``, else ``~/.cache/medvs``; its ``meshes/``
subfolder holds one ``.npz`` per mesh, written by medvs only (to a temporary
name, then renamed). A file that cannot be read back is ignored and the mesh
parsed again; a folder that cannot be written leaves the cache off.
"""
from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Optional

import numpy as np

__all__ = ["Mesh", "cache_folder", "cached"]


class Mesh:
    """Triangles of one phantom mesh, in the phantom frame (m).

    Parameters
    ----------
    vertices : ndarray, shape (n, 3)
    faces : ndarray of int, shape (m, 3)
        Vertex indices of each triangle.
    face_normals : ndarray, shape (m, 3)
        Unit outward normals, as trimesh computed them.
    is_watertight : bool
        Whether the surface is closed (every edge shared by two faces): only a
        closed mesh has an inside.

    Attributes
    ----------
    bounds : ndarray, shape (2, 3)
        Minimum and maximum corner of the axis-aligned bounding box (m).

    Examples
    --------
    >>> import trimesh
    >>> m = Mesh.of(trimesh.creation.box(extents=[2, 2, 2]))
    >>> m.bounds.tolist(), m.is_watertight, len(m.trimesh().faces)
    ([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]], True, 12)
    """

    __slots__ = ("vertices", "faces", "face_normals", "is_watertight", "bounds", "_trimesh")

    def __init__(self, vertices, faces, face_normals, is_watertight: bool):
        self.vertices, self.faces, self.face_normals = vertices, faces, face_normals
        self.is_watertight = bool(is_watertight)
        self.bounds = np.array([vertices.min(axis=0), vertices.max(axis=0)])
        self._trimesh = None

    @classmethod
    def of(cls, mesh) -> "Mesh":
        """The arrays of a ``trimesh.Trimesh`` (which is then what :meth:`trimesh` returns)."""
        out = cls(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64),
                  np.asarray(mesh.face_normals, float), mesh.is_watertight)
        out._trimesh = mesh
        return out

    def trimesh(self):
        """The ``trimesh.Trimesh`` of these arrays, made (and trimesh imported) on the first call.

        ``process=False``: the arrays are already what trimesh made of the file,
        merged vertices and all, so the mesh is the one a fresh parse gives.
        """
        if self._trimesh is None:
            import trimesh

            self._trimesh = trimesh.Trimesh(vertices=self.vertices, faces=self.faces,
                                            face_normals=self.face_normals, process=False)
        return self._trimesh


def cache_folder(environ=os.environ) -> Optional[Path]:
    """The folder of cached meshes, or None when ``MEDVS_CACHE_DIR=off``.

    Parameters
    ----------
    environ : mapping
        The environment variables to read.

    Examples
    --------
    >>> str(cache_folder({"MEDVS_CACHE_DIR": "/tmp/medvs-cache"}))
    '/tmp/medvs-cache/meshes'
    >>> str(cache_folder({"XDG_CACHE_HOME": "/home/me/.cache"}))
    '/home/me/.cache/medvs/meshes'
    >>> cache_folder({"MEDVS_CACHE_DIR": "off"}) is None
    True
    >>> cache_folder({"MEDVS_CACHE_DIR": "rel/dir"}) is None      # relative: would land in the working folder
    True
    """
    root = environ.get("MEDVS_CACHE_DIR")
    if root is not None:
        return Path(root) / "meshes" if root != "off" and Path(root).is_absolute() else None
    xdg = environ.get("XDG_CACHE_HOME")  # a relative one is to be ignored (XDG base directory spec)
    return (Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache") / "medvs" / "meshes"


@functools.cache
def _trimesh_version() -> str:
    from importlib.metadata import version

    return version("trimesh")


def cached(make, *key_parts: bytes) -> Mesh:
    """The :class:`Mesh` that ``make()`` (a ``trimesh.Trimesh``) gives, from the cache when it holds it.

    Parameters
    ----------
    make : callable
        Builds the trimesh (parses the file, checks it): called on a miss only.
        Whatever it raises reaches the caller, and nothing is cached.
    *key_parts : bytes
        Everything the mesh depends on besides trimesh's version.

    Examples
    --------
    >>> import os, tempfile, trimesh
    >>> saved = dict(os.environ); os.environ["MEDVS_CACHE_DIR"] = tempfile.mkdtemp()
    >>> calls = []
    >>> def make():
    ...     calls.append(1)
    ...     return trimesh.creation.box(extents=[1, 2, 3])
    >>> a, b = cached(make, b"box 1 2 3"), cached(make, b"box 1 2 3")
    >>> len(calls), b.bounds.tolist(), b.is_watertight
    (1, [[-0.5, -1.0, -1.5], [0.5, 1.0, 1.5]], True)
    >>> os.environ.clear(); os.environ.update(saved)
    """
    folder = cache_folder()
    if folder is None:
        return Mesh.of(make())
    digest = hashlib.sha256(_trimesh_version().encode())
    for part in key_parts:
        digest.update(len(part).to_bytes(8, "little"))
        digest.update(part)
    path = folder / f"{digest.hexdigest()}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            return Mesh(z["vertices"], z["faces"], z["face_normals"], bool(z["is_watertight"]))
    except Exception:  # noqa: BLE001 - absent, partly written by a killed run, or not ours: parse again
        pass
    mesh = Mesh.of(make())
    _store(folder, path, mesh)
    return mesh


def _store(folder: Path, path: Path, mesh: Mesh) -> None:
    """Write ``mesh`` to ``path`` whole or not at all (a temporary file renamed), also with runs in parallel."""
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".", suffix=".npz.partial")
        with os.fdopen(fd, "wb") as f:
            np.savez(f, vertices=mesh.vertices, faces=mesh.faces, face_normals=mesh.face_normals,
                     is_watertight=np.array(mesh.is_watertight))
        os.replace(tmp, path)
    except OSError:  # a read-only home, a full disk: the run goes on without the cache
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)  # our own temporary file
