"""The laser pointer of paper 004: its spot, its depth, its interaction matrix, the switching law's stages."""
import csv
from pathlib import Path

import numpy as np
import pytest

from medvs.errors import FeatureLost
from medvs.feature.camera.laser_spot import LaserSpotFeature
from medvs.feature.camera.point import PointFeature
from medvs.geometry import T_from_pose, homogeneous, inverse, rotation_from_rpy
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.modality.camera.laser import LaserParams, draw_spot, find_spot
from medvs.phantom import load_phantom
from medvs.status import FAILED
from scenarios_util import simulate
from shipped import shipped

#: The exact-colour image: these tests are about geometry (lit images: tests/test_robust_extraction.py).
FLAT = {"model": "flat"}

ROOT = Path(__file__).resolve().parents[1]
PAPER_CAMERA = {"fx": 813.5, "fy": 813.5, "cx": 326, "cy": 228, "width": 640, "height": 480}
#: Camera poses above the part: tilted, turned, 30–55 mm away, the spot on the plate or the platform.
POSES = [homogeneous(rotation_from_rpy([np.pi + a, b, c]), [x, y, z]) for x, y, z, a, b, c in
         [(-5e-3, 0, 0.04, 0, 0, 0.2), (3e-3, -4e-3, 0.05, 0.1, -0.05, 1.0), (8e-3, 6e-3, 0.035, -0.15, 0.1, -2.0),
          (-0.01, 0.01, 0.055, 0.2, 0.2, 2.5), (0.0, -0.02, 0.03, -0.1, -0.2, -0.7)]]


def camera(tilt=0.0, intrinsics=PAPER_CAMERA, side=1, **kw):
    laser = LaserParams(tilt=tilt, side=side)
    return Endoscope(EndoscopeParams(intrinsics=intrinsics, laser=laser, **kw), load_phantom("laser_part"),
                     np.random.default_rng(0))


@pytest.mark.parametrize("side", [1, -1])
def test_laser_depth_matches_the_ray_cast_truth(side):
    cam = camera(side=side)
    for cTo in POSES:
        f = cam.acquire(cTo, 0.0)
        assert f.laser.px is not None
        assert f.laser_depth() == pytest.approx(f.laser.P[2], abs=1e-9)   # m; a sign error in β is ≥ 1 mm off


def test_the_coplanar_spot_runs_on_a_line_through_the_principal_point():
    """Paper §III.B: with the beam in the x–z plane, v = c_y whatever the motion; tilted 3°, it leaves the line."""
    for tilt, on_line in ((0.0, True), (np.radians(3.0), False)):
        cam = camera(tilt)
        v = np.array([cam.acquire(cTo, 0.0).laser.px[1] for cTo in POSES])
        off = np.abs(v - PAPER_CAMERA["cy"])
        assert (off.max() < 1e-6) if on_line else (off.min() > 1.0), (tilt, off)


def _sight_meets_beam(x, d, alpha, side):
    """Depth (m) where the line of sight (x, 0, 1) t meets the beam o + s u in the x–z plane, or None:
    the 2 × 2 system t (x, 1) − s (u_x, u_z) = (o_x, 0), solved directly, independent of Laser.depth."""
    A = np.array([[x, side * np.cos(alpha)], [1.0, -np.sin(alpha)]])
    t, s = np.linalg.solve(A, [side * d, 0.0])
    return t if t > 0 and s > 0 else None


def test_table_one_bad_pointer_triangulates_only_with_the_pointer_on_minus_x():
    """Paper 004's Table I, bad values (c = (384, 288) px, f = 7.2 mm, d = 6 mm, α = 76°) at its 123 mm.

    On +x the believed line of sight and beam part in front of the camera: no depth, and the
    corners' laser depth is refused (not a NaN); on −x they meet, ≈ 65 mm (biased, not lost).
    """
    bad = {"fx": PAPER_CAMERA["fx"] * 7.2 / 6.02, "cx": 384}
    cTo = T_from_pose([0, 0, 0.123], [np.pi, 0, 0])
    for side in (1, -1):
        cam = Endoscope(EndoscopeParams(intrinsics=PAPER_CAMERA, laser=LaserParams(
            side=side, believed={"d": 0.006, "alpha": np.radians(76)}),
            calibration_error={"focal_scale": 7.2 / 6.02 - 1, "principal_point": [58, 60]}),
            load_phantom("laser_part"), np.random.default_rng(0))
        f = cam.acquire(cTo, 0.0)
        x_hat = (f.laser.px[0] - bad["cx"]) / bad["fx"]
        truth = _sight_meets_beam(x_hat, 0.006, np.radians(76), side)
        if side == 1:
            assert truth is None and f.laser_depth() is None
            assert np.isnan(f.laser.beam.depth(np.array([x_hat]))[0])
            with pytest.raises(FeatureLost, match="misses the believed beam"):
                PointFeature(PointFeature.Params(markers=CORNERS, depth="laser"), cam.phantom).measure(f)
        else:
            assert f.laser_depth() == pytest.approx(truth, abs=1e-9) and 0.060 < truth < 0.070


def test_the_bad_hand_eye_is_table_one_s_relative_pose():
    """The badcalib mount's error composes Table I's good ᴱH_C into its bad one (0.01 mm, 0.001°)."""
    import yaml

    mount = yaml.safe_load(open(ROOT / "scenarios" / "laser_switching_ibvs_badcalib.yaml"))["mount"]
    T = lambda p: homogeneous(rotation_from_rpy(np.radians(p["rpy_deg"])), np.array(p["t_mm"]) * 1e-3)  # noqa: E731
    assert mount["eMc"] == {"t_mm": [-7, 5, 189], "rpy_deg": [-2, 0, -179]}
    bad = T({"t_mm": [-20, 20, 210], "rpy_deg": [5, 5, 180]})
    got = T(mount["eMc"]) @ T(mount["error"])
    assert np.abs(got[:3, 3] - bad[:3, 3]).max() < 1e-5
    assert np.degrees(np.arccos(np.clip((np.trace(got[:3, :3].T @ bad[:3, :3]) - 1) / 2, -1, 1))) < 1e-3


def _spot_xy(cam, cTo):
    return cam.camera.normalize(cam.acquire(cTo, 0.0).laser.px[None])[0]


@pytest.mark.parametrize("k", range(len(POSES)))
def test_laser_spot_L_is_the_finite_difference_of_the_ray_cast_spot(k):
    """The sliding spot's L (true normal) is the derivative of the simulator's own spot; a fixed point's is not."""
    cam, cTo = camera(), POSES[k]
    feat = LaserSpotFeature(LaserSpotFeature.Params(normal="ideal"), cam.phantom)
    fixed = LaserSpotFeature(LaserSpotFeature.Params(interaction="fixed_point"), cam.phantom)
    f = cam.acquire(cTo, 0.0)
    L, L_fixed = feat.interaction(feat.measure(f)[1]), fixed.interaction(fixed.measure(f)[1])
    h = 1e-6
    fd = np.empty((2, 6))
    for j in range(6):
        tw = np.zeros(6)
        tw[j] = h
        # The camera moves by the twist (camera frame): cTo(h) = exp(−[tw]) cTo, to first order.
        dT = T_from_pose(tw[:3], tw[3:])
        fd[:, j] = (_spot_xy(cam, inverse(dT) @ cTo) - _spot_xy(cam, cTo)) / h
    scale = np.abs(fd).max()
    assert np.abs(L - fd).max() < 1e-3 * scale, (L, fd)
    assert np.abs(L_fixed - fd).max() > 0.2 * scale     # the paper's fixed-point L: v_x, v_y move it


def test_the_spot_is_lost_when_the_beam_hits_nothing_or_falls_out_of_view():
    cam = camera()
    up = T_from_pose([0, 0, -0.04], [0, 0, 0])           # under the platform, looking down into nothing
    spot = cam.acquire(up, 0.0).laser
    assert spot.px is None and spot.P is None and "hits nothing" in spot.lost
    narrow = camera(intrinsics={**PAPER_CAMERA, "cx": 60})   # the spot, 100 px left of the axis, leaves the image
    spot = narrow.acquire(POSES[0], 0.0).laser
    assert spot.px is None and spot.P is not None and "outside the image" in spot.lost
    feat = LaserSpotFeature(LaserSpotFeature.Params(), narrow.phantom)
    with pytest.raises(FeatureLost):
        feat.measure(narrow.acquire(POSES[0], 0.0))


def test_the_spot_is_lost_when_tissue_blocks_the_line_of_sight(tmp_path):
    """A flap of tissue between the camera and the spot, clear of the beam: the spot is there but not seen.

    Camera 40 mm above the plate, looking down: the spot is at X = d − Z cot α = −5 mm. The
    line of sight X = −Z/8 and the beam X = 8 mm − Z cot α part by 3–4 mm at depths 18–25 mm;
    a 2.5 mm flap there (phantom x −4 … −1.5 mm) crosses the first, not the second.
    """
    import yaml

    raw = yaml.safe_load(open(ROOT / "phantoms" / "laser_part.yaml"))
    raw["meshes"].append({"name": "flap", "primitive": {"type": "box", "extents_mm": [2.5, 10, 7]},
                          "pose": {"t_mm": [-2.75, 0, 18.5]},
                          "tissue": {"name": "flap", "stiffness": 2000.0, "color": [200, 120, 120]}})
    (tmp_path / "flap.yaml").write_text(yaml.safe_dump(raw))
    cTo = T_from_pose([0, 0, 0.04], [np.pi, 0, 0])
    seen = {}
    flap = str(tmp_path / "flap.yaml")
    for name, check in (("laser_part", True), (flap, True), (flap, False)):
        cam = Endoscope(EndoscopeParams(intrinsics=PAPER_CAMERA, laser=LaserParams(), check_occlusion=check),
                        load_phantom(name), np.random.default_rng(0))
        seen[name, check] = (cam, cam.acquire(cTo, 0.0).laser)
    free, hidden, unchecked = seen.values()
    for _, spot in seen.values():          # the beam reaches the plate every time: the flap is off its path
        assert spot.P[0] == pytest.approx(-0.004997, abs=1e-5) and spot.P[2] == pytest.approx(0.04, abs=1e-6)
    assert free[1].px is not None and unchecked[1].px is not None
    assert hidden[1].px is None and "hidden" in hidden[1].lost
    # Why: the camera's ray towards the spot meets the flap's top face first, 18 mm away, before the plate.
    cam, spot = hidden
    R, t = cTo[:3, :3], cTo[:3, 3]
    hit, _ = cam.scene().ray_hit(R.T @ -t, R.T @ (spot.P - t))
    assert float((R @ hit + t)[2]) == pytest.approx(0.018, abs=1e-6)


def test_image_mode_finds_the_saturated_spot():
    cam = camera(mode="image", appearance=FLAT)
    for cTo in POSES[:3]:
        f = cam.acquire(cTo, 0.0)
        true = cam.camera.project(f.laser.P[None])[0]
        assert np.abs(f.laser.px - true).max() < 0.25        # px; the spot's radius is 2 px
        assert f.image.min(axis=2).max() == 255               # saturated


def test_find_spot_sees_no_spot_in_an_image_without_one():
    im = np.full((30, 30, 3), 200, np.uint8)
    assert find_spot(im) is None
    draw_spot(im, (5.0, 5.0), 2.0, 1.0)
    assert find_spot(im) is not None


def test_a_plain_law_never_converges_on_rows_of_an_optional_feature_it_did_not_measure():
    """P3 starts out of view, optional: its rows read s* (e = 0), but ‖e‖ < stop_error is no convergence then.

    The three measured dots start within stop_error. Barely moving (λ = 10⁻³), P3 stays
    out: the run completes, never converged (it reported converged at t = 0 when the
    stop read ‖e‖ alone). At λ = 0.8 P3 comes into view and the run converges on a
    tick where it is measured: its s is no longer s*.
    """
    features = [{"type": "point", "markers": ["P1", "P2", "P4"]},
                {"type": "point", "markers": ["P3"], "optional": True}]
    for lam, status in ((1e-3, "completed"), (0.8, "converged")):
        log, sim = simulate(features=features, controller={"type": "p", "lambda": lam},
                            start={"cMo": {"t_mm": [-10, 60, 300], "rpy_deg": [180, 0, 135]}},
                            run={"duration": 1.0, "stop_error": 2.0})
        p3 = log.s[:log.n, 6:]
        assert log.enorm[0] < 2.0 and np.array_equal(p3[0], sim.s_star[6:])   # lost at the start
        assert log.status == status, (lam, log.status_detail)
        assert np.array_equal(p3[-1], sim.s_star[6:]) == (status == "completed")


# -- the switching law, from the shipped runs ------------------------------------------------------
CORNERS = ["P1", "P2", "P3", "P4"]
THRESHOLDS = {"1B": 10.0, "1A": 10.0, "2": 10.0, "3": 3.0}


def _log(run):
    rows = list(csv.DictReader(open(run.folder / "timeseries.csv")))
    # An empty cell is a row not measured at that tick (a corner out of view): NaN here.
    return {k: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in rows[0]
            if k.startswith(("t", "s_", "L"))}


def _stage_errors(c, f):
    """Each stage's error norm (px) at every logged tick, as paper 004 defines them, from s and s*."""
    def pts(prefix, names):
        return np.stack([np.stack([c[f"{prefix}{n}_x"], c[f"{prefix}{n}_y"]], -1) for n in names], 1)

    s, ss = pts("s_", CORNERS), pts("s_star_", CORNERS)
    l, ls = pts("s_", ["spot"])[:, 0], pts("s_star_", ["spot"])[:, 0]
    region = pts("s_", ["part_vis"])[:, 0]
    e1a = np.concatenate([(s - ss - (l - ls)[:, None]).reshape(len(l), -1), s.mean(1) - l], 1)
    e2 = np.concatenate([(s - ss).reshape(len(l), -1), l - ls], 1)
    norm = lambda e: np.linalg.norm(e, axis=1) * f   # noqa: E731
    return {"1B": norm(l - region), "1A": norm(e1a), "2": norm(e2), "3": norm((s - ss).reshape(len(l), -1))}


@pytest.mark.parametrize("name, focal_px", [("laser_switching_ibvs", 813.5), ("laser_switching_ibvs_180", 813.5),
                                            ("laser_switching_ibvs_badcalib", 973.0)])
def test_each_stage_switches_at_the_first_tick_below_its_threshold(name, focal_px):
    """Thresholds in the believed pixels: s is normalised with the believed intrinsics (973 px, Table I's bad)."""
    run = shipped(name)
    c, stages = _log(run), run.metrics["controller_info"]["stages"]
    errs = _stage_errors(c, focal_px)
    t = c["t"]
    for cur, nxt in zip(stages, stages[1:] + [None]):
        k0 = int(np.searchsorted(t, cur["t"] - 1e-9))
        below = np.flatnonzero(errs[cur["stage"]][k0:] <= THRESHOLDS[cur["stage"]])
        if cur["stage"] == "1B":   # 1B also waits for every corner in view: their cells are empty until then
            below = below[np.isfinite(c["s_P1_x"][k0:][below])]
        first = k0 + below[0] if below.size else len(t)   # len(t): the tick after the last logged one
        expected = len(t) if nxt is None else int(np.searchsorted(t, nxt["t"] - 1e-9))
        assert first == expected, (cur, nxt, errs[cur["stage"]][k0:first + 2])
    assert [s["stage"] for s in stages][-1] == "3" and run.metrics["status"] == "converged"


def test_plain_ibvs_fails_the_180_degree_case_that_the_switching_law_solves():
    # The corners alone, and no controllers map: its switching entry reads features the plain run has not.
    plain = shipped("laser_switching_ibvs_180", "controller={type: p, lambda: 1}",
                    "features=[{type: point, markers: [P1, P2, P3, P4]}]", "controllers={}").metrics
    assert plain["status"] in FAILED and plain["max_retreat_mm"] > 100.0
    solved = shipped("laser_switching_ibvs_180").metrics
    assert solved["status"] == "converged" and solved["max_retreat_mm"] < 1.0


def test_the_timeseries_leaves_the_rows_not_measured_empty():
    """Stage 1B starts with corners out of view: their s_ and e_ cells are empty then, never 0 or s*,
    and filled once every corner is in view."""
    run = shipped("laser_switching_ibvs")
    rows = list(csv.DictReader(open(run.folder / "timeseries.csv")))
    first, last = rows[0], rows[-1]
    assert first["s_P1_x"] == first["e_P1_x"] == "" and first["s_star_P1_x"] != ""
    assert first["s_spot_x"] != "" and first["e_norm"] != ""   # the spot and the norm are there
    assert last["s_P1_x"] != "" and last["e_P1_x"] != ""
