"""ICaRo and paper 003: the annulus, the Bézier replanning, the inner PD loop, Table 1's spread, the scenarios."""
import math

import numpy as np
import pytest

from fdcheck import analytic_interaction, numeric_interaction, relative_error
from medvs.controller.base import TaskState
from medvs.controller.bezier import BezierParams, BezierPlanner
from medvs.controller.trajectory import bezier, bezier_tangent, control_points, trapezoid_speed
from medvs.errors import StopRun
from medvs.feature.camera.annulus import AnnulusFeature
from medvs.geometry import T_from_pose
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.phantom import load_phantom
from medvs.robot.base import Unreachable
from medvs.robot.icaro import GRAVITY, ICaRo, ICaRoParams
from shipped import shipped

#: The exact-colour image: these tests are about geometry (lit images: tests/test_robust_extraction.py).
FLAT = {"model": "flat"}

INTR = {"fx": 600.0, "fy": 600.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480}
FACE_ON = [([0.0, 0.0, 0.3], [np.pi, 0, 0]), ([0.04, -0.03, 0.45], [np.pi, 0, 0]), ([-0.02, 0.05, 0.2], [np.pi, 0, 0])]
TILTED = [([0.03, -0.02, 0.35], [2.8, 0.3, 0.2]), ([-0.04, 0.01, 0.25], [3.0, -0.4, -0.6])]


@pytest.fixture(scope="module")
def camera():
    return Endoscope(EndoscopeParams(intrinsics=INTR, check_occlusion=False), load_phantom("icaro_target"),
                     np.random.default_rng(0))


def annulus(plane):
    return AnnulusFeature(AnnulusFeature.Params(marker="annulus", diameter=0.04, plane=plane),
                          load_phantom("icaro_target"))


@pytest.mark.parametrize("pose", TILTED)
def test_annulus_L_matches_finite_differences_on_a_tilted_circle(camera, pose):
    f = annulus("ideal")
    cTo = T_from_pose(*pose)
    assert relative_error(analytic_interaction(f, camera, cTo), numeric_interaction(f, camera, cTo)) < 1e-5


@pytest.mark.parametrize("pose", FACE_ON)
def test_annulus_L_face_on_is_the_papers_eq10_and_matches_finite_differences(camera, pose):
    """Face-on, the translation block is −(paper's L_e) with z = f D / d; the major axis of a circle has a kink
    under tilt (either axis may become the longer), so only (u, v) are differentiated under rotation."""
    for plane in ("ideal", "diameter"):
        f = annulus(plane)
        cTo = T_from_pose(*pose)
        L, Ln = analytic_interaction(f, camera, cTo), numeric_interaction(f, camera, cTo)
        assert relative_error(L[:, :3], Ln[:, :3]) < 1e-5
        assert relative_error(L[:2, 3:], Ln[:2, 3:]) < 1e-5
        (u, v, d), _ = f.measure(camera.acquire(cTo, 0.0, ideal=True))
        z = 600.0 * 0.04 / d
        assert abs(z - cTo[2, 3]) < 1e-6 * z
        paper = np.array([[600 / z, 0, -(u - 320) / z], [0, 600 / z, -(v - 240) / z], [0, 0, -600 * 0.04 / z ** 2]])
        np.testing.assert_allclose(L[:, :3], -paper, rtol=1e-6, atol=1e-9)


def test_annulus_centre_and_axis_on_a_rendered_image():
    """Image mode: OpenCV's moments of the rendered disc give (u, v, d) within a pixel of the projected circle."""
    ph = load_phantom("icaro_target")
    cam = Endoscope(EndoscopeParams(intrinsics=INTR, mode="image", appearance=FLAT), ph, np.random.default_rng(0))
    cTo = T_from_pose([0.03, -0.02, 0.25], [np.pi, 0, 0])
    s, _ = annulus("diameter").measure(cam.acquire(cTo, 0.0))
    expected = [320 + 600 * 0.03 / 0.25, 240 - 600 * 0.02 / 0.25, 600 * 0.04 / 0.25]
    np.testing.assert_allclose(s, expected, atol=1.0)


def test_bezier_passes_its_ends_tangent_to_the_polyline():
    rng = np.random.default_rng(3)
    for _ in range(5):
        P0, P3, v0, vf = rng.normal(size=(4, 3))
        P = control_points(P0, P3, v0, vf, 3.0)
        np.testing.assert_allclose(bezier(P, 0.0), P0, atol=1e-15)
        np.testing.assert_allclose(bezier(P, 1.0), P3, atol=1e-15)
        t0, t1 = bezier_tangent(P, 0.0), bezier_tangent(P, 1.0)
        np.testing.assert_allclose(t0, 3 * (P[1] - P[0]), atol=1e-14)
        np.testing.assert_allclose(t1, 3 * (P[3] - P[2]), atol=1e-14)
        # P0 → P1 along v̂0, P2 → P3 along v̂f, each ‖P3 − P0‖/3 long
        L = np.linalg.norm(P3 - P0)
        np.testing.assert_allclose(t0, L * v0 / np.linalg.norm(v0), atol=1e-12)
        np.testing.assert_allclose(t1, L * vf / np.linalg.norm(vf), atol=1e-12)
        # and the derivative is the curve's: central differences
        h = 1e-6
        np.testing.assert_allclose((bezier(P, 0.5 + h) - bezier(P, 0.5 - h)) / (2 * h), bezier_tangent(P, 0.5),
                                   atol=1e-7)


def test_trapezoid_reaches_vmax_at_amax_and_stops_at_the_end():
    vmax, amax, dt, length = 0.1, 0.5, 0.001, 0.3
    v, done, speeds = 0.0, 0.0, []
    while True:
        v = trapezoid_speed(v, length - done, vmax, amax, dt)
        if v == 0.0:
            break
        done += v * dt
        speeds.append(v)
    speeds = np.array(speeds)
    assert speeds.max() == pytest.approx(vmax, abs=1e-15)
    assert np.max(np.abs(np.diff(speeds))) <= amax * dt * (1 + 1e-9)
    assert done == pytest.approx(length, abs=1e-12)
    # a trapezoid's duration: L / vmax + vmax / amax, to a few ticks
    assert len(speeds) * dt == pytest.approx(length / vmax + vmax / amax, abs=3 * dt)


def _planner_run(space, target, dt=0.01, every=4, ticks=400, amax=0.5, vmax=0.2):
    """A translating carrier (the plan is where it is) servoed on ct_o = T(t) − q: images every ``every`` ticks."""
    c = BezierPlanner(BezierParams(space=space, vmax=vmax, amax=amax))
    c.reset(dt, 0, 3, 3)
    L = np.hstack([-np.eye(3), np.zeros((3, 3))])
    W = np.vstack([np.eye(3), np.zeros((3, 3))])
    us, replan_ticks = [], []
    for k in range(ticks):
        age = k % every
        if age == 0:  # a new image: where the target is seen from where the carrier is
            e_img = target(k * dt) - c.P
        n = len(c.replans)
        u = c.step(TaskState(k * dt, dt, e_img, L, L, W, age, s=e_img, s_star=np.zeros(3)))
        if len(c.replans) > n:
            replan_ticks.append(k)
        us.append(u.copy())
    return np.array(us), replan_ticks, c


@pytest.mark.parametrize("space", ["cartesian", "image"])
def test_velocity_is_continuous_at_each_replanning_towards_a_moving_target(space):
    def target(t):  # a jump at 0.5 s, then a conveyor
        return np.array([0.1, -0.05, -0.2]) + (t > 0.5) * np.array([0.03, 0.02, 0.0]) + max(0.0, t - 1.0) * \
            np.array([0.0, 0.04, 0.0])

    us, replans, c = _planner_run(space, target)
    dt, amax = 0.01, 0.5
    jumps = np.linalg.norm(np.diff(us, axis=0), axis=1)
    assert jumps.max() <= amax * dt * (1 + 1e-9)
    assert np.linalg.norm(us, axis=1).max() <= 0.2 * (1 + 1e-12)
    # at a replanning the new curve starts along the velocity commanded: the same direction
    for k in replans[1:]:
        a, b = us[k - 1], us[k]
        if np.linalg.norm(a) > 1e-3 and np.linalg.norm(b) > 1e-3:
            cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
            assert cos > 1 - 1e-9, (k, a, b)
    assert len(replans) == 100  # one per image


BIG = {"workspace": {"edge": 2.0}}  # room for the runs below


def _constant_velocity_error(v, seconds=2.0):
    r = ICaRo(ICaRoParams(**BIG), np.eye(4), 0.01)
    r.command(np.array([v, 0.0, 0.0]))
    for _ in range(int(seconds / 0.01)):
        r.advance(0.01)
    return r.x_plan[0] - r.x[0], r


def test_inner_loop_lag_doubles_with_the_speed():
    """At constant planned velocity with velocity feedforward, M ẍ = Kp e + Kd ė − b ẋ settles to e = b v / Kp."""
    e1, r = _constant_velocity_error(0.1)
    e2, _ = _constant_velocity_error(0.2)
    assert e1 == pytest.approx(r.params.viscous_friction * 0.1 / r.kp, rel=1e-6)
    assert e2 / e1 == pytest.approx(2.0, rel=1e-6)


@pytest.mark.parametrize("vmax", [0.1, 0.2])
def test_inner_loop_error_under_a_trapezoid_is_bounded_by_friction_plus_inertia(vmax):
    """Critically damped error dynamics do not overshoot: b vmax/Kp ≤ max |e| ≤ (b vmax + m amax)/Kp."""
    r, amax = ICaRo(ICaRoParams(**BIG), np.eye(4), 0.01), 0.5
    v, done = 0.0, 0.0
    for _ in range(400):
        v = trapezoid_speed(v, 0.3 - done, vmax, amax, 0.01)
        done += v * 0.01
        r.command(np.array([0.0, v, 0.0]))
        r.advance(0.01)
    m = r.metrics(None, None)["plan_error_max_mm"] * 1e-3
    b, mass = r.params.viscous_friction, r.params.mass
    assert b * vmax / r.kp * 0.99 <= m <= (b * vmax + mass * amax) / r.kp


def test_gravity_compensation_leaves_no_sag_at_rest():
    for comp in (True, False):
        r = ICaRo(ICaRoParams(gravity_compensation=comp), np.eye(4), 0.01)
        r.command(np.zeros(3))
        for _ in range(300):
            r.advance(0.01)
        sag = -r.x[2]
        if comp:
            assert abs(sag) < 1e-12
        else:  # the PD alone holds the weight at m g / Kp
            assert sag == pytest.approx(r.params.mass * GRAVITY / r.kp, rel=1e-3)


def test_leaving_the_workspace_cube_ends_the_run():
    r = ICaRo(ICaRoParams(), np.eye(4), 0.01)
    r.command(np.array([0.0, 0.0, 0.5]))
    with pytest.raises(StopRun) as exc:
        for _ in range(200):
            r.advance(0.01)
    assert exc.value.status == "workspace_limit" and "along z" in exc.value.detail
    assert 0.3 < r.x[2] < 0.31  # stopped at the cube's face, 300 mm above its centre


def test_a_start_outside_the_workspace_is_refused_at_the_start_pose(tmp_path, capsys):
    with pytest.raises(Unreachable, match="1000.0 mm outside along x"):  # 1.3 m off a 0.6 m cube's centre
        ICaRo(ICaRoParams(workspace={"center": [1.3, 0.0, 0.0]}), np.eye(4), 0.01)
    from pathlib import Path

    from medvs.cli import main

    path = Path(__file__).resolve().parents[1] / "scenarios" / "icaro_pbvs_vs_ibvs.yaml"
    code = main(["validate", str(path), "--set", "robot.workspace.edge_mm=10"])  # in-process: no import again
    err = capsys.readouterr().err
    assert code == 2 and "start.cMo" in err and "workspace cube" in err, err
    assert "Traceback" not in err


def test_table1_spread_scales_with_depth_as_the_linearised_pnp_says():
    """σ_x, σ_y ∝ z and σ_z ∝ z²; 400 samples a depth give each std to 3.5 % (1/√(2·399)), a ratio to 5 %."""
    from medvs.analysis.pose_spread import table1

    t = table1(n=400)
    zr = t[500]["depth_after"] / t[150]["depth_after"]
    ratio = t[500]["std_mm"] / t[150]["std_mm"]
    np.testing.assert_allclose(ratio, [zr, zr, zr * zr], rtol=0.2)
    for r in t.values():  # the step itself, within 4 standard errors (and the first image's own error)
        assert np.all(np.abs(r["mean_mm"] - 7.0) < 4 * r["std_mm"] * math.sqrt(1 + 1 / 400))


IBVS = ("controller.space=image", "controller.feature=1")


@pytest.mark.parametrize("name", ["icaro_pbvs_vs_ibvs", "icaro_pbvs_vs_ibvs_fast", "icaro_pbvs_vs_ibvs_moving_target"])
def test_ibvs_variant_reaches_the_grasping_pose(name):
    m = shipped(name, *IBVS).metrics
    assert m["status"] == "converged" and m["final_pose_error_mm"] < 0.1


def test_plan_error_grows_with_speed_as_friction_and_inertia_say():
    """Slow and fast share amax: max |e| = (b vmax + c)/Kp with 0 ≤ c ≤ m amax, so fast/slow lies in
    [(0.2 b)/(0.1 b + m amax), 2]: about 2 when friction dominates (the paper's figure 10)."""
    p = ICaRoParams()
    kp = p.mass * (2 * np.pi * p.bandwidth) ** 2
    slow = shipped("icaro_pbvs_vs_ibvs").metrics["plan_error_max_mm"]
    fast = shipped("icaro_pbvs_vs_ibvs_fast").metrics["plan_error_max_mm"]
    b, ma = p.viscous_friction, p.mass * 0.5
    assert 0.2 * b / (0.1 * b + ma) <= fast / slow <= 2.0
    assert 1e-3 * slow <= (0.1 * b + ma) / kp


def _planner_ticks(e, ticks, tolerance=1e-4):
    """Run the Cartesian planner on a fixed translation error ``e`` (m) for ``ticks`` ticks: the commands."""
    c = BezierPlanner(BezierParams(vmax=0.1, amax=0.5, arrive_tolerance=tolerance))
    c.reset(0.01, 0, 3, 3)
    L = np.hstack([-np.eye(3), np.zeros((3, 3))])
    W = np.vstack([np.eye(3), np.zeros((3, 3))])
    return [c.step(TaskState(0.01 * k, 0.01, np.asarray(e, float), L, L, W)) for k in range(ticks)]


def test_the_planner_ends_the_run_converged_only_at_rest_within_its_tolerance():
    with pytest.raises(StopRun) as exc:   # already there: at rest at once, 0 mm away
        _planner_ticks([0.0, 0.0, 0.0], 1)
    assert exc.value.status == "converged" and "0 mm" in exc.value.detail
    # 50 µm away, 0.1 mm allowed, but the plan moves first: no stop while a command is non-zero
    u = _planner_ticks([5e-5, 0.0, 0.0], 1)
    assert np.linalg.norm(u[0]) > 0
    # An image that always says 10 mm: the plan chases it and never comes to rest, even with a
    # tolerance that would cover the distance
    assert all(np.linalg.norm(u) > 0 for u in _planner_ticks([0.01, 0.0, 0.0], 200, tolerance=0.02))


def test_the_inner_loop_s_stability_bound_is_its_integrator_s():
    """Semi-implicit Euler is stable iff ωn² h² + 2 a h < 4: held just below, diverging just above (the
    parameters built unchecked); validation refuses from half that bound."""
    from pydantic import ValidationError

    def growth(mass):
        p = ICaRoParams.model_construct(**{**ICaRoParams().__dict__, "mass": mass})
        r = ICaRo(p, np.eye(4), 0.01)
        r.x = r.x + [1e-3, 0.0, 0.0]                     # 1 mm off the plan, at rest
        try:
            for _ in range(100):
                r.advance(0.01)
        except StopRun:                                  # out of the 0.6 m cube: it diverged
            return math.inf
        return abs(r.x[0]) / 1e-3

    # a = 2ζωn + b/m, ωn h ≈ 0.0377: the bound 4 is met at b/m ≈ 1962 (m ≈ 0.02039 kg for b = 40)
    wn, h, b = 2 * np.pi * 6.0, 1e-3, 40.0
    m_edge = b / ((4 - (wn * h) ** 2) / (2 * h) - 2 * wn)
    assert growth(1.02 * m_edge) < 1.0 < growth(0.98 * m_edge)
    for mass in (0.01, 0.98 * m_edge, 2 * m_edge):       # margin ≥ 2: refused
        with pytest.raises(ValidationError, match="integrates stably"):
            ICaRoParams(mass=mass)
    ICaRoParams(mass=2.2 * m_edge)                       # margin < 2: accepted
