"""Where the image plane of a 2D probe cuts a closed mesh: the section contours and their normals.

The plane is z = 0 of the probe frame (x lateral, y axial, z elevation). The cut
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

import numpy as np

from .us_frame import Section

__all__ = ["plane_sections"]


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
    R, t = cTo[:3, :3], cTo[:3, 3]
    F = np.asarray(mesh.faces)
    # Only z is needed for every vertex; x, y only at the crossed edges.
    z = np.asarray(mesh.vertices) @ R[2] + t[2]
    above = z > 0.0
    a8 = above.view(np.uint8)
    n_above = a8[F[:, 0]] + a8[F[:, 1]] + a8[F[:, 2]]      # three gathers: cheaper than above[F].sum(1)
    fi = np.flatnonzero((n_above == 1) | (n_above == 2))
    if fi.size == 0:
        return []
    Fc = F[fi]
    Ac = above[Fc]
    Bc = np.roll(Ac, -1, axis=1)                  # the side of each edge's end vertex
    r = np.arange(fi.size)
    k_down = np.argmax(Ac & ~Bc, axis=1)          # the edge going from z > 0 to z ≤ 0
    k_up = np.argmax(~Ac & Bc, axis=1)            # and the one coming back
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
    V = np.asarray(mesh.vertices)
    Pi = V[i0] @ R.T + t
    Pj = V[j0] @ R.T + t
    s = z[i0] / (z[i0] - z[j0])
    P = Pi + s[:, None] * (Pj - Pi)
    N = np.asarray(mesh.face_normals)[fi] @ R.T

    sections = []
    seen = np.zeros(fi.size, dtype=bool)
    nxt_list = nxt.tolist()
    for f0 in range(fi.size):
        if seen[f0]:
            continue
        loop, f = [], f0
        while f >= 0 and not seen[f]:
            seen[f] = True
            loop.append(f)
            f = nxt_list[f]
        if f != f0 or len(loop) < 3:              # open chain, or a degenerate sliver
            continue
        idx = np.array(loop)
        sections.append(Section(xy=P[idx, :2].copy(), normals=N[idx].copy()))
    return sections
