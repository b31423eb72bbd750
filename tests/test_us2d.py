"""The 2D probe's B-mode slices: speckle that moves with the tissue, decorrelates out of plane, and contact."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from medvs.errors import StopRun
from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.phantom import load_phantom

#: The probe at the top of a phantom whose skin is z = 0, looking along −z, 2 mm into the tissue.
PRESS = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
PX = 0.0002


def shifted(cTo, d):
    """The phantom pose after the probe moves by ``d`` (m, probe frame)."""
    T = np.eye(4)
    T[:3, 3] = -np.asarray(d, float)
    return T @ cTo


@pytest.fixture(scope="module")
def gel_probe():
    return Us2d(Us2dParams(), load_phantom("gel_box"), np.random.default_rng(0))


def subpixel_peak(r):
    """Peak (x, y) of a correlation map, refined by a parabola through its neighbours on each axis."""
    j, i = np.unravel_index(np.argmax(r), r.shape)
    out = []
    for (a, b, c), k in (((r[j, i - 1], r[j, i], r[j, i + 1]), i), ((r[j - 1, i], r[j, i], r[j + 1, i]), j)):
        out.append(k + 0.5 * (a - c) / (a - 2 * b + c))
    return np.array(out)


@pytest.mark.parametrize("image", ["envelope", "bmode"])
@pytest.mark.parametrize("d_px", [(1.7, 1.3), (-0.4, 2.6), (3.25, -0.8)])
def test_an_in_plane_translation_moves_the_speckle_correlation_peak_with_it(gel_probe, image, d_px):
    import cv2

    a = gel_probe.acquire(PRESS, 0.0).image(image).astype(np.float32)
    d = np.array([d_px[0], d_px[1], 0.0]) * PX
    b = gel_probe.acquire(shifted(PRESS, d), 0.0).image(image).astype(np.float32)
    # A patch of plain gel (above the inclusions), searched ±8 px around where it was.
    v0, u0, n, m = 30, 100, 48, 8
    patch = a[v0:v0 + n, u0:u0 + n]
    r = cv2.matchTemplate(b[v0 - m:v0 + n + m, u0 - m:u0 + n + m], patch, cv2.TM_CCOEFF_NORMED)
    found = subpixel_peak(r) - m
    # The probe moved by +d: the tissue moved by −d in the image.
    assert np.all(np.abs(found - (-np.array(d_px))) < 0.5), (found, d_px)
    assert r.max() > 0.6


def test_the_speckle_decorrelates_monotonically_with_the_elevation_distance(gel_probe):
    sigma = gel_probe.params.elevation_fwhm / 2.3548
    ds = np.linspace(0.0, 2.0, 9) * sigma
    ref = gel_probe.acquire(PRESS, 0.0).image("envelope")[20:80, 40:216].ravel()
    rho = [np.corrcoef(ref, gel_probe.acquire(shifted(PRESS, [0, 0, d]), 0.0).image("envelope")[20:80, 40:216]
                       .ravel())[0, 1] for d in ds]
    assert rho[0] == pytest.approx(1.0)
    assert np.all(np.diff(rho) < 0), rho
    # Envelope (≈ intensity) correlation of a Gaussian two-way profile: exp(−d²/2σ²) at 1 σ, within 0.15.
    assert rho[4] == pytest.approx(np.exp(-0.5), abs=0.15), rho
    assert rho[-1] < 0.35


def test_the_same_pose_at_the_same_time_gives_the_same_image_bit_for_bit():
    ph = load_phantom("abdomen")
    a = Us2d(Us2dParams(), ph, np.random.default_rng(0)).acquire(PRESS, 0.5)
    b = Us2d(Us2dParams(), ph, np.random.default_rng(1)).acquire(PRESS, 0.5)  # another device, same tissue
    c = Us2d(Us2dParams(), ph, np.random.default_rng(0))
    c.acquire(shifted(PRESS, [0.001, 0, 0.0005]), 0.0).image("bmode")       # a frame in between
    c = c.acquire(PRESS, 0.5)
    for name in ("bmode", "envelope", "labels"):
        assert np.array_equal(a.image(name), b.image(name)) and np.array_equal(a.image(name), c.image(name))
    other = Us2d(Us2dParams(speckle_seed=7), ph, np.random.default_rng(0)).acquire(PRESS, 0.5)
    assert not np.array_equal(a.image("bmode"), other.image("bmode"))


def test_the_abdomen_slice_shows_its_tissues_as_ultrasound_does():
    """Labels where the meshes are; an anechoic vessel, a hyperechoic lesion, a shadow under the calcification."""
    probe = Us2d(Us2dParams(), load_phantom("abdomen"), np.random.default_rng(0))
    f = probe.acquire(PRESS, 0.0)
    lab, b = f.image("labels"), f.image("bmode").astype(float)
    names = probe.mesh_names
    assert set(np.unique(lab)) == set(range(1, len(names) + 1))
    assert len(f.sections["liver"]) >= 1 and len(f.sections["vessel"]) == 1
    assert f.image("envelope").dtype == np.float32 and f.image("bmode").dtype == np.uint8
    mean = {n: b[lab == i + 1].mean() for i, n in enumerate(names)}
    assert mean["vessel"] < 0.5 * mean["liver"] < mean["lesion"]
    # The column under the calcification (x = −4 mm) is darker deep down than its neighbours.
    u = int(round(f.cu - 4e-3 / PX))
    deep = slice(150, 250)
    assert b[deep, u - 3:u + 4].mean() < 0.5 * b[deep, u + 40:u + 60].mean()


def test_a_convex_probe_gives_a_fan():
    probe = Us2d(Us2dParams(geometry="convex", depth=0.04, pixel_size=0.0003), load_phantom("gel_box"),
                 np.random.default_rng(0))
    b = probe.acquire(PRESS, 0.0).image("bmode")
    H, W = b.shape
    assert b[H - 1, 0] == 0 and b[H - 1, W - 1] == 0          # outside the fan, nothing
    assert b[H // 2, W // 2] > 0 and b[H - 5, W // 2] > 0


def test_a_probe_lifted_off_the_tissue_raises_contact_lost(gel_probe):
    with pytest.raises(StopRun) as exc:
        gel_probe.acquire(shifted(PRESS, [0, -0.005, 0]), 0.0)   # 3 mm above the gel
    assert exc.value.status == "contact_lost" and "3.00 mm above" in exc.value.detail


def strict_json(path):
    def refuse(name):
        raise AssertionError(f"{name} in {path}")

    return json.loads(Path(path).read_text(), parse_constant=refuse)


def _gel_scenario(tmp_path, start_mm, desired_mm):
    """A us2d centroid scenario on the gel box, the probe at ``start_mm`` and ``desired_mm`` (t_mm)."""
    scn = {
        "name": "us_contact",
        "phantom": "gel_box",
        "device": {"type": "us2d", "rate_hz": 20.0},
        "robot": {"type": "ideal"},
        "features": [{"type": "us_centroid", "marker": "sphere"}],
        "controller": {"type": "p", "lambda": 0.5},
        "start": {"cMo": {"t_mm": start_mm, "thetau_deg": [90, 0, 0]}},
        "desired": {"cMo": {"t_mm": desired_mm, "thetau_deg": [90, 0, 0]}},
        "run": {"duration": 0.5},
    }
    path = tmp_path / "contact.yaml"
    path.write_text(yaml.safe_dump(scn))
    return path


def test_a_run_started_off_the_tissue_ends_contact_lost_without_nan(tmp_path, capsys):
    from medvs.cli import main

    path = _gel_scenario(tmp_path, [3, 3, 0], [0, -2, 0])        # the face 3 mm above the gel
    out = tmp_path / "r"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    m = strict_json(out / "metrics.json")
    assert m["status"] == "contact_lost", m
    assert "above the tissue" in m["status_detail"]


def test_a_desired_pose_off_the_tissue_is_refused_naming_desired(tmp_path, capsys):
    from medvs.cli import main

    path = _gel_scenario(tmp_path, [0, -2, 0], [0, 0, 0])        # desired: the face on the skin, no contact
    assert main(["run", str(path), "--out", str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "desired.cMo" in err and "0.00 mm above the tissue" in err and "-0.00" not in err
    assert not (tmp_path / "r").exists()


def test_snapshot_arrays_and_view(gel_probe):
    f = gel_probe.acquire(PRESS, 0.0)
    arr = gel_probe.arrays(f)
    assert {k: v.dtype.name for k, v in arr.items()} == {"bmode": "uint8", "envelope": "float32", "labels": "uint8"}

    class F:
        def markers(self):
            return ["sphere"]

        def overlay(self, frame):
            return []

    star = gel_probe.acquire(shifted(PRESS, [0.001, 0, 0]), 0.0)
    img = gel_probe.view(f, [F()], star)
    assert img.shape == f.image("bmode").shape + (3,) and img.dtype == np.uint8
    green = (img[..., 1] > 150) & (img[..., 0] < 60)
    red = (img[..., 0] > 200) & (img[..., 1] < 60)
    assert green.sum() > 50 and red.sum() > 50
    out = np.zeros(1)
    gel_probe.log_values(f, [], out)
    assert gel_probe.log_columns([]) == ["contact_mm"] and out[0] == pytest.approx(2.0)


def test_the_scatterers_are_fixed_in_the_tissue_whatever_the_plane_orientation():
    """Across a 45° tilt the lattice is walked along another phantom axis: the same cells, the same scatterers."""
    from scipy.spatial import cKDTree

    from medvs.geometry import rotation_from_rpy

    probe = Us2d(Us2dParams(), load_phantom("gel_box"), np.random.default_rng(0))
    model = probe.model

    def tissue_points(cTo):
        X, Y, Z, _bits, inside = model.scatterers(cTo)
        pc = np.column_stack([X, Y, Z]).astype(float)[inside]
        return (pc - cTo[:3, 3]) @ cTo[:3, :3], pc      # phantom frame, probe frame

    poses = []
    for tilt in (np.radians(44.0), np.radians(46.0)):
        T = np.eye(4)
        T[:3, :3] = rotation_from_rpy([0.0, tilt, 0.0])   # about the probe's axial direction
        poses.append(T @ PRESS)
    (o1, _), (o2, _) = tissue_points(poses[0]), tissue_points(poses[1])
    # The points of the first slab that lie well inside the second one.
    assert [int(np.argmax(np.abs(T[2, :3]))) for T in poses] == [1, 0]   # columns along y, then x
    q = o1 @ poses[1][:3, :3].T + poses[1][:3, 3]
    both = (np.abs(q[:, 2]) < 0.5 * model.reach) & (np.abs(q[:, 0]) < 0.015) & (q[:, 1] > 0.005) \
        & (q[:, 1] < 0.045)
    assert both.sum() > 1000
    dist, _ = cKDTree(o2).query(o1[both])
    assert dist.max() < 1e-6, dist.max()


@pytest.mark.parametrize("geometry", ["linear", "convex"])
@pytest.mark.parametrize("dx", [0.0, 0.006])
def test_the_strings_image_where_they_cross_the_plane(geometry, dx):
    """Scan conversion: each string of crossed_strings (15, 25, 35 mm under the skin) is a bright dot there."""
    kw = {"geometry": geometry, "depth": 0.04} if geometry == "convex" else {}
    probe = Us2d(Us2dParams(**kw), load_phantom("crossed_strings"), np.random.default_rng(0))
    f = probe.acquire(shifted(PRESS, [dx, 0, 0]), 0.0)
    env = f.image("envelope")
    for y in (0.013, 0.023, 0.033):                       # the probe face is 2 mm under the skin
        v = int(round(y / f.pixel_size))
        win = env[v - 15:v + 15]
        j, i = np.unravel_index(np.argmax(win), win.shape)
        assert win.max() > 5 * np.median(env[env > 0])
        found = f.to_metric(np.array([[i, v - 15 + j]], float))[0]
        assert np.allclose(found, [-dx, y], atol=0.0005), (found, y)


def test_a_run_shows_the_slices_it_started_and_ended_on(tmp_path):
    """plots/bmode.png: start and end B-mode panels with the features drawn (the ROI box in green)."""
    import matplotlib.image as mpimg
    from medvs.cli import main

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "us_intensity_positioning.yaml"
    assert main(["run", str(scenario), "--out", str(tmp_path / "r"), "--quiet", "--set", "run.duration=0.1"]) == 0
    img = mpimg.imread(tmp_path / "r" / "plots" / "bmode.png")[..., :3]
    green = (img[..., 1] > 0.6) & (img[..., 0] < 0.3) & (img[..., 2] < 0.3)
    grey = (np.abs(img[..., 0] - img[..., 1]) < 0.02) & (img[..., 0] > 0.2) & (img[..., 0] < 0.9)
    assert green.sum() > 200 and grey.sum() > 50_000
