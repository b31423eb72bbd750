"""Lens distortion: the Brown/OpenCV model against OpenCV, its Newton inversion, the rendered lens, believed coefficients."""
import numpy as np
import pytest

from medvs.geometry import T_from_pose
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.modality.camera.extract import MarkerTracker
from medvs.modality.camera.model import CameraModel
from medvs.modality.camera.render import render
from medvs.phantom import load_phantom
from medvs.scene.scene import PhantomScene

LENSES = [(-0.5, 0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 0.0, 0.0), (-0.5, 0.2, 0.002, -0.003, 0.05),
          (0.5, -0.1, 0.003, 0.002, -0.02), (-0.25, 0.08, 0.002, -0.001, 0.0)]


def _cam(dist):
    return CameraModel(300, 305, 158.3, 121.7, 320, 240, dist)


def _image_rays(cam, n=81):
    """Normalised undistorted coordinates whose distorted pixel lies inside the image."""
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    xy = np.column_stack([x.ravel(), y.ravel()])
    uv = cam.distort(xy) * (cam.fx, cam.fy) + (cam.cx, cam.cy)
    # Past the fold of a barrel lens (d r_d / d r = 0) two rays share a pixel: keep the monotone part.
    k1, k2, _, _, k3 = cam.dist
    r2 = np.linspace(0, 1, 200)[:, None] * (xy ** 2).sum(1)
    monotone = (1 + 3 * k1 * r2 + 5 * k2 * r2 ** 2 + 7 * k3 * r2 ** 3 > 0.1).all(0)
    return xy[cam.inside(uv) & monotone]


@pytest.mark.parametrize("dist", LENSES)
def test_project_matches_opencv(dist):
    import cv2

    cam = _cam(dist)
    X = np.column_stack([_image_rays(cam), np.ones(len(_image_rays(cam)))]) * 0.3
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), cam.K, np.array(dist))
    assert np.abs(cam.project(X) - ref.reshape(-1, 2)).max() < 1e-9


@pytest.mark.parametrize("dist", LENSES)
def test_distortion_round_trips(dist):
    cam = _cam(dist)
    xy = _image_rays(cam)
    assert len(xy) > 1000
    # The distortion moves these rays by up to tens of pixels: the round trip is not trivially exact.
    assert np.abs(cam.distort(xy) - xy).max() * cam.fx > 10
    assert np.abs(cam.undistort(cam.distort(xy)) - xy).max() < 1e-9
    uv = cam.distort(xy) * (cam.fx, cam.fy) + (cam.cx, cam.cy)
    assert np.abs(cam.normalize(uv) - xy).max() < 1e-9


def test_undistort_stays_finite_beyond_the_fold():
    cam = _cam((-0.5, 0.0, 0.0, 0.0, 0.0))   # the image corners are beyond the fold: no ray reaches them
    corners = np.array([[0.0, 0.0], [319.0, 239.0]])
    xy = cam.normalize(corners)
    assert np.isfinite(xy).all() and np.abs(xy).max() < 3
    assert np.isnan(cam.normalize(np.array([[np.nan, np.nan]]))).all()


@pytest.fixture(scope="module")
def planar():
    ph = load_phantom("planar_4dots")
    return ph, PhantomScene(ph)


@pytest.mark.parametrize("k1", [-0.3, 0.3])
def test_rendered_dots_land_on_the_distorted_projection(planar, k1):
    ph, scene = planar
    cam = CameraModel(300, 300, 160, 120, 320, 240, (k1, 0.05, 0.001, -0.002, 0.0))
    flipped = CameraModel(300, 300, 160, 120, 320, 240, (-k1, 0.05, 0.001, -0.002, 0.0))
    for cTo in (T_from_pose([0, 0, 0.2], [np.pi, 0, 0]), T_from_pose([0.01, 0.01, 0.21], [0.9 * np.pi, 0.2, 0.3])):
        Xc = ph.points @ cTo[:3, :3].T + cTo[:3, 3]
        uv_true = cam.project(Xc)
        tracker = MarkerTracker(ph, 0.0, np.random.default_rng(0))
        uv, visible, _ = tracker.extract(render(scene, cam, cTo), uv_true, np.ones(len(Xc), bool))
        assert visible.all()
        # Centroid of a nearest-neighbour remap of a pinhole render: off by a fraction of a pixel.
        assert np.abs(uv - uv_true).max() < 0.6
        # A sign error in k1 moves the dots (≈ 0.3 normalised off axis) by pixels.
        assert np.abs(flipped.project(Xc) - uv).max() > 3


def test_features_are_undistorted_with_the_believed_coefficients():
    ph = load_phantom("planar_4dots")
    true = [-0.3, 0.05, 0.001, -0.002, 0.0]
    cTo = T_from_pose([0.01, 0.01, 0.21], [0.9 * np.pi, 0.2, 0.3])
    Xc = ph.points @ cTo[:3, :3].T + cTo[:3, 3]
    xy = Xc[:, :2] / Xc[:, 2:]

    def measured(**believed):
        cam = Endoscope(EndoscopeParams(distortion=true, believed=believed, check_occlusion=False), ph,
                        np.random.default_rng(0))
        f = cam.acquire(cTo, 0.0)
        return f.camera.normalize(f.points_px)

    assert np.abs(measured(distortion=true) - xy).max() < 1e-9
    # Believing a pinhole: the points are off by the distortion itself (≈ k1 r³, r ≈ 0.3).
    assert np.abs(measured(distortion=[0.0] * 5) - xy).max() > 5e-3
    # Believed intrinsics replace the true ones: a 1 % focal error scales x by 1/1.01.
    assert np.allclose(measured(distortion=true, fx=303.0)[:, 0], xy[:, 0] / 1.01, atol=1e-3)


def test_rendered_features_are_undistorted_with_the_believed_coefficients():
    ph = load_phantom("planar_4dots")
    true = [-0.3, 0.05, 0.001, -0.002, 0.0]
    cTo = T_from_pose([0.01, 0.01, 0.21], [0.9 * np.pi, 0.2, 0.3])
    Xc = ph.points @ cTo[:3, :3].T + cTo[:3, 3]
    xy = Xc[:, :2] / Xc[:, 2:]

    def measured(believed):
        cam = Endoscope(EndoscopeParams(mode="image", distortion=true, believed=believed), ph,
                        np.random.default_rng(0))
        f = cam.acquire(cTo, 0.0)
        assert f.points_visible.all()
        return f.camera.normalize(f.points_px)

    # The rendered centroids are within 0.6 px of the lens's projection: 0.6 / f in normalised units.
    assert np.abs(measured({}) - xy).max() < 0.6 / 300
    assert np.abs(measured({"distortion": [0.0] * 5}) - xy).max() > 5e-3
