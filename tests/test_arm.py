"""The pybullet arm: its Jacobians against its own forward kinematics, its start, its loops and its statuses.

Precision: pybullet returns link poses in float32 (its quaternions are), so a
pose it gives is exact to ε ≈ 1e-7 (m, rad). A central difference of step h
is then exact to ε/h plus its truncation, h² |J''|/6 ≤ h² (links under 1.3 m):
h = 1e-3 gives 1e-4 + 1e-6, and the tolerance 1e-3 keeps a factor 10. A
swapped linear/angular block, or a Jacobian left in the base frame, is off by
0.1 to 1 (the entries of eJe, whose angular part has unit columns).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from medvs.errors import ConfigError
from medvs.geometry import T_from_pose, inverse, log_transform, twist_transform
from medvs.robot.arm import Arm, ArmParams
from medvs.scenario.load import validate_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

H = 1e-3
FD_TOLERANCE = 1e-3
NDOF = {"kuka_iiwa": 7, "medvs_arm6": 6}


def arm(urdf="medvs_arm6", **kw):
    return Arm(ArmParams(urdf=urdf, **kw), None, 0.04)


def fd_eJe(a, q):
    """Central differences of the effector pose through the log map: column i is log(e(q)⁻¹ e(q ± h eᵢ)) / 2h."""
    a.reset(q)
    T0 = a.bTe.copy()
    cols = []
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = H
        a.reset(q + dq)
        Tp = a.bTe.copy()
        a.reset(q - dq)
        cols.append((log_transform(inverse(T0) @ Tp) - log_transform(inverse(T0) @ a.bTe)) / (2 * H))
    a.reset(q)
    return np.column_stack(cols)


@pytest.mark.parametrize("urdf", sorted(NDOF))
def test_eJe_and_fJe_match_finite_differences_of_pybullets_forward_kinematics(urdf):
    a = arm(urdf, gravity=False)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(0.8 * a.q_min, 0.8 * a.q_max)
        Jfd = fd_eJe(a, q)
        eJe = a.jacobian()
        assert np.abs(eJe - Jfd).max() < FD_TOLERANCE
        # fJe is the same twist in the base frame: fJe = blockdiag(bRe, bRe) eJe.
        R = a.bTe[:3, :3]
        assert np.abs(a.fJe() - np.vstack([R @ Jfd[:3], R @ Jfd[3:]])).max() < FD_TOLERANCE
        # What the checks would catch: the blocks swapped, or fJe taken for eJe.
        assert np.abs(np.vstack([eJe[3:], eJe[:3]]) - Jfd).max() > 100 * FD_TOLERANCE
        assert np.abs(a.fJe() - Jfd).max() > 100 * FD_TOLERANCE


def test_the_effectors_centre_of_mass_is_off_its_origin_on_both_arms():
    """The Jacobian test means something only if the COM offset (pybullet's localPosition trap) is there."""
    for urdf in NDOF:
        a = arm(urdf)
        offset = a._p.getLinkState(a._body, a._link, physicsClientId=a._cid)[2]
        assert np.linalg.norm(offset) > 4e-3


def test_ik_start_meets_the_asked_pose_and_the_base_pose_is_honoured():
    base = T_from_pose([0.2, -0.1, 0.05], [0.0, 0.0, 0.6])
    seed = [0.1, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0]
    rest = Arm(ArmParams(base={"t": base[:3, 3].tolist(), "thetau": [0.0, 0.0, 0.6]}, q0=seed), None, 0.04)
    wTe = rest.wTe @ T_from_pose([0.04, -0.03, 0.05], [0.1, -0.2, 0.15])
    a = Arm(ArmParams(base={"t": base[:3, 3].tolist(), "thetau": [0.0, 0.0, 0.6]}, q0=seed), wTe, 0.04)
    assert np.linalg.norm(log_transform(inverse(a.wTe) @ wTe)) < 1e-6      # 1 µm, 1 µrad
    assert np.allclose(a.wTe, base @ a.bTe, atol=1e-12)
    assert np.all(a.q > a.q_min) and np.all(a.q < a.q_max)


def test_unreachable_start_is_a_config_error_naming_start_cmo():
    scn = dict(SCENARIO, start={"cMo": {"t_mm": [0, 0, 3000], "rpy_deg": [180, 0, 0]}})
    with pytest.raises(ConfigError) as exc:
        build(validate_scenario(scn, "<arm>"), file="arm.yaml")
    assert exc.value.path == "start.cMo" and "reaches" in exc.value.expected


def test_arm_config_errors_name_the_robots_field(tmp_path):
    for change, field in [({"urdf": "missing.urdf"}, "robots.arm.urdf"), ({"effector": "nope"}, "robots.arm.effector"),
                          ({"q0_deg": [0, 1]}, "robots.arm.q0"), ({"physics_hz": 1010}, "robots.arm.physics_hz")]:
        scn = dict(SCENARIO, robots={"arm": dict(SCENARIO["robots"]["arm"], **change)})
        with pytest.raises(ConfigError) as exc:
            build(validate_scenario(scn, "<arm>"), tmp_path, "arm.yaml")
        assert exc.value.path == field, (change, str(exc.value))


def test_a_users_urdf_is_found_beside_the_scenario(tmp_path):
    from medvs.robot.arm import urdf_path

    (tmp_path / "my_arm.urdf").write_text(urdf_path("medvs_arm6").read_text())
    scn = dict(SCENARIO, robots={"arm": dict(SCENARIO["robots"]["arm"], urdf="my_arm.urdf")})
    assert build(validate_scenario(scn, "<arm>"), tmp_path, "arm.yaml").robot.ndof == 6


def test_the_device_follows_the_measured_link_pose():
    scn = dict(SCENARIO, run={"duration": 0.4, "stop_error": 0.0})
    sim = build(validate_scenario(scn, "<arm>"))
    log = run(sim)
    eTc = T_from_pose([0.0, 0.0, 0.05], [0.0, 0.0, 0.3])   # SCENARIO's mount
    a = sim.robot
    # The last logged tick: its device pose is the link's pose then; the arm has moved since.
    assert np.allclose(log.wTc[-1], log.robots_wTe[-1, 0] @ eTc, atol=1e-12)
    assert np.allclose(sim.world.device_pose("cam"), a.wTb @ a.bTe @ eTc, atol=1e-12)
    a.reset(log.q[-1])
    assert np.allclose(a.wTe, log.robots_wTe[-1, 0], atol=1e-12)


def test_joint_loop_tracks_the_commanded_velocity_within_the_torque_limits_lag():
    """At rest then commanded 0.5 rad/s on every joint: the mean velocity over a 40 ms period is the command
    to 1 % once the 1 kHz loop has caught up (the iiwa's 300 N·m reach it in one period), and a joint whose
    effort is too small lags by at most what its torque allows."""
    a = Arm(ArmParams(q0=[0.1, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0]), None, 0.04)
    u = np.full(7, 0.5)
    a.command(u)
    for _ in range(3):
        a.advance(0.04)
    assert np.allclose(a.u_real, u, rtol=1e-2)
    # The lag of a torque-starved joint: 1 N·m on the iiwa's shoulder cannot hold the arm against gravity.
    weak = Arm(ArmParams(q0=[0.1, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0]), None, 0.04)
    weak._forces[1] = 1.0
    weak.command(np.zeros(7))
    weak.advance(0.04)
    assert abs(weak.u_real[1]) > 0.1          # it falls
    assert np.allclose(np.delete(weak.u_real, 1), 0.0, atol=0.05)


def test_command_is_scaled_to_the_urdf_velocity_limits():
    a = arm()
    a.command(np.array([4.0, 0.0, 0.0, 0.0, 0.0, 0.0]))   # joint1: 2 rad/s at most
    assert np.allclose(a.u_cmd, [2.0, 0, 0, 0, 0, 0])


def test_a_stretched_out_arm_ends_the_run_singular():
    """medvs_arm6 straight up (q = 0): the pan and flange axes on one line, the elbow stretched."""
    a = arm(q0=[0.0] * 6)
    assert np.linalg.matrix_rank(a.jacobian(), tol=1e-6) < 6
    cTo = inverse(a.wTe @ EMC) @ WTO
    t, tu = cTo[:3, 3], _thetau(cTo)
    scn = dict(SCENARIO, robots={"arm": dict(SCENARIO["robots"]["arm"], q0_deg=[0.0] * 6, base={"t": [0, 0, 0]})},
               phantom={"name": "planar_4dots", "pose": {"t": WTO[:3, 3].tolist(), "thetau": _thetau(WTO).tolist()}},
               start={"cMo": {"t": t.tolist(), "thetau": tu.tolist()}})
    log = run(build(validate_scenario(scn, "<arm>")))
    assert log.status == "singular" and log.n == 1, log.status_detail


def test_a_joint_reaching_its_limit_ends_the_run_joint_limit():
    from medvs.errors import StopRun

    a = arm(q0=[math.radians(165), 0.3, 0.6, 0.3, 0.2, 0.0])   # the pan 5° off its 170° limit
    a.command(np.r_[1.0, np.zeros(5)])
    with pytest.raises(StopRun) as exc:
        for _ in range(10):
            a.advance(0.04)
    assert exc.value.status == "joint_limit" and "joint1" in exc.value.detail
    # Stopped on the first period that entered the 1° margin: 40 ms at 1 rad/s is 2.3°.
    assert math.radians(169) <= a.q[0] < math.radians(169) + 0.04 + 1e-3
    assert a.info()["closest_limit_joint"] == "joint1" and a.info()["closest_limit_deg"] < 1.0


def test_eye_to_hand_arm_converges():
    """The arm carries the target; a camera fixed above it servoes it (W = −cVe eJe)."""
    scn = {
        "name": "arm_eye_to_hand", "seed": 0,
        "robots": {"arm": {"type": "arm", "urdf": "medvs_arm6", "q0_deg": [0, 30, 60, -90, 0, 0]},
                   "holder": {"type": "ideal", "start": {"t_mm": [475, 0, 1080], "thetau_deg": [180, 0, 0]}}},
        "devices": {"cam": {"type": "endoscope", "mode": "ideal", "rate_hz": 25, "on": "holder"}},
        "phantom": {"name": "planar_4dots", "on": "arm", "pose": {"t_mm": [0, 0, 20]}},
        "features": [{"type": "point", "device": "cam", "markers": ["P1", "P2", "P3", "P4"]}],
        "controller": {"type": "p", "robot": "arm", "lambda": 1.0},
        "start": {"cMo": {"t_mm": [20, -15, 330], "rpy_deg": [172, 6, 15]}},
        "desired": {"cMo": {"t_mm": [0, 0, 300], "rpy_deg": [180, 0, 0]}},
        "run": {"duration": 15, "stop_error": 1e-5},
    }
    sim = build(validate_scenario(scn, "<arm>"))
    W = sim.world.W_hat("cam")
    cTe = inverse(sim.world.device_pose("cam")) @ sim.robot.wTe
    assert np.allclose(W, -twist_transform(cTe) @ sim.robot.jacobian())
    log = run(sim)
    assert log.status == "converged", log.status_detail
    assert np.allclose(log.wTc[0], log.wTc[-1])      # the camera did not move


def test_joint_limit_avoidance_is_refused_without_joints():
    scn = validate_scenario({
        "name": "x", "phantom": "planar_4dots", "device": {"type": "endoscope", "mode": "ideal"},
        "features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}],
        "controller": {"type": "p", "secondary": {"type": "joint_limits"}},
        "start": {"cMo": {"t_mm": [0, 0, 350], "rpy_deg": [180, 0, 0]}},
        "desired": {"cMo": {"t_mm": [0, 0, 300], "rpy_deg": [180, 0, 0]}}}, "<x>")
    with pytest.raises(ConfigError) as exc:
        build(scn, file="x.yaml")
    assert exc.value.path == "controller.secondary.type"


def test_projected_avoidance_leaves_e_dot_alone_and_pushes_the_joint_off_its_limit():
    from medvs.controller.joint_limits import joint_limit_avoidance

    a = Arm(ArmParams(q0=[0.1, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0]), None, 0.04)
    rng = np.random.default_rng(1)
    L = rng.normal(size=(8, 6))                      # a full-rank 8×6 interaction: 6-DOF task, 1-D null space
    J = L @ a.jacobian()
    Jp = np.linalg.pinv(J)
    P = np.eye(7) - Jp @ J
    dq1 = -Jp @ rng.normal(size=8) * 0.01
    for i in range(7):
        span = a.q_max[i] - a.q_min[i]
        q = a.q.copy()
        q[i] = a.q_max[i] - 0.02 * span           # past full activation (ρ (1 − ρ1) = 7 % of the range)
        dq1_i = dq1.copy()
        dq1_i[i] = abs(dq1[i]) + 1e-3               # heading for the limit
        if dq1_i[i] >= P[i, i]:                      # no room in the null space: ViSP leaves the joint alone
            continue
        dq2 = joint_limit_avoidance(q, dq1_i, a.q_min, a.q_max, P)
        assert np.abs(J @ dq2).max() < 1e-12 * max(1.0, np.abs(dq2).max())
        assert dq1_i[i] + dq2[i] == pytest.approx(-0.7 * dq1_i[i], rel=1e-9)   # backs off at λ |q̇1_i|


def _thetau(T):
    from medvs.geometry import thetau_from_rotation

    return thetau_from_rotation(T[:3, :3])


EMC = T_from_pose([0.0, 0.0, 0.05], [0.0, 0.0, 0.3])
WTO = T_from_pose([0.0, 0.0, 1.43], [math.pi, 0.0, 0.0])   # the target above the straight-up arm, facing it
#: medvs_arm6 with a camera 50 mm beyond its flange, servoing the planar target in front of it.
SCENARIO = {
    "name": "arm", "seed": 0, "phantom": "planar_4dots",
    "robots": {"arm": {"type": "arm", "urdf": "medvs_arm6", "base": {"t_mm": [-460, 0, 280]},
                       "q0_deg": [0, 45, 90, 45, 0, 0]}},
    "devices": {"cam": {"type": "endoscope", "mode": "ideal", "rate_hz": 25, "on": "arm",
                        "pose": {"t_mm": [0, 0, 50], "thetau": [0, 0, 0.3]}}},
    "features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}],
    "controller": {"type": "p", "lambda": 0.8},
    "start": {"cMo": {"t_mm": [20, -10, 330], "rpy_deg": [175, 5, 10]}},
    "desired": {"cMo": {"t_mm": [0, 0, 300], "rpy_deg": [180, 0, 0]}},
    "run": {"duration": 8, "stop_error": 1e-5},
}


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_the_avoidance_sigmoid_rises_from_the_threshold_to_full_push_on_both_sides(side):
    """Two joints, Ĵ = [1, 1] (P = [[½, −½], [−½, ½]]), joint 0 moving towards a limit of ±1 at 0.1 rad/s:
    b = 0.1 / ½ = 0.2, so the push on joint 0 is −g λ_l (1 + λ) b P₀₀ = −g 0.17 λ_l. Range 2: the sigmoid runs
    from q_l0 = ±0.8 (λ_l = 1/(1 + e⁶)) through ±0.83 (½) to q_l1 = ±0.86 (1/(1 + e⁻⁶)), full beyond."""
    from medvs.controller.joint_limits import joint_limit_avoidance

    J = np.array([[1.0, 1.0]])
    P = np.eye(2) - np.linalg.pinv(J) @ J
    dq1 = np.array([0.1, 0.1]) * side
    expected = {0.8: 1 / (1 + math.exp(6)), 0.83: 0.5, 0.86: 1 / (1 + math.exp(-6)), 0.9: 1.0, 0.7: 0.0}
    for q0, active in expected.items():
        dq2 = joint_limit_avoidance(np.array([side * q0, 0.0]), dq1, -np.ones(2), np.ones(2), P)
        assert dq2[0] == pytest.approx(-side * 0.17 * active, abs=1e-12), (q0, dq2)
        assert abs(J @ dq2)[0] < 1e-15
