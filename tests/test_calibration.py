"""Lab 5: checkerboard corners, camera calibration and hand-eye calibration from rendered views, medvs calibrate."""
from pathlib import Path

import numpy as np
import pytest

from medvs.calibration.board import BOARD
from medvs.calibration.calibrate import board_views, calibrate, fill_scale, render_view
from medvs.calibration.command import calibration_warnings
from medvs.cli import main
from medvs.geometry import T_from_pose, inverse, thetau_from_rotation
from medvs.modality.camera.model import CameraModel
from medvs.phantom import load_phantom, shipped_phantoms
from medvs.scene.scene import PhantomScene

ROOT = Path(__file__).resolve().parents[1]
LENS = CameraModel(300, 300, 160, 120, 320, 240, (-0.25, 0.08, 0.001, -0.002, 0.0))
# A mount far from the identity: a convention error (eMc for cMe) would be off by 30° and 60 mm.
EMC = T_from_pose([0.01, -0.02, 0.03], np.radians([5.0, -8.0, 12.0]))


def test_shipped_board_is_the_board_of_the_code():
    assert shipped_phantoms()["checkerboard"].read_text() == BOARD.phantom_yaml()


@pytest.fixture(scope="module")
def scene():
    return PhantomScene(load_phantom("checkerboard"))


def test_corners_are_found_in_the_boards_order(scene):
    """Views rolled by 0 and 180° about the optical axis, and tilted ones: OpenCV's numbering is made the board's."""
    views = [T_from_pose([0, 0, 0.25], [np.pi, 0, 0]), T_from_pose([0, 0, 0.25], [0, np.pi, 0])]
    views += board_views(LENS, 6, np.random.default_rng(3))
    found = 0
    for cTo in views:
        uv = BOARD.find_corners(render_view(scene, LENS, cTo))
        if uv is None:   # (OpenCV misses a steep view now and then: calibrate skips it)
            continue
        found += 1
        true = LENS.project(BOARD.object_points() @ cTo[:3, :3].T + cTo[:3, 3])
        # One square is ≥ 15 px: a wrongly numbered grid is off by that much.
        assert np.abs(uv - true).max() < 0.5
    assert found >= 6


@pytest.fixture(scope="module")
def lens_cal():
    return calibrate(LENS, EMC, n_views=15, seed=0)


def test_calibration_recovers_the_intrinsics(lens_cal):
    err = lens_cal.intrinsics_error()
    assert lens_cal.views == 15
    assert abs(err["fx_rel"]) < 0.005 and abs(err["fy_rel"]) < 0.005      # the 0.5 %
    # The principal point within 0.5 % of the focal length: the optical axis within 0.3°.
    assert abs(err["cx_px"]) < 0.005 * 300 and abs(err["cy_px"]) < 0.005 * 300
    # Corners found to ≈ 0.1 px: the re-projection RMS is of that size, not of a pixel.
    assert lens_cal.rms_px < 0.3


def test_calibrated_lens_maps_the_image_like_the_true_one(lens_cal):
    """k1 and k2 trade against each other; what matters is the ray of each pixel where the board was seen.

    (The views' corners span 25–295 × 21–208 px; beyond, the polynomial is extrapolated.)
    """
    est = CameraModel(*lens_cal.K[[0, 1, 0, 1], [0, 1, 2, 2]], 320, 240, tuple(lens_cal.dist))
    u, v = np.meshgrid(np.arange(30, 290, 8.0), np.arange(25, 205, 8.0))
    uv = np.column_stack([u.ravel(), v.ravel()])
    xy = est.normalize(uv)
    back = LENS.project(np.column_stack([xy, np.ones(len(xy))]))
    assert np.abs(back - uv).max() < 1.0
    # Believing a pinhole instead is off by several pixels.
    pinhole = CameraModel(300, 300, 160, 120, 320, 240)
    assert np.abs(LENS.project(np.column_stack([pinhole.normalize(uv), np.ones(len(uv))])) - uv).max() > 5


@pytest.mark.parametrize("method", ["tsai", "park"])
def test_hand_eye_recovers_the_mount(lens_cal, method):
    rot_deg, t_mm = lens_cal.hand_eye_error(method)
    assert rot_deg < 0.5 and t_mm < 2.0
    # The estimate is eMc (the camera in the effector frame), not its inverse.
    wrong = inverse(EMC) @ inverse(lens_cal.eMc[method])
    assert np.degrees(np.linalg.norm(thetau_from_rotation(wrong[:3, :3]))) > 20


def test_calibrate_command_feeds_a_run(tmp_path, capsys):
    from medvs.scenario.layout import layout
    from medvs.scenario.load import load_scenario

    scn_file = ROOT / "scenarios" / "pbvs.yaml"
    mount = ["mount.eMc.t_mm=[10,-20,30]", "mount.eMc.rpy_deg=[5,-8,12]"]
    args = [a for kv in mount for a in ("--set", kv)]
    assert main(["calibrate", str(scn_file), "--out", str(tmp_path / "cal"), "--views", "8", *args]) == 0
    out = capsys.readouterr()
    assert "hand-eye (tsai)" in out.out and "warning" not in out.err
    assert (tmp_path / "cal" / "views.png").stat().st_size > 0
    import yaml

    report = yaml.safe_load((tmp_path / "cal" / "calibration.yaml").read_text())
    kv = (tmp_path / "cal" / "overrides.txt").read_text().splitlines()
    scn = load_scenario(scn_file, mount + kv)
    b = scn.device.believed
    est = report["estimated"]
    # overrides.txt rounds to 1e-4 px and 1e-7 of a coefficient, far below what the calibration resolves.
    assert np.allclose([b.fx, b.fy, b.cx, b.cy], [est["fx"], est["fy"], est["cx"], est["cy"]], rtol=0, atol=5e-5)
    assert np.allclose(b.distortion, est["distortion"], rtol=0, atol=5e-8)
    # The run believes eMc · error: the hand-eye estimate.
    place = layout(scn).placements["device"]
    eMc_hat = place.pose.T() @ place.error.T()
    tsai = est["eMc"]["tsai"]
    assert np.allclose(eMc_hat[:3, 3] * 1e3, tsai["t_mm"], atol=1e-5)
    assert np.allclose(np.degrees(thetau_from_rotation(eMc_hat[:3, :3])), tsai["thetau_deg"], atol=1e-5)


def test_calibrated_run_drops_the_scenarios_given_calibration_error(tmp_path, capsys):
    """pbvs_calibration_error gives a focal +10 %: the calibrated run believes the estimate, not 1.1 × it."""
    from medvs.modality.camera.endoscope import Endoscope

    scn_file = ROOT / "scenarios" / "pbvs_calibration_error.yaml"
    assert main(["calibrate", str(scn_file), "--out", str(tmp_path / "cal"), "--views", "8", "--quiet"]) == 0
    kv = (tmp_path / "cal" / "overrides.txt").read_text().splitlines()
    assert main(["run", str(scn_file), "--out", str(tmp_path / "run"), "--quiet",
                 *[a for x in kv for a in ("--set", x)]]) == 0
    import json

    from medvs.scenario.load import load_scenario

    scn = load_scenario(scn_file, kv)
    b = scn.device.believed
    cam = Endoscope(scn.device, load_phantom("planar_4dots"), np.random.default_rng(0))
    assert (cam.camera_hat.fx, cam.camera_hat.fy) == (b.fx, b.fy)
    # The calibration bound, fx within 0.5 %, scales the 300 mm final depth by as much: ≤ 1.5 mm
    # (the given +10 % leaves 300 (1 − 1/1.1) = 27.3 mm).
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["final_pose_error_mm"] < 300 * 0.005


@pytest.mark.parametrize("f", [120.0, 1000.0])
def test_views_follow_the_focal_length(f):
    """A wide (106° across) and a narrow (18°) lens: the views stand where the board fills the image as much.

    Views at the default's fixed 0.17–0.3 m found the board in 4 of 15 at f = 120 px (fx −17 %), in none at
    f = 1000 px.
    """
    cam = CameraModel(f, f, 160, 120, 320, 240)
    cal = calibrate(cam, EMC, n_views=15, seed=0)
    assert 2 * cal.views >= 15
    # The 0.5 %, for a field of view at least the default's; a narrower one weakens the perspective that
    # pins f down in proportion to f / width (fill_scale).
    err = cal.intrinsics_error()
    assert max(abs(err["fx_rel"]), abs(err["fy_rel"])) < 0.005 * max(1.0, fill_scale(cam))
    assert cal.rms_px < 0.3   # corners to ≈ 0.1 px, as at the default focal
    # The narrow lens's principal point is loose (OpenCV's σ ≈ 4 px for cx): said, though the RMS looks fine.
    words = calibration_warnings(cal, 15, (320, 240))
    assert (any("cx, cy" in w for w in words)) == (f == 1000)


def test_loose_parameters_are_judged_by_their_shift_at_the_image_corner():
    """σ_k2 = 0.01 at f = 300 px, corner radius r = 200/300: f r⁵ σ = 0.40 px, below 1 px; σ_k2 = 0.03 is 1.2 px."""
    from types import SimpleNamespace

    K = np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]])
    tight, loose = (SimpleNamespace(rms_px=0.1, views=15, K=K, std=np.r_[0.1, 0.1, 0.2, 0.2, 0.001, s, 0, 0, 0])
                    for s in (0.01, 0.03))
    assert calibration_warnings(tight, 15, (320, 240)) == []
    assert "k2 (1.2 px)" in calibration_warnings(loose, 15, (320, 240))[0]


def _calibrate_image(tmp_path, capsys, w, h):
    size = [f"device.intrinsics.width={w}", f"device.intrinsics.height={h}", f"device.intrinsics.cx={w / 2}",
            f"device.intrinsics.cy={h / 2}"]
    code = main(["calibrate", str(ROOT / "scenarios" / "pbvs.yaml"), "--out", str(tmp_path / "c"), "--quiet",
                 *[a for kv in size for a in ("--set", kv)]])
    return code, capsys.readouterr().err


def test_too_few_views_is_a_config_error(tmp_path, capsys):
    """64 × 48 px: a square is ≈ 4 px, OpenCV finds no board; the user is told what to change (exit 2, not 3)."""
    code, err = _calibrate_image(tmp_path, capsys, 64, 48)
    assert code == 2 and "device.intrinsics, --views" in err and "0 of 15 views" in err


def test_a_poor_calibration_is_warned_about(tmp_path, capsys):
    """128 × 96 px: the board is found in 7 of 15 views, 2.4 px RMS, fx −43 %, every parameter loose: printed,
    and in calibration.yaml."""
    import yaml

    code, err = _calibrate_image(tmp_path, capsys, 128, 96)
    assert code == 0
    assert "warning: calibrate: re-projection RMS" in err and "views (< half)" in err and "loosely" in err
    assert len(yaml.safe_load((tmp_path / "c" / "calibration.yaml").read_text())["warnings"]) == 3


def test_calibrate_says_what_it_leaves_out(tmp_path, capsys):
    """stereo_ibvs: the reference camera alone is calibrated, from noise-free views; the printout says both."""
    scn_file = ROOT / "scenarios" / "stereo_ibvs.yaml"
    assert main(["calibrate", str(scn_file), "--out", str(tmp_path / "c"), "--views", "4",
                 "--set", "devices.left.pixel_noise=0.5"]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if "noise-free" in line)
    assert "pixel_noise 0.5 px" in line and "only left is calibrated (right: as in the scenario)" in line
    kv = (tmp_path / "c" / "overrides.txt").read_text()
    assert "devices.left." in kv and "devices.right." not in kv


@pytest.mark.parametrize("extra, field", [
    (["--set", "mount.type=eye_to_hand"], "mount.type"),
    (["--views", "2"], "--views"),
])
def test_calibrate_refuses_what_it_cannot_calibrate(tmp_path, capsys, extra, field):
    assert main(["calibrate", str(ROOT / "scenarios" / "pbvs.yaml"), "--out", str(tmp_path / "c"), *extra]) == 2
    assert field in capsys.readouterr().err


def test_calibrate_needs_an_endoscope(tmp_path, capsys):
    us = next(p for p in sorted((ROOT / "scenarios").glob("*.yaml")) if "type: us2d" in p.read_text())
    assert main(["calibrate", str(us), "--out", str(tmp_path / "c")]) == 2
    assert "an endoscope" in capsys.readouterr().err
