"""Device and feature families stand side by side: none imports another, and what they share lies below.

Read from the code's own imports (``ast``, imports inside functions included), so
that a lazy import cannot hide a sideways edge.
"""
import ast
import pathlib

import pytest

import medvs

ROOT = pathlib.Path(medvs.__file__).parent
FAMILIES = ("camera", "ultrasound", "slice", "sensor")


def _module(path):
    parts = ("medvs",) + path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path):
    """The medvs modules that ``path`` imports anywhere in it, resolved to dotted names."""
    package = _module(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.split(".")[0] == "medvs")
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([base] if base else []))
            if base.split(".")[0] == "medvs":
                yield from (f"{base}.{a.name}" for a in node.names)


EDGES = sorted({(_module(p), t) for p in ROOT.rglob("*.py") for t in _imports(p)})


def _part(name, depth):
    return ".".join(name.split(".")[:depth])


def test_the_graph_is_read():
    """The reader sees relative, absolute and in-function imports (a reader that saw none would pass all)."""
    assert ("medvs.modality.slice.scanner", "medvs.sections.cut.plane_sections") in EDGES
    assert ("medvs.feature.slice.rod_points", "medvs.feature.crossings.CrossingPoints") in EDGES
    assert any(a == "medvs.modality.slice.scanner" and b.startswith("medvs.report.mpl") for a, b in EDGES)  # lazy


@pytest.mark.parametrize("seam", ["modality", "feature"])
def test_no_family_imports_another(seam):
    fam = {f"medvs.{seam}.{f}" for f in FAMILIES}
    bad = [(a, b) for a, b in EDGES if _part(a, 3) in fam and _part(b, 3) in fam and _part(a, 3) != _part(b, 3)]
    assert bad == []


def test_no_device_imports_a_feature():
    bad = [(a, b) for a, b in EDGES if a.startswith("medvs.modality.") and b.startswith("medvs.feature.")]
    assert bad == []


@pytest.mark.parametrize("part", ["medvs.sections", "medvs.scene"])
def test_shared_parts_below_the_devices_import_only_geometry_and_errors(part):
    bad = [(a, b) for a, b in EDGES if a.startswith(part) and not b.startswith((part, "medvs.geometry", "medvs.errors"))]
    assert bad == []


def test_geometry_imports_nothing_of_medvs():
    bad = [(a, b) for a, b in EDGES if a.startswith("medvs.geometry") and not b.startswith("medvs.geometry")]
    assert bad == []



def test_robots_know_no_law_and_no_device():
    bad = [(a, b) for a, b in EDGES if a.startswith("medvs.robot")
           and b.startswith(("medvs.controller", "medvs.modality", "medvs.feature"))]
    assert bad == []
