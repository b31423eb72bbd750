"""The rod-point feature of the slice modality: L against finite differences of the simulator's own
slices (section geometry and rendered images), the frame-to-frame track, and what is refused."""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import numpy as np
import pytest

pytest.importorskip("trimesh")
pytest.importorskip("cv2")

from fdcheck import analytic_interaction, numeric_interaction, relative_error

from medvs.errors import ConfigError, FeatureLost
from medvs.feature.slice.rod_points import RodPointsFeature
from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.modality.slice.scanner import Slice, SliceParams
from medvs.phantom import load_phantom

Z_RODS = ["z1", "z2", "z3", "z4", "z5", "z6", "z7"]
N_RODS = ["n1a", "n1d", "n1b", "n2a", "n2d", "n2b", "n3a", "n3d", "n3b"]
# General poses: the slice tilted 9 … 20° and turned, so that every column of L is exercised.
POSES = [T_from_pose([0.002, -0.001, -0.004], [0.15, -0.1, 0.2]),
         T_from_pose([-0.003, 0.002, 0.006], [-0.2, 0.3, -0.1])]


@pytest.fixture(scope="module")
def phantoms():
    return {"z_frame": load_phantom("z_frame"), "n_localizer": load_phantom("n_localizer")}


def feature(ph, rods, source):
    return RodPointsFeature(RodPointsFeature.Params(markers=rods, source=source), ph)


@pytest.mark.parametrize("name,rods", [("z_frame", Z_RODS), ("n_localizer", N_RODS)])
@pytest.mark.parametrize("k", range(len(POSES)))
def test_L_matches_finite_differences_of_the_section_geometry(phantoms, name, rods, k):
    ph = phantoms[name]
    f = feature(ph, rods, "ideal")
    scanner = Slice(SliceParams(width=0.1, height=0.1), ph, np.random.default_rng(0))
    L = analytic_interaction(f, scanner, POSES[k])
    Ln = numeric_interaction(f, scanner, POSES[k], h=1e-6)
    # 1e-6: the central difference's h² term on 30 mm lever arms; a wrong sign is an error of 2.
    assert relative_error(L, Ln) < 1e-6
    assert np.linalg.matrix_rank(L, tol=1e-3 * np.abs(L).max()) == 6


@pytest.mark.parametrize("name,rods", [("z_frame", Z_RODS), ("n_localizer", N_RODS)])
def test_L_matches_finite_differences_of_the_rendered_slices(phantoms, name, rods):
    # The blob centroids of noise-free slices (the pixel grid makes them only piecewise smooth):
    # steps of 0.7 mm (1.4 pixels: no whole-pixel shift) and 0.03 rad move the points by
    # 0.7 … 2 mm each way, so the centroids' error (< 0.05 px, test_slice.py) is ≤ 4 % of the
    # difference (≤ 2 % seen). Every frame is at t = 0: each is searched from the model, no track.
    ph = phantoms[name]
    f = feature(ph, rods, "image")
    scanner = Slice(SliceParams(width=0.1, height=0.1), ph, np.random.default_rng(0))
    cTo = POSES[0]
    _, data = f.measure(scanner.acquire(cTo, 0.0, ideal=True))
    L = f.interaction(data)

    steps = np.array([7e-4, 7e-4, 7e-4, 3e-2, 3e-2, 3e-2])
    Ln = np.empty_like(L)
    for j in range(6):
        xi = np.zeros(6)
        xi[j] = steps[j]
        sp, _ = f.measure(scanner.acquire(inverse(exp_twist(xi)) @ cTo, 0.0, ideal=True))
        sm, _ = f.measure(scanner.acquire(inverse(exp_twist(-xi)) @ cTo, 0.0, ideal=True))
        Ln[:, j] = (sp - sm) / (2 * steps[j])
    # Column by column, relative to the column's size: 5 %; a sign error would be 200 %.
    for j in range(6):
        assert np.abs(L[:, j] - Ln[:, j]).max() < 0.05 * np.abs(Ln[:, j]).max(), j


def test_interaction_rows_are_the_crossing_formula(phantoms):
    # The corner rods of the Z-frame are normal to the slice: (a, b) = 0, a planar point's rows.
    f = feature(phantoms["z_frame"], ["z1"], "ideal")
    scanner = Slice(SliceParams(), phantoms["z_frame"], np.random.default_rng(0))
    s, data = f.measure(scanner.acquire(T_from_pose([0.001, 0.002, 0.0], [0, 0, 0]), 0.0))
    x, y = s
    assert np.allclose(f.interaction(data), [[-1, 0, 0, 0, 0, y], [0, -1, 0, 0, 0, -x]], atol=1e-12)


def test_the_track_follows_the_blobs_and_is_lost_beyond_the_gate(phantoms):
    ph = phantoms["z_frame"]
    f = feature(ph, Z_RODS, "image")
    scanner = Slice(SliceParams(gate=0.002), ph, np.random.default_rng(0))
    s0, _ = f.measure(scanner.acquire(np.eye(4), 0.0))
    s1, _ = f.measure(scanner.acquire(T_from_pose([0.0015, 0.0, 0.0], [0, 0, 0]), 0.2))      # 1.5 mm on
    assert np.abs((s1 - s0).reshape(-1, 2) - [0.0015, 0.0]).max() < 0.3 * scanner.params.pixel_size
    with pytest.raises(FeatureLost, match="not seen"):                                       # 3 mm jump
        f.measure(scanner.acquire(T_from_pose([0.0045, 0.0, 0.0], [0, 0, 0]), 0.4))
    # A frame seen again (a plot) or the desired frame is searched from the model: found.
    f.set_desired(star := scanner.acquire(T_from_pose([0.0045, 0.0, 0.0], [0, 0, 0]), 0.4, ideal=True))
    assert f.measure(star)[0].shape == (14,)


def test_a_mesh_that_is_not_a_rod_is_refused(phantoms):
    with pytest.raises(ConfigError, match="mount"):
        feature(phantoms["z_frame"], ["z1", "mount"], "ideal")
    with pytest.raises(ConfigError, match="z9"):
        feature(phantoms["z_frame"], ["z9"], "ideal")
