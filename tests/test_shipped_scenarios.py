"""Every shipped scenario runs, and its metrics show what its header (and docs page) says.

The regression fixtures (tests/fixtures/regression/<name>.json) are the
metrics.json of each shipped scenario as it ran before the modality-blind core
(issue 7): the same scenario must give the same metrics, to 1e-9. A scenario
changed on purpose since is named in :data:`CHANGED_ON_PURPOSE`, and checked
against its new figures (tests/fixtures/regression_changed/<name>.json).
The proof scenarios of issue 7 (stereo_ibvs, eye_to_hand_instrument) came with
it: their fixtures are their figures when they were added.
"""
import functools
import json
import math
from pathlib import Path

import pytest

from medvs.metrics.summary import summarize
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


FIXTURES = Path(__file__).resolve().parent / "fixtures" / "regression"

#: Metrics keys that describe the machine or the build, not the run.
NOT_COMPARED = {"wall_time_s", "medvs_version", "seed"}

#: Changes made on purpose since the fixtures were stored: scenario → why.
CHANGED_ON_PURPOSE = {
    # The Jacobian is estimated through the loop's own path (rendered images, template
    # matching, believed intrinsics), no longer from the ideal geometry (issue 7, §3).
    "flexible_endoscope": "estimate_jacobian measures through the loop's path",
    # A needle reports its shaft's angle (its pose error's 178.8° is mostly the roll the law spins);
    # the end-of-insertion detail says the tip was measured.
    "needle_steering_3dus": "new key shaft_angle_deg; detail says 'measured tip'",
    "needle_duty_cycle_curvature": "new key shaft_angle_deg",
}
CHANGED = FIXTURES.parent / "regression_changed"


@functools.lru_cache(maxsize=None)
def metrics(name, *overrides):
    path = SCENARIOS / f"{name}.yaml"
    sim = build(load_scenario(path, overrides), path.parent, str(path))
    return summarize(run(sim), sim)


def _same(a, b, path=""):
    """The paths where two JSON values differ (floats compared to 1e-9, relative or absolute)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) for d in _same(a.get(k), b.get(k), f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _same(x, y, f"{path}.{i}")]
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return [] if math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9) else [f"{path}: {a!r} != {b!r}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


@pytest.mark.parametrize("name", sorted(p.stem for p in FIXTURES.glob("*.json")))
def test_shipped_scenario_gives_its_stored_metrics(name):
    want = json.loads(((CHANGED if name in CHANGED_ON_PURPOSE else FIXTURES) / f"{name}.json").read_text())
    got = json.loads(json.dumps(metrics(name)))  # as metrics.json holds it
    diff = _same({k: v for k, v in got.items() if k not in NOT_COMPARED},
                 {k: v for k, v in want.items() if k not in NOT_COMPARED})
    assert not diff, diff


def test_a_change_on_purpose_does_change_the_figures():
    for name in CHANGED_ON_PURPOSE:
        old = json.loads((FIXTURES / f"{name}.json").read_text())
        new = json.loads((CHANGED / f"{name}.json").read_text())
        assert _same(old, new), f"{name} is listed as changed but its figures are the old ones"


def test_every_shipped_scenario_has_a_regression_fixture():
    assert {p.stem for p in SCENARIOS.glob("*.yaml")} <= {p.stem for p in FIXTURES.glob("*.json")}


def test_every_shipped_scenario_is_checked_here():
    assert {p.stem for p in SCENARIOS.glob("*.yaml")} <= set(CLAIMS) | set(TRACKING) | {"rotation_optical_axis"}


CLAIMS = {
    "quickstart": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 2.0,
    "ibvs_4points": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.05
    and m["path_ratio"] > 1.02,
    "pbvs": lambda m: m["status"] == "converged" and m["path_ratio"] < 1.001,
    "servo_2_5d": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.05,
    "look_then_move": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.5,
    # The image reference absorbs the calibration errors ...
    "ibvs_calibration_error": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.05,
    # ... the Euclidean reference does not.
    "pbvs_calibration_error": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] > 10.0,
    # Two cameras, one law (the left camera alone loses a dot: tests/test_multi_device.py).
    "stereo_ibvs": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.05,
    # The laparoscope does not move; the instrument reaches its target.
    "eye_to_hand_instrument": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.05
    and m["camera_path_length_mm"] == 0.0,
    # Force pressing on the soft pad converges; the stiff variant is in tests/test_force.py.
    "us_force_pressing": lambda m: m["status"] == "converged" and m["final_feature_error"] < 1e-4
    and m["convergence_time_s"] < 0.5,
    # Two jaw echoes servoed in the B-mode image; 4 features, 6 DOF: the image is matched, the
    # pose is not (two free rotations, docs/scenarios/us_instrument_guidance.md).
    "us_instrument_guidance": lambda m: m["status"] == "converged" and m["final_feature_error"] < 5e-5
    and m["convergence_time_s"] < 4.0 and m["final_pose_error_mm"] > 0.5,
    # Six section moments of an asymmetric lesion from 15 mm / 20° (image section, mesh normals);
    # 0.1 mm is half a 0.2 mm pixel, and the equal-feature wrong poses are ≥ 10 mm away.
    "us_lesion_positioning": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.1
    and m["final_pose_error_deg"] < 0.2,
    # Intensity-based positioning (Nadeau & Krupa 2013), constant desired L, from 2 mm / 3.5° in all six DOF;
    # 0.1 mm is half a pixel, 0.5° moves the region's centre (21 mm deep) by about one pixel.
    "us_intensity_positioning": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.1
    and m["final_pose_error_deg"] < 0.5 and m["convergence_time_s"] < 3.0,
    # Force + vessel centring first, the confidence barycentre in their null space
    # (per-task checks: tests/test_us_confidence.py).
    "us_force_scanning": lambda m: m["status"] == "completed" and m["final_feature_error"] < 0.02
    and m["max_angular_velocity_deg_s"] < 60.0 and m["max_linear_velocity_mm_s"] < 30.0,
    # The soft tissue's gain on stiff tissue: pole 1 − 2.4 = −1.4, the probe bounces off.
    "us_force_scanning_stiff": lambda m: m["status"] == "contact_lost" and m["simulated_time_s"] < 0.2
    and m["final_feature_error"] > 1.0,
    # IBVS of a Z-frame carried by the robot on its seven rod points in a fixed CT/MRI slice
    # (eye-to-hand), points from the rendered slice, from 4 mm / 5°; 0.05 mm is a tenth of a
    # 0.5 mm pixel, and 0.05° moves a rod 30 mm away by 0.05 px.
    "slice_rods_ibvs": lambda m: m["status"] == "converged" and m["convergence_time_s"] < 8.0
    and m["final_pose_error_mm"] < 0.05 and m["final_pose_error_deg"] < 0.05,
    # Look-then-move under CT (RCM-PAKY): one slice per look, the pose from nine rod points, blind moves
    # through a robot 20 % / 6° wrong: it converges over several looks, not in one move.
    "slice_rods_look_then_move": lambda m: m["status"] == "converged" and m["controller_info"]["looks"] >= 3
    and m["final_pose_error_mm"] < 0.5 and m["final_pose_error_deg"] < 0.5,
    # Duty-cycled spinning at DC = 0.5 over 60 mm: 30 turns. The law κ(1 − DC) is checked across DC
    # from fitted circles in tests/test_needle.py (within 2 %).
    "needle_duty_cycle_curvature": lambda m: m["status"] == "completed"
    and abs(m["robot_info"]["insertion_mm"] - 60.0) < 0.1 and 29.5 < m["robot_info"]["spins"] < 31.0,
    # κ = 1.3 κ̂, the tip measured in the simulated 3D US volume (needle_us3d, image source):
    # steered into the 5 mm target (0.88 mm); open loop misses it (tests/test_needle.py).
    "needle_steering_3dus": lambda m: m["status"] == "completed" and "end of insertion" in m["status_detail"]
    and m["targeting_error_mm"] < 2.5 and 79.0 < m["robot_info"]["insertion_mm"] < 85.0,
    # 3-DOF centring of a lesion's centroid by a 3D probe (label volume): the error decays along a straight
    # line; 0.1 mm is a fifth of a voxel. The start rotation (9.0°) stays: a centroid fixes 3 of the 6 DOF.
    "us3d_target_positioning": lambda m: m["status"] == "converged" and m["final_feature_error"] < 1e-4
    and m["path_ratio"] < 1.01 and 8.5 < m["final_pose_error_deg"] < 9.5,
}


@pytest.mark.parametrize("name", sorted(CLAIMS))
def test_scenario_claim(name):
    m = metrics(name)
    assert CLAIMS[name](m), m


def test_rotation_optical_axis_three_interaction_choices():
    retreat = {mode: metrics("rotation_optical_axis", f"controller.interaction={mode}")["max_retreat_mm"]
               for mode in ("current", "desired", "mean")}
    assert retreat["current"] > 50.0
    assert retreat["mean"] < 1.0 and retreat["desired"] < 1.0


def test_quickstart_runs_on_rendered_images():
    m = metrics("quickstart", "device.mode=image")
    assert m["status"] == "converged" and m["final_pose_error_mm"] < 5.0


def compare_rms(name, controllers, *overrides):
    from medvs.compare import compare

    path = SCENARIOS / f"{name}.yaml"
    rows, _ = compare(load_scenario(path, overrides), controllers, 1, path.parent, str(path), workers=1)
    assert all(r["statuses"] == "completed" for r in rows), rows
    return {r["controller"]: r["rms_error"] for r in rows} | {r["controller"] + "_mm": r["rms_error_mm"] for r in rows}


#: scenario → (controllers, overrides that keep the test short, claim on the RMS errors)
TRACKING = {
    "endoscope_breathing": (["p", "pi", "repetitive", "predictive"], [],
                            lambda r: r["p"] / r["repetitive"] > 10 and r["p"] / r["predictive"] > 10
                            and r["pi"] > 0.8 * r["p"]),
    "constant_velocity": (["p", "pi"], [], lambda r: r["pi"] < 1e-3 * r["p"]),
    "beating_heart": (["p", "repetitive", "predictive"], ["run.duration=8", "run.steady_after=5"],
                      lambda r: r["repetitive"] < r["p"] / 3 and r["predictive"] < r["repetitive"]),
    # Ideal mode (the template is then the patch centroid): the image mode takes 10 ms a frame.
    "flexible_endoscope": (["p", "repetitive"], ["device.mode=ideal", "run.duration=20", "run.steady_after=12"],
                           lambda r: r["repetitive"] < r["p"] / 5),
    # In-plane speckle tracking: repetitive learns the breathing in one period. ‖e‖ mixes metres and
    # the ≈ 1 mrad of θ tracking noise that no law removes; the true 3D error shows the rejection
    # (floored by the 0.45 mm of elevation motion nobody commands).
    "us_hifu_motion_compensation": (["p", "repetitive"], [],
                                    lambda r: r["p"] / r["repetitive"] > 1.8 and r["p_mm"] / r["repetitive_mm"] > 4),
}


@pytest.mark.parametrize("name", sorted(TRACKING))
def test_tracking_scenario_claim(name):
    controllers, overrides, claim = TRACKING[name]
    rms = compare_rms(name, controllers, *overrides)
    assert claim(rms), rms
