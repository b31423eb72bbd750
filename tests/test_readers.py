"""Reading scenario, phantom, mesh and recording files that someone else wrote (issue 6, section 2).

Every broken or hostile file ends in exit 2 with a message that names the file,
quotes at most about 200 characters of it, never shows a traceback, and comes
at once: no file can block medvs (a FIFO), feed it forever (/dev/zero) or make
it expand aliases without end (billion laughs).
"""
import contextlib
import errno
import importlib
import os
import signal
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml

from medvs import cli
from medvs.errors import QUOTE_LIMIT, ConfigError
from medvs.files import MAX_MESH_BYTES, MAX_YAML_BYTES
from medvs.motion.recorded import read_trajectory
from medvs.phantom.phantom import MESH_SUFFIXES, load_mesh
from medvs.scenario.yaml_io import MAX_DEPTH, MAX_NODES, load_yaml

ROOT = Path(__file__).resolve().parents[1]
# Every message quotes at most QUOTE_LIMIT characters of the file name, the path and
# what was found, and twice that of what was expected: this bounds the whole line.
MAX_MESSAGE = 6 * QUOTE_LIMIT

POINTS = {"points": [{"name": f"P{i + 1}", "position_mm": [x, y, 0]}
                     for i, (x, y) in enumerate([(-50, -50), (50, -50), (50, 50), (-50, 50)])]}
SCENARIO = {
    "name": "readers",
    "phantom": "planar_4dots",
    "device": {"type": "endoscope", "mode": "ideal", "check_occlusion": False},
    "features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}],
    "controller": {"type": "p"},
    "start": {"cMo": {"t_mm": [10, 0, 400], "thetau_deg": [180, 0, 0]}},
    "desired": {"cMo": {"t_mm": [0, 0, 300], "thetau_deg": [180, 0, 0]}},
    "run": {"duration": 1.0},
}
BILLION_LAUGHS = ('a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n'
                  + "".join(f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 9)}]\n"
                            for i in range(8)))


class Hung(Exception):
    pass


def _hung(signum, frame):
    raise Hung


@contextlib.contextmanager
def deadline(seconds):
    """Fail instead of hanging: SIGALRM interrupts even a blocking open() of a FIFO."""
    previous = signal.signal(signal.SIGALRM, _hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def refused(capsys, *args, names=(), seconds=10.0):
    """Run ``medvs args``; assert exit 2, no traceback, a bounded message naming ``names``."""
    with deadline(seconds):
        code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    assert code == 2, (code, out.err)
    assert "Traceback" not in out.err and out.err.startswith("medvs: error: "), out.err
    assert len(out.err) <= MAX_MESSAGE, len(out.err)
    for name in names:  # a long name is cut in its middle: its start is shown
        assert str(name)[:100] in out.err, (name, out.err)
    return out.err


def write_scenario(folder, **changes):
    f = Path(folder) / "scenario.yaml"
    f.write_text(yaml.safe_dump({**SCENARIO, **changes}))
    return f


def write_phantom(folder, mesh, **mesh_fields):
    f = Path(folder) / "phantom.yaml"
    entry = {"name": "organ", "file": str(mesh), "scale": 0.01, "pose": {"t_mm": [0, 0, -20]}, **mesh_fields}
    f.write_text(yaml.safe_dump({"name": "test", "meshes": [entry], "markers": POINTS}))
    return f


def box_files(folder):
    """A unit box in every format medvs claims, written by trimesh's exporters."""
    import trimesh

    box = trimesh.creation.box(extents=[1, 1, 1])
    files = {
        "ascii.stl": trimesh.exchange.stl.export_stl_ascii(box).encode(),
        "binary.stl": trimesh.exchange.stl.export_stl(box),
        "box.obj": trimesh.exchange.obj.export_obj(box).encode(),
        "ascii.ply": trimesh.exchange.ply.export_ply(box, encoding="ascii"),
        "binary.ply": trimesh.exchange.ply.export_ply(box, encoding="binary"),
    }
    for name, data in files.items():
        (Path(folder) / name).write_bytes(data)
    return [Path(folder) / name for name in files]


# ---------------------------------------------------------------- any file medvs reads


@pytest.fixture(params=["scenario", "phantom", "mesh", "recording"])
def role(request):
    return request.param


def place(tmp_path, role, target):
    """A scenario that reads ``target`` as a ``role`` file; returns (scenario, file named in the message)."""
    if role == "scenario":
        return target, target
    if role == "phantom":
        return write_scenario(tmp_path, phantom=str(target)), target
    if role == "mesh":
        mesh = target
        if target.suffix != ".stl":  # a mesh needs a suffix: reach /dev/zero & co through a link
            mesh = tmp_path / "mesh.stl"
            mesh.symlink_to(target)
        return write_scenario(tmp_path, phantom=str(write_phantom(tmp_path, mesh))), mesh
    recording = {"type": "recorded", "file": str(target)}
    return write_scenario(tmp_path, motion=[recording]), target


BAD_BYTES = {
    "binary": bytes(range(256)) * 4,
    "utf16": "name: x\ndescription: é\n".encode("utf-16"),
    "utf16 without BOM": "name: x\n".encode("utf-16-le"),
    "latin1": "name: x\ndescription: café\n".encode("latin-1"),
    "nul": b"name: x\n\0\n",
}


@pytest.mark.parametrize("case", sorted(BAD_BYTES))
def test_undecodable_text_names_the_file(tmp_path, capsys, case):
    for what in ("scenario", "phantom", "recording"):
        f = tmp_path / f"bad-{what}.txt"
        f.write_bytes(BAD_BYTES[case])
        scenario, named = place(tmp_path, what, f)
        err = refused(capsys, "validate", scenario, names=[named])
        assert "UTF-8" in err


@pytest.mark.parametrize("special", ["/dev/zero", "fifo", "directory"])
def test_special_files_are_refused_before_opening(tmp_path, capsys, role, special):
    if special == "fifo":
        target = tmp_path / "pipe"
        os.mkfifo(target)
    elif special == "directory":
        target = tmp_path / "folder"
        target.mkdir()
    else:
        target = Path(special)
    scenario, named = place(tmp_path, role, target)
    t0 = time.perf_counter()
    err = refused(capsys, "validate", scenario, names=[named])
    assert time.perf_counter() - t0 < 5.0
    assert role == "recording" or any(k in err for k in ("device", "pipe", "directory")), err


def test_permission_denied(tmp_path, capsys, role, monkeypatch):
    target = tmp_path / ("locked.stl" if role == "mesh" else "locked.yaml")
    target.write_text("name: x\n")
    real_open = os.open

    def deny(path, *args, **kwargs):  # chmod 000 does not stop root: refuse like the kernel does
        if str(path) == str(target):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)

    scenario, named = place(tmp_path, role, target)
    monkeypatch.setattr(os, "open", deny)
    err = refused(capsys, "validate", scenario, names=[named])
    assert "permission denied" in err


@pytest.mark.parametrize("relative", [False, True])
def test_a_missing_file_is_said_to_be_not_found_with_its_path(tmp_path, capsys, monkeypatch, role, relative):
    target = tmp_path / "sub" / ("gone.stl" if role == "mesh" else "gone.csv" if role == "recording" else "gone.yaml")
    scenario, named = place(tmp_path, role, target)
    if relative:  # the absolute path is added, where medvs looked
        monkeypatch.chdir(tmp_path)
        scenario = scenario.relative_to(tmp_path) if role == "scenario" else scenario
    err = refused(capsys, "validate", scenario)
    assert f"{role} file not found" in err and str(target) in err, err
    field = {"scenario": None, "phantom": "phantom", "mesh": "meshes.0.file", "recording": "motion.0.file"}[role]
    assert field is None or f": {field}: {role} file not found: " in err, err
    assert "expected" not in err and "no such file" not in err


@pytest.mark.parametrize("problem", ["name too long", "path under a file"])
def test_os_errors_of_the_path(tmp_path, capsys, role, problem):
    suffix = ".stl" if role == "mesh" else ".yaml"
    if problem == "name too long":
        target = tmp_path / ("n" * 300 + suffix)
    else:
        (tmp_path / "plain").write_text("x")
        target = tmp_path / "plain" / ("inside" + suffix)
    scenario, named = place(tmp_path, role, target)
    err = refused(capsys, "validate", scenario, names=[named])
    assert ("file name too long" if problem == "name too long" else "not a directory") in err


def test_a_nul_in_a_file_name_is_the_field_s_fault(tmp_path, capsys):
    f = write_scenario(tmp_path, phantom="liver\0.yaml")
    assert "phantom: expected a file name without NUL" in refused(capsys, "validate", f, names=[f])
    phantom = write_phantom(tmp_path, "organ\0.stl")
    refused(capsys, "validate", write_scenario(tmp_path, phantom=str(phantom)), names=[phantom, "meshes.0.file"])


def test_too_large_files_are_refused_without_reading_them(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(MAX_YAML_BYTES + 1)  # sparse: the size alone refuses it
    refused(capsys, "validate", big, names=[big])
    mesh = tmp_path / "big.stl"
    with open(mesh, "wb") as f:
        f.truncate(MAX_MESH_BYTES + 1)
    err = refused(capsys, "validate", write_scenario(tmp_path, phantom=str(write_phantom(tmp_path, mesh))),
                  names=[mesh, "meshes.0.file"])
    assert "at most 64 MiB" in err


def test_long_values_are_quoted_with_an_ellipsis(tmp_path, capsys):
    f = write_scenario(tmp_path, device={"type": "endoscope", "mode": "x" * 100_000})
    err = refused(capsys, "validate", f, names=[f])
    assert "…" in err and "x" * (QUOTE_LIMIT + 1) not in err
    assert len(str(ConfigError("f", "p", "e", list(range(10**6))))) < MAX_MESSAGE


# ---------------------------------------------------------------- YAML


def test_billion_laughs_is_refused_without_expanding_it(tmp_path, capsys):
    for role in ("scenario", "phantom"):
        f = tmp_path / f"{role}-laughs.yaml"
        f.write_text(BILLION_LAUGHS)
        scenario, named = place(tmp_path, role, f)
        t0 = time.perf_counter()
        err = refused(capsys, "validate", scenario, names=[named])
        # Expanded, its 9⁹ ≈ 4·10⁸ values would take minutes and gigabytes; refused, well under a second
        # (0.5 s with the first imports): 10 s tells the two apart on a loaded CI machine too.
        assert time.perf_counter() - t0 < 10.0
        assert f"at most {MAX_NODES} values" in err


YAML_CASES = {
    "recursive alias": ("a: &a [1, *a]\n", "recursive alias"),
    "recursive mapping": ("a: &a {b: *a}\n", "recursive alias"),
    "deep flow": ("a: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5) + "\n", f"at most {MAX_DEPTH} levels"),
    "deep block": ("".join("  " * i + f"k{i}:\n" for i in range(MAX_DEPTH + 5)), f"at most {MAX_DEPTH} levels"),
    "duplicate key": ("name: a\ncontroller:\n  type: p\n  lambda: 1\n  lambda: 2\n",
                      "lines 4 and 5: expected each key once per mapping, found \"the key 'lambda' twice\""),
    "integer key": ("1: a\n", "a string key"),
    "boolean key": ("no: a\n", "a string key"),
    "python tag": ("name: !!python/object/apply:os.system [echo hi]\n", "without tags such as !!python"),
    "local tag": ("name: !secret x\n", "without tags"),
    "huge integer": ("seed: " + "9" * 5000 + "\n", "a valid YAML int"),
    "bad date": ("name: 2024-13-45\n", "a valid YAML timestamp"),
    "control character": ("name: a\x07b\n", "control character"),
    "undefined alias": ("name: *nowhere\n", "undefined alias"),
    "two documents": ("name: a\n---\nname: b\n", "valid YAML"),
    "a list": ("- a\n- b\n", "a mapping of scenario fields, found 'a list'"),
    "empty": ("", "found 'an empty file'"),
}


@pytest.mark.parametrize("case", sorted(YAML_CASES))
def test_yaml_tricks_exit_2_with_the_line(tmp_path, capsys, case):
    text, message = YAML_CASES[case]
    f = tmp_path / "tricky.yaml"
    f.write_text(text)
    err = refused(capsys, "validate", f, names=[f])
    assert message in err, err


def test_phantom_yaml_goes_through_the_same_reader(tmp_path, capsys):
    ph = tmp_path / "ph.yaml"
    ph.write_text("name: a\nname: b\n")
    err = refused(capsys, "validate", write_scenario(tmp_path, phantom=str(ph)), names=[ph])
    assert "lines 1 and 2" in err


@pytest.mark.parametrize("value, message", [
    ("{a: 1, a: 2}", "each key once"),
    ("!!python/object/apply:os.system [ls]", "without tags"),
    ("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "levels deep"),
    ("&a [*a]", "recursive alias"),
])
def test_set_values_use_the_same_reader(tmp_path, capsys, value, message):
    err = refused(capsys, "validate", write_scenario(tmp_path), "--set", f"description={value}", names=["--set"])
    assert "description" in err and message in err


def test_set_paths_are_bounded(tmp_path, capsys):
    err = refused(capsys, "validate", write_scenario(tmp_path), "--set", "a" + ".a" * 10_000 + "=1")
    assert f"at most {MAX_DEPTH} parts" in err


def test_yaml_merge_keys_are_not_duplicates():
    assert load_yaml("base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  x: 3\n")["c"] == {"x": 3, "y": 2}


# ---------------------------------------------------------------- meshes


def test_every_claimed_mesh_format_loads(tmp_path, capsys):
    files = box_files(tmp_path)
    assert {f.suffix for f in files} == set(MESH_SUFFIXES)
    for f in files:
        assert len(load_mesh(f).faces) == 12, f
        assert cli.main(["validate", str(write_scenario(tmp_path, phantom=str(write_phantom(tmp_path, f))))]) == 0
        assert "valid scenario" in capsys.readouterr().out


def test_the_text_encoding_guess_of_trimesh_is_installed():
    # trimesh's STL and OBJ readers import charset_normalizer for any file that is not
    # UTF-8; it is an optional dependency of trimesh, so medvs declares it.
    importlib.import_module("charset_normalizer")
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(d.startswith("charset-normalizer") for d in deps)
    assert "charset-normalizer" in (ROOT / "docs" / "dependencies.md").read_text()


MESH_CASES = {
    "random.stl": np.random.default_rng(0).bytes(3000),
    "empty.stl": b"",
    "truncated.stl": b"solid organ\nfacet normal 0 0 1\n  outer loop\n    vertex 0 0 0\n",
    "points.ply": b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                  b"property float z\nend_header\n0 0 0\n1 1 1\n",
    "short.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 100000000000\nproperty float x\n"
                 b"property float y\nproperty float z\nend_header\n" + b"\0" * 64,
    "passwd.obj": b"alice:x:1000:1000:Alice:/home/alice:/bin/bash\nbob:x:1001:1001::/home/bob:/bin/sh\n",
    "bad-index.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n",
    "organ.3mf": b"PK\3\4",
}


@pytest.mark.parametrize("name", sorted(MESH_CASES))
def test_validate_catches_a_broken_mesh(tmp_path, capsys, name):
    mesh = tmp_path / name
    mesh.write_bytes(MESH_CASES[name])
    phantom = write_phantom(tmp_path, mesh)
    err = refused(capsys, "validate", write_scenario(tmp_path, phantom=str(phantom)),
                  names=[phantom, "meshes.0.file", mesh])
    assert "alice" not in err and "Error:" not in err and "not installed" not in err


def test_non_finite_mesh_vertices_are_refused(tmp_path):
    mesh = tmp_path / "far.obj"
    mesh.write_text("v 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nf 1 2 3\n")
    with pytest.raises(ConfigError, match=r"ph\.yaml: meshes\.2\.file: expected finite vertex"):
        load_mesh(mesh, 1e10, None, "ph.yaml", "meshes.2.file")


def test_mesh_files_are_checked_before_any_run(tmp_path, capsys):
    mesh = tmp_path / "organ.stl"
    mesh.write_bytes(b"")
    f = write_scenario(tmp_path, phantom=str(write_phantom(tmp_path, mesh)))
    refused(capsys, "run", f, "--out", tmp_path / "out", names=[mesh])
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- recordings


def test_recording_loader_does_not_echo_a_foreign_file(tmp_path, capsys):
    f = tmp_path / "passwd"
    f.write_text("alice:x:1000:1000:Alice:/home/alice:/bin/bash\nbob:x:1001:1001::/home/bob:/bin/sh\n")
    err = refused(capsys, "validate", write_scenario(tmp_path, motion=[{"type": "recorded", "file": str(f)}]),
                  names=[f])
    assert "alice" not in err and "bob" not in err and "/bin/" not in err
    assert "expected a column 't'" in err and "found '1 column, none named t'" in err
    g = tmp_path / "other.csv"
    g.write_text("name,ssn,salary\nalice,123,456\n")
    with pytest.raises(ConfigError, match="3 columns, none named t") as info:
        read_trajectory(g)
    assert "alice" not in str(info.value) and "ssn" not in str(info.value)


def test_recording_with_a_huge_field_is_a_csv_error(tmp_path):
    f = tmp_path / "huge.csv"
    f.write_text('t,x,y,z\n"' + "1" * 200_000 + '",0,0,0\n')
    with pytest.raises(ConfigError, match=r"huge\.csv: line 2: expected a CSV file, found 'field larger"):
        read_trajectory(f)


def test_an_override_of_an_anchor_or_an_alias_changes_only_its_own_place():
    """PyYAML gives an anchor and its aliases one object; medvs copies them, so `--set controllers.vs.ki=7`
    leaves `controller` (the anchor) and a merge key's copy as written."""
    from medvs.scenario.load import apply_override

    raw = load_yaml("controller: &vs {type: pi, ki: 1}\ncontrollers:\n  vs: *vs\n  alone: {<<: *vs, ki: 0}\n")
    out = apply_override(raw, "controllers.vs.ki=7")
    assert (out["controller"]["ki"], out["controllers"]["vs"]["ki"], out["controllers"]["alone"]["ki"]) == (1, 7, 0)
    out = apply_override(raw, "controller.ki=5")
    assert (out["controller"]["ki"], out["controllers"]["vs"]["ki"]) == (5, 1)


def test_aliases_that_nest_anchors_in_anchors_are_bounded_by_the_depth_too():
    """Each anchor 20 levels deep around the previous one: no single text nests more than MAX_DEPTH, but the
    expanded document does (4 × 20 levels), and the copies of the aliases would recurse that deep."""
    chain = ["a0: &a0 " + "[" * 20 + "1" + "]" * 20]
    chain += [f"a{i}: &a{i} " + "[" * 20 + f"*a{i - 1}" + "]" * 20 for i in range(1, 4)]
    with pytest.raises(ConfigError, match=f"nested at most {MAX_DEPTH} levels deep, aliases expanded") as exc:
        load_yaml("\n".join(chain), "deep.yaml")
    assert exc.value.path.startswith("line 3")
    load_yaml("\n".join(chain[:2]), "deep.yaml")   # 40 levels: within the bound
