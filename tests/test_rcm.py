"""The RCM laparoscope holder: kinematics against finite differences, the trocar held over shipped runs,
joint limits, and the 4-DOF start's reachability."""
import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from fdcheck import relative_error
from medvs import cli, registry
from medvs.errors import ConfigError, StopRun
from medvs.geometry import T_from_pose, inverse, log_transform
from medvs.robot.base import Unreachable
from medvs.robot.rcm import RcmHolder, cone_angle, rcm_jacobian, rcm_joints, rcm_pose
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run
from shipped import shipped

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: The trocar of laparoscope_rcm: 150 mm above the liver's dome, entering straight down.
TROCAR = T_from_pose([0.0, 0.0, 0.15], [math.pi, 0.0, 0.0])
#: Random configurations within a 60° cone, insertions 1–30 cm, any roll.
CONFIGS = [np.array([t, p, d, r]) for t, p, d, r in np.random.default_rng(15).uniform(
    [-0.7, -0.7, 0.01, -math.pi], [0.7, 0.7, 0.3, math.pi], size=(12, 4))]


def _params(**kw):
    kw.setdefault("trocar", {"t": [0.0, 0.0, 0.15], "thetau": [math.pi, 0.0, 0.0]})
    return RcmHolder.Params(**kw)


def _robot(q, dt=0.04, **kw):
    p = _params(q0=dict(zip(("tilt", "pan", "insertion", "roll"), q)), **kw)
    return RcmHolder(p, RcmHolder.pose_of(p, q), dt)


def _build(name, *overrides):
    path = SCENARIOS / f"{name}.yaml"
    return build(load_scenario(path, list(overrides)), path.parent, str(path))


def _distance_to_shaft(wTe, centre):
    """Distance (m) from ``centre`` to the line through each pose's origin along its z axis, shape (n,)."""
    p, z = wTe[:, :3, 3], wTe[:, :3, 2]
    return np.linalg.norm(np.cross(centre - p, z), axis=1)


# -- kinematics ---------------------------------------------------------------------------

def _fd_jacobian(q, h=1e-6):
    """Central differences of the tip pose (log map of the relative pose): a tip-frame twist per joint."""
    T = rcm_pose(q)
    cols = []
    for k in range(4):
        dq = np.zeros(4)
        dq[k] = h
        cols.append((log_transform(inverse(T) @ rcm_pose(q + dq)) - log_transform(inverse(T) @ rcm_pose(q - dq)))
                    / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("q", CONFIGS)
def test_jacobian_matches_finite_differences_of_the_kinematics(q):
    # Central differences err by O(h²) ≈ 1e-12 here; a wrong sign or a swapped axis errs by O(1).
    assert relative_error(rcm_jacobian(q), _fd_jacobian(q)) < 1e-6


@pytest.mark.parametrize("q", CONFIGS)
def test_every_configuration_keeps_the_shaft_through_the_trocar(q):
    T = rcm_pose(q)
    np.testing.assert_allclose(T[:3, 3], q[2] * T[:3, 2], atol=1e-15)   # the tip on the axis, at the insertion
    assert abs(cone_angle(q) - math.acos(T[2, 2])) < 1e-12                # the cone: the angle of the axis from z


@pytest.mark.parametrize("q", CONFIGS)
def test_joints_of_a_pose_invert_the_kinematics(q):
    found, distance, nearest = rcm_joints(rcm_pose(q))
    np.testing.assert_allclose(found, q, atol=1e-12)
    assert distance < 1e-15 and np.allclose(nearest, rcm_pose(q), atol=1e-15)


def test_the_nearest_reachable_pose_keeps_the_tip_and_turns_the_shaft_least():
    q = np.array([0.3, -0.2, 0.08, 0.5])
    wanted = rcm_pose(q) @ T_from_pose([0.004, -0.003, 0.0], [0.0, 0.0, 0.0])  # 5 mm across the shaft
    found, distance, nearest = rcm_joints(wanted)
    assert abs(distance - 0.005) < 1e-12
    np.testing.assert_allclose(nearest[:3, 3], wanted[:3, 3], atol=1e-15)
    assert rcm_joints(nearest)[1] < 1e-15
    # The least turn that puts a point 5 mm across at 80 mm on the axis: atan(5/80), about the shaft's normal.
    turn = math.acos(np.clip(nearest[:3, 2] @ wanted[:3, 2], -1, 1))
    assert abs(turn - math.atan2(0.005, math.hypot(0.08, 0.0))) < 1e-9
    assert abs(nearest[:3, 0] @ wanted[:3, 2]) < 1.0 and abs(found[3] - q[3]) < 0.1   # roll nearly kept


def test_a_small_step_moves_the_tip_by_the_jacobian():
    """What the controller believes (eJe q̇ dt) is what the integrated joints do, to first order."""
    dt = 1e-5
    r = _robot([0.3, -0.2, 0.08, 0.5], dt)
    J, T0 = r.jacobian(), r.wTe
    u = np.array([0.4, -0.7, 0.02, 1.1])
    r.command(u)
    r.advance(dt)
    # Joint-space integration differs from exp(eJe u dt) at second order, ‖u dt‖² ≈ 2e-10 (a sign: 1e-5).
    np.testing.assert_allclose(log_transform(inverse(T0) @ r.wTe), J @ u * dt, rtol=0,
                               atol=(np.linalg.norm(u) * dt) ** 2)
    np.testing.assert_allclose(r.q, [0.3, -0.2, 0.08, 0.5] + u * dt, atol=1e-15)


def test_a_tilt_about_the_trocar_x_axis_turns_the_shaft_the_right_way():
    """Signs from the geometry alone: a positive tilt about the trocar's +x sends the tip towards its −y."""
    r = _robot([0.0, 0.0, 0.1, 0.0])
    r.command(np.array([0.1, 0.0, 0.0, 0.0]))
    r.advance(1.0)
    tTe = inverse(r.wTt) @ r.wTe
    np.testing.assert_allclose(tTe[:3, 3], [0.0, -0.1 * math.sin(0.1), 0.1 * math.cos(0.1)], atol=1e-15)


def test_registered_with_its_params_and_joints():
    entry = registry.get("robot", "rcm")
    assert entry.cls is RcmHolder and entry.params(trocar={}).type == "rcm"
    j = _robot([0.1, 0.2, 0.05, -0.3], max_cone=0.5, insertion_min=0.02, insertion_max=0.2, max_roll=2.0).joints()
    np.testing.assert_allclose(j.q, [0.1, 0.2, 0.05, -0.3])
    np.testing.assert_allclose(j.q_min, [-0.5, -0.5, 0.02, -2.0])
    np.testing.assert_allclose(j.q_max, [0.5, 0.5, 0.2, 2.0])


def test_velocity_saturation_keeps_the_direction():
    r = _robot([0.0, 0.0, 0.1, 0.0], max_joint_velocity=0.5, max_insertion_velocity=0.01)
    r.command(np.array([1.0, -0.5, 0.01, 0.25]))  # rotations twice too fast
    np.testing.assert_allclose(r.u_cmd, [0.5, -0.25, 0.005, 0.125])
    r.command(np.array([0.1, 0.0, 0.04, 0.0]))   # insertion four times too fast
    np.testing.assert_allclose(r.u_cmd, [0.025, 0.0, 0.01, 0.0])


# -- joint limits ---------------------------------------------------------------------------

@pytest.mark.parametrize("u, limit", [([0.0, 0.0, 0.05, 0.0], "insertion"), ([0.0, 0.0, -0.05, 0.0], "insertion"),
                                      ([0.4, 0.4, 0.0, 0.0], "max_cone"), ([0.0, 0.0, 0.0, 2.0], "roll")])
def test_a_step_out_of_the_limits_ends_the_run_and_keeps_the_joints(u, limit):
    r = _robot([0.0, 0.0, 0.1, 0.0], insertion_min=0.06, insertion_max=0.14, max_cone=0.5, max_roll=1.0)
    r.command(np.array(u))
    q_inside = None
    with pytest.raises(StopRun, match=limit) as exc:
        for _ in range(100):
            q_inside = r.q.copy()
            r.advance(0.1)
    assert exc.value.status == "joint_limit"
    np.testing.assert_array_equal(r.q, q_inside)
    assert r.params.outside(r.q) is None


def test_start_joints_outside_the_limits_are_refused_by_field():
    with pytest.raises(ValidationError, match=r"q0 within the joint limits \(found the shaft 40.00° .* max_cone 30"):
        _params(q0={"tilt": math.radians(40), "insertion": 0.1}, max_cone=math.radians(30))
    with pytest.raises(ValidationError, match="insertion_min"):
        _params(insertion_min=0.2, insertion_max=0.1)


def test_a_shipped_run_stopped_by_its_insertion_range_says_so():
    m = shipped("laparoscope_rcm", "robot.insertion_max_mm=60").metrics
    assert m["status"] == "joint_limit" and "insertion" in m["status_detail"] and "[20, 60] mm" in m["status_detail"]
    assert 55.0 < m["robot_info"]["insertion_mm"] <= 60.0  # where the desired view (70 mm) was out of reach


# -- the start of a 4-DOF robot -------------------------------------------------------------

_OFF_AXIS = "start.cMo={t_mm: [5, 0, 80], rpy_deg: [180, 0, 0]}"  # the desired view moved 5 mm sideways


def test_an_unreachable_start_names_start_cMo_and_offers_the_nearest_reachable_pose():
    with pytest.raises(ConfigError) as exc:
        _build("laparoscope_rcm", "robot.q0=null", _OFF_AXIS)
    e = exc.value
    assert e.path == "start.cMo" and "through the trocar" in e.expected and "5 mm from the trocar" in e.found
    assert "four joints reach only such poses" in e.expected
    hint = e.hint.split("reaches: ", 1)[1]
    sim = _build("laparoscope_rcm", "robot.q0=null", f"start.cMo={hint}")  # the offered pose is reachable
    assert rcm_joints(inverse(TROCAR) @ sim.robot.wTe)[1] < 1e-6


def test_start_joints_and_a_start_pose_that_disagree_are_refused(capsys):
    with pytest.raises(ConfigError, match="the pose its q0 gives") as exc:
        _build("laparoscope_rcm", "robot.q0.roll_deg=41")
    assert exc.value.path == "start.cMo" and "1° from it" in exc.value.found
    code = cli.main(["validate", str(SCENARIOS / "laparoscope_rcm.yaml"), "--set", _OFF_AXIS, "--set", "robot.q0=null"])
    err = capsys.readouterr().err
    assert code == 2 and "start.cMo" in err and "Traceback" not in err


def test_the_start_joints_are_the_start_pose_and_the_desired_pose_is_reachable():
    """So that IBVS with 8 rows on 4 joints can bring e to 0: the desired view is one the robot reaches."""
    for name in ("laparoscope_rcm", "laparoscope_rcm_instrument"):
        sim = _build(name)
        robot, lay = sim.robot, sim.layout
        q0 = lay.robots[lay.robot].q0.vector()
        np.testing.assert_allclose(robot.q, q0, atol=1e-15)
        wTe_star = sim.world.effector_for(lay.reference, sim.scenario.desired.cMo.T())
        q_star, distance, _ = rcm_joints(inverse(robot.wTt) @ wTe_star)
        assert distance < 1e-6, name
        # The start needs all four joints: each differs from the desired one by over 4° (20 mm).
        assert np.all(np.abs(q0 - q_star) * [1, 1, 200, 1] > math.radians(4)), (name, q0, q_star)


# -- shipped runs ---------------------------------------------------------------------------

def test_the_laparoscope_pivots_about_its_trocar_over_the_whole_run():
    """From the logged camera poses (eMc = I: the camera is the shaft tip): within 0.1 mm of the trocar."""
    r = shipped("laparoscope_rcm")
    d = np.genfromtxt(r.folder / "timeseries.csv", delimiter=",", names=True)
    wTc = np.array([T_from_pose([x, y, z], [a, b, c]) for x, y, z, a, b, c in
                    zip(*(d[f"device_{k}"] for k in ("x", "y", "z", "tux", "tuy", "tuz")))])
    assert len(wTc) == r.metrics["iterations"] > 100
    assert _distance_to_shaft(wTc, TROCAR[:3, 3]).max() < 1e-4
    # Not a run that stood still: the shaft turned by ≥ 10° and slid by ≥ 20 mm through the trocar.
    z0, z1 = wTc[0, :3, 2], wTc[-1, :3, 2]
    assert math.degrees(math.acos(z0 @ z1)) > 10.0
    depth = np.linalg.norm(wTc[:, :3, 3] - TROCAR[:3, 3], axis=1)
    assert np.ptp(depth) > 0.02


def test_the_instrument_pivots_about_its_own_trocar_over_the_whole_run():
    """Eye-to-hand: the RCM robot's logged effector poses, while the laparoscope stays still."""
    sim = _build("laparoscope_rcm_instrument")
    log = run(sim)
    assert log.status == "converged"
    j = log.robots.index("rcm")
    wTe = log.robots_wTe[:log.n, j]
    assert _distance_to_shaft(wTe, sim.robot.wTt[:3, 3]).max() < 1e-4
    assert math.degrees(math.acos(wTe[0, :3, 2] @ wTe[-1, :3, 2])) > 5.0
    assert np.ptp(log.wTc[:log.n, :3, 3], axis=0).max() == 0.0


def test_an_unreachable_robot_start_of_a_robot_not_commanded_names_its_start():
    with pytest.raises(ConfigError) as exc:
        _build("laparoscope_rcm_instrument", "controller.robot=holder",
               "robots.rcm.start={t_mm: [0, 0, 50]}", "robots.rcm.q0=null")
    assert exc.value.path == "robots.rcm.start" and "through the trocar" in exc.value.expected


def test_unreachable_carries_what_the_build_reports():
    e = Unreachable("x", "y", np.eye(4))
    assert str(e) == "expected x, found y" and e.nearest.shape == (4, 4)


def test_the_shaft_point_at_the_trocar_does_not_move_sideways():
    """The RCM constraint on eJe itself: the shaft's material point at the trocar, p = (0, 0, −d) in the tip
    frame, moves at v + ω × p, and only along the shaft (the insertion), whatever the joint velocities.
    A sign error in a tilt or pan column moves it sideways by 2 d per rad/s."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = [rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(0.03, 0.2), rng.uniform(-3, 3)]
        J = rcm_jacobian(q)
        p = np.array([0.0, 0.0, -q[2]])
        v_trocar = J[:3] + np.cross(J[3:].T, p).T    # one column per joint
        np.testing.assert_allclose(v_trocar, [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]], atol=1e-15)
