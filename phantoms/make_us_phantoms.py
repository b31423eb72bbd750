"""Regenerate the meshes of the ultrasound phantoms: abdomen_liver.stl (abdomen.yaml), egg.stl (gel_box.yaml)
and lesion.stl (lesion_gel.yaml).

Run from this folder: ``python make_us_phantoms.py``. Phantom frames have z up,
out of the skin; the skin (top face of the wall or gel box) is z = 0.

- ``abdomen_liver.stl``: a liver-like organ, a deformed icosphere of 5
  subdivisions (20,480 faces), 140 × 100 × 60 mm, thick on the right lobe
  (x < 0), its dome top 12 mm under the skin, in metres.
- ``egg.stl``: an egg-shaped inclusion (an ellipsoid 20 × 13 × 13 mm whose
  cross-section grows along +x), centred at the origin, in metres.
- ``lesion.stl``: an irregular lesion with no symmetry plane or axis, for
  6-DOF guidance by section moments (a body of revolution leaves its rotation
  about its axis unobservable; an ellipsoid's sections are all centrally
  symmetric): an ellipsoid with semi-axes 12, 8 and 6.5 mm, made egg-shaped
  along two axes (its y extent grows along +x, its z extent along +y) and
  given a low-order bump (``1 + 0.2 x z − 0.1 x y z``, unit-sphere
  coordinates); an icosphere of 4 subdivisions (5,120 faces), centred on its
  centroid, in metres. Its tilt is the phantom file's.
"""
import numpy as np
import trimesh


def make_abdomen_liver():
    """The liver-like organ (trimesh.Trimesh, metres, phantom frame)."""
    m = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    x, y, z = m.vertices.T
    thickness = 0.5 * (1.3 - 0.5 * x)          # thick right lobe, thin left lobe
    v = np.column_stack([0.07 * x, 0.05 * y * (1.0 - 0.2 * x), 0.06 * z * thickness])
    v[:, 2] += 0.004 * np.sin(3.0 * x) * np.cos(2.0 * y)  # a gently undulating capsule
    v[:, 2] = np.where(v[:, 2] < 0, 0.8 * v[:, 2], v[:, 2])
    v[:, 2] -= v[:, 2].max() + 0.012
    return trimesh.Trimesh(v, m.faces, process=True)


def make_egg():
    """The egg-shaped inclusion (trimesh.Trimesh, metres, centred at the origin)."""
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    x, y, z = m.vertices.T
    s = 1.0 + 0.25 * x                           # fatter towards +x
    return trimesh.Trimesh(np.column_stack([0.010 * x, 0.0065 * y * s, 0.0065 * z * s]), m.faces, process=True)


def make_lesion():
    """The irregular lesion (trimesh.Trimesh, metres, centred on its centroid)."""
    m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    x, y, z = m.vertices.T
    bump = 1.0 + 0.2 * x * z - 0.1 * x * y * z
    v = np.column_stack([0.012 * x, 0.008 * y * (1.0 + 0.5 * x), 0.0065 * z * (1.0 + 0.4 * y)]) * bump[:, None]
    mesh = trimesh.Trimesh(v, m.faces, process=True)
    mesh.apply_translation(-mesh.center_mass)
    return mesh


if __name__ == "__main__":
    for name, mesh in (("abdomen_liver.stl", make_abdomen_liver()), ("egg.stl", make_egg()),
                       ("lesion.stl", make_lesion())):
        assert mesh.is_watertight, name
        mesh.export(name)
        print(name, len(mesh.faces), "faces", mesh.bounds.round(4).tolist())
