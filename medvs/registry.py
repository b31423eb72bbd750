"""Registry of components: YAML names map to classes and their parameter models.

Every seam (modality, feature, controller, robot, ...) registers its
implementations with :func:`register`. The scenario schema is assembled from the
registered parameter models, and ``medvs list`` prints them.

A scenario needs only the components it names: :func:`get` imports the one
module that :data:`INDEX` gives for a name, and :func:`names` lists every name
without importing any. :func:`load_all` imports every module of every seam, for
``medvs list`` and ``medvs schema``. Adding a component is its file and its line
in :data:`INDEX`.

Examples
--------
>>> from medvs import registry
>>> registry.get("feature", "point").name
'point'
>>> "us_area" in registry.names("feature")
True
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

__all__ = ["Entry", "register", "get", "names", "entries", "load_all", "SEAMS", "INDEX"]

#: Seams and the packages that hold their implementations.
SEAMS = {
    "modality": "medvs.modality",
    "feature": "medvs.feature",
    "controller": "medvs.controller",
    "robot": "medvs.robot",
    "motion": "medvs.motion",
}

#: Where each YAML name is registered: seam → name → module (in the seam's package).
#: A scenario imports only the modules of the components it names; tests/test_registry.py
#: keeps this table equal to what :func:`load_all` registers.
INDEX = {
    "modality": {
        "endoscope": "camera.endoscope",
        "force_sensor": "sensor.force",
        "needle_tracker": "sensor.needle_tracker",
        "slice": "slice.scanner",
        "us2d": "ultrasound.us2d",
        "us3d": "ultrasound.us3d",
        "confocal": "confocal.probe",
        "oct": "oct.oct",
    },
    "feature": {
        "annulus": "camera.annulus",
        "depth": "camera.depth",
        "force": "sensor.force",
        "laser_spot": "camera.laser_spot",
        "line": "camera.line",
        "moment_area": "camera.moments",
        "moment_centroid": "camera.moments",
        "moment_normalized": "camera.moments",
        "moment_orientation": "camera.moments",
        "needle_target": "sensor.needle_target",
        "needle_us3d": "ultrasound.needle3d",
        "point": "camera.point",
        "point3d": "camera.point3d",
        "rod_points": "slice.rod_points",
        "rod_pose": "slice.rod_pose",
        "template": "camera.template",
        "thetau": "camera.thetau",
        "translation": "camera.translation",
        "us3d_intensity": "ultrasound.volume",
        "us3d_needle": "ultrasound.volume",
        "us3d_target": "ultrasound.volume",
        "us_area": "ultrasound.moments",
        "us_centroid": "ultrasound.moments",
        "us_confidence": "ultrasound.confidence",
        "us_crossing_points": "ultrasound.points",
        "us_intensity": "ultrasound.intensity",
        "us_invariants": "ultrasound.moments",
        "us_moments": "ultrasound.moments",
        "us_orientation": "ultrasound.moments",
        "us_speckle_elevation": "ultrasound.speckle_track",
        "us_speckle_inplane": "ultrasound.speckle_track",
        "us_target_angle": "ultrasound.confidence",
        "visible_centroid": "camera.visible_centroid",
        "confocal_position": "confocal.position",
        "oct_profile": "oct.profile",
    },
    "controller": {
        "bezier": "bezier",
        "gpc": "gpc",
        "hierarchical": "hybrid",
        "hybrid": "hybrid",
        "laser_switching": "laser_switching",
        "look_then_move": "look_then_move",
        "needle_steering": "needle_steering",
        "p": "proportional",
        "pi": "pi",
        "predictive": "predictive",
        "repetitive": "repetitive",
        "smith": "smith",
        "tracking": "tracking",
        "partitioned": "partitioned",
    },
    "robot": {
        "arm": "arm",
        "flexible_endoscope": "flexible",
        "icaro": "icaro",
        "ideal": "ideal",
        "needle": "needle",
        "rcm": "rcm",
    },
    "motion": {
        "cardiac": "fourier",
        "drift": "drift",
        "heart_breathing": "fourier",
        "lujan": "lujan",
        "recorded": "recorded",
        "step": "drift",
    },
}

_REGISTRY: dict[str, dict[str, "Entry"]] = {seam: {} for seam in SEAMS}


@dataclass(frozen=True)
class Entry:
    """One registered component.

    Attributes
    ----------
    seam : str
        The seam it belongs to (``"feature"``, ``"controller"``, ...).
    name : str
        The name used in YAML (the ``type`` field).
    cls : type
        The implementation.
    params : type
        Its pydantic parameter model (``cls.Params``).
    summary : str
        First line of the class docstring.
    """

    seam: str
    name: str
    cls: type
    params: type
    summary: str


def register(seam: str, name: str):
    """Class decorator registering ``cls`` (with its ``Params`` model) under ``name``."""

    def deco(cls):
        doc = (cls.__doc__ or "").strip().splitlines()
        _REGISTRY[seam][name] = Entry(seam, name, cls, cls.Params, doc[0] if doc else "")
        cls.registered_name = name
        return cls

    return deco


_loaded = False


def load_all() -> None:
    """Import every module of every seam's package, so that the registry is complete.

    The modules import their heavy libraries inside functions, so this stays cheap.
    """
    global _loaded
    if _loaded:
        return
    for package in SEAMS.values():
        pkg = importlib.import_module(package)
        for info in pkgutil.walk_packages(pkg.__path__, f"{package}."):
            importlib.import_module(info.name)
    _loaded = True


def get(seam: str, name: str) -> Entry:
    """The entry registered as ``name`` in ``seam``, its module imported if it is not yet.

    Raises
    ------
    KeyError
        ``name`` is neither registered nor in :data:`INDEX`.

    Examples
    --------
    >>> get("controller", "p").cls.__name__
    'Proportional'
    """
    if name not in _REGISTRY[seam]:
        importlib.import_module(f"{SEAMS[seam]}.{INDEX[seam][name]}")
    return _REGISTRY[seam][name]


def names(seam: str) -> list[str]:
    """Every name of ``seam``, sorted, without importing a component.

    Examples
    --------
    >>> names("robot")
    ['arm', 'flexible_endoscope', 'icaro', 'ideal', 'needle', 'rcm']
    """
    return sorted({*INDEX[seam], *_REGISTRY[seam]})


def entries(seam: str) -> list[Entry]:
    """All entries of a seam, sorted by name (every module of the seam imported).

    Examples
    --------
    >>> [e.name for e in entries("robot")]
    ['arm', 'flexible_endoscope', 'icaro', 'ideal', 'needle', 'rcm']
    """
    return [get(seam, name) for name in names(seam)]
