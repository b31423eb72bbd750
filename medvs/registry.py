"""Registry of components: YAML names map to classes and their parameter models.

Every seam (modality, feature, controller, robot, ...) registers its
implementations with :func:`register`. The scenario schema is assembled from the
registered parameter models, and ``medvs list`` prints them, so adding a
component touches one file.

Examples
--------
>>> from medvs import registry
>>> registry.load_all()
>>> registry.get("feature", "point").name
'point'
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

__all__ = ["Entry", "register", "get", "entries", "load_all", "SEAMS"]

#: Seams and the packages that hold their implementations: every module of a
#: seam's package is imported, so a new component is found by adding its file.
SEAMS = {
    "modality": "medvs.modality",
    "feature": "medvs.feature",
    "controller": "medvs.controller",
    "robot": "medvs.robot",
    "motion": "medvs.motion",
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
    """The entry registered as ``name`` in ``seam`` (KeyError if unknown)."""
    load_all()
    return _REGISTRY[seam][name]


def entries(seam: str) -> list[Entry]:
    """All entries of a seam, sorted by name."""
    load_all()
    return [_REGISTRY[seam][k] for k in sorted(_REGISTRY[seam])]
