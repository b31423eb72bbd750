"""Meshes kept between runs: a cached mesh is the parsed one, and the cache never changes a result."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from medvs.phantom import load_phantom
from medvs.phantom.phantom import read_mesh, shipped_phantoms

ROOT = Path(__file__).resolve().parents[1]
LIVER = shipped_phantoms()["liver"].parent / "liver.stl"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MEDVS_CACHE_DIR", str(tmp_path))
    return tmp_path / "meshes"


def _same(a, b):
    ta, tb = a.trimesh(), b.trimesh()
    for name in ("vertices", "faces", "face_normals", "vertex_normals", "bounds"):
        assert np.array_equal(getattr(ta, name), getattr(tb, name)), name
    assert ta.is_watertight == tb.is_watertight


def test_a_cached_mesh_is_the_parsed_one(cache):
    fresh = read_mesh(LIVER, 0.001)                       # a miss: parsed by trimesh, then stored
    assert len(list(cache.glob("*.npz"))) == 1 and fresh._trimesh is not None
    again = read_mesh(LIVER, 0.001)                       # a hit: arrays only, no trimesh made yet
    assert again._trimesh is None
    _same(fresh, again)


def test_what_the_mesh_depends_on_is_in_the_key(cache, tmp_path):
    read_mesh(LIVER, 0.001)
    read_mesh(LIVER, 0.002)                               # another scale
    T = np.eye(4); T[0, 3] = 0.01
    moved = read_mesh(LIVER, 0.001, T)                    # another pose
    copy = tmp_path / "liver.stl"
    data = bytearray(LIVER.read_bytes()); data[-1] ^= 1    # other bytes, same name
    copy.write_bytes(bytes(data))
    read_mesh(copy, 0.001)
    assert len(list(cache.glob("*.npz"))) == 4
    assert np.allclose(moved.bounds, read_mesh(LIVER, 0.001).bounds + [0.01, 0, 0])


def test_a_broken_cache_file_is_parsed_again_and_replaced(cache):
    good = read_mesh(LIVER, 0.001)
    (entry,) = cache.glob("*.npz")
    entry.write_bytes(b"not a zip")                        # a run killed while writing, a disk error
    again = read_mesh(LIVER, 0.001)
    _same(good, again)
    assert entry.stat().st_size > 1000 and not list(cache.glob(".*partial"))


def test_off_and_unwritable_leave_the_run_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("MEDVS_CACHE_DIR", "off")
    assert len(read_mesh(LIVER, 0.001).faces) == 5120
    blocked = tmp_path / "file"
    blocked.write_text("a file where the cache folder should be")
    monkeypatch.setenv("MEDVS_CACHE_DIR", str(blocked))
    assert len(read_mesh(LIVER, 0.001).faces) == 5120
    assert blocked.read_text().startswith("a file")


def test_a_bad_mesh_is_refused_whatever_the_cache(cache, tmp_path):
    from medvs.errors import ConfigError

    bad = tmp_path / "empty.stl"
    bad.write_bytes(b"")
    for _ in range(2):                                     # nothing was cached the first time
        with pytest.raises(ConfigError, match="no faces|parse"):
            read_mesh(bad, 1.0, None, "ph.yaml", "meshes.0.file")
    assert not list(cache.glob("*.npz"))


def test_primitives_are_cached_too(cache):
    a = load_phantom("planar_4dots").surfaces()[0][0]
    b = load_phantom("planar_4dots").surfaces()[0][0]
    assert a._trimesh is not None and b._trimesh is None
    _same(a, b)


def test_validate_and_run_of_the_quickstart_need_no_trimesh_once_cached(tmp_path):
    """The start-up the cache is for: trimesh (most of a second to import) only where a mesh is worked on."""
    env = os.environ | {"MEDVS_CACHE_DIR": str(tmp_path / "cache")}
    probe = ("import sys\n"
             "from medvs import cli\n"
             "code = cli.main(sys.argv[1:]); print('trimesh' in sys.modules); sys.exit(code)")
    quick = str(ROOT / "scenarios" / "quickstart.yaml")
    runs = [["validate", "-q", quick], ["validate", "-q", quick],
            ["run", "-q", quick, "--out", str(tmp_path / "out")]]
    seen = [subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, env=env,
                           check=True).stdout.split()[-1] for args in runs]
    assert seen == ["True", "False", "False"]


def test_a_relative_cache_folder_writes_nothing_where_the_command_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MEDVS_CACHE_DIR", "rel/cache")
    assert len(read_mesh(LIVER, 0.001).faces) == 5120
    assert list(tmp_path.iterdir()) == []
