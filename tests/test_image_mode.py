"""Rendered-image mode of the endoscope: rendering geometry, blob and patch extraction, occlusion."""
import numpy as np
import pytest

from medvs.geometry import T_from_pose
from medvs.geometry.polygon import polygon_moments
from medvs.modality.camera.model import CameraModel
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.modality.camera.extract import MarkerTracker
from medvs.modality.camera.render import render
from medvs.scene.scene import PhantomScene
from medvs.phantom import load_phantom

#: The exact-colour image: these tests are about geometry (lit images: tests/test_robust_extraction.py).
FLAT = {"model": "flat"}

CAM = CameraModel(300, 300, 160, 120, 320, 240)
# Off-centre principal point and unequal focal lengths: catches a wrong OpenGL projection.
CAM_OFF = CameraModel(320, 305, 141.3, 131.7, 320, 240)
CAM_DIST = CameraModel(300, 300, 160, 120, 320, 240, (-0.25, 0.08, 0.002, -0.001, 0.0))
TOP = T_from_pose([0, 0, 0.3], [np.pi, 0, 0])
POSES = [
    TOP,
    T_from_pose([0.02, -0.01, 0.28], [0.9 * np.pi, 0.2, 0.3]),
    T_from_pose([-0.03, 0.02, 0.33], [2.7, -0.45, 0.2]),
    T_from_pose([0, 0, 0.3], [2.4, 0.5, 0.6]),    # 45° off the pad normal
    T_from_pose([0, 0, 0.3], [2.4, 0, 1.0]),      # 54°
]
# Close enough for the distortion to move the dots by 2-4 px.
DIST_POSES = [T_from_pose([0, 0, 0.2], [np.pi, 0, 0]),
              T_from_pose([0.01, 0.01, 0.21], [0.9 * np.pi, 0.2, 0.3])]


@pytest.fixture(scope="module")
def planar():
    ph = load_phantom("planar_4dots")
    return ph, PhantomScene(ph)


@pytest.fixture(scope="module")
def liver():
    ph = load_phantom("liver")
    return ph, PhantomScene(ph)


def _camera_points(ph, cTo):
    return ph.points @ cTo[:3, :3].T + cTo[:3, 3]


def _measure(ph, scene, cam, cTo):
    """Render one image and extract it with a fresh tracker (initialised on the true pixels)."""
    uv_true = cam.project(_camera_points(ph, cTo))
    tracker = MarkerTracker(ph, 0.0, np.random.default_rng(0))
    uv, visible, moments = tracker.extract(render(scene, cam, cTo), uv_true, np.ones(len(uv_true), bool))
    return uv, visible, moments, uv_true


@pytest.mark.parametrize("cam", [CAM, CAM_OFF], ids=["centred", "off-centre"])
@pytest.mark.parametrize("k", range(len(POSES)))
def test_blob_centroids_match_projection(planar, cam, k):
    ph, scene = planar
    cTo = POSES[k]
    uv, visible, _, uv_true = _measure(ph, scene, cam, cTo)
    assert cam.inside(uv_true, margin=15).all()  # the pose keeps every dot well inside
    assert visible.all()
    assert np.abs(uv - uv_true).max() <= 0.5


def test_render_image_content(planar):
    ph, scene = planar
    img = render(scene, CAM, TOP)
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    pad = ph.spec.meshes[0].tissue.color
    assert img[120 + 40, 160].tolist() == pad  # between the dots and the patch
    assert img[120, 160].tolist() == ph.spec.markers.patches[0].color
    u, v = np.rint(CAM.project(_camera_points(ph, TOP))).astype(int).T
    assert all(img[vi, ui].tolist() == ph.spec.markers.points[0].color for ui, vi in zip(u, v))


@pytest.mark.parametrize("cam", [CAM, CAM_OFF], ids=["centred", "off-centre"])
@pytest.mark.parametrize("k", [0, 1, 3, 4])
def test_patch_moments_match_polygon(planar, cam, k):
    ph, scene = planar
    cTo = POSES[k]
    _, _, moments, _ = _measure(ph, scene, cam, cTo)
    (name, verts), = ph.patches.items()
    ref = polygon_moments(cam.project(verts @ cTo[:3, :3].T + cTo[:3, 3]), order=3)
    m = moments[name]
    assert m.shape == (4, 4)
    # Rasterisation bounds, not one run's figures: each of the P ≈ 110-150 boundary pixels is
    # counted in or out, an area error uniform in ±½ px², so σ ≈ √(P/12) ≈ 3 px² on ≥ 660 px²
    # (0.5 %): 2 % is 4 σ. A centroid is quantised to ½ px. Second moments weigh the boundary
    # pixels by their squared offset, about twice the patch's mean: σ ≈ 1 %, and 5 % is 5 σ.
    assert abs(m[0, 0] / ref[0, 0] - 1) < 0.02
    centroid = np.array([m[1, 0], m[0, 1]]) / m[0, 0]
    assert np.abs(centroid - np.array([ref[1, 0], ref[0, 1]]) / ref[0, 0]).max() < 0.5

    def central2(mm):
        xg, yg = mm[1, 0] / mm[0, 0], mm[0, 1] / mm[0, 0]
        return np.array([mm[2, 0] / mm[0, 0] - xg ** 2, mm[0, 2] / mm[0, 0] - yg ** 2])

    np.testing.assert_allclose(central2(m), central2(ref), rtol=0.05)


def test_patch_cut_by_border_is_none(planar):
    ph, scene = planar
    _, _, moments, _ = _measure(ph, scene, CAM, T_from_pose([0.16, 0, 0.3], [np.pi, 0, 0]))
    assert moments["Q"] is None


def test_marker_leaving_and_reentering_the_image(planar):
    ph, scene = planar
    tracker = MarkerTracker(ph, 0.0, np.random.default_rng(0))
    radius_px = 300 * 0.006 / 0.3
    shifts = np.concatenate([np.arange(0.0, 0.14, 0.004), np.arange(0.14, -0.001, -0.004)])
    seen_out, back = False, None
    for s in shifts:
        cTo = T_from_pose([s, 0, 0.3], [np.pi, 0, 0])
        uv_true = CAM.project(_camera_points(ph, cTo))
        uv, visible, _ = tracker.extract(render(scene, CAM, cTo), uv_true, np.ones(4, bool))
        cut = ~CAM.inside(uv_true, margin=radius_px + 1)
        assert not visible[cut].any()  # cut or outside: never reported
        assert np.all(np.isnan(uv[~visible]))
        assert np.abs(uv[visible] - uv_true[visible]).max() <= 0.5
        seen_out |= bool(cut.any())
        back = visible
    assert seen_out
    assert back.all()  # the dots that left were found again on the way back


def _dots_image(centres, radius=6):
    import cv2

    img = np.full((240, 320, 3), (225, 215, 200), np.uint8)
    for c in centres:
        cv2.circle(img, (int(c[0]), int(c[1])), radius, (20, 20, 20), -1)
    return img


def test_ambiguous_and_jumping_markers_are_invisible():
    ph = load_phantom("planar_4dots")
    dots = np.array([[100.0, 80.0], [220.0, 80.0], [220.0, 160.0], [100.0, 160.0]])
    tracker = MarkerTracker(ph, 0.0, np.random.default_rng(0))
    # P1 and P2 both expected next to the same single blob: ambiguous.
    guess = dots.copy()
    guess[1] = dots[0] + (8, 0)
    uv, visible, _ = tracker.extract(_dots_image(dots[[0, 2, 3]]), guess, np.ones(4, bool))
    assert visible.tolist() == [False, False, True, True]
    np.testing.assert_allclose(uv[2:], dots[2:], atol=0.01)
    # Later frames ignore uv_true; a 30 px jump exceeds the 20 px gate.
    moved = dots[[0, 2, 3]] + (0, 30)
    _, visible, _ = tracker.extract(_dots_image(moved), np.full((4, 2), np.nan), np.ones(4, bool))
    assert not visible.any()


def test_pixel_noise_on_centroids(planar):
    ph, scene = planar
    img = render(scene, CAM, TOP)
    uv_true = CAM.project(_camera_points(ph, TOP))
    tracker = MarkerTracker(ph, 0.5, np.random.default_rng(1))
    err = np.vstack([tracker.extract(img, uv_true, np.ones(4, bool))[0] - uv_true for _ in range(200)])
    assert 0.45 < err.std() < 0.55


def test_occlusion_rays_liver(liver):
    ph, scene = liver
    every = np.ones(len(ph.points), bool)
    above = T_from_pose([0.01, -0.01, 0.25], [np.pi, 0.1, 0])
    below = T_from_pose([0, 0, 0.3], [0, 0, 0])  # under the organ, looking up through it
    assert not scene.occluded(above, _camera_points(ph, above), every).any()
    assert scene.occluded(below, _camera_points(ph, below), every).all()
    some = every.copy()
    some[::2] = False
    assert scene.occluded(below, _camera_points(ph, below), some).tolist() == some.tolist()


def test_liver_markers_hidden_in_image_from_below(liver):
    ph, scene = liver
    below = T_from_pose([0, 0, 0.3], [0, 0, 0])
    _, visible, _, uv_true = _measure(ph, scene, CAM, below)
    assert CAM.inside(uv_true).all() and not visible.any()
    _, visible, _, _ = _measure(ph, scene, CAM, T_from_pose([0, 0, 0.25], [np.pi, 0, 0]))
    assert visible.all()


@pytest.mark.parametrize("cTo", DIST_POSES)
def test_distorted_render_matches_projection(planar, cTo):
    ph, scene = planar
    uv, visible, _, uv_true = _measure(ph, scene, CAM_DIST, cTo)
    assert visible.all()
    # Two ½ px quantisations: the pinhole canvas, then its nearest-neighbour remap to the lens.
    assert np.abs(uv - uv_true).max() <= 1.0
    # The distortion is strong enough to matter: the pinhole projection is far off.
    pinhole = CAM.project(_camera_points(ph, cTo))
    assert np.abs(pinhole - uv_true).max() > 2


def test_endoscope_image_mode_matches_ideal():
    ph = load_phantom("planar_4dots")
    for cTo in POSES[:2]:
        # A new endoscope per pose: its tracker would (rightly) lose dots over such a jump.
        cam = Endoscope(EndoscopeParams(mode="image", appearance=FLAT), ph, np.random.default_rng(0))
        frame = cam.acquire(cTo, 0.0)
        ideal = cam.acquire(cTo, 0.0, ideal=True)
        assert frame.image is not None and frame.image.shape == (240, 320, 3)
        assert frame.points_visible.tolist() == ideal.points_visible.tolist()
        assert np.abs(frame.points_px - ideal.points_px).max() <= 0.5
        m, ref = frame.patch_moments_px["Q"], ideal.patch_moments_px["Q"]
        assert abs(m[0, 0] / ref[0, 0] - 1) < 0.02
