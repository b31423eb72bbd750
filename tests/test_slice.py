"""The CT/MRI slice device: frame conventions, partial volume against its closed form, rod points
from the image against the section geometry, the ways a rod is lost, seeding and validation."""
import pathlib

import numpy as np
import pytest
from pydantic import ValidationError

pytest.importorskip("trimesh")
pytest.importorskip("cv2")

from medvs.errors import FeatureLost
from medvs.geometry import T_from_pose
from medvs.modality.slice.scanner import Slice, SliceParams
from medvs.modality.slice.frame import SliceFrame, rod_crossing
from medvs.phantom import load_phantom
from medvs.phantom.phantom import Phantom, PhantomSpec

RADIUS = 1e-3


def one_rod(thetau):
    """A phantom of one rod (2 mm across, 60 mm long, CT 2000) in air, its axis turned by ``thetau`` from z."""
    spec = PhantomSpec(name="one_rod", meshes=[
        {"name": "rod", "primitive": {"type": "cylinder", "radius": RADIUS, "height": 0.06},
         "pose": {"thetau": list(thetau)}, "tissue": {"ct_number": 2000.0}}])
    return Phantom(spec, pathlib.Path("."))


@pytest.fixture(scope="module")
def phantoms():
    return {name: load_phantom(name) for name in ("z_frame", "n_localizer")}


def test_pixels_and_metres_are_inverse_and_centred():
    f = SliceFrame(0.0, np.eye(4), 5e-4, (120, 160))
    uv = np.array([[79.5, 59.5], [0.0, 0.0], [159.0, 119.0]])
    xy = f.to_metric(uv)
    assert np.allclose(xy[0], 0.0)                              # the centre of the image is x = y = 0
    assert np.allclose(xy[1], [-0.03975, -0.02975])             # column 0 is −x, row 0 is −y
    assert np.allclose(f.to_pixels(xy), uv, atol=1e-12)


def test_a_rod_is_drawn_where_its_axis_crosses_the_plane():
    # A rod along z at (x, y) = (10, −5) mm: its blob centroid sits on that point's pixel.
    scanner = Slice(SliceParams(noise=0.0), one_rod([0, 0, 0]), np.random.default_rng(0))
    f = scanner.acquire(T_from_pose([0.010, -0.005, 0.0], [0, 0, 0]), 0.0)
    u, v = f.to_pixels(np.array([[0.010, -0.005]]))[0]
    img = f.image("slice") + 1000.0
    vv, uu = np.indices(img.shape)
    assert abs((img * uu).sum() / img.sum() - u) < 0.05 and abs((img * vv).sum() / img.sum() - v) < 0.05
    assert f.image("labels")[int(round(v)), int(round(u))] == 1 and f.image("labels")[0, 0] == 0


@pytest.mark.parametrize("tilt_deg", [30.0, 50.0])
@pytest.mark.parametrize("thickness", [0.002, 0.005])
def test_an_oblique_rod_is_smeared_by_the_slice_thickness(tilt_deg, thickness):
    # A rod tilted by θ about x crosses the slab along y: its section is an ellipse of semi-axis
    # r / cos θ along y (variance r² / (4 cos² θ)), smeared uniformly over T tan θ (variance
    # T² tan² θ / 12); along x the variance stays r² / 4. Intensity-weighted, noise-free.
    th = np.radians(tilt_deg)
    scanner = Slice(SliceParams(noise=0.0, thickness=thickness, pixel_size=2.5e-4, width=0.04, height=0.04),
                    one_rod([th, 0, 0]), np.random.default_rng(0))
    f = scanner.acquire(np.eye(4), 0.0)
    w = f.image("slice").astype(float) + 1000.0
    vv, uu = np.indices(w.shape)
    m = w.sum()
    var_u = ((uu - (w * uu).sum() / m) ** 2 * w).sum() / m * f.pixel_size ** 2
    var_v = ((vv - (w * vv).sum() / m) ** 2 * w).sum() / m * f.pixel_size ** 2
    pix2 = f.pixel_size ** 2 / 12                                # the pixel's own box
    want_v = RADIUS ** 2 / (4 * np.cos(th) ** 2) + thickness ** 2 * np.tan(th) ** 2 / 12 + pix2
    want_u = RADIUS ** 2 / 4 + pix2
    # 3 %: the 32-gon section and the fine grid; ignoring the smear (a thin slice) errs by 25 … 400 %.
    assert var_v == pytest.approx(want_v, rel=0.03)
    assert var_u == pytest.approx(want_u, rel=0.03)
    # The blob holds the rod's section area, c · π r² / cos θ, whatever the smear.
    assert m * f.pixel_size ** 2 / 3000.0 == pytest.approx(np.pi * RADIUS ** 2 / np.cos(th), rel=0.01)


POSES = [T_from_pose([0.0, 0.0, 0.002], [0, 0, 0]),
         T_from_pose([0.001, -0.002, 0.005], [0.2, -0.15, 0.1]),       # 14° obliquity
         T_from_pose([-0.002, 0.001, -0.002], [-0.35, 0.25, -0.3]),    # 25°
         T_from_pose([0.0015, 0.0005, 0.001], [0.0, 0.5, 0.0])]        # 29° about y
# (The diagonals then cross the slice at 20 … 74° from its normal, all rods within 22 mm of the centre.)


@pytest.mark.parametrize("name", ["z_frame", "n_localizer"])
def test_image_rod_points_are_within_a_third_of_a_pixel_of_the_ideal_ones(phantoms, name):
    ph = phantoms[name]
    scanner = Slice(SliceParams(width=0.1, height=0.1, noise=20.0), ph, np.random.default_rng(1))
    names = sorted(scanner.axes)
    assert len(names) == {"z_frame": 7, "n_localizer": 9}[name]
    worst = 0.0
    for cTo in POSES:
        f = scanner.acquire(cTo, 0.0)
        ideal = f.rod_points(names, "ideal")
        model, _ = f.model_points(names)
        # The section centroid is the axis crossing (a prism's section is an affine image of its base).
        assert np.abs(ideal - model).max() < 1e-9
        worst = max(worst, np.abs(f.rod_points(names, "image") - ideal).max() / f.pixel_size)
    assert worst < 0.3


def test_rod_crossing_closed_form():
    # The axis through (0, 0, 5 mm) along (1, 0, 1)/√2 meets z = 0 at x = −5 mm; cTo moves it.
    cTo = T_from_pose([0.001, 0.002, 0.0], [0, 0, 0])
    xy, d = rod_crossing(cTo, np.array([0.0, 0.0, 0.005]), np.array([1.0, 0.0, 1.0]) / np.sqrt(2))
    assert np.allclose(xy, [-0.004, 0.002]) and np.allclose(d, [2 ** -0.5, 0, 2 ** -0.5])


def test_a_rod_out_of_the_slice_or_parallel_to_it_is_lost(phantoms):
    ph = phantoms["z_frame"]
    scanner = Slice(SliceParams(thickness=0.001), ph, np.random.default_rng(0))
    # A 1 mm slab 29.3 mm up the frame: past the diagonals' ends (their end caps reach z = 28.7 mm),
    # still across the corner rods (up to 30 mm).
    f = scanner.acquire(T_from_pose([0, 0, -0.0293], [0, 0, 0]), 0.0)
    with pytest.raises(FeatureLost, match="z2"):
        f.rod_points(["z1", "z2"], "ideal")
    # From the image, a first slice labels its blobs by the whole frame's pattern: four corner
    # blobs for seven rods cannot be labelled. A tracker (previous detections) keeps z1 and z3.
    with pytest.raises(FeatureLost, match="4 blobs in the slice for the frame's 7 rods"):
        f.rod_points(["z1", "z3"], "image")
    seen = f.rod_points(["z1", "z3"], "ideal")
    assert np.abs(f.rod_points(["z1", "z3"], "image", previous=seen) - seen).max() < 0.3 * f.pixel_size
    with pytest.raises(FeatureLost, match="rod z2: not seen"):    # its track 15 mm from every blob
        f.rod_points(["z1", "z2"], "image", previous=np.vstack([seen[0], seen[0] + [0.015, 0.0]]))
    with pytest.raises(FeatureLost, match="merged"):              # two tracks on one blob
        f.rod_points(["z1", "z3"], "image", previous=np.vstack([seen[0], seen[0] + [0.001, 0.0]]))
    # Turned 90° about x: the corner rods lie in the slice plane.
    f = scanner.acquire(T_from_pose([0, 0, 0], [np.pi / 2, 0, 0]), 0.0)
    with pytest.raises(FeatureLost, match="slice plane"):
        f.rod_points(["z1"], "ideal")
    with pytest.raises(FeatureLost, match="blobs in the slice"):
        f.rod_points(["z1"], "image")


def test_a_prediction_too_far_from_every_blob_loses_the_rod(phantoms):
    scanner = Slice(SliceParams(gate=0.002), phantoms["z_frame"], np.random.default_rng(0))
    f = scanner.acquire(np.eye(4), 0.0)
    good = f.rod_points(["z1", "z2"], "image")
    assert np.allclose(f.rod_points(["z1", "z2"], "image", previous=good + 0.001), good)   # 1.4 mm off
    with pytest.raises(FeatureLost, match="not seen"):
        f.rod_points(["z1", "z2"], "image", previous=good + [[0.0025, 0.0], [0.0, 0.0]])


def test_noise_is_seeded_and_ideal_frames_have_none(phantoms):
    ph = phantoms["z_frame"]
    a = Slice(SliceParams(noise=15.0), ph, np.random.default_rng(7)).acquire(np.eye(4), 0.0).image("slice")
    b = Slice(SliceParams(noise=15.0), ph, np.random.default_rng(7)).acquire(np.eye(4), 0.0).image("slice")
    clean = Slice(SliceParams(noise=15.0), ph, np.random.default_rng(7)).acquire(np.eye(4), 0.0, ideal=True)
    assert np.array_equal(a, b)
    resid = a - clean.image("slice")
    assert resid.std() == pytest.approx(15.0, rel=0.05) and abs(resid.mean()) < 1.0
    assert clean.image("display").dtype == np.uint8
    assert Slice(SliceParams(), ph, np.random.default_rng(0)).arrays(clean).keys() == {"slice", "labels"}


@pytest.mark.parametrize("bad", [{"pixel_size": 0.004, "width": 0.02}, {"width": 1.0}, {"window": [100, 0]},
                                 {"thickness": 0.0}, {"noise": -1.0}, {"colour": 1}, {"fiducial_up": [0, 0, 0]}])
def test_bad_parameters_are_refused(bad):
    with pytest.raises(ValidationError):
        SliceParams(**bad)
