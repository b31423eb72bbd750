"""The OCT scanner, its B-scan profile features and the partitioned camera / OCT law (lecture part 5)."""
import numpy as np
import pytest

from fdcheck import analytic_interaction, numeric_interaction
from medvs.controller.base import TaskState
from medvs.controller.partitioned import Partitioned, PartitionedParams
from medvs.errors import FeatureLost
from medvs.feature.oct.profile import OctProfile, OctProfileParams
from medvs.geometry import T_from_pose, homogeneous, inverse, pose_from_T
from medvs.geometry.transforms import rotation_from_rpy
from medvs.modality.oct.oct import Oct, OctParams
from medvs.phantom import load_phantom

#: The sample frame in the OCT frame with the crest along the B-scan normal, the top 1 mm deep.
cRo = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0.0]])
S_OCT = [0, 1, 1, 1, 0, 0]
S_CAM = [1, 0, 0, 0, 1, 1]


@pytest.fixture(scope="module")
def setup():
    ph = load_phantom("oct_ridge")
    return Oct(OctParams(), ph, None), OctProfile(OctProfileParams(), ph)


def _pose(t_mm, rpy_deg):
    """The sample at the nominal pose displaced by (t, rpy) in its own frame, in the OCT frame."""
    return homogeneous(cRo, [0, 0.001, 0]) @ homogeneous(rotation_from_rpy(np.radians(rpy_deg)),
                                                         np.asarray(t_mm) * 1e-3)


@pytest.mark.parametrize("t_mm, rpy_deg", [
    ([0, 0, 0], [0, 0, 0]),
    ([0.4, 0.3, -0.2], [6, 4, -7]),        # crest oblique to the plane, surface tilted both ways
    ([-1.0, -0.8, 0.3], [-10, -8, 12]),
])
def test_profile_interaction_matches_finite_differences(setup, t_mm, rpy_deg):
    """L of (x_a, y_a, θ) against central differences of the simulator's own plane section."""
    dev, feat = setup
    cTo = _pose(t_mm, rpy_deg)
    L = analytic_interaction(feat, dev, cTo)
    Ln = numeric_interaction(feat, dev, cTo, h=1e-7)
    # Entries are O(1) (m/m, rad/rad) or O(1 mm) (m/rad); FD of a piecewise-planar cut is exact to
    # rounding (1e-16 m over 1e-7), so 1e-6 of the largest entry catches any wrong term or sign.
    assert np.abs(L - Ln).max() < 1e-6 * np.abs(Ln).max()
    assert np.abs(L).max() > 0.9


def test_profile_constrains_only_the_in_plane_motion(setup):
    """At the goal (crest normal to the plane, level top) L has no vz, ωx, ωy column: the OCT sees the
    in-plane motion (vx, vy, ωz of its frame) alone, as the lecture's S_OCT says, and that with rank 3."""
    dev, feat = setup
    L = analytic_interaction(feat, dev, _pose([0, 0, 0], [0, 0, 0]))
    assert np.abs(L[:, [2, 3, 4]]).max() < 1e-12
    assert np.linalg.matrix_rank(L[:, [0, 1, 5]]) == 3
    np.testing.assert_allclose(L[:, [0, 1, 5]], [[-1, 0, L[0, 5]], [0, -1, 0], [0, 0, -1]], atol=1e-12)


def test_profile_lost_without_a_crest(setup):
    dev, feat = setup
    with pytest.raises(FeatureLost, match="crest"):
        feat.measure(dev.acquire(_pose([0, 5.0, 0], [0, 0, 0]), 0.0))   # the ridge 5 mm aside, out of the scan


def test_bscan_shows_the_surface(setup):
    """The B-scan is dark above the surface (the −50 dB floor), white on it (0 dB; −3 dB half a pixel off
    the line's centre) and darker with depth under it (exp(−2 μ d): −5 dB at 0.2 mm, −26 dB at 1 mm)."""
    dev, _ = setup
    f = dev.acquire(_pose([0, 0, 0], [0, 0, 0]), 0.0)
    img = f.image("bscan").astype(float)
    y, _ = f.profile()
    v = np.round(y / f.axial_pixel).astype(int)
    cols = np.arange(img.shape[1])
    assert img[v, cols].min() >= 255 * (50 - 3.5) / 50
    assert img[: v.min() - 2].mean() < 20
    assert img[v + 20, cols].mean() > img[v + 100, cols].mean() + 40


def _two_tasks(s1, s2):
    return Partitioned(PartitionedParams(tasks=[{"rows": [0, 1, 2], "selection": s1, "lambda": 1.0},
                                                {"rows": [3, 4, 5], "selection": s2, "lambda": 2.0}]))


def test_partitioned_law_closed_form():
    """u = −Σ λ_i S_i J_i⁺ e_i: with J = I each task's error reaches only its own selected axes."""
    c = _two_tasks(S_OCT, S_CAM)
    c.reset(0.01, 0, 6, 6)
    e = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    J = np.eye(6)[[1, 2, 3, 0, 4, 5]]            # task 1 sees (vy, vz, ωx), task 2 (vx, ωy, ωz)
    u = c.step(TaskState(0, 0.01, e, J, J, np.eye(6)))
    np.testing.assert_allclose(u, [-2 * 4, -1, -2, -3, -2 * 5, -2 * 6])
    swapped = _two_tasks(S_CAM, S_OCT)
    swapped.reset(0.01, 0, 6, 6)
    assert np.allclose(swapped.step(TaskState(0, 0.01, e, J, J, np.eye(6))), 0.0)   # each task on the wrong axes


def test_partitioned_selection_size_checked():
    c = Partitioned(PartitionedParams(tasks=[{"rows": [0], "selection": [1, 0, 0]}]))
    c.reset(0.01, 0, 2, 6)
    with pytest.raises(ValueError, match="selection has 3 values, the robot takes 6"):
        c.step(TaskState(0, 0.01, np.zeros(2), np.ones((2, 6)), np.ones((2, 6)), np.eye(6)))
    with pytest.raises(ValueError, match="one per robot DOF"):
        PartitionedParams(tasks=[{"rows": [0], "selection": [1, 0]}, {"rows": [1], "selection": [1]}])


def _pose_error(tasks):
    """Per-DOF pose error of the sample (mm, deg, in its desired frame) at the start and the end of a run."""
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build
    from medvs.sim.loop import run

    sets = [f"controller.tasks=[{', '.join(tasks)}]"]
    log = run(build(load_scenario("scenarios/partitioned_camera_oct.yaml", sets)))
    cdTo = T_from_pose([0, 0, 0.06], [np.pi, 0, 0])     # desired.cMo, in the camera frame
    err = [pose_from_T(inverse(cdTo) @ log.cTo[k]) for k in (0, log.n - 1)]
    return [np.r_[p[:3] * 1e3, np.degrees(p[3:])] for p in err], log.status


OCT_TASK = "{features: [0], selection: [0, 1, 1, 1, 0, 0], lambda: 1.5}"
CAM_TASK = "{features: [1], selection: [1, 0, 0, 0, 1, 1], lambda: 1.5}"
IN_PLANE, OUT_OF_PLANE = [1, 2, 3], [0, 4, 5]     # (y, z, θx) and (x, θy, θz) of the sample frame


def test_partition_converges():
    (start, end), status = _pose_error([OCT_TASK, CAM_TASK])
    assert status == "converged"
    assert np.abs(start).min() > 0.1                 # every DOF starts off
    assert np.abs(end).max() < 1e-3                  # mm and deg


def test_camera_alone_leaves_the_oct_dof():
    """S_cam alone: x, θy, θz reach the goal (Ĵ_cam has full rank: Ĵ⁺Ĵ = I), y, z, θx stay where they were."""
    (start, end), _ = _pose_error([CAM_TASK])
    assert np.abs(end[OUT_OF_PLANE]).max() < 1e-2
    np.testing.assert_allclose(end[IN_PLANE], start[IN_PLANE], rtol=0.1)


def test_oct_alone_leaves_the_camera_dof():
    """S_OCT alone: x, θy, θz stay; y, z, θx go most of the way (the profile matches s*, biased by the
    out-of-plane error left: the crest crossing moves 0.6 mm · tan 5° = 0.05 mm aside, the top 0.6 mm ·
    tan 3° = 0.03 mm up)."""
    (start, end), _ = _pose_error([OCT_TASK])
    np.testing.assert_allclose(end[OUT_OF_PLANE], start[OUT_OF_PLANE], rtol=0.1)
    x, ty, tz = end[OUT_OF_PLANE]
    np.testing.assert_allclose(np.abs(end[1:3]), [abs(x * np.tan(np.radians(tz))), abs(x * np.tan(np.radians(ty)))],
                               rtol=0.2)
    assert abs(end[3]) < 0.05 * abs(start[3])


@pytest.mark.parametrize("t_mm, rpy_deg", [([0, 0, 0], [0, 0, 0]), ([0.4, 0.3, -0.2], [6, 4, -7]),
                                           ([0.6, 0.5, -0.2], [4, 3, -5])])
def test_image_mode_measures_the_section(t_mm, rpy_deg):
    """From the B-scan (10 µm pixels, speckle) the crest's crossing is within half a pixel of the section's,
    and the tilt within the angle of half a pixel at each end of the 5.4 mm chord (0.1°)."""
    ph = load_phantom("oct_ridge")
    dev, feat = Oct(OctParams(mode="image"), ph, None), OctProfile(OctProfileParams(), ph)
    cTo = _pose(t_mm, rpy_deg)
    s_img, _ = feat.measure(dev.acquire(cTo, 0.0))
    s_true, _ = feat.measure(dev.acquire(cTo, 0.0, ideal=True))
    half_px = 0.5 * dev.params.axial_pixel
    assert np.abs(s_img[:2] - s_true[:2]).max() < half_px
    assert abs(s_img[2] - s_true[2]) < np.arctan(2 * half_px / (1.8 * dev.params.width / 2))


def test_image_mode_run_reaches_the_goal_within_a_pixel():
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build
    from medvs.sim.loop import run

    log = run(build(load_scenario("scenarios/partitioned_camera_oct.yaml", ["devices.oct.mode=image"])))
    cdTo = T_from_pose([0, 0, 0.06], [np.pi, 0, 0])
    p = pose_from_T(inverse(cdTo) @ log.cTo[log.n - 1])
    # A 10 µm pixel; the tilt's resolution, half a pixel at each end of the 5.4 mm chord (0.1°).
    assert np.abs(p[:3]).max() < 1e-5 and np.degrees(np.abs(p[3:]).max()) < 0.1
