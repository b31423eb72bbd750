"""Every shipped scenario runs, gives its stored metrics, and shows what its header (and docs page) says.

The regression fixtures (tests/fixtures/regression/<name>.json) hold each
shipped scenario's metrics.json with a tolerance per number measured from the
scenario's own sensitivity to a nudge of its poses (tests/regression.py says
how, and writes them): they hold on any CPU's rounding and still catch a change
of the physics, which :func:`test_a_planted_change_of_gain_or_latency_is_caught`
checks. A fixture changed on purpose keeps the reason in its ``history``.
"""
import json

import pytest

from medvs.scenario.load import load_scenario
from regression import FIXTURES, SCENARIOS, differences, planted_changes, run_metrics
from shipped import shipped


def metrics(name, *overrides):
    """The metrics.json of ``medvs run scenarios/<name>.yaml`` (one run per session)."""
    m = shipped(name, *overrides)
    assert m.code == 0 and m.metrics, m.stdout
    return m.metrics


def fixture(name):
    return json.loads((FIXTURES / f"{name}.json").read_text())


@pytest.mark.parametrize("name", sorted(p.stem for p in FIXTURES.glob("*.json")))
def test_shipped_scenario_gives_its_stored_metrics(name):
    diff = differences(metrics(name), fixture(name))
    assert not diff, diff


def test_the_fixture_helpers_examples():
    import doctest

    import regression

    assert doctest.testmod(regression).failed == 0


@pytest.mark.parametrize("name", ["pbvs", "ibvs_4points", "us_lesion_positioning"])
def test_a_planted_change_of_gain_or_latency_is_caught(name):
    """pbvs has the loosest tolerances (solvePnP's stop tick moves with the rounding); the others are typical."""
    changes = planted_changes(name)
    assert set(changes) == {"gain +1 %", "latency +1 tick"}
    for what, overrides in changes.items():
        assert differences(run_metrics(name, overrides), fixture(name)), what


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
    and m["device_path_length_mm"] == 0.0,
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
    # The final error's norm mixes the force (N) and two angles (rad), and the force's dominates: within
    # 0.06 N of F* after 0.1 s since the rib shadows have soft edges and reverberate (issue 19; 0.04 N before).
    "us_force_scanning": lambda m: m["status"] == "completed" and m["final_feature_error"] < 0.06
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
    # 8 rows on 4 RCM joints, a reachable desired view: exact convergence, the joints at the desired ones
    # (0, 0, 70 mm, 0). ‖e‖ < 1e-5 leaves about 1e-5 × the 80 mm depth (1 µm); 0.01 mm and 0.01° are far
    # below every joint's start offset (≥ 5°, 25 mm), and a wrong Jacobian does not converge at all.
    "laparoscope_rcm": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.01
    and m["final_pose_error_deg"] < 0.01 and abs(m["robot_info"]["insertion_mm"] - 70.0) < 0.01
    and m["robot_info"]["cone_deg"] < 0.01,
    # Eye-to-hand on the RCM holder: the laparoscope does not move, the instrument reaches its view.
    "laparoscope_rcm_instrument": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.01
    and m["final_pose_error_deg"] < 0.01 and m["device_path_length_mm"] == 0.0
    and abs(m["robot_info"]["insertion_mm"] - 218.0) < 0.01,
    # Paper 004's switching IBVS at its geometry: every stage in order, stopped by stage 3's 3 px;
    # 3 px leaves the 16 mm part's tilt/translation ambiguity at 123 mm (3° ≈ 6 mm), hence 10 mm.
    "laser_switching_ibvs": lambda m: m["status"] == "converged"
    and [s["stage"] for s in m["controller_info"]["stages"]] == ["1B", "1A", "2", "3"]
    and m["final_pose_error_mm"] < 10.0,
    # All of Table I's bad calibration (20 % intrinsics, laser, hand-eye rotation and translation):
    # it still converges, as the paper reports.
    "laser_switching_ibvs_badcalib": lambda m: m["status"] == "converged"
    and [s["stage"] for s in m["controller_info"]["stages"]] == ["1B", "1A", "2", "3"]
    and m["final_pose_error_mm"] < 10.0,
    # 180° about the optical axis: all corners in view (1A first), converged without backing away.
    "laser_switching_ibvs_180": lambda m: m["status"] == "converged"
    and m["controller_info"]["stages"][0]["stage"] == "1A" and m["max_retreat_mm"] < 1.0,
    # An iiwa's flange roll would run into its −175° limit: the joint-limit avoidance keeps it ≥ 10° off
    # (5 × the 2.3° a 40 ms period at 1 rad/s moves it) and the run converges; without it, joint_limit
    # on that joint before the task is half done.
    "arm_endoscope_ibvs_joint_limits": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.05
    and m["robot_info"]["closest_limit_deg"] > 10.0 and _plain_arm_run_hits_the_limit(),
    # ICaRo, PBVS (the IBVS runs: tests/test_icaro.py). The law ends the run on arrival (the plan at rest, the
    # target within 0.1 mm); no trapezoid over the 328.7 mm straight line is faster than L/vmax + vmax/amax
    # (3.49 s at 0.1 m/s, 2.04 s at 0.2 m/s), and arriving takes at most a few images more. The PD's plan
    # error within the bound of friction plus inertia, b vmax/Kp ≤ max |e| ≤ (b vmax + m amax)/Kp:
    # 0.47–0.82 mm at 0.1 m/s, 0.94–1.29 mm at 0.2 m/s.
    "icaro_pbvs_vs_ibvs": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.1
    and 3.49 <= m["convergence_time_s"] < 4.0
    and 0.47 < m["plan_error_max_mm"] < 0.82 and m["max_linear_velocity_mm_s"] < 100.0 + 1e-6,
    "icaro_pbvs_vs_ibvs_fast": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.1
    and 2.04 <= m["convergence_time_s"] < 2.6
    and 0.94 < m["plan_error_max_mm"] < 1.29 and m["max_linear_velocity_mm_s"] < 200.0 + 1e-6,
    # The target carried 100 mm by the conveyor during the approach: reached as if it had not moved, after
    # the belt stops at 3 s, by a path that bends after it (path ratio 1.23; 1.01–1.03 for the fixed target).
    "icaro_pbvs_vs_ibvs_moving_target": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.1
    and m["convergence_time_s"] > 3.0
    and m["path_ratio"] > 1.1,
    # The depth-adapted Ĵ and memory against the same run without them: 0.0042 vs 0.0072 over 10–20 s
    # (a withdrawal of 10 mm at 10–14 s, the memory replaying the breathing at its old image amplitude).
    "flexible_endoscope_depth_change": lambda m: m["status"] == "completed" and 1.4 * m["tracking_rms_error"]
    < shipped("flexible_endoscope_depth_change", "jacobian.depth=fixed",
              "controller.depth_correction=false").metrics["tracking_rms_error"],
    # Confocal mosaicking (coverage and holes: tests/test_confocal.py): e = s − s*(t) is the tracking error of
    # the spiral; past the PI's transient (a peak |v|/e = 25 µm at 1 s for the 67 µm/s drift) it stays within
    # the dead reckoning's few µm and the feedforward's command held over a tick along the curve (15 µm), and
    # the probe runs at the reference's 1 mm/s plus what the PI adds.
    "confocal_mosaicking": lambda m: m["status"] == "completed" and m["tracking_max_error"] < 25e-6 + 15e-6
    and m["max_linear_velocity_mm_s"] < 1.2,
    # The partition S_OCT / S_cam brings all six DOF to the goal (1 µm, 0.001°); each sensor alone leaves
    # its complement's error (tests/test_oct.py). λ = 1.5: ‖e‖ from 0.08 to 1e-6 takes ln(8e4)/1.5 = 7.5 s.
    "partitioned_camera_oct": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 1e-3
    and m["final_pose_error_deg"] < 1e-3 and 6.5 < m["convergence_time_s"] < 8.0,
    # The lit image of a wet fold, the highlight sliding over the dots: the robust extraction converges
    # (‖e‖ < 2e-3, 0.2 mm and 0.3° from the goal); the naive colour threshold loses a dot at once.
    "endoscope_specular_highlights": lambda m: m["status"] == "converged" and m["final_pose_error_mm"] < 0.2
    and m["final_pose_error_deg"] < 0.3
    and shipped("endoscope_specular_highlights", "device.extraction=naive").metrics["status"] == "target_lost",
}


def _plain_arm_run_hits_the_limit():
    m = shipped("arm_endoscope_ibvs_joint_limits", "controller.secondary=null").metrics
    return m["status"] == "joint_limit" and "lbr_iiwa_joint_7" in m["status_detail"] \
        and m["final_feature_error"] > 0.05 and m["robot_info"]["closest_limit_deg"] < 1.0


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
    from medvs.comparison import compare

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
