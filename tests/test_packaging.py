"""The installed package has every sub-package and the shipped phantoms."""
import os
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "medvs").rglob("__init__.py")}
    assert found - {"medvs.data.phantoms"} <= listed, sorted(found - listed)


def test_shipped_phantoms_are_installed():
    from medvs.phantom import shipped_phantoms

    assert {"liver", "planar_4dots", "heart_surface", "stomach_wall"} <= set(shipped_phantoms())


def test_a_test_run_starts_with_the_numpy_and_blas_configuration():
    """CI's first lines say which numpy and which BLAS kernel the numbers came from."""
    import subprocess
    import sys

    import numpy

    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--collect-only",
                          str(Path(__file__).parent / "test_geometry.py")], capture_output=True, text=True,
                         env=os.environ | {"OPENBLAS_CORETYPE": "Sandybridge"}, check=True).stdout.splitlines()
    assert out[0] == f"numpy {numpy.__version__}; BLAS environment: OPENBLAS_CORETYPE=Sandybridge"
    assert out[1].startswith("BLAS openblas") and "kernel Sandybridge" in out[1]
