"""Every analytic interaction matrix against finite differences of the simulator's projection."""
import numpy as np
import pytest

from fdcheck import analytic_interaction, numeric_interaction, relative_error
from medvs.feature.camera.depth import DepthFeature
from medvs.feature.camera.point import PointFeature
from medvs.feature.camera.point3d import Point3DFeature
from medvs.feature.camera.thetau import ThetaUFeature
from medvs.feature.camera.translation import TranslationFeature
from medvs.geometry import T_from_pose
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.phantom import load_phantom

POSES = [
    ([0.0, 0.0, 0.30], [np.pi, 0.0, 0.0]),
    ([0.03, -0.02, 0.45], [2.8, 0.35, 0.25]),
    ([-0.04, 0.01, 0.25], [3.0, -0.4, -0.6]),
    ([0.01, 0.03, 0.6], [2.6, 0.1, 0.9]),
]
DESIRED = T_from_pose([0.005, 0.01, 0.35], [3.0, 0.1, -0.2])


@pytest.fixture(scope="module")
def setup():
    ph = load_phantom("planar_4dots")
    cam = Endoscope(EndoscopeParams(check_occlusion=False), ph, np.random.default_rng(0))
    return ph, cam


def make(setup, cls, **kw):
    ph, cam = setup
    f = cls(cls.Params(**kw), ph)
    if hasattr(f, "set_desired"):
        f.set_desired(cam.acquire(DESIRED, 0.0, ideal=True))
    return f


CASES = [
    (PointFeature, dict(markers=["P1", "P2", "P3", "P4"])),
    (Point3DFeature, dict(markers=["P1", "P3"], pose="ideal")),
    (DepthFeature, dict(marker="P2", pose="ideal")),
    (ThetaUFeature, dict(pose="ideal")),
    (TranslationFeature, dict(pose="ideal")),
    (TranslationFeature, dict(pose="ideal", of="object_in_camera")),
]


@pytest.mark.parametrize("cls,kw", CASES, ids=lambda c: getattr(c, "__name__", ""))
@pytest.mark.parametrize("pose", POSES)
def test_interaction_matches_finite_differences(setup, cls, kw, pose):
    f = make(setup, cls, **kw)
    cTo = T_from_pose(*pose)
    L = analytic_interaction(f, setup[1], cTo)
    Ln = numeric_interaction(f, setup[1], cTo)
    assert L.shape == (f.dim, 6)
    assert relative_error(L, Ln) < 1e-6


def test_thetau_large_rotation(setup):
    """Near θ = 170° the Lω correction term dominates: a wrong sign would show here."""
    f = make(setup, ThetaUFeature, pose="ideal")
    cTo = DESIRED @ T_from_pose([0, 0, 0], [0.0, 0.0, np.radians(170)])
    assert relative_error(analytic_interaction(f, setup[1], cTo),
                          numeric_interaction(f, setup[1], cTo)) < 1e-6


def test_point_interaction_closed_form():
    """On the optical axis at depth Z: ẋ = −vx/Z − ωy, ẏ = −vy/Z + ωx."""
    from medvs.feature.camera.point import point_interaction

    L = point_interaction(np.array([0.0]), np.array([0.0]), np.array([0.5]))
    np.testing.assert_allclose(L, [[-2, 0, 0, 0, -1, 0], [0, -2, 0, 1, 0, 0]], atol=0)
