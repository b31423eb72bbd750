"""Mistakes named with their fix: the nearest valid name, the unit a number was meant in."""
from pathlib import Path

import pytest
import yaml

from medvs import cli
from medvs.errors import closest

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "scenarios" / "quickstart.yaml"
US2D = ROOT / "scenarios" / "us_hifu_motion_compensation.yaml"


def refused(capsys, *args):
    """Run ``medvs args`` in this process; assert exit 2 without a traceback; return the message."""
    code = cli.main([str(a) for a in args])
    err = capsys.readouterr().err
    assert code == 2, (code, err)
    assert err.startswith("medvs: error: ") and "Traceback" not in err, err
    return err


def copied(tmp_path, source=QUICK, **changes):
    """``source`` with top-level ``changes``, its phantom named by its shipped name, as a file in ``tmp_path``."""
    raw = yaml.safe_load(source.read_text())
    raw["phantom"] = Path(raw["phantom"]).stem  # a shipped phantom, by name
    raw.update(changes)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(raw))
    return f


@pytest.mark.parametrize("name, candidates, best", [
    ("t", ["t_mm", "thetau"], "t_mm"),              # the unit-suffixed form comes first
    ("f0", ["fov_deg", "f0_mhz", "f0_mhz_x"], "f0_mhz"),  # the shortest of them
    ("controler", ["controller", "controllers", "run"], "controller"),
    ("predictve", ["p", "pi", "predictive", "repetitive"], "predictive"),
    ("gel_boxx", ["gel_box", "liver", "lesion_gel"], "gel_box"),
    ("zzz", ["p", "pi", "smith"], None),
    ("", ["p"], None),
])
def test_closest(name, candidates, best):
    assert closest(name, candidates) == best


@pytest.mark.parametrize("source, setting, field, hint", [
    (QUICK, "controler.lambda=2", "controler", "controller"),
    (QUICK, "controller.lamda=2", "controller.lamda", "lambda"),
    (US2D, "device.f0=5", "device.f0", "f0_mhz"),
    (QUICK, "start.cMo.tt_mm=[0, 0, 100]", "start.cMo.tt_mm", "t_mm"),  # quoted as written, suffix kept
    (QUICK, "features=[{type: point, markerz: [F1]}]", "features.0.markerz", "markers"),  # not 'markers missing'
    (QUICK, "features=[{type: point, markers: [F1, FF2]}]", "features.0.markers.1", "F2"),
    (QUICK, "controller.type=predictve", "controller.type", "predictive"),
    (QUICK, "phantom=gel_boxx", "phantom", "gel_box"),
    (QUICK, "phantom=../phantoms/livr.yaml", "phantom", "liver"),
])
def test_a_mistyped_name_gets_the_nearest_valid_one(capsys, source, setting, field, hint):
    err = refused(capsys, "validate", source, "--set", setting)
    assert f"{source}: {field}: " in err and err.rstrip().endswith(f"; did you mean '{hint}'?"), err


def test_no_suggestion_when_nothing_is_near(capsys):
    err = refused(capsys, "validate", QUICK, "--set", "xyzzy=1")
    assert ": xyzzy: expected no such key" in err and "did you mean" not in err


@pytest.mark.parametrize("verb", ["compare", "analyze"])
def test_a_mistyped_controller_name_on_the_command_line(tmp_path, capsys, verb):
    scenario = ROOT / "scenarios" / "constant_velocity.yaml"
    err = refused(capsys, verb, scenario, "--controllers", "p,predictve", "--out", tmp_path / "x")
    assert "--controllers" in err and "found 'predictve'; did you mean 'predictive'?" in err, err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("pose, field, found, hint", [
    ({"t_mm": [0, 0, 120], "thetau": [90, 0, 0]}, "start.cMo.thetau", "90 rad = 5157°", "thetau_deg"),
    ({"t_mm": [0, 0, 120], "thetau": [5, 5, 0]}, "start.cMo.thetau", "7.07107 rad = 405°", "thetau_deg"),  # ‖θu‖
    ({"t_mm": [0, 0, 120], "rpy": [3.1, 0, -7]}, "start.cMo.rpy.2", "-7 rad = -401°", "rpy_deg"),
    ({"t_mm": [0, 0, 120], "thetau_deg": [400, 0, 0]}, "start.cMo.thetau_deg", "400°", None),
])
def test_an_angle_beyond_a_turn_is_refused_with_its_unit(tmp_path, capsys, pose, field, found, hint):
    f = copied(tmp_path, start={"cMo": pose})
    for verb in ("validate", "run"):
        err = refused(capsys, verb, f, "--out", tmp_path / "out") if verb == "run" else refused(capsys, verb, f)
        assert f": {field}: expected an angle within " in err and f"found '{found}'" in err, err
        assert (f"did you mean '{hint}'?" in err) if hint else "did you mean" not in err, err
    assert not (tmp_path / "out").exists()


def test_angles_of_motions_and_robots_are_bounded_too(capsys):
    err = refused(capsys, "validate", QUICK, "--set", "robot.kinematic_error.rotation=[0, 0, 7]")
    assert ": robot.kinematic_error.rotation: " in err and "did you mean 'rotation_deg'?" in err
    err = refused(capsys, "validate", QUICK, "--set", "motion=[{type: lujan, phase: 10}]")
    assert ": motion.0.phase: " in err and "did you mean 'phase_deg'?" in err
    assert cli.main(["validate", "-q", str(QUICK), "--set", "motion=[{type: lujan, phase_deg: 350}]"]) == 0


def test_the_issue_s_probe_4_m_away_is_refused_with_t_mm(tmp_path, capsys):
    """``t: [-4, -2, 0]`` meant in mm ran to contact_lost at t = 0 and exited 0."""
    f = copied(tmp_path, ROOT / "scenarios" / "us_intensity_positioning.yaml",
               start={"cMo": {"t": [-4, -2, 0], "thetau_deg": [90, 0, 0]}})
    for verb in ("validate", "run"):
        err = refused(capsys, verb, f, "--out", tmp_path / "out") if verb == "run" else refused(capsys, verb, f)
        assert ": start.cMo.t: expected a device within 1.41 m of the phantom (10 × its size, 141 mm" in err, err
        assert "found \"device 4.46 m from the phantom's centre\"" in err and "did you mean 't_mm'?" in err, err
    assert not (tmp_path / "out").exists()


# planar_4dots: its bounding box (meshes and markers) is 200 × 200 × 10 mm, 283 mm across, centred at z = −5 mm.
@pytest.mark.parametrize("setting, field, hint", [
    ("start.cMo={t_mm: [0, 0, 2900], rpy_deg: [180, 0, 0]}", "start.cMo.t_mm", None),  # 2.905 m > 2.83 m
    ("desired.cMo={t: [0, 0, 3], rpy_deg: [180, 0, 0]}", "desired.cMo.t", "t_mm"),
])
def test_a_device_beyond_ten_phantom_sizes_names_its_pose(capsys, setting, field, hint):
    err = refused(capsys, "validate", ROOT / "scenarios" / "ibvs_4points.yaml", "--set", setting)
    assert f": {field}: expected a device within 2.83 m of the phantom" in err, err
    assert (f"did you mean '{hint}'?" in err) if hint else "did you mean" not in err, err


def test_a_device_within_ten_phantom_sizes_is_accepted():
    within = "start.cMo={t_mm: [0, 0, 2800], rpy_deg: [180, 0, 0]}"  # 2.805 m < 2.83 m
    assert cli.main(["validate", "-q", str(ROOT / "scenarios" / "ibvs_4points.yaml"), "--set", within]) == 0


def test_a_second_device_far_away_names_its_own_pose(capsys):
    err = refused(capsys, "validate", ROOT / "scenarios" / "stereo_ibvs.yaml",
                  "--set", "devices.right.pose={t: [4, 0, 0]}")
    assert ": devices.right.pose.t: " in err and "found \"right 4.03 m" in err and "did you mean 't_mm'?" in err, err
