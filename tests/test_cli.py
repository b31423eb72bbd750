"""The command line as a user meets it: exit codes, messages, the results folder.

The commands run in this process, through ``medvs.cli.main`` (all that the
entry point runs but its exit), which saves the second of imports a new
process pays each time; the entry point itself runs as a process in
:func:`test_help_imports_no_heavy_library` and
:func:`test_output_piped_into_head_is_not_an_internal_error`.
"""
import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from medvs.cli import main

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "scenarios" / "quickstart.yaml"


def medvs(*args, cwd=None):
    """``medvs ARGS`` run from ``cwd`` (default the repository): its exit code, stdout and stderr."""
    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    os.chdir(cwd or ROOT)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in args])
            except SystemExit as exc:  # argparse's usage errors and --help, as the process would exit
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def test_help_imports_no_heavy_library():
    code = ("import sys, medvs.cli; heavy = [m for m in ('numpy', 'pybullet', 'cv2', 'matplotlib', "
            "'trimesh', 'pydantic', 'scipy') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    assert subprocess.run([sys.executable, "-m", "medvs.cli", "--help"], capture_output=True).returncode == 0
    shown = medvs("--help")
    assert shown.returncode == 0 and "usage" in shown.stdout


def test_run_quickstart_writes_a_complete_results_folder(tmp_path):
    out = tmp_path / "qs"
    r = medvs("run", QUICK, "--out", out, "--video")
    assert r.returncode == 0, r.stderr
    assert "status" in r.stdout and "converged" in r.stdout
    m = json.loads((out / "metrics.json").read_text())
    for key in ("status", "convergence_time_s", "final_feature_error", "rms_feature_error",
                "final_pose_error_mm", "final_pose_error_deg", "device_path_length_mm",
                "device_straight_line_mm", "max_linear_velocity_mm_s", "max_cond_J", "seed"):
        assert key in m
    assert m["status"] == "converged" and m["final_pose_error_mm"] < 5.0
    csv = (out / "timeseries.csv").read_text()
    assert "nan" not in csv.lower()
    header = csv.splitlines()[0].split(",")
    assert header[0] == "t" and "e_norm" in header and "v_wz" in header
    assert len(csv.splitlines()) == m["iterations"] + 1
    for png in ("error_norm", "image_trajectories", "velocity", "trajectory_3d"):
        assert (out / "plots" / f"{png}.png").stat().st_size > 10_000
    assert (out / "video.mp4").stat().st_size > 10_000
    assert "medvs_version" in (out / "scenario.resolved.yaml").read_text()
    again = medvs("validate", out / "scenario.resolved.yaml", cwd=tmp_path)  # re-runnable from anywhere
    assert again.returncode == 0, again.stderr
    assert not list(tmp_path.glob(".*partial"))


def test_set_overrides_a_field(tmp_path):
    r = medvs("run", QUICK, "--out", tmp_path / "o", "--quiet", "--set", "controller.lambda=0.3",
              "--set", "run.duration=1.0")
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    resolved = (tmp_path / "o" / "scenario.resolved.yaml").read_text()
    assert "lambda: 0.3" in resolved and "duration: 1.0" in resolved


BAD = {
    "unknown key": ("controler:\n  type: p\n", "controler", "expected a known key; did you mean 'controller'?"),
    "wrong type": ("run:\n  duration: soon\n", "run.duration", "a number"),
    "out of range": ("controller:\n  type: p\n  lambda: -1\n", "controller.lambda", "> 0"),
    "unknown type": ("controller:\n  type: pid\n", "controller", "one of"),
    "bad marker": ("features:\n  - {type: point, markers: [F1, F9]}\n", "features.0.markers.1", "F9"),
}


def _scenario_with(tmp_path, patch):
    import yaml

    base = yaml.safe_load(QUICK.read_text())
    base["phantom"] = str(ROOT / "phantoms" / "liver.yaml")
    base.update(yaml.safe_load(patch))
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(base))
    return f


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_file_field_and_reason(tmp_path, case):
    patch, path, expected = BAD[case]
    f = _scenario_with(tmp_path, patch)
    for cmd in ("validate", "run"):
        r = medvs(cmd, f, "--out", tmp_path / "out") if cmd == "run" else medvs(cmd, f)
        assert r.returncode == 2, (case, r.stdout, r.stderr)
        assert "Traceback" not in r.stderr
        assert str(f) in r.stderr and path in r.stderr and expected in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_truncated_yaml_and_missing_mesh(tmp_path):
    f = tmp_path / "trunc.yaml"
    f.write_text(QUICK.read_text()[:400] + "\n  features: [ {type: point, markers: [F1")
    r = medvs("validate", f)
    assert r.returncode == 2 and "valid YAML" in r.stderr and "line" in r.stderr
    ph = tmp_path / "ph.yaml"
    ph.write_text("name: broken\nmeshes:\n  - {name: organ, file: nowhere.stl}\n")
    g = _scenario_with(tmp_path, f"phantom: {ph}\n")
    r = medvs("run", g, "--out", tmp_path / "out")
    assert r.returncode == 2 and "meshes.0.file" in r.stderr and "nowhere.stl" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


def test_bad_override_is_a_clear_error(tmp_path):
    r = medvs("validate", QUICK, "--set", "controller.lambda")
    assert r.returncode == 2 and "PATH=VALUE" not in r.stderr and "dotted.path=value" in r.stderr
    r = medvs("validate", QUICK, "--set", "features.3.markers=[F1]")
    assert r.returncode == 2 and "features.3" in r.stderr


def test_an_unknown_component_type_names_its_type_field_and_the_closest_type():
    r = medvs("validate", QUICK, "--set", "features=[{type: pointz, markers: [F1]}]")
    assert r.returncode == 2 and "features.0.type:" in r.stderr and "found 'pointz'" in r.stderr
    assert "did you mean 'point'?" in r.stderr and "a mapping" not in r.stderr
    r = medvs("validate", QUICK, "--set", "controller={type: zzz}")
    assert r.returncode == 2 and "controller.type:" in r.stderr and "'repetitive'" in r.stderr
    assert "did you mean" not in r.stderr


def test_interrupted_run_leaves_no_folder(tmp_path):
    from medvs.report.folder import results_folder

    out = tmp_path / "res"
    with pytest.raises(KeyboardInterrupt):
        with results_folder(out) as tmp:
            (tmp / "metrics.json").write_text("{}")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_list_and_schema():
    r = medvs("list")
    assert r.returncode == 0
    for name in ("endoscope", "point", "moment_normalized", "thetau", "look_then_move", "ideal",
                 "liver", "planar_4dots"):
        assert name in r.stdout
    schema = json.loads(medvs("schema").stdout)
    assert "features" in schema["properties"]


def _list_entries(section):
    """The entries of a ``medvs list`` section: name -> its lines joined, runs of spaces made one."""
    entries = {}
    for line in section:
        if not line.startswith(" " * 3):  # "  name  text…" opens an entry, deeper lines continue it
            name = line.split()[0]
            entries[name] = []
        entries[name].append(line)
    return {name: " ".join(" ".join(lines).split()) for name, lines in entries.items()}


def test_list_shows_each_phantom_whole_with_the_names_its_features_take(capsys):
    from medvs.cli import main
    from medvs.phantom import load_phantom, shipped_phantoms

    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert max(map(len, lines)) <= 80  # an 80-column terminal, components included
    start = next(i for i, line in enumerate(lines) if line.startswith("phantom"))
    entries = _list_entries(lines[start + 1:])
    assert sorted(entries) == sorted(shipped_phantoms())
    for name, text in entries.items():
        spec = load_phantom(name).spec
        description = " ".join(spec.description.split())
        assert text.startswith(f"{name} {description} meshes: "), name  # whole, not cut
        rows = text[len(name) + len(description) + 2:]
        for m in spec.meshes:
            assert f" {m.name}" in f" {rows}".replace(",", " ").replace(";", " "), (name, m.name)
        for kind, markers in (("point", spec.markers.points), ("line", spec.markers.lines),
                              ("patch", spec.markers.patches)):
            assert (f"{kind} markers: {', '.join(m.name for m in markers)}" in rows) == bool(markers), (name, kind)
    assert entries["liver"].endswith("meshes: liver point markers: F1, F2, F3, F4, F5 patch markers: lesion")
    assert "meshes: gel; target (inclusion); vessel (forbidden)" in entries["needle_gel_vessel"]
    assert "meshes: body (soft_tissue); rib_left, rib_right (bone); vessel (blood)" in entries["scan_soft"]


def test_scenario_format_reference_is_up_to_date():
    from medvs.scenario.reference import reference_markdown

    assert (ROOT / "docs" / "scenario-format.md").read_text() == reference_markdown(), \
        "regenerate with: medvs schema --markdown > docs/scenario-format.md"


def test_compare_writes_table_csv_and_plot(tmp_path):
    out = tmp_path / "cmp"
    r = medvs("compare", ROOT / "scenarios" / "constant_velocity.yaml", "--controllers", "p,pi", "--seeds", "2",
              "--set", "run.duration=8", "--set", "run.steady_after=5", "--set", "device.pixel_noise=0.3",
              "--out", out)
    assert r.returncode == 0, r.stderr
    lines = (out / "comparison.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:2] == ["controller", "rms_error"] and "rms_error_mm" in header and len(lines) == 3
    rows = {ln.split(",")[0]: dict(zip(header, ln.split(","))) for ln in lines[1:]}
    assert float(rows["pi"]["rms_error"]) < float(rows["p"]["rms_error"])
    assert rows["p"]["runs"] == "2" and float(rows["p"]["rms_error_std"]) > 0  # seeds differ
    assert (out / "comparison.png").stat().st_size > 10_000
    assert "±" in r.stdout  # spread over the seeds


def test_compare_unknown_controller_is_a_clear_error(tmp_path):
    r = medvs("compare", ROOT / "scenarios" / "constant_velocity.yaml", "--controllers", "p,pid",
              "--out", tmp_path / "x")
    assert r.returncode == 2 and "pid" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()


def test_analyze_prints_margins_and_writes_the_sensitivity_plot(tmp_path):
    r = medvs("analyze", ROOT / "scenarios" / "constant_velocity.yaml", "--controllers", "p,pi",
              "--out", tmp_path / "an")
    assert r.returncode == 0, r.stderr
    assert "phase margin" in r.stdout and "λ Te < 2 sin" in r.stdout
    assert r.stdout.count(" yes ") == 2
    assert (tmp_path / "an" / "sensitivity.png").stat().st_size > 10_000


def test_run_check_exits_1_on_a_failure_status(tmp_path):
    lost = ["--set", "start.cMo.t_mm=[400, 0, 300]", "--set", "output.plots=false"]  # the markers out of view
    r = medvs("run", QUICK, "--out", tmp_path / "a", "--quiet", "--check", *lost)
    assert r.returncode == 1 and json.loads((tmp_path / "a" / "metrics.json").read_text())["status"] == "target_lost"
    assert medvs("run", QUICK, "--out", tmp_path / "a", "--quiet", *lost).returncode == 0  # without --check
    ok = medvs("run", QUICK, "--out", tmp_path / "b", "--quiet", "--check", "--set", "output.plots=false")
    assert ok.returncode == 0, ok.stderr


def test_every_verb_takes_quiet_and_verbose_and_documents_every_argument():
    import argparse

    from medvs.cli import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        dests = {a.dest for a in sp._actions}
        assert {"quiet", "verbose"} <= dests, name
        for a in sp._actions:
            assert a.help, (name, a.dest)


def test_compare_applies_set_controller_to_the_named_controllers(tmp_path):
    cv = ROOT / "scenarios" / "constant_velocity.yaml"
    r = medvs("compare", cv, "--controllers", "p", "--out", tmp_path / "c", "--set", "controller.lambda=4",
              "--set", "run.duration=12", "--set", "run.steady_after=6")
    assert r.returncode == 0, r.stderr
    base = medvs("compare", cv, "--controllers", "p", "--out", tmp_path / "d",
                 "--set", "run.duration=12", "--set", "run.steady_after=6")
    assert base.returncode == 0, base.stderr
    rms = [float(Path(d, "comparison.csv").read_text().splitlines()[1].split(",")[1]) for d in
           (tmp_path / "c", tmp_path / "d")]
    # A ramp: P lags by v / λ, so a larger λ must shrink the lag (were the --set ignored they would be equal).
    assert rms[0] < 0.8 * rms[1], rms


def test_output_piped_into_head_is_not_an_internal_error():
    """`medvs list | head -3`: the closed pipe ends the command quietly, exit 0 (it was 'internal error')."""
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-m", "medvs.cli", "list"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.readline()
    p.stdout.close()  # as head does after its lines
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and "internal error" not in err and "Traceback" not in err, err
