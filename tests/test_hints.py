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
    assert ": xyzzy: expected a known key" in err and "did you mean" not in err


@pytest.mark.parametrize("setting, field, hint", [
    ("start.cMo.t_dg=[0, 0, 100]", "start.cMo.t_dg", "t_mm"),   # a length has one suffix: _mm, never _deg
    ("start.cMo.thetau_rad=[3, 0, 0]", "start.cMo.thetau_rad", "thetau"),  # radians are the key itself
    ("start.cMo.thetau_dg=[90, 0, 0]", "start.cMo.thetau_dg", "thetau_deg"),
    ("start.cMo.thetaa_mm=[90, 0, 0]", "start.cMo.thetaa_mm", "thetau_deg"),  # the nearest key, in its own unit
    ("controller.lamda_mm=2", "controller.lamda_mm", "lambda"),   # a gain (1/s) takes no suffix
])
def test_a_mistyped_key_is_offered_only_in_its_own_unit(capsys, setting, field, hint):
    err = refused(capsys, "validate", QUICK, "--set", setting)
    assert f": {field}: expected a known key; did you mean '{hint}'?" in err, err


@pytest.mark.parametrize("source, setting, field, expected, found, hint", [
    # t_deg validated: a translation scaled by π/180 as if in degrees
    (QUICK, "start.cMo={t_deg: [0, 0, 300], thetau_deg: [180, 0, 0]}", "start.cMo.t_deg",
     "t in m or t_mm in mm", "_deg, an angle suffix", "t_mm"),
    # thetau_mm validated: a rotation scaled by 1e-3 as if in millimetres
    (QUICK, "start.cMo={t_mm: [0, 0, 300], thetau_mm: [180, 0, 0]}", "start.cMo.thetau_mm",
     "thetau in rad or thetau_deg in deg", "_mm, a length suffix", "thetau_deg"),
    (QUICK, "controller={type: p, lambda_mm: 500}", "controller.lambda_mm",
     "lambda without a unit suffix", "_mm, a length suffix", "lambda"),
    (QUICK, "motion=[{type: drift, velocity_deg: [1, 0, 0]}]", "motion.0.velocity_deg",
     "velocity in m/s or velocity_mm in mm/s", "_deg, an angle suffix", "velocity_mm"),
    (US2D, "device.fov_mm=60", "device.fov_mm", "fov in rad or fov_deg in deg", "_mm, a length suffix", "fov_deg"),
])
def test_a_suffix_of_another_dimension_is_refused(tmp_path, capsys, source, setting, field, expected, found, hint):
    for verb in ("validate", "run"):
        args = ("--out", tmp_path / "out") if verb == "run" else ()
        err = refused(capsys, verb, source, "--set", setting, *args)
        assert f"{source}: {field}: expected {expected}" in err and f"found '{found}'" in err, err
        assert err.rstrip().endswith(f"; did you mean '{hint}'?"), err
    assert not (tmp_path / "out").exists()


def test_a_phantom_file_s_suffix_must_fit_its_field_too(tmp_path, capsys):
    text = (ROOT / "phantoms" / "gel_box.yaml").read_text()
    assert "radius_mm: 7" in text
    ph = tmp_path / "gel.yaml"
    ph.write_text(text.replace("radius_mm: 7", "radius_deg: 7"))
    err = refused(capsys, "validate", QUICK, "--set", f"phantom={ph}")
    assert f"{ph}: meshes.1.primitive.radius_deg: expected radius in m or radius_mm in mm" in err, err


def test_a_field_of_two_units_takes_either_suffix():
    """us_confidence's target is an angle for a convex probe, a lateral position for a linear one."""
    from medvs.scenario.units import suffixes_for
    from medvs.feature.ultrasound.confidence import UsConfidenceParams
    assert suffixes_for(UsConfidenceParams.model_fields["target"].description) == ("_mm", "_deg")


def test_every_field_that_says_a_suffix_is_allowed_takes_it():
    """A description's "x_mm allowed" and the unit it gives agree (the unit decides what validates)."""
    import re
    import typing

    from pydantic import BaseModel

    from medvs.phantom.phantom import PhantomSpec
    from medvs.scenario.model import scenario_model
    from medvs.scenario.units import field_suffixes

    seen, said = set(), 0

    def walk(model):
        nonlocal said
        if model in seen:
            return
        seen.add(model)
        for name, f in model.model_fields.items():
            for suffix in re.findall(rf"\b{re.escape(f.alias or name)}(_mm|_deg)`? allowed", f.description or ""):
                said += 1
                assert suffix in field_suffixes(f), (model.__name__, name, f.description)
            stack = [f.annotation]
            while stack:
                ann = stack.pop()
                if isinstance(ann, type) and issubclass(ann, BaseModel):
                    walk(ann)
                stack += typing.get_args(ann)

    walk(scenario_model())
    walk(PhantomSpec)
    assert said >= 20  # the descriptions were found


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


@pytest.mark.parametrize("scenario, setting, found", [
    ("icaro_pbvs_vs_ibvs", "controller.feature=5", "feature 5: the task has 2 features"),
    ("laser_switching_ibvs", "controller.corners=7", "indices 7, 1, 2"),
    ("us_force_scanning", "controller.priority_features=[9]", "priority_features has feature 9"),
])
def test_a_feature_index_beyond_the_task_is_refused_before_the_run(capsys, scenario, setting, found):
    extra = ["--set", "controller.priority_rows=null"] if scenario == "us_force_scanning" else []
    err = refused(capsys, "validate", ROOT / "scenarios" / f"{scenario}.yaml", "--set", setting, *extra)
    assert ": controller: expected feature indices within the task's" in err and found in err, err


@pytest.mark.parametrize("setting, expected", [
    ("controller.secondary.type=joint_limit", "one of 'velocity', 'joint_limits', found 'joint_limit'; "
                                              "did you mean 'joint_limits'?"),
    ("controller.secondary.rho=2", "controller.secondary.rho: expected a number < 0.5"),
])
def test_a_secondary_task_s_mistakes_name_its_own_field(capsys, setting, expected):
    err = refused(capsys, "validate", ROOT / "scenarios" / "arm_endoscope_ibvs_joint_limits.yaml", "--set", setting)
    assert expected in err, err


def test_a_bad_number_under_a_unit_suffix_is_named_and_said_as_written(capsys):
    laser = ROOT / "scenarios" / "laser_switching_ibvs.yaml"
    err = refused(capsys, "validate", laser, "--set", "device.laser.d_mm=.nan")
    assert "device.laser.d_mm: expected a finite number, found nan" in err, err
    err = refused(capsys, "validate", laser, "--set", "device.laser.tilt_deg=90")
    assert "device.laser.tilt_deg: expected a number ≤ 28.6479, found 90" in err, err
