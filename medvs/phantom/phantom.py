"""Phantoms: meshes with tissue properties, and markers attached to the phantom frame.

A phantom file (YAML) lists meshes (an STL, OBJ or PLY file, or a trimesh
primitive), their tissue, and markers: 3D points, lines and planar patches, all
expressed in the phantom frame (metres; ``_mm`` keys allowed).
"""
from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from ..errors import ConfigError, FileNotFound, did_you_mean
from ..files import MAX_MESH_BYTES, read_bytes
from ..scenario.base import MAX_MARKERS, Pose, PositiveFloat, StrictModel, Vec3
from ..scenario.yaml_io import read_yaml_mapping
from .mesh import cached

__all__ = ["Phantom", "PhantomSpec", "load_phantom", "load_mesh", "read_mesh", "shipped_phantoms", "MESH_SUFFIXES"]

#: The mesh file formats medvs reads, by suffix. Each one loads from a fresh install
#: (tests/test_readers.py); trimesh reads more, some of them only with optional packages.
MESH_SUFFIXES = (".stl", ".obj", ".ply")

RGB = Annotated[list[Annotated[int, Field(ge=0, le=255)]], Field(min_length=3, max_length=3)]
#: Most meshes of a phantom: each is rendered and ray-cast for occlusion at every frame.
MAX_MESHES = 64
#: Most vertices of a patch marker: its moments are computed from the projected polygon every frame.
MAX_PATCH_VERTICES = 1024


class Texture(StrictModel):
    """Procedural surface texture of a tissue, fixed in the phantom frame (an endoscope's lit image).

    The albedo is ``colour · T · (1 − V) + vessel_color · V``: ``T = 1 + contrast · fBm`` mottling,
    ``V`` the vessel mask (docs/devices.md, "Tip light, tissue optics and sensor").
    """

    kind: Literal["mucosa", "parenchyma", "none"] = Field(
        "mucosa", description="mucosa: mottled areas and a vessel network; parenchyma: fine lobular mottling, "
                              "few large vessels; none: the flat colour")
    scale: float = Field(0.0015, gt=0.0, le=0.05, description="size of the mottling's cells (m), ≤ 50 mm; "
                                                             "gastric areae 1–3 mm, liver lobules ≈ 1 mm")
    contrast: float = Field(0.25, ge=0.0, le=1.0, description="relative amplitude of the mottling, 0 … 1")
    vessel_density: float = Field(1.0, ge=0.0, le=20.0,
                                  description="vessels per cm² of surface (each a few cm long), 0 … 20")
    vessel_color: RGB = Field(default_factory=lambda: [140, 40, 50], description="RGB 0-255 of the vessels")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="seed of the pattern (the tissue's index is added)")


class Optics(StrictModel):
    """How a surface reflects the endoscope's tip light: diffuse colour (the ``color``), a wet specular lobe
    and a texture (docs/devices.md)."""

    specular: float = Field(0.02, ge=0.0, le=1.0,
                            description="specular reflectance at normal incidence F0 = ((η−1)/(η+1))²: a water "
                                        "film (η = 1.33) 0.02, dry ink 0.005, 0 … 1")
    roughness: float = Field(0.06, ge=0.02, le=1.0,
                             description="microfacet roughness α of the specular lobe (Blinn–Phong exponent "
                                         "2/α² − 2): mucosa under a water film 0.05–0.1 (small saturated "
                                         "highlights), dry tissue 0.3, matte 1, 0.02 … 1")
    texture: Texture = Field(default_factory=Texture)


#: Printed or inked markers: nearly matte, untextured.
INK = {"specular": 0.005, "roughness": 0.6, "texture": {"kind": "none"}}


class Tissue(StrictModel):
    """Tissue properties of a mesh.

    The acoustic fields are read by the ultrasound modalities (docs/ultrasound.md),
    ``ct_number`` by the slice modality (docs/slice.md): the defaults are those
    of a generic soft tissue (liver-like).
    """

    name: str = "soft_tissue"
    stiffness: PositiveFloat = Field(1000.0, description="contact stiffness k (N/m)")
    echogenicity: float = Field(1.0, ge=0.0, le=100.0,
                                description="relative scattering amplitude of the tissue's scatterers: 1 = "
                                            "liver-like, 0 = anechoic (blood, cyst fluid), 0 … 100")
    scatterer_density: float = Field(10.0, gt=0.0, le=1000.0,
                                     description="scatterers per mm³ (about 10 per resolution cell or more "
                                                 "gives fully developed speckle), 0 … 1000")
    attenuation: float = Field(0.5, ge=0.0, le=100.0,
                               description="attenuation α (dB/cm/MHz): soft tissue 0.3–1, blood 0.15, "
                                           "bone 10–20, 0 … 100")
    impedance: float = Field(1.63, gt=0.0, le=100.0,
                             description="acoustic impedance Z (MRayl): water 1.48, fat 1.38, liver 1.65, "
                                         "bone 7.8; boundaries reflect R = (Z₂ − Z₁)/(Z₂ + Z₁), 0 … 100")
    ct_number: float = Field(40.0, ge=-1024.0, le=30000.0,
                             description="intensity in a CT/MRI slice (CT number, HU): air −1000, water 0, "
                                         "soft tissue 40, bone 700–1900, aluminium ≈ 2500, −1024 … 30000")
    color: RGB = Field(default_factory=lambda: [200, 120, 110], description="RGB 0-255")
    forbidden: bool = Field(False, description="an instrument must not enter it (a vessel, a nerve, bone): "
                                               "a needle tip inside its closed mesh ends the run with status "
                                               "obstacle_hit")
    optics: Optics = Field(default_factory=Optics,
                           description="the endoscope's lit image: specular F0, roughness α, texture")


class Primitive(StrictModel):
    """A trimesh primitive: ``box`` (extents), ``sphere`` (radius), ``cylinder`` (radius, height)."""

    type: Literal["box", "sphere", "cylinder"]
    extents: Optional[Vec3] = Field(None, description="box: side lengths along x, y, z (m)")
    radius: Optional[PositiveFloat] = Field(None, description="sphere, cylinder: radius (m)")
    height: Optional[PositiveFloat] = Field(None, description="cylinder: length along z (m)")

    @model_validator(mode="after")
    def _needs(self):
        need = {"box": ["extents"], "sphere": ["radius"], "cylinder": ["radius", "height"]}
        for f in need[self.type]:
            if getattr(self, f) is None:
                raise ValueError(f"a {self.type} primitive needs '{f}'")
        return self


class MeshSpec(StrictModel):
    """One mesh: a file (path relative to the phantom file) or a primitive."""

    name: str
    file: Optional[str] = None
    primitive: Optional[Primitive] = None
    scale: PositiveFloat = Field(1.0, le=1000.0,
                                 description="factor applied to file coordinates (e.g. 0.001 for mm), ≤ 1000")
    pose: Pose = Field(default_factory=Pose, description="pose of the mesh in the phantom frame")
    tissue: Tissue = Field(default_factory=Tissue)

    @model_validator(mode="after")
    def _one_source(self):
        if (self.file is None) == (self.primitive is None):
            raise ValueError("give exactly one of 'file' or 'primitive'")
        return self


class PointMarker(StrictModel):
    """A fiducial point (rendered as a disc of ``radius`` facing +z of the phantom)."""

    name: str
    position: Vec3 = Field(description="centre in the phantom frame (m)")
    radius: PositiveFloat = Field(0.004, description="radius of the disc (m)")
    color: RGB = Field(default_factory=lambda: [20, 20, 20])
    optics: Optics = Field(default_factory=lambda: Optics(**INK),
                           description="lit image: specular F0, roughness α (default matte ink, no texture)")


class LineMarker(StrictModel):
    """A straight line through ``start`` and ``end``, lying in the plane of normal ``normal``."""

    name: str
    start: Vec3 = Field(description="one end in the phantom frame (m)")
    end: Vec3 = Field(description="the other end (m)")
    normal: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 1.0], description="normal of its plane (unitless)")
    width: PositiveFloat = Field(0.002, description="width of the drawn line (m)")
    color: RGB = Field(default_factory=lambda: [20, 20, 20])
    optics: Optics = Field(default_factory=lambda: Optics(**INK),
                           description="lit image: specular F0, roughness α (default matte ink, no texture)")


class PatchMarker(StrictModel):
    """A planar polygonal patch (vertices in order, coplanar)."""

    name: str
    vertices: list[Vec3] = Field(min_length=3, max_length=MAX_PATCH_VERTICES,
                                 description=f"3 … {MAX_PATCH_VERTICES} vertices (m)")
    color: RGB = Field(default_factory=lambda: [30, 30, 160])
    optics: Optics = Field(default_factory=lambda: Optics(**INK),
                           description="lit image: specular F0, roughness α (default matte ink, no texture)")


class Markers(StrictModel):
    points: list[PointMarker] = Field(default_factory=list, max_length=MAX_MARKERS,
                                      description=f"at most {MAX_MARKERS}")
    lines: list[LineMarker] = Field(default_factory=list, max_length=MAX_MARKERS,
                                    description=f"at most {MAX_MARKERS}")
    patches: list[PatchMarker] = Field(default_factory=list, max_length=MAX_MARKERS,
                                       description=f"at most {MAX_MARKERS}")


class PhantomSpec(StrictModel):
    """A phantom description file."""

    name: str
    description: str = ""
    meshes: list[MeshSpec] = Field(default_factory=list, max_length=MAX_MESHES,
                                   description=f"at most {MAX_MESHES}")
    markers: Markers = Field(default_factory=Markers)


class Phantom:
    """A loaded phantom: marker geometry as arrays, and its meshes.

    Mesh files are read and checked when the phantom is made (:func:`load_mesh`),
    so that ``medvs validate`` catches a broken one; primitives, whose fields the
    schema checks, are built on the first call of :meth:`meshes`.

    Attributes
    ----------
    name : str
    point_names : list of str
    points : ndarray, shape (n, 3)
        Point markers in the phantom frame (m).
    lines : dict name -> (start (3,), end (3,), normal (3,))
    patches : dict name -> ndarray (m, 3), polygon vertices (m)
    """

    def __init__(self, spec: PhantomSpec, base_dir: Path, file: str = "<phantom>"):
        self.spec = spec
        self.name = spec.name
        self.file = file
        self.base_dir = Path(base_dir)
        self.point_names = [p.name for p in spec.markers.points]
        self.points = np.array([p.position for p in spec.markers.points], dtype=float).reshape(-1, 3)
        self.lines = {
            l.name: (np.array(l.start, float), np.array(l.end, float), np.array(l.normal, float))
            for l in spec.markers.lines
        }
        self.patches = {p.name: np.array(p.vertices, dtype=float) for p in spec.markers.patches}
        self._file_meshes = {i: read_mesh(self.base_dir / m.file, m.scale, m.pose.T(), file, f"meshes.{i}.file")
                             for i, m in enumerate(spec.meshes) if m.file is not None}
        self._surfaces = self._meshes = None

    def bounds(self):
        """Bounding box of the meshes and markers in the phantom frame (m), shape (2, 3): min, max.

        None for a phantom with neither.

        Examples
        --------
        >>> load_phantom("planar_4dots").bounds().round(3).tolist()
        [[-0.1, -0.1, -0.01], [0.1, 0.1, 0.0]]
        """
        parts = [self.points, *(np.array(line[:2]) for line in self.lines.values()), *self.patches.values(),
                 *(mesh.bounds for mesh, _ in self.surfaces())]
        pts = np.vstack([p.reshape(-1, 3) for p in parts])
        return np.array([pts.min(axis=0), pts.max(axis=0)]) if len(pts) else None

    def point_index(self, name: str) -> int:
        """Index of the point marker ``name`` in :attr:`points`."""
        return self.point_names.index(name)

    def surfaces(self):
        """List of ``(Mesh, Tissue)``: each mesh's arrays in the phantom frame, without trimesh.

        Primitives are built on the first call; a mesh in the cache
        (:mod:`medvs.phantom.mesh`) needs no trimesh at all.

        Examples
        --------
        >>> [(m.is_watertight, len(m.faces)) for m, _ in load_phantom("planar_4dots").surfaces()]
        [(True, 12)]
        """
        if self._surfaces is None:
            self._surfaces = [(self._file_meshes[i] if m.file is not None else
                               cached(lambda m=m: _primitive(m), b"primitive", m.primitive.model_dump_json().encode(),
                                      m.pose.T().tobytes()), m.tissue)
                              for i, m in enumerate(self.spec.meshes)]
        return self._surfaces

    def meshes(self):
        """List of ``(trimesh.Trimesh in the phantom frame, Tissue)``, made (and trimesh imported) on first use."""
        if self._meshes is None:
            self._meshes = [(mesh.trimesh(), tissue) for mesh, tissue in self.surfaces()]
        return self._meshes


def _primitive(m: MeshSpec):
    """The trimesh primitive of ``m``, placed in the phantom frame.

    Examples
    --------
    >>> _primitive(MeshSpec(name="pad", primitive={"type": "box", "extents": [1, 1, 1]})).faces.shape
    (12, 3)
    """
    import trimesh

    p = m.primitive
    if p.type == "box":
        mesh = trimesh.creation.box(extents=p.extents)
    elif p.type == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=p.radius)
    else:
        # Built in millimetres, then scaled: trimesh drops faces whose area is under its absolute
        # tolerance, which took the end caps off a 0.25 mm string built in metres (an open mesh).
        mesh = trimesh.creation.cylinder(radius=p.radius * 1e3, height=p.height * 1e3).apply_scale(1e-3)
    return mesh.apply_transform(m.pose.T())


def _parse_mesh(data: bytes, suffix: str, path, file, field):
    """``data`` parsed by trimesh as a ``suffix`` file, as one ``trimesh.Trimesh``.

    Several objects in one file are concatenated; a file that trimesh reads as
    nothing gives an empty mesh, which :func:`load_mesh` refuses.

    Examples
    --------
    >>> obj = b"v 0 0 0\\nv 1 0 0\\nv 0 1 0\\nf 1 2 3\\n"
    >>> len(_parse_mesh(obj, ".obj", "tri.obj", "ph.yaml", "meshes.0.file").faces)
    1
    """
    import trimesh

    try:
        # errstate: a huge coordinate overflows trimesh's vertex merging; the
        # finiteness check of load_mesh tells the user, numpy need not warn.
        with np.errstate(all="ignore"):
            return trimesh.load(io.BytesIO(data), file_type=suffix[1:], force="mesh")
    except ImportError as exc:  # an optional module of trimesh: the install's fault, not the file's
        raise ConfigError(file, field, f"a {suffix} mesh file that this install can read (trimesh needs "
                          f"the module {exc.name!r}, which is not installed)", str(path)) from None
    except Exception as exc:  # each trimesh parser fails its own way (ValueError, IndexError, struct.error...)
        # Only the kind of failure: the text of the error may quote the file.
        raise ConfigError(file, field, f"a {suffix} mesh file that trimesh can parse",
                          f"{path}: {type(exc).__name__} while parsing") from None


def load_mesh(path, scale: float = 1.0, T=None, file: str = "<phantom>", field: str = "meshes.0.file"):
    """Read, parse and check one mesh file, scaled then placed by the pose ``T``: :func:`read_mesh`'s trimesh.

    Parameters
    ----------
    path : str or Path
        An STL, OBJ or PLY file (:data:`MESH_SUFFIXES`), at most
        :data:`medvs.files.MAX_MESH_BYTES` bytes.
    scale : float
        Factor applied to the file's coordinates.
    T : ndarray (4, 4), optional
        Pose of the mesh in the phantom frame (identity if None).
    file, field : str
        The phantom file and the field that names the mesh, for messages.

    Returns
    -------
    trimesh.Trimesh
        With at least one face and finite vertices.

    Raises
    ------
    ConfigError
        Naming the phantom file, ``field`` and the mesh file: another suffix,
        unreadable or too large, not parsable, no faces (an empty file, a point
        cloud, or no mesh at all), non-finite vertices.

    Examples
    --------
    >>> len(load_mesh(shipped_phantoms()["liver"].parent / "liver.stl", 0.001).faces)
    5120
    >>> load_mesh("organ.3mf", file="ph.yaml", field="meshes.0.file")
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: ph.yaml: meshes.0.file: expected a mesh file ending in .stl, .obj or .ply, found 'organ.3mf'
    """
    return read_mesh(path, scale, T, file, field).trimesh()


def read_mesh(path, scale: float = 1.0, T=None, file: str = "<phantom>", field: str = "meshes.0.file"):
    """:func:`load_mesh` as a :class:`~medvs.phantom.mesh.Mesh`: from the cache when it holds these bytes.

    The file is always read, and checked for its suffix and size; parsing and
    the checks of the parsed mesh happen once per content, scale and pose.

    Examples
    --------
    >>> m = read_mesh(shipped_phantoms()["liver"].parent / "liver.stl", 0.001)
    >>> len(m.faces), m.is_watertight
    (5120, True)
    """
    suffix = Path(path).suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise ConfigError(file, field, "a mesh file ending in .stl, .obj or .ply", str(path))
    try:
        data = read_bytes(path, MAX_MESH_BYTES, "mesh file")
    except FileNotFound as exc:
        raise exc.moved(file, field) from None
    except ConfigError as exc:
        raise ConfigError(file, field, exc.expected, f"{path}: {exc.found}") from None

    def make():
        mesh = _parse_mesh(data, suffix, path, file, field)
        if len(mesh.faces) == 0:
            raise ConfigError(file, field, f"a triangle mesh in {suffix} format",
                              f"{path}: no faces, {len(mesh.vertices)} vertices (empty, a point cloud or no mesh)")
        with np.errstate(all="ignore"):  # an overflow to inf is what the check below reports
            mesh.apply_scale(scale)
            if T is not None:
                mesh.apply_transform(T)
        bad = int(np.count_nonzero(~np.isfinite(mesh.vertices)))
        if bad:
            raise ConfigError(file, field, "finite vertex coordinates (after scale and pose)",
                              f"{path}: {bad} non-finite coordinates")
        return mesh

    return cached(make, b"file", data, suffix.encode(), np.float64(scale).tobytes(),
                  b"" if T is None else np.asarray(T, float).tobytes())


def shipped_phantoms() -> dict[str, Path]:
    """Phantom files shipped with medvs, by name (file stem)."""
    from importlib import resources

    try:
        root = resources.files("medvs.data.phantoms")
    except ModuleNotFoundError:
        root = Path(__file__).resolve().parents[2] / "phantoms"
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".yaml")}


def load_phantom(ref: str, base_dir: Path | str = ".", context: str = "<scenario>") -> Phantom:
    """Load a phantom from a file path (relative to ``base_dir``) or a shipped name.

    Parameters
    ----------
    ref : str
        ``"planar_4dots"`` (a shipped phantom) or a path to a phantom YAML file.
    base_dir : path
        Folder that relative paths are resolved against (the scenario's folder).
    context : str
        Where ``ref`` came from, for error messages.

    Returns
    -------
    Phantom

    Raises
    ------
    ConfigError
        Unknown phantom; unreadable or invalid phantom file; missing, unreadable
        or malformed mesh file (see :func:`load_mesh`).

    Examples
    --------
    >>> ph = load_phantom("planar_4dots")
    >>> ph.points.shape
    (4, 3)
    """
    path = _phantom_path(ref, base_dir, context)
    raw = read_yaml_mapping(path, "phantom file")
    from ..scenario.validate import validate_si

    spec, _ = validate_si(PhantomSpec, raw, str(path))
    return Phantom(spec, path.parent, str(path))


def _phantom_path(ref: str, base_dir, context: str) -> Path:
    """The file of the phantom ``ref``: a path relative to ``base_dir``, else a shipped name.

    A missing file is named with its path; a missing name, with the shipped
    name nearest to it.

    Examples
    --------
    >>> _phantom_path("gel_boxx", ".", "s.yaml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: s.yaml: phantom: expected a phantom file or a shipped phantom, one of ..., found 'gel_boxx'; did you mean 'gel_box'?
    """
    shipped = shipped_phantoms()
    name_expected = f"a phantom file or a shipped phantom, one of {', '.join(sorted(shipped))}"
    if not ref.strip():  # "" would name the scenario's own folder
        raise ConfigError(context, "phantom", name_expected, ref)
    path = Path(base_dir) / ref
    if ref in shipped and not os.path.isfile(path):
        return shipped[ref]
    try:
        os.lstat(path)
    except FileNotFoundError:
        hint = did_you_mean(Path(ref).stem, shipped)
        if Path(ref).suffix or len(Path(ref).parts) > 1:  # written as a file
            raise FileNotFound(context, "phantom", "phantom file", path, hint) from None
        raise ConfigError(context, "phantom", name_expected, ref, hint) from None
    except ValueError:  # no file can have that name: the field is wrong
        raise ConfigError(context, "phantom", "a file name without NUL characters", ref) from None
    except OSError:  # a name too long, a path under a file...: the reader says which
        pass
    return path
