"""Crossing points of thin objects with the ultrasound plane: L against finite differences of the
simulator's own sections and against the section-moment theory, the echo detector against the
section geometry, and the ways the feature is lost or refused."""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

from medvs.errors import ConfigError, FeatureLost
from medvs.feature.ultrasound.moments import UsCentroidFeature
from medvs.feature.ultrasound.points import UsCrossingPointsFeature, top_offset
from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.modality.ultrasound.frame import UsFrame
from medvs.sections.crossings import rod_axis
from medvs.sections.cut import plane_sections
from medvs.sections.moments import section_moments
from medvs.phantom import load_phantom
from medvs.phantom.phantom import Phantom, PhantomSpec

PIXEL = 2e-4
# Two rods 1 mm thick and 40 mm long; the second one turned and shifted, so that the pair is in
# general position (neither parallel nor in one plane).
ROD2_POSE = T_from_pose([0.006, 0.002, -0.003], [-0.3, 0.5, 0.2])


@pytest.fixture(scope="module")
def rods():
    spec = PhantomSpec(name="us_rods", meshes=[
        {"name": "block", "primitive": {"type": "box", "extents": [0.1, 0.1, 0.1]}},
        {"name": "rod1", "primitive": {"type": "cylinder", "radius": 5e-4, "height": 0.04}},
        {"name": "rod2", "primitive": {"type": "cylinder", "radius": 5e-4, "height": 0.04},
         "pose": {"t": ROD2_POSE[:3, 3].tolist(), "thetau": [-0.3, 0.5, 0.2]}}])
    return Phantom(spec, pathlib.Path("."))


def frame(phantom, cTo):
    """The section geometry a probe at ``cTo`` sees (no images)."""
    secs = {}
    for m, (mesh, _) in zip(phantom.spec.meshes, phantom.meshes()):
        s = plane_sections(mesh, cTo)
        if s:
            secs[m.name] = s
    return UsFrame(0.0, cTo, PIXEL, (256, 256), 128.0, sections=secs)


def numeric(feature, phantom, cTo, h):
    """Central differences of s, the probe moved by exp(±h e_k) in its own frame (as tests/fdcheck.py)."""
    cols = []
    for k in range(6):
        xi = np.zeros(6)
        xi[k] = h
        sp, _ = feature.measure(frame(phantom, inverse(exp_twist(xi)) @ cTo))
        sm, _ = feature.measure(frame(phantom, inverse(exp_twist(-xi)) @ cTo))
        cols.append((sp - sm) / (2 * h))
    return np.column_stack(cols)


# Rod 1 along the phantom's z; the rotation about x sets its angle to the image plane: d_z = cos α
# for α = 25°, 55°, 75° (then a turn about the probe axis and the elevation), 20–40 mm deep.
POSES = [
    ([0.004, 0.03, 0.003], [np.radians(25), 0.2, 0.1]),
    ([-0.006, 0.04, -0.005], [np.radians(55), -0.3, 0.4]),
    ([0.002, 0.02, 0.002], [np.radians(75), 0.1, -0.6]),
]

# s is a rational function of the pose (the crossing of a line with a plane), smooth, and for a
# prism mesh the section centroid is that crossing exactly: no mesh kink enters. With h = 1e-6
# (m and rad) the truncation is ~(h / 0.02 m)² ≈ 3e-9 and the round-off ~1e-16 · 0.04 m / h ≈ 4e-12
# of a row whose largest entry is ≥ 1 (the −1 of vx or vy). A sign error or a swapped term is an
# O(1) error of its row.
H = 1e-6
TOL = 1e-6


def row_errors(L, Ln):
    return np.abs(L - Ln).max(axis=1) / np.abs(Ln).max(axis=1)


@pytest.mark.parametrize("pose", POSES)
def test_interaction_matches_finite_differences_of_the_sections(rods, pose):
    f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["rod1", "rod2"]), rods)
    cTo = T_from_pose(*pose)
    s, data = f.measure(frame(rods, cTo))
    L, Ln = f.interaction(data), numeric(f, rods, cTo, H)
    assert L.shape == (4, 6) and f.labels == ["rod1_x", "rod1_y", "rod2_x", "rod2_y"]
    assert np.all(row_errors(L, Ln) < TOL), row_errors(L, Ln)
    # The out-of-plane columns are exercised: each point slides by ≥ 0.2 m/m of vz (its rod's
    # in-plane slope (a, b)), and by that times its depth with ωx.
    assert np.all(np.hypot(Ln[0::2, 2], Ln[1::2, 2]) > 0.2)
    assert np.all(np.hypot(Ln[0::2, 3], Ln[1::2, 3]) > 0.2 * 0.02)


@pytest.mark.parametrize("pose", POSES)
def test_section_centroid_is_the_axis_crossing_and_L_is_the_section_moment_one(rods, pose):
    """The centroid of a cylinder mesh's cut is its axis crossing (affine image of the polygon's
    centre), and its L from the contour normals (Mebarki 2010, us_centroid) is the line formula."""
    cTo = T_from_pose(*pose)
    fr = frame(rods, cTo)
    f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["rod1"]), rods)
    s, data = f.measure(fr)
    p0, d, _, _ = rod_axis(rods.meshes()[1][0])
    p, dc = cTo[:3, :3] @ p0 + cTo[:3, 3], cTo[:3, :3] @ d
    np.testing.assert_allclose(s, p[:2] - p[2] / dc[2] * dc[:2], rtol=0, atol=1e-12)
    c = UsCentroidFeature(UsCentroidFeature.Params(marker="rod1"), rods)
    sc, dcen = c.measure(fr)
    np.testing.assert_allclose(sc, s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.interaction(dcen), f.interaction(data), rtol=0, atol=1e-9)


def test_closed_form_cases(rods):
    """Axis along the elevation: no out-of-plane term. Axis at 45° in depth: vz moves the point
    1:1 in depth, the wrong way for a sign error."""
    f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["rod1"]), rods)
    _, data = f.measure(frame(rods, T_from_pose([0.003, 0.03, 0.002], [0, 0, 0])))
    L = f.interaction(data)
    np.testing.assert_allclose(L, [[-1, 0, 0, 0, 0, 0.03], [0, -1, 0, 0, 0, -0.003]], atol=1e-12)
    # Rod rotated by −45° about x: its direction (0, 1, 1)/√2, going deeper as z grows: a probe
    # moving along +z meets it deeper.
    _, data = f.measure(frame(rods, T_from_pose([0.0, 0.03, 0.0], [-np.pi / 4, 0, 0])))
    L = f.interaction(data)
    np.testing.assert_allclose(L[:, 2], [0, 1], atol=1e-12)
    np.testing.assert_allclose(L[1, 3:5], [0.03, 0], atol=1e-12)


def test_rod_axis_and_top_offset():
    rod = trimesh.creation.cylinder(radius=5e-4, height=0.04, sections=32)
    T = T_from_pose([0.01, -0.02, 0.003], [0.3, -0.8, 0.5])
    p0, d, r, k = rod_axis(rod.copy().apply_transform(T))
    np.testing.assert_allclose(p0, T[:3, 3], atol=1e-12)
    assert abs(abs(d @ T[:3, 2]) - 1) < 1e-12
    # A 32-gon inscribed in the circle: area and inertia about the axis a little under the disc's.
    assert 0.99 * 5e-4 < r < 5e-4 and k == pytest.approx(80, rel=0.01)
    # The top of the section: the lowest-y point of the cut polygon, from its vertices.
    cTo = T_from_pose([0.002, 0.03, 0.001], [0.7, 0.4, -0.2])
    sec = plane_sections(rod, cTo)[0]
    m = section_moments([sec], order=1)
    centre = np.array([m[1, 0], m[0, 1]]) / m[0, 0]
    lowest = sec.xy[np.argmin(sec.xy[:, 1])]
    top = top_offset(cTo[:3, 2], 5e-4)
    edge = np.hypot(*(np.roll(sec.xy, -1, axis=0) - sec.xy).T).max()
    # The polygon's lowest vertex is on the ellipse, within one edge of its lowest point, which
    # is 0.7–1.2 mm above the centre here (a sign error would put it below).
    assert top[1] < -5e-4 and abs(lowest[1] - centre[1] - top[1]) < 0.05 * abs(top[1])
    assert abs(lowest[0] - centre[0] - top[0]) < edge



def test_turning_the_plane_about_the_line_through_two_points_moves_neither(rods):
    """The rotation of the probe about the line through the two crossings is in the null space of
    the stacked L: both points lie on its axis, so the rods still cross the turned plane there
    (the DOF us_instrument_guidance leaves free)."""
    f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["rod1", "rod2"]), rods)
    cTo = T_from_pose(*POSES[1])
    s, data = f.measure(frame(rods, cTo))
    pa, pb = np.r_[s[:2], 0.0], np.r_[s[2:], 0.0]
    u = (pb - pa) / np.linalg.norm(pb - pa)
    xi = np.r_[-np.cross(u, pa), u]                  # rotation about the axis (pa, u): v = −ω × pa
    L = f.interaction(data)
    assert np.abs(L @ xi).max() < 1e-12
    # The simulator's sections agree at a finite angle, exactly (the points on the axis do not
    # move and the turned plane still holds them: round-off, ~1e-16 m), where the same 1 mrad about
    # a parallel axis 1 mm away moves them by ~1 µm.
    s1, _ = f.measure(frame(rods, inverse(exp_twist(1e-3 * xi)) @ cTo))
    off = np.r_[-np.cross(u, pa + [0, 0, 1e-3]), u]
    s2, _ = f.measure(frame(rods, inverse(exp_twist(1e-3 * off)) @ cTo))
    assert np.abs(s1 - s).max() < 1e-12 and np.abs(s2 - s).max() > 1e-7

# -- the image source: the echoes of the forceps jaws ---------------------------------------

# The scenario's probe: 5 MHz, a long pulse (bandwidth 0.3, axial σ ≈ 1 pixel), so that the
# echo's depth is resolved below a pixel (docs/scenarios/us_instrument_guidance.md).
F0_MHZ = 5.0
BANDWIDTH = 0.3


@pytest.fixture(scope="module")
def instrument():
    ph = load_phantom("us_instrument")
    return ph, Us2d(Us2dParams(depth=0.04, width=0.04, f0_mhz=F0_MHZ, bandwidth=BANDWIDTH), ph, np.random.default_rng(0))


def probe_poses(n, seed=1):
    """Probe poses around the one above the forceps (2 mm into the gel): ±3 mm, ±0.15 rad."""
    rng = np.random.default_rng(seed)
    top = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
    for _ in range(n):
        xi = np.concatenate([rng.uniform(-3e-3, 3e-3, 3) * [1, 0.3, 1], rng.uniform(-0.15, 0.15, 3)])
        yield inverse(exp_twist(xi)) @ top


def test_image_source_finds_the_jaws_where_the_sections_are(instrument):
    ph, probe = instrument
    markers = ["jaw_a", "jaw_b"]
    ideal = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=markers), ph)
    image = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=markers, source="image"), ph)
    err = []
    for cTo in probe_poses(6):
        fr = probe.acquire(cTo, 0.0)
        (s0, d0), (s1, d1) = ideal.measure(fr), image.measure(fr)
        err.append((s1 - s0).reshape(-1, 2))
        # Same model directions: the image L differs only through the measured point.
        np.testing.assert_allclose(image.interaction(d1)[:, 2], ideal.interaction(d0)[:, 2], atol=1e-12)
    err = np.concatenate(err) / PIXEL
    # Every echo within a pixel of its section's centre (the lateral PSF, λ·F# = 0.62 mm, is
    # 3 px wide: the blob's centroid interpolates between pixels), and no bias over half a pixel
    # (the spacing of the specular sources along a cut). Without the top-of-section correction
    # the echo sits r·sqrt(1 + d_y²/d_z²) ≈ 2.6 px above the centre.
    assert np.abs(err).max() < 1.0, err
    assert np.all(np.abs(err.mean(axis=0)) < 0.5), err.mean(axis=0)


def test_image_source_tracks_from_its_previous_detection_not_from_the_model(instrument):
    """After the first frame, the search starts at the last echoes: a model 3 mm off (beyond the
    2 mm window) does not move the measurement; a fresh feature, which starts from the model, is
    misled by it."""
    ph, probe = instrument
    markers = ["jaw_a", "jaw_b"]
    params = UsCrossingPointsFeature.Params(markers=markers, source="image")
    press = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
    tracker = UsCrossingPointsFeature(params, ph)
    tracker.measure(probe.acquire(press, 0.0))
    moved = T_from_pose([0.0004, 0.0002, 0], [0, 0, 0]) @ press          # 2 px, 1 px on the next frame
    truth, _ = UsCrossingPointsFeature(params, ph).measure(probe.acquire(moved, 0.1))
    wrong = probe.acquire(moved, 0.1)
    wrong.cTo = T_from_pose([0.003, 0, 0], [0, 0, 0]) @ wrong.cTo       # the model's echoes 3 mm aside
    s, _ = tracker.measure(wrong)
    np.testing.assert_allclose(s, truth, atol=1e-9)
    fresh = UsCrossingPointsFeature(params, ph)
    try:
        s_fresh, _ = fresh.measure(wrong)
        assert np.abs(s_fresh - truth).max() > 1e-3
    except FeatureLost:
        pass


def test_image_source_loses_an_echo_out_of_the_image_or_too_faint(instrument):
    ph, probe = instrument
    fr = probe.acquire(T_from_pose([-0.024, -0.002, 0], [np.pi / 2, 0, 0]), 0.0)  # jaw_a at x = −28.7 mm
    f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["jaw_a"], source="image"), ph)
    with pytest.raises(FeatureLost, match="outside the image"):
        f.measure(fr)
    fr = probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0)
    f.measure(fr)
    faint = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["jaw_a"], source="image",
                                                                   contrast_db=60.0), ph)
    with pytest.raises(FeatureLost, match="not detected"):
        faint.measure(fr)


def test_lost_when_parallel_or_not_cut(rods):
    f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["rod1"]), rods)
    with pytest.raises(FeatureLost, match="in the image plane"):
        f.measure(frame(rods, T_from_pose([0, 0.03, 0], [np.pi / 2, 0, 0])))   # the rod along y
    with pytest.raises(FeatureLost, match="not cut"):
        f.measure(frame(rods, T_from_pose([0, 0.03, 0.025], [0, 0, 0])))       # 5 mm past its end


def test_refuses_a_mesh_that_is_not_thin_or_unknown(rods):
    with pytest.raises(ConfigError, match="thin mesh"):
        UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["rod1", "block"]), rods)
    with pytest.raises(ConfigError, match="rod3"):
        UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=["rod3"]), rods)


def test_every_shipped_phantoms_primitives_are_closed_and_the_strings_are_thin():
    """A sub-millimetre cylinder built in metres lost its end caps (trimesh's absolute face tolerance):
    open, with a wrong inertia, so us_crossing_points refused crossed_strings' 0.25 mm strings as not thin."""
    from medvs.phantom import load_phantom, shipped_phantoms

    for name in shipped_phantoms():
        ph = load_phantom(name)
        for (mesh, _), spec in zip(ph.meshes(), ph.spec.meshes):
            if spec.primitive is not None:
                assert mesh.is_watertight, (name, spec.name)
    strings = load_phantom("crossed_strings")
    names = [m.name for m in strings.spec.meshes if m.name.startswith("s")]
    f = UsCrossingPointsFeature(UsCrossingPointsFeature.Params(markers=names), strings)
    assert f.dim == 2 * len(names) == 12
