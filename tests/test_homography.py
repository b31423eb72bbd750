"""Pose from a planar homography: normalised DLT, decomposition, SVD orthonormalisation (course 002 §1.3)."""
import numpy as np
import pytest

from medvs.errors import FeatureLost
from medvs.geometry import T_from_pose, rotation_from_rpy, thetau_from_rotation
from medvs.geometry.homography import DegenerateHomography, dlt_homography, pose_from_homography
from medvs.scenario.load import validate_scenario
from medvs.sim.build import build
from scenarios_util import BASE, merge, simulate

K = np.array([[800.0, 0.0, 320.0], [0.0, 780.0, 240.0], [0.0, 0.0, 1.0]])
# A planar target z_o = 0, not symmetric (a symmetric one would hide a swapped correspondence).
OBJ = np.array([[-0.04, -0.03], [0.05, -0.035], [0.045, 0.04], [-0.035, 0.03], [0.01, 0.005], [0.0, -0.02]])

# Face-on, tilted by 35°, seen obliquely at 60°, rotated 170° about the optical axis, and off-centre.
POSES = [T_from_pose([0.0, 0.0, 0.3], [np.pi, 0, 0]),
         T_from_pose([0.01, -0.02, 0.25], thetau_from_rotation(rotation_from_rpy(np.radians([180 - 35, 10, 20])))),
         T_from_pose([0.02, 0.01, 0.4], thetau_from_rotation(rotation_from_rpy(np.radians([120, -5, 60])))),
         T_from_pose([0.0, 0.0, 0.3], thetau_from_rotation(rotation_from_rpy(np.radians([180, 0, 170])))),
         T_from_pose([-0.08, 0.05, 0.5], thetau_from_rotation(rotation_from_rpy(np.radians([150, 25, -40]))))]


def project(cTo, obj=OBJ):
    X = obj @ cTo[:3, :2].T + cTo[:3, 3]
    uv = X @ K.T
    return uv[:, :2] / uv[:, 2:]


@pytest.mark.parametrize("cTo", POSES)
def test_known_pose_recovered_to_1e9_from_noise_free_points(cTo):
    for obj in (OBJ, OBJ[:4]):
        est = pose_from_homography(dlt_homography(obj, project(cTo, obj)), K)
        assert np.abs(est[:3, :3] - cTo[:3, :3]).max() < 1e-9
        assert np.abs(est[:3, 3] - cTo[:3, 3]).max() < 1e-9
        assert np.allclose(est[:3, :3] @ est[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(est[:3, :3]) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("cTo", POSES)
def test_dlt_agrees_with_opencv_findhomography(cTo):
    import cv2

    img = project(cTo)
    H = dlt_homography(OBJ, img)
    Hcv, _ = cv2.findHomography(OBJ, img, 0)
    # OpenCV's Levenberg-Marquardt refinement stops at a float32-level tolerance (1e-7 relative here);
    # ours is exact to rounding (test above), so the bound is OpenCV's.
    assert np.abs(H / H[2, 2] - Hcv / Hcv[2, 2]).max() < 1e-6 * np.abs(Hcv / Hcv[2, 2]).max()
    # With noise the DLT (algebraic error) and OpenCV (refined on the reprojection error) differ, but by
    # far less than the noise moves the homography: their images of the points agree to a fraction of it.
    noisy = img + np.random.default_rng(1).normal(0, 0.5, img.shape)
    H, Hcv = dlt_homography(OBJ, noisy), cv2.findHomography(OBJ, noisy, 0)[0]
    a = np.c_[OBJ, np.ones(len(OBJ))]
    p, q = a @ H.T, a @ Hcv.T
    assert np.abs(p[:, :2] / p[:, 2:] - q[:, :2] / q[:, 2:]).max() < 0.25


def test_sign_traps_handedness_and_target_in_front():
    cTo = POSES[1]
    H = K @ np.column_stack([cTo[:3, 0], cTo[:3, 1], cTo[:3, 3]])
    # H is known up to any scale, negative ones included: the pose must not change.
    for scale in (1.0, -1.0, 37.0, -1e-4):
        est = pose_from_homography(scale * H, K)
        assert est[2, 3] > 0                                    # in front (a t_z < 0 sign would flip t)
        assert np.linalg.det(est[:3, :3]) > 0.999               # a rotation, not a reflection
        assert np.abs(est[:3, :3] - cTo[:3, :3]).max() < 1e-12  # r3 = r1 × r2, not r2 × r1
    # Seen from its back (the plane's z_o towards the camera): the mirror image of a front view, still a
    # proper rotation with the target in front; a wrong handedness would be det −1, a wrong sign t_z < 0.
    back = T_from_pose([0.01, 0.02, 0.3], thetau_from_rotation(rotation_from_rpy(np.radians([20, -10, 30]))))
    est = pose_from_homography(-37.0 * dlt_homography(OBJ, project(back)), K)
    assert np.abs(est - back).max() < 1e-9


@pytest.mark.parametrize("obj, reason", [
    (OBJ[:3], "3 points, a homography needs 4"),
    (np.array([[0.0, 0], [0.01, 0], [0.03, 0], [0.02, 0.04]]), "3 of the 4 object points collinear"),
    (np.array([[0.0, 0], [0.01, 0.01], [0.03, 0.03], [0.05, 0.05], [0.07, 0.07]]), "all object points collinear"),
    (np.array([[0.0, 0], [0.01, 0], [0.03, 0], [0.05, 0], [0.02, 0.04]]), "rank-deficient DLT"),
    (np.zeros((4, 2)), "all object points collinear"),
])
def test_degenerate_sets_have_a_named_reason(obj, reason):
    img = project(POSES[1], obj) if len(obj) else obj
    with pytest.raises(DegenerateHomography) as exc:
        dlt_homography(obj, img)
    assert exc.value.reason.startswith(reason)


def _camera_and_phantom(phantom="planar_4dots", points=None):
    scn = validate_scenario(merge(BASE, {"phantom": phantom}), "<test>")
    sim = build(scn)
    if points is not None:
        sim.phantom.points = points
    return sim.device, sim.phantom


def test_frame_pose_by_homography_is_the_true_pose_and_pnp_agrees():
    cam, _ = _camera_and_phantom()
    for cTo in POSES[:3]:
        frame = cam.acquire(cTo, 0.0, ideal=True)
        assert np.abs(frame.pose("homography") - cTo).max() < 1e-9
        assert np.abs(frame.pose("pnp") - cTo).max() < 1e-9


def test_lost_and_non_coplanar_markers_end_the_pose_with_their_reason():
    from medvs.feature.camera.pose_source import frame_pose

    cam, phantom = _camera_and_phantom()
    frame = cam.acquire(POSES[0], 0.0, ideal=True)
    frame._visible = np.array([True, True, True, False])
    with pytest.raises(FeatureLost, match="3 points, a homography needs 4"):
        frame_pose(frame, "homography")
    bent = phantom.points.copy()
    bent[2, 2] = 0.004
    cam, _ = _camera_and_phantom(points=bent)
    with pytest.raises(FeatureLost, match="not coplanar"):
        frame_pose(cam.acquire(POSES[0], 0.0, ideal=True), "homography")


def test_a_run_that_sees_3_dots_ends_target_lost_with_the_reason():
    pbvs = [{"type": "translation", "pose": "homography"}, {"type": "thetau", "pose": "homography"}]
    # Off-centre and rolled by 10°: one dot of the four is outside the image.
    log, _ = simulate(features=pbvs, start={"cMo": {"t_mm": [55, 0, 200], "rpy_deg": [180, 0, 10]}},
                      run={"duration": 5.0, "stop_error": 1e-7})
    assert log.status == "target_lost"
    assert "not estimable by homography: 3 points, a homography needs 4" in log.status_detail


def test_pbvs_on_the_homography_pose_converges_like_pnp():
    pbvs = [{"type": "translation", "pose": "homography"}, {"type": "thetau", "pose": "homography"}]
    log, _ = simulate(features=pbvs, run={"duration": 20.0, "stop_error": 1e-7})
    ref, _ = simulate(features=[{**f, "pose": "pnp"} for f in pbvs], run={"duration": 20.0, "stop_error": 1e-7})
    assert log.status == ref.status == "converged"
    # Noise-free points: both poses are exact, so the runs are the same to the stop criterion's tick.
    assert abs(log.n - ref.n) <= 1
    assert np.abs(log.wTc[log.n - 1] - ref.wTc[ref.n - 1]).max() < 1e-6


def _errors(sigma, method, cTo, n=150):
    """Translation errors (m) of ``n`` poses from frames with pixel noise ``sigma``; the draws repeat per σ."""
    scn = validate_scenario(merge(BASE, {"device": {"pixel_noise": sigma}, "seed": 3}), "<test>")
    cam = build(scn).device
    return np.array([np.linalg.norm(cam.acquire(cTo, 0.0).pose(method)[:3, 3] - cTo[:3, 3]) for _ in range(n)])


def test_noise_reaches_the_pose_linearly_and_pnp_is_the_better_estimator():
    tilted = POSES[1]
    for method in ("homography", "pnp"):
        # The same draws scaled by 2: to first order the error scales with them (2 up to O(σ) terms).
        ratio = np.sqrt(np.mean(_errors(1.0, method, tilted) ** 2) / np.mean(_errors(0.5, method, tilted) ** 2))
        assert ratio == pytest.approx(2.0, rel=0.05)
    # PnP minimises the reprojection error: the maximum-likelihood pose under Gaussian pixel noise, whose
    # mean-square error is the smallest to first order (Cramér-Rao); the homography's cannot be below it.
    rms = {m: np.sqrt(np.mean(_errors(0.5, m, tilted) ** 2)) for m in ("homography", "pnp")}
    assert rms["pnp"] < rms["homography"]
