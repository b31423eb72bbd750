"""Where a plane cuts a closed mesh: the section contours and their normals, and the cut segments.

The plane is z = 0 of the device frame (a 2D probe: x lateral, y axial, z
elevation; a CT/MRI slice: x along the columns, y along the rows). The cut
is vectorised over the faces: a face is crossed when its vertices lie on both
sides of the plane; each crossed face holds one segment of the section, from the
crossing on its edge that goes from z > 0 to z ≤ 0 to the crossing on its edge
that goes back. With the faces wound counter-clockwise around their outward
normal (trimesh's convention), that orientation runs counter-clockwise seen from
+z around the material, so outer contours come out counter-clockwise (positive
area) and the contours of holes clockwise, with no test on the area. The
segments are chained into closed loops through the crossed edges they share.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Section", "MeshCut", "plane_sections", "plane_segments"]


@dataclass
class Section:
    """One closed contour where the plane cuts a closed mesh.

    Attributes
    ----------
    xy : ndarray, shape (n, 2)
        Contour vertices in the device frame (m), counter-clockwise seen from +z.
    normals : ndarray, shape (n, 3)
        Outward unit normals of the mesh surface at the vertices, in the device frame.
    """

    xy: np.ndarray
    normals: np.ndarray


def plane_sections(mesh, cTo) -> list:
    """The contours where the plane z = 0 of the probe frame cuts a closed mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed (watertight) mesh in the phantom frame, faces wound around
        their outward normals.
    cTo : array_like, shape (4, 4)
        Pose of the phantom frame in the probe frame.

    Returns
    -------
    list of Section
        One per closed loop (empty when the plane misses the mesh). Vertex k of
        a loop is where the plane crosses a mesh edge; the contour edge from
        vertex k to vertex k + 1 lies in one mesh face, and ``normals[k]`` is
        that face's outward unit normal in the probe frame, so it holds exactly
        all along that contour edge (a face is planar). Outer loops are
        counter-clockwise seen from +z, holes clockwise. Vertices with z = 0
        exactly count as z < 0, so a loop may repeat a point (a zero-length
        edge); open chains (a mesh that is not closed) are dropped.

    Examples
    --------
    >>> import trimesh
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.geometry.polygon import polygon_moments
    >>> box = trimesh.creation.box(extents=[0.04, 0.02, 0.01])
    >>> (sec,) = plane_sections(box, T_from_pose([0.0, 0.03, 0.002], [0, 0, 0]))
    >>> round(float(polygon_moments(sec.xy)[0, 0]) * 1e4, 9)   # a 4 cm × 2 cm rectangle, in cm²
    8.0
    >>> np.abs(sec.normals).max(axis=0).tolist()        # side faces: normals in the plane
    [1.0, 1.0, 0.0]
    >>> plane_sections(box, T_from_pose([0.0, 0.03, 0.02], [0, 0, 0]))   # the plane misses it
    []
    """
    cTo = np.asarray(cTo, dtype=float)
    return MeshCut(np.asarray(mesh.vertices), np.asarray(mesh.faces), np.asarray(mesh.face_normals),
                   cTo).sections()[0]


def plane_segments(V: np.ndarray, F: np.ndarray, N: np.ndarray, cTo: np.ndarray):
    """Where the plane z = 0 of the probe cuts a mesh: segments and their outward normals.

    Parameters
    ----------
    V : ndarray (n, 3)
        Vertices in the phantom frame.
    F : ndarray (m, 3)
        Triangles.
    N : ndarray (m, 3)
        Outward face normals in the phantom frame.
    cTo : ndarray (4, 4)
        Phantom pose in the probe frame.

    Returns
    -------
    P, Q : ndarray (k, 2)
        Segment ends (x, y) in the probe frame (m).
    n : ndarray (k, 3)
        Outward normals of the cut faces, in the probe frame.

    Examples
    --------
    >>> import trimesh
    >>> m = trimesh.creation.box(extents=[0.02, 0.02, 0.02])
    >>> P, Q, n = plane_segments(m.vertices, m.faces, m.face_normals, np.eye(4))
    >>> len(P), round(float(np.abs(np.vstack([P, Q])).max()), 6)
    (8, 0.01)
    """
    return MeshCut(V, F, N, cTo).segments()[0]


def _code_tables():
    """Per face code ``a0 + 2 a1 + 4 a2`` (a_k: vertex k on the + side): the edge going from + to −,
    the edge coming back, and the lone vertex (alone on its side), as argmax would pick them."""
    A = ((np.arange(8)[:, None] >> np.arange(3)) & 1).astype(bool)
    B = np.roll(A, -1, axis=1)
    lone = np.where(A.sum(1) == 1, np.argmax(A, 1), np.argmin(A, 1))
    return np.argmax(A & ~B, 1), np.argmax(~A & B, 1), lone


_K_DOWN, _K_UP, _LONE = _code_tables()


def _crossed(F0, F1, F2, side):
    """The faces with vertices on both sides (``side`` per vertex) and their codes."""
    s8 = side.view(np.uint8)
    code = s8[F0] + (s8[F1] << 1)
    code += s8[F2] << 2
    fi = np.flatnonzero((code - np.uint8(1)) < 6)     # codes 1 … 6 (0 − 1 wraps to 255)
    return fi, code[fi]


class MeshCut:
    """The plane z = 0 of the probe against meshes: the section contours and, on demand, the label
    map's segments, from one pass over the faces.

    Both share the vertices' signed distances and the crossed faces; they count a vertex exactly
    on the plane on opposite sides (:func:`plane_sections`: z ≤ 0, :func:`plane_segments`:
    z ≥ 0), so only then are the segments' faces found again. Several meshes are cut at once
    as one concatenation (their vertex indices offset), which shares no edge between them.

    Parameters
    ----------
    V, F, N : ndarray
        Vertices (n, 3), triangles (m, 3) and outward face normals (m, 3) in the phantom frame.
    cTo : ndarray (4, 4)
        Phantom pose in the probe frame.
    cols : tuple of 3 ndarray, optional
        ``F[:, 0]``, ``F[:, 1]``, ``F[:, 2]`` as contiguous arrays (made once by the caller).
    parts : sequence of int, optional
        The first face of each mesh of the concatenation, then the face count (default: one mesh).
    """

    def __init__(self, V, F, N, cTo, cols=None, parts=None):
        self.V, self.F, self.N = V, F, N
        self.cols = cols if cols is not None else (F[:, 0], F[:, 1], F[:, 2])
        self.parts = np.asarray(parts if parts is not None else (0, len(F)))
        self.R, self.t = cTo[:3, :3], cTo[:3, 3]
        # Only z is needed for every vertex; x, y only at the crossed edges.
        self.z = V @ self.R[2] + self.t[2]
        self.fi, self.code = _crossed(*self.cols, self.z > 0.0)
        self._n = None

    def normals(self):
        """Outward normals of the crossed faces (z > 0 convention) in the probe frame."""
        if self._n is None:
            self._n = self.N[self.fi] @ self.R.T
        return self._n

    def sections(self) -> list:
        """Per mesh, its closed contours (as :func:`plane_sections`)."""
        fi, z, R, t = self.fi, self.z, self.R, self.t
        sections = [[] for _ in range(len(self.parts) - 1)]
        if fi.size == 0:
            return sections
        Fc = self.F[fi]
        r = np.arange(fi.size)
        k_down = _K_DOWN[self.code]                   # the edge going from z > 0 to z ≤ 0
        k_up = _K_UP[self.code]                       # and the one coming back
        nv = len(z)

        def edge(k):
            i, j = Fc[r, k], Fc[r, (k + 1) % 3]
            return np.minimum(i, j), np.maximum(i, j)

        i0, j0 = edge(k_down)
        start = i0 * nv + j0
        i1, j1 = edge(k_up)
        end = i1 * nv + j1
        # The loop goes on with the face whose start edge is this face's end edge.
        order = np.argsort(start, kind="stable")
        pos = np.minimum(np.searchsorted(start[order], end), fi.size - 1)
        nxt = np.where(start[order][pos] == end, order[pos], -1)
        # Crossing points of the start edges (from the sorted vertex pair: shared edges agree).
        V = self.V
        Pi = V[i0] @ R.T + t
        Pj = V[j0] @ R.T + t
        s = z[i0] / (z[i0] - z[j0])
        P = Pi + s[:, None] * (Pj - Pi)
        N = self.normals()

        seen = bytearray(fi.size)                     # plain Python containers: the walk is scalar
        nxt_list = nxt.tolist()
        part = (np.searchsorted(self.parts, fi, side="right") - 1).tolist()
        for f0 in range(fi.size):
            if seen[f0]:
                continue
            loop, f = [], f0
            while f >= 0 and not seen[f]:
                seen[f] = 1
                loop.append(f)
                f = nxt_list[f]
            if f != f0 or len(loop) < 3:              # open chain, or a degenerate sliver
                continue
            idx = np.array(loop)
            sections[part[f0]].append(Section(xy=P[idx, :2], normals=N[idx]))
        return sections

    def segments(self) -> list:
        """Per mesh, the segments P, Q (k, 2) and the cut faces' normals n (k, 3), as
        :func:`plane_segments` gives them (vertices with z = 0 on the + side)."""
        z, R, t = self.z, self.R, self.t
        fi, code, n = self.fi, self.code, None
        if (z == 0.0).any():                          # the other convention cuts other faces
            fi, code = _crossed(*self.cols, z >= 0.0)
            n = self.N[fi] @ R.T
        if fi.size == 0:
            e = np.zeros((0, 2))
            return [(e, e, np.zeros((0, 3)))] * (len(self.parts) - 1)
        if n is None:
            n = self.normals()
        Fc = self.F[fi]
        # The lone vertex (the one on its own side) and the two others, keeping the cyclic order.
        lone = _LONE[code]
        r = np.arange(fi.size)
        i0 = Fc[r, lone]
        i1 = Fc[r, (lone + 1) % 3]
        i2 = Fc[r, (lone + 2) % 3]
        # The three vertices of each cut face in the probe frame, by one product (BLAS gives each
        # row the bits it gives it in the product of all the vertices).
        m = fi.size
        Vc = self.V[np.concatenate([i0, i1, i2])] @ R.T + t
        V0, V1, V2 = Vc[:m, :2], Vc[m:2 * m, :2], Vc[2 * m:, :2]
        z0, z1, z2 = z[i0], z[i1], z[i2]
        a = (z0 / (z0 - z1))[:, None]
        b = (z0 / (z0 - z2))[:, None]
        P = V0 + a * (V1 - V0)
        Q = V0 + b * (V2 - V0)
        cut = np.searchsorted(fi, self.parts).tolist()
        return [(P[u:v], Q[u:v], n[u:v]) for u, v in zip(cut[:-1], cut[1:])]
