"""Flexible-endoscope bending tip (kinematics, limits, dynamics) and the template-matching feature."""
import dataclasses
import math

import numpy as np
import pytest
from pydantic import ValidationError

from fdcheck import numeric_interaction, relative_error
from medvs import registry
from medvs.errors import ConfigError, FeatureLost
from medvs.feature.camera.point import point_interaction
from medvs.feature.camera.template import TemplateFeature
from medvs.geometry import T_from_pose, exp_twist, inverse, log_transform, rotation_from_thetau
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.phantom import load_phantom
from medvs.robot.flexible import FlexibleEndoscope, bending_jacobian, bending_pose

#: The exact-colour image: these tests are about geometry (lit images: tests/test_robust_extraction.py).
FLAT = {"model": "flat"}

ELL = 0.04
TOP = T_from_pose([0, 0, 0.3], [np.pi, 0, 0])
# Joints near 0 and around the switch of the Taylor series (θ = 0.05), up to the limits.
JOINTS = [(0.0, 0.0), (1e-7, -2e-7), (1e-3, 2e-3), (0.03, -0.0399), (0.03, -0.04), (0.3, 0.5),
          (-0.9, 0.2), (1.2, -1.2)]


def Params(**kw):
    return FlexibleEndoscope.Params(**kw)


# -- kinematics -----------------------------------------------------------------------

def _standard_cc(q, ell):
    """Textbook constant curvature (Webster & Jones 2010): bending plane φ, angle θ."""
    theta = math.hypot(*q)
    phi = math.atan2(-q[0], q[1])  # bending direction u × z = (q2, −q1, 0)/θ
    Rz = rotation_from_thetau([0, 0, phi])
    R = Rz @ rotation_from_thetau([0, theta, 0]) @ Rz.T
    p = ell / theta * np.array([(1 - math.cos(theta)) * math.cos(phi),
                                (1 - math.cos(theta)) * math.sin(phi), math.sin(theta)])
    return R, p


@pytest.mark.parametrize("q", [(0.3, 0.5), (-0.9, 0.2), (1.2, -1.2), (0.0, 0.7), (-0.4, 0.0)])
def test_pose_is_the_standard_constant_curvature_arc(q):
    T = bending_pose(q, ELL)
    R, p = _standard_cc(q, ELL)
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-14)
    np.testing.assert_allclose(T[:3, 3], p, atol=1e-15)
    # The tip stays on the circle of radius ℓ/θ through the base, tangent to it.
    theta = math.hypot(*q)
    centre = (ELL / theta) * np.array([q[1], -q[0], 0.0]) / theta
    assert abs(np.linalg.norm(T[:3, 3] - centre) - ELL / theta) < 1e-15
    assert abs((T[:3, 3] - centre) @ T[:3, 2]) < 1e-15


def test_pose_is_smooth_at_zero():
    np.testing.assert_array_equal(bending_pose([0, 0], ELL), T_from_pose([0, 0, ELL], [0, 0, 0]))
    h = 1e-7  # first order: rotation by q about x, tip moved by −ℓ q/2 along y
    for q, xy in (([h, 0], [0, -ELL * h / 2]), ([0, h], [ELL * h / 2, 0])):
        T = bending_pose(q, ELL)
        np.testing.assert_allclose(T[:2, 3], xy, rtol=0, atol=1e-22)
        np.testing.assert_allclose(T[:3, :3], rotation_from_thetau(q + [0]), rtol=0, atol=1e-16)


def _fd_jacobian(q, h=1e-6):
    """Central differences of the tip pose, as a tip-frame twist per unit joint motion."""
    q = np.asarray(q, float)
    T = bending_pose(q, ELL)
    cols = []
    for k in range(2):
        dq = np.zeros(2)
        dq[k] = h
        up = log_transform(inverse(T) @ bending_pose(q + dq, ELL))
        down = log_transform(inverse(T) @ bending_pose(q - dq, ELL))
        cols.append((up - down) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("q", JOINTS)
def test_jacobian_matches_finite_differences(q):
    assert relative_error(bending_jacobian(q, ELL), _fd_jacobian(q)) < 1e-6


def test_jacobian_closed_form_at_zero():
    expected = np.array([[0, ELL / 2], [-ELL / 2, 0], [0, 0], [1, 0], [0, 1], [0, 0]])
    np.testing.assert_allclose(bending_jacobian([0, 0], ELL), expected, atol=1e-17)


def test_registered_with_its_params():
    entry = registry.get("robot", "flexible_endoscope")
    assert entry.cls is FlexibleEndoscope and entry.params().type == "flexible_endoscope"


# -- the robot ------------------------------------------------------------------------

@pytest.mark.parametrize("q0", [(0.0, 0.0), (0.4, -0.7)])
def test_base_placed_so_that_the_tip_starts_at_wTe(q0):
    wTe = T_from_pose([0.1, -0.2, 0.3], [0.4, -2.0, 0.9])
    r = FlexibleEndoscope(Params(q0=list(q0), bending_length=0.05), wTe, 0.04)
    np.testing.assert_allclose(r.wTe, wTe, atol=1e-15)
    np.testing.assert_allclose(r.q, q0)
    assert r.ndof == 2 and r.jacobian().shape == (6, 2)


def test_motion_follows_the_jacobian():
    """A small joint step moves the tip by exp(eJe q̇ dt) (the Jacobian the controller sees)."""
    dt = 1e-5
    r = FlexibleEndoscope(Params(q0=[0.3, -0.2]), np.eye(4), dt)
    J, T0 = r.jacobian(), r.wTe
    u = np.array([0.5, -0.8])
    r.command(u)
    r.advance(dt)
    np.testing.assert_allclose(log_transform(inverse(T0) @ r.wTe), J @ u * dt, rtol=0, atol=1e-12)


def test_joint_limits_clamp_and_stop_the_motion():
    r = FlexibleEndoscope(Params(joint_limit=0.5), np.eye(4), 0.1)
    r.command(np.array([2.0, -1.0]))
    for _ in range(6):  # q1 at the limit after 3 steps, q2 after 5: both still after 6
        r.advance(0.1)
    np.testing.assert_allclose(r.q, [0.5, -0.5])
    np.testing.assert_allclose(r.u_real, [0.0, 0.0])
    with pytest.raises(ValidationError, match="joint_limit"):
        Params(q0=[0.6, 0.0], joint_limit=0.5)


def test_velocity_saturation_keeps_the_direction():
    r = FlexibleEndoscope(Params(max_joint_velocity=0.2), np.eye(4), 0.1)
    r.command(np.array([0.4, -0.1]))
    np.testing.assert_allclose(r.u_cmd, [0.2, -0.05])
    r.command(np.array([0.1, 0.05]))
    np.testing.assert_allclose(r.u_cmd, [0.1, 0.05])
    with pytest.raises(ValueError, match="2 joint velocities"):
        r.command(np.zeros(6))


def test_dynamics_and_actuation_error_pass_through():
    dyn = {"type": "first_order", "time_constant": 0.1}
    r = FlexibleEndoscope(Params(dynamics=dyn, joint_error_scale=0.25), np.eye(4), 0.1)
    r.command(np.array([1.0, -2.0]))
    r.advance(0.1)
    gain = 1.25 * (1 - math.exp(-1))  # one time constant of the lag, times the error
    np.testing.assert_allclose(r.u_real, gain * np.array([1.0, -2.0]), rtol=1e-9)
    np.testing.assert_allclose(r.q, 0.1 * r.u_real)


# -- the template feature ---------------------------------------------------------------

@pytest.fixture(scope="module")
def planar():
    return load_phantom("planar_4dots")


def _image_cam(ph):
    return Endoscope(EndoscopeParams(mode="image", appearance=FLAT), ph, np.random.default_rng(0))


def _template(ph, marker="Q", **kw):
    return TemplateFeature(TemplateFeature.Params(marker=marker, **kw), ph)


def _moved(xi, cTo):
    """The phantom seen after the camera moved by the twist ``xi`` (held 1 s) in its own frame."""
    return inverse(exp_twist(xi)) @ cTo


def test_unknown_marker_is_a_config_error(planar):
    with pytest.raises(ConfigError, match="marker"):
        _template(planar, "P1")


MOTIONS = [
    [0.004, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, -0.006, 0.01, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.02, -0.015, 0.0],
    [0.003, 0.002, -0.01, -0.01, 0.01, 0.02],
    [-0.01, 0.008, 0.0, 0.0, 0.01, -0.01],
]


def test_tracks_the_ideal_centroid_under_small_motions(planar):
    cam, f = _image_cam(planar), _template(planar)
    s0, _ = f.measure(cam.acquire(TOP, 0.0))
    # Half a pixel, here and below: the rasterised patch's centroid (the grab frame's reference
    # point) and the integer correlation peak refined by a ±½ px parabola are quantised to it.
    np.testing.assert_allclose(s0 * 300, f.measure(cam.acquire(TOP, 0.0, ideal=True))[0] * 300, atol=0.5)
    for k, xi in enumerate(MOTIONS):  # a trajectory: each frame is searched around the last one
        cTo = _moved(xi, TOP)
        s, _ = f.measure(cam.acquire(cTo, 0.1 * (k + 1)))
        s_ideal, _ = f.measure(cam.acquire(cTo, 0.0, ideal=True))
        assert np.abs(s - s_ideal).max() * 300 < 0.5, k
        assert np.abs(s - s0).max() * 300 > 2.0  # it did move


def test_stomach_wall_lesion_is_tracked_at_endoscope_distance():
    ph = load_phantom("stomach_wall")
    cam, f = _image_cam(ph), _template(ph, "lesion")
    view = T_from_pose([0.002, -0.003, 0.045], [np.pi, 0, 0])
    f.measure(cam.acquire(view, 0.0))
    for xi in ([0.002, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.01, 0.02, 0.0]):
        cTo = _moved(xi, view)
        s, _ = f.measure(cam.acquire(cTo, 0.1))
        assert np.abs(s - f.measure(cam.acquire(cTo, 0.0, ideal=True))[0]).max() * 300 < 0.5


POSES = [TOP, T_from_pose([0.02, -0.01, 0.28], [0.9 * np.pi, 0.2, 0.3])]


@pytest.mark.parametrize("cTo", POSES, ids=["parallel", "tilted"])
def test_ideal_interaction_matches_finite_differences(planar, cTo):
    cam = Endoscope(EndoscopeParams(), planar, np.random.default_rng(0))
    f = _template(planar)
    _, data = f.measure(cam.acquire(cTo, 0.0, ideal=True))
    assert relative_error(f.interaction(data), numeric_interaction(f, cam, cTo)) < 1e-6


@pytest.mark.parametrize("cTo", POSES, ids=["parallel", "tilted"])
def test_image_interaction_is_the_point_one_at_the_plane_depth(planar, cTo):
    cam, f = _image_cam(planar), _template(planar)
    s, data = f.measure(cam.acquire(cTo, 0.0))
    # Depth by intersecting the ray of s with the pad plane z = 0, in the phantom frame.
    R, t = cTo[:3, :3], cTo[:3, 3]
    eye, ray = -R.T @ t, R.T @ np.array([s[0], s[1], 1.0])
    Z = -eye[2] / ray[2]
    np.testing.assert_allclose(f.interaction(data), point_interaction(s[:1], s[1:], np.array([Z])),
                               rtol=1e-12)
    if cTo is TOP:
        assert abs(Z - 0.3) < 1e-12


def test_a_jump_beyond_the_search_radius_is_lost(planar):
    cam, f = _image_cam(planar), _template(planar, search_radius=10)
    f.measure(cam.acquire(TOP, 0.0))
    f.measure(cam.acquire(_moved([0.008, 0, 0, 0, 0, 0], TOP), 0.1))  # 8 px: within reach
    with pytest.raises(FeatureLost, match="patch Q"):
        f.measure(cam.acquire(_moved([0.008 + 0.015, 0, 0, 0, 0, 0], TOP), 0.2))  # 15 px more


def test_occluded_patch_is_lost(planar):
    cam, f = _image_cam(planar), _template(planar)
    frame = cam.acquire(TOP, 0.0)
    f.measure(frame)
    image = frame.image.copy()
    image[95:150, 120:200] = (110, 110, 115)  # an instrument over the patch
    with pytest.raises(FeatureLost, match="correlation"):
        f.measure(dataclasses.replace(frame, image=image))


def test_patch_leaving_the_image_is_lost(planar):
    cam, f = _image_cam(planar), _template(planar)
    f.measure(cam.acquire(TOP, 0.0))
    with pytest.raises(FeatureLost):
        for k in range(1, 20):  # 12 px a frame to the right: out of the image after ~10 frames
            f.measure(cam.acquire(_moved([-0.012 * k, 0, 0, 0, 0, 0], TOP), 0.1 * k))
    assert k > 5  # tracked while it was inside


def test_not_visible_when_grabbing_is_lost(planar):
    cam, f = _image_cam(planar), _template(planar)
    with pytest.raises(FeatureLost, match="grabbed"):
        f.measure(cam.acquire(T_from_pose([0.2, 0, 0.3], [np.pi, 0, 0]), 0.0))


def _joint_space_servo(ph, mode, ticks=25):
    """Ott et al.'s loop q̇ = −λ (L eJe)⁻¹ e with λ dt = 0.5; the measured errors (px) and the last camera pose."""
    cam = Endoscope(EndoscopeParams(mode=mode, appearance=FLAT), ph, np.random.default_rng(0))
    f = _template(ph, "lesion")
    robot = FlexibleEndoscope(Params(), T_from_pose([0.006, -0.004, 0.045], [np.pi, 0, 0]), 0.04)
    errors = []
    for k in range(ticks):
        s, data = f.measure(cam.acquire(inverse(robot.wTe), 0.04 * k))
        errors.append(np.abs(s).max() * cam.params.intrinsics.fx)
        robot.command(-0.5 / 0.04 * np.linalg.solve(f.interaction(data) @ robot.jacobian(), s))
        robot.advance(0.04)
    return np.array(errors), cam, f, inverse(robot.wTe)


def test_joint_space_servo_centres_the_lesion():
    """The joint-space loop on rendered images, camera at the tip, against the same loop on ideal features."""
    ph = load_phantom("stomach_wall")
    ideal, *_ = _joint_space_servo(ph, "ideal")
    image, cam, f, cTo = _joint_space_servo(ph, "image")
    assert ideal[0] > 30 and image[0] > 30  # px: the lesion starts far off the centre
    # Ideal features: the error contracts by 1 − λ dt = 0.5 a tick, 0.5^24 ≈ 6e-8 after 24 ticks.
    assert ideal[-1] < 1e-6 * ideal[0]
    # Rendered images: the tracker resolves s only to its floor, not to 0. The template's image
    # is rasterised (it changes in whole-pixel steps) and its match is the integer correlation
    # peak refined by a parabola whose offset is bounded by ±½ px: ½ px per axis is the
    # tracker's quantisation bound. The image-mode loop must reach the ideal-mode result (0)
    # within it, both in what it measures and in where the lesion's centroid truly is.
    HALF_PIXEL = 0.5
    assert image[-1] - ideal[-1] < HALF_PIXEL
    true_centroid, _ = f.measure(cam.acquire(cTo, 0.0, ideal=True))
    assert np.abs(true_centroid).max() * cam.params.intrinsics.fx < HALF_PIXEL


def test_homography_tracking_with_a_lens_reaches_s_star_at_the_desired_pose(planar):
    """s of warp: homography goes through camera.normalize, as s* (the ideal frame's) does.

    Grabbed at a start pose, tracked back to the desired one, where the lesion sits off-centre
    (r ≈ 0.32): K⁻¹ H_px K x* (no undistortion) errs there by the lens's radial displacement
    |k1| r³ f ≈ 3 px. The fixed s may differ from s* by what the lens-free tracking cannot see:
    the rendered patch's centroid against the ideal frame's polygon one (curved edges, ≈ 0.14 px at
    the grab pose) and the tracked point against the projected centroid (≈ 0.1 px): a quarter of
    the displacement bounds both with room and is 4 times below the defect."""
    k1 = -0.3
    cam = Endoscope(EndoscopeParams(mode="image", appearance=FLAT, pixel_noise=0, distortion=[k1, 0, 0, 0, 0]), planar,
                    np.random.default_rng(0))
    cTo = T_from_pose([0.08, 0.05, 0.3], [np.pi, 0, 0])
    s_star = _template(planar, warp="homography").measure(cam.acquire(cTo, 0.0, ideal=True))[0]
    f = _template(planar, warp="homography")
    f.measure(cam.acquire(T_from_pose([0.004, -0.003, 0.01], [0, 0, 0.05]) @ cTo, 0.0))
    s = f.measure(cam.acquire(cTo, 0.1))[0]
    fx = cam.camera.K[0, 0]
    displacement = abs(k1) * np.linalg.norm(s_star) ** 3 * fx
    assert displacement > 2.5
    assert np.linalg.norm(s - s_star) * fx < displacement / 4
