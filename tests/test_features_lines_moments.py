"""Line and image-moment features: interaction matrices against finite differences, closed forms."""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import numpy as np
import pytest

from fdcheck import analytic_interaction, numeric_interaction, relative_error
from medvs.errors import ConfigError, FeatureLost
from medvs.feature.camera.line import LineFeature
from medvs.feature.camera.moments import (MomentAreaFeature, MomentCentroidFeature, MomentNormalizedFeature,
                                   MomentOrientationFeature, normalized_moments)
from medvs.geometry import T_from_pose, homogeneous, inverse
from medvs.geometry.polygon import polygon_moments
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.phantom import load_phantom

# Top view, then oblique views (0.3–0.6 rad between the optical axis and the
# target normal) with off-centre translations.
POSES = [
    ([0.0, 0.0, 0.30], [np.pi, 0.0, 0.0]),
    ([0.03, -0.02, 0.45], [2.8, 0.35, 0.25]),
    ([-0.04, 0.01, 0.35], [3.0, -0.4, -0.6]),
    ([0.01, 0.03, 0.50], [2.6, 0.1, 0.9]),
    ([0.02, 0.02, 0.40], [2.7, -0.3, 0.3]),
]
DESIRED = T_from_pose([0.005, 0.01, 0.30], [np.pi, 0.0, 0.0])
PARALLEL = T_from_pose([0.01, -0.02, 0.35], [np.pi, 0.0, 0.0])

# The pixel moments carry a round-off of ~1e-13 relative, amplified by the
# cancellations of centred moments; h = 1e-5 keeps the finite-difference
# round-off (∝ 1/h) and truncation (∝ h²) errors both well below 1e-6.
H = 1e-5


@pytest.fixture(scope="module")
def phantom():
    return load_phantom("planar_4dots")


@pytest.fixture(scope="module")
def cam(phantom):
    return Endoscope(EndoscopeParams(check_occlusion=False), phantom, np.random.default_rng(0))


def make(phantom, cam, cls, **kw):
    f = cls(cls.Params(**kw), phantom)
    if hasattr(f, "set_desired"):
        f.set_desired(cam.acquire(DESIRED, 0.0, ideal=True))
    return f


CASES = [
    (LineFeature, dict(markers=["L1", "L2"])),
    (MomentAreaFeature, dict(marker="Q")),
    (MomentCentroidFeature, dict(marker="Q")),
    (MomentOrientationFeature, dict(marker="Q")),
    (MomentNormalizedFeature, dict(marker="Q")),
    (MomentNormalizedFeature, dict(marker="Q", desired_depth=0.25, desired_area=0.02)),
]


@pytest.mark.parametrize("cls,kw", CASES, ids=lambda c: getattr(c, "__name__", ""))
@pytest.mark.parametrize("pose", POSES)
def test_interaction_matches_finite_differences(phantom, cam, cls, kw, pose):
    f = make(phantom, cam, cls, **kw)
    cTo = T_from_pose(*pose)
    L = analytic_interaction(f, cam, cTo)
    Ln = numeric_interaction(f, cam, cTo, h=H)
    assert L.shape == (f.dim, 6)
    assert relative_error(L, Ln) < 1e-6


def test_normalized_moments_closed_form_on_a_parallel_plane(phantom, cam):
    # Desired pose parallel to the target: Z*² a* is the patch's metric area, an = Z.
    f = make(phantom, cam, MomentNormalizedFeature, marker="Q")
    s, data = f.measure(cam.acquire(PARALLEL, 0.0, ideal=True))
    assert s[2] == pytest.approx(0.35, rel=1e-9)
    L = f.interaction(data)
    np.testing.assert_allclose(L[:, :3], -np.eye(3), atol=1e-9)


def test_normalized_moments_with_given_desired_values(phantom, cam):
    f = make(phantom, cam, MomentNormalizedFeature, marker="Q", desired_depth=0.25, desired_area=0.02)
    s, data = f.measure(cam.acquire(PARALLEL, 0.0, ideal=True))
    np.testing.assert_allclose(f.interaction(data)[:, :3], -(s[2] / 0.35) * np.eye(3), atol=1e-9)


def test_normalized_moments_default_desired_depth_is_the_depth_there(phantom, cam):
    f = make(phantom, cam, MomentNormalizedFeature, marker="Q")
    s_star, _ = f.measure(cam.acquire(DESIRED, 0.0, ideal=True))
    assert s_star[2] == pytest.approx(0.30, rel=1e-9)


def test_orientation_rotates_against_the_camera_about_the_optical_axis(phantom, cam):
    f = make(phantom, cam, MomentOrientationFeature, marker="Q")
    L = analytic_interaction(f, cam, PARALLEL)
    assert L[0, 5] == pytest.approx(-1.0, abs=1e-9)
    np.testing.assert_allclose(L[0, :3], 0.0, atol=1e-9)


def test_orientation_error_wraps_modulo_pi(phantom):
    f = MomentOrientationFeature(MomentOrientationFeature.Params(marker="Q"), phantom)
    e = f.error(np.array([np.pi / 2 - 0.01]), np.array([-np.pi / 2 + 0.01]))
    assert e[0] == pytest.approx(-0.02)


@pytest.mark.parametrize("calib", [dict(), dict(focal_scale=0.1, principal_point=[3.0, -2.0])])
def test_pixel_moments_convert_to_normalised_moments(phantom, calib):
    cam = Endoscope(EndoscopeParams(check_occlusion=False, calibration_error=calib), phantom,
                    np.random.default_rng(0))
    cTo = T_from_pose(*POSES[2])
    frame = cam.acquire(cTo, 0.0, ideal=True)
    Vc = phantom.patches["Q"] @ cTo[:3, :3].T + cTo[:3, 3]
    ref = polygon_moments(frame.camera.normalize(cam.camera.project(Vc)), order=3)
    m = normalized_moments(frame.patch_moments_px["Q"], frame.camera)
    assert relative_error(m, ref) < 1e-10
    for order in range(4):  # small high-order moments too, not only the area
        mask = np.add.outer(range(4), range(4)) == order
        assert relative_error(m[mask], ref[mask]) < 1e-8


def test_line_angle_is_continuous_and_rho_signed(phantom, cam):
    f = make(phantom, cam, LineFeature, markers=["L1"])
    # L1 (y ≈ −77.5 mm) crossing the optical axis: ρ changes sign, θ does not jump by π.
    above, _ = f.measure(cam.acquire(T_from_pose([0.0, -0.0675, 0.3], [np.pi, 0, 0]), 0.0, ideal=True))
    below, _ = f.measure(cam.acquire(T_from_pose([0.0, -0.0875, 0.3], [np.pi, 0, 0]), 0.0, ideal=True))
    assert above[0] * below[0] < 0
    assert above[1] == pytest.approx(below[1], abs=1e-12)
    # Rolling the camera half a turn turns the oriented line by π, ρ unchanged.
    roll = homogeneous(np.diag([-1.0, -1.0, 1.0]), [0.0, 0.0, 0.0])
    s0, _ = f.measure(cam.acquire(PARALLEL, 0.0, ideal=True))
    s1, _ = f.measure(cam.acquire(inverse(roll) @ PARALLEL, 0.0, ideal=True))
    assert s1[0] == pytest.approx(s0[0])
    assert abs(f.error(s1, s0)[1]) == pytest.approx(np.pi)


def test_lost_when_not_visible(phantom, cam):
    away = T_from_pose([0.5, 0.0, 0.3], [np.pi, 0.0, 0.0])
    frame = cam.acquire(away, 0.0, ideal=True)
    for cls, kw in CASES[:4]:
        with pytest.raises(FeatureLost):
            make(phantom, cam, cls, **kw).measure(frame)


def test_line_lost_when_its_plane_contains_the_optical_centre(phantom, cam):
    # Camera on the target plane, looking along its +y axis: L1 is seen edge-on.
    oRc = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    cTo = inverse(homogeneous(oRc, [0.0, -0.3, 0.0]))
    frame = cam.acquire(cTo, 0.0, ideal=True)
    assert frame.lines_px["L1"] is not None
    with pytest.raises(FeatureLost, match="optical centre"):
        make(phantom, cam, LineFeature, markers=["L1"]).measure(frame)


def test_unknown_markers_are_config_errors(phantom):
    with pytest.raises(ConfigError):
        LineFeature(LineFeature.Params(markers=["L9"]), phantom)
    with pytest.raises(ConfigError):
        MomentAreaFeature(MomentAreaFeature.Params(marker="P1"), phantom)
