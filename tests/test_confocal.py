"""Confocal mosaicking (Rosa et al. 2013): the probe's images, the correlation's sign, dead reckoning, the
spiral reference, and the tracking law's mosaic against the robot alone's."""
import csv
import json
import math

import numpy as np
import pytest

from medvs.geometry.spiral import spiral, spiral_length
from medvs.errors import FeatureLost
from medvs.feature.confocal.position import ConfocalPositionFeature, image_shift
from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.modality.confocal.mosaic import coverage_maps
from medvs.modality.confocal.probe import Confocal, ConfocalParams
from medvs.phantom import load_phantom

from shipped import SCENARIOS, shipped

DOWN = T_from_pose([0, 0, 0], [math.pi, 0, 0])     # the probe on the mucosa, looking into it


def _probe(**kw):
    ph = load_phantom("stomach_wall")
    return Confocal(ConfocalParams(tissue_size=0.003, **kw), ph, np.random.default_rng(3)), ph


def _at(x, y):
    """cTo with the probe's centre at (x, y) of its desired axes (m)."""
    return inverse(T_from_pose([x, y, 0], [0, 0, 0])) @ DOWN


def test_a_known_image_shift_is_measured_with_its_sign():
    rng = np.random.default_rng(0)
    a = rng.random((96, 96), dtype=np.float32)
    b = np.roll(a, (-3, 7), axis=(0, 1))          # pattern 7 px to +u, 3 px to −v
    shift, response = image_shift(a, b, np.ones((96, 96), np.float32))
    assert np.allclose(shift, [7.0, -3.0], atol=1e-6) and response > 0.9


def test_the_probe_moving_to_plus_x_moves_the_pattern_to_minus_u_and_s_to_plus_x():
    probe, ph = _probe(noise=0.0)
    a, b = probe.acquire(_at(0, 0), 0.0), probe.acquire(_at(2e-5, 0), 0.0)   # 20 µm = 9.6 px
    n = len(a.image)
    win = np.ones((100, 100), np.float32)
    crop = slice(n // 2 - 50, n // 2 + 50)
    shift, _ = image_shift(a.image[crop, crop], b.image[crop, crop], win)
    assert shift[0] == pytest.approx(-2e-5 / probe.pixel_size, abs=0.2) and abs(shift[1]) < 0.2
    f = ConfocalPositionFeature(ConfocalPositionFeature.Params(), ph)
    f.set_desired(a)
    s, _ = f.measure(b)
    assert s == pytest.approx([2e-5, 0.0], abs=0.25 * probe.pixel_size)


def test_L_matches_finite_differences_of_the_true_position():
    """ṡ = L v for the probe's true centre in the desired axes, each twist component of the device."""
    probe, ph = _probe()
    f = ConfocalPositionFeature(ConfocalPositionFeature.Params(), ph)
    L = f.interaction(None)
    cTo = _at(3e-4, -2e-4)
    oTd = inverse(DOWN)

    def p(cTo):
        return (inverse(cTo)[:2, 3] - oTd[:2, 3]) @ oTd[:2, :2]

    h = 1e-7
    for i in range(6):
        v = np.eye(6)[i]
        moved = inverse(exp_twist(v * h)) @ cTo        # device displaced by the twist v h in its own frame
        fd = (p(moved) - p(cTo)) / h
        assert fd == pytest.approx(L[:, i], abs=1e-6), i
    assert L[0, 0] == 1.0 and L[1, 1] == 1.0       # a sign error would read −1


def test_dead_reckoning_stays_within_one_pixel_per_100_frames_without_deformation():
    probe, ph = _probe()       # noise on (0.02)
    f = ConfocalPositionFeature(ConfocalPositionFeature.Params(), ph)
    f.set_desired(probe.acquire(_at(0, 0), 0.0))
    errs = []
    for k in range(1, 301):    # a circle of 0.4 mm at 1 mm/s, 30 Hz: 16 px a frame
        a = k / 30 * 2.5
        x, y = 4e-4 * (math.cos(a) - 1.0), 4e-4 * math.sin(a)
        s, _ = f.measure(probe.acquire(_at(x, y), k / 30))
        errs.append(np.hypot(s[0] - x, s[1] - y))
    errs = np.array(errs) / probe.pixel_size
    assert errs[99] < 1.0 and errs[199] < 2.0 and errs[299] < 3.0, errs[[99, 199, 299]]


def test_a_probe_lifted_off_the_tissue_or_off_its_tile_loses_the_feature():
    probe, ph = _probe()
    f = ConfocalPositionFeature(ConfocalPositionFeature.Params(), ph)
    f.set_desired(probe.acquire(DOWN, 0.0))
    with pytest.raises(FeatureLost, match="from the tissue surface"):
        f.measure(probe.acquire(T_from_pose([0, 0, 1e-4], [0, 0, 0]) @ DOWN, 0.1))
    with pytest.raises(FeatureLost, match="tile"):
        f.measure(probe.acquire(_at(1.4e-3, 0), 0.1))
    with pytest.raises(FeatureLost, match="phase correlation peak"):     # a jump of 0.3 mm in one frame
        f.measure(probe.acquire(_at(3e-4, 0), 0.1))


def test_the_spiral_velocity_is_the_derivative_of_its_point_at_constant_speed():
    pitch, speed, radius = 4e-4, 1e-3, 1.2e-3
    T = spiral_length(pitch, radius) / speed
    h = 1e-6
    for t in np.linspace(0.05, T - 0.05, 17):
        r, v = spiral(t, pitch, speed, radius)
        fd = (spiral(t + h, pitch, speed, radius)[0] - spiral(t - h, pitch, speed, radius)[0]) / (2 * h)
        assert v == pytest.approx(fd, abs=1e-9) and np.hypot(*v) == pytest.approx(speed, rel=1e-9)
        th = np.arctan2(r[1], r[0]) % (2 * np.pi)
        assert np.hypot(*r) % pitch == pytest.approx(pitch * th / (2 * np.pi), abs=1e-9)   # ρ = b θ (mod a turn)
    r, v = spiral(T + 1.0, pitch, speed, radius)
    assert np.hypot(*r) == pytest.approx(radius) and not v.any()


def test_coverage_counts_a_gap_between_passes_as_a_hole_and_an_unreached_edge_as_missed():
    x = np.linspace(-1e-3, 1e-3, 401)
    rows = lambda ys: np.vstack([np.c_[x, np.full_like(x, y)] for y in ys])   # noqa: E731
    full = coverage_maps(rows(np.arange(-1e-3, 1.01e-3, 2.5e-4)), 5e-4, 1e-3, 1.5e-3)
    assert full[3] == pytest.approx(1.0) and full[4] == 0.0
    gap = coverage_maps(rows([-1e-3, -7e-4, -4e-4, 4e-4, 7e-4, 1e-3]), 5e-4, 1e-3, 1.5e-3)
    # The gap |y| < 0.15 mm, narrower than a frame: a band across the disc of 1 mm, ≈ 19 % of its area.
    band = (2 * (0.15 * math.sqrt(1 - 0.0225) + math.asin(0.15))) / math.pi
    assert gap[4] == pytest.approx(band, abs=0.02) and gap[3] == pytest.approx(1 - band, abs=0.02)
    edge = coverage_maps(rows([-1e-3, -7.5e-4, -5e-4]), 5e-4, 1e-3, 1.5e-3)
    assert edge[4] == 0.0 and edge[3] < 0.5      # missed, not enclosed: no hole


def _mosaic(*overrides):
    return json.loads((shipped("confocal_mosaicking", *overrides).folder / "plots" / "mosaic.json").read_text())


def test_feedforward_and_pi_keep_the_spiral_on_the_drifting_tissue_and_the_robot_alone_does_not():
    vs, alone = _mosaic(), _mosaic("controller.lambda=0", "controller.ki=0")
    # The drift carries the tissue 0.8 mm over the 12 s scan, 8 times a turn's overlap (0.1 mm): the robot
    # alone misses a crescent of the planned disc and leaves gaps between turns; VS covers it all.
    assert vs["coverage_pct"] > 99.0 and vs["hole_pct"] < 0.5
    assert alone["coverage_pct"] < 90.0 and alone["hole_pct"] > 1.0


def test_the_robot_alone_leaves_the_whole_drift_in_the_error_and_the_pi_its_ramp_transient_only():
    """The drift (60, 30) µm/s is a ramp d = v t in the tracking error e = s − s*(t): the robot alone keeps
    all of it, max |v| T and RMS |v| T/√3 over [0, T]; the PI with the robot's integrator, (s + 1)² for λ = 2,
    ki = 1, leaves e(t) = v t e^(−t): a peak v/e at 1 s, then none."""
    v = math.hypot(6e-5, 3e-5)

    def error_norm(*overrides):
        run = shipped("confocal_mosaicking", *overrides)
        with open(run.folder / "timeseries.csv") as f:
            rows = list(csv.DictReader(f))
        e = np.array([float(r["e_norm"]) for r in rows])
        s = np.array([[float(r[f"s_confocal_{a}"]) - float(r[f"s_star_confocal_{a}"]) for a in "xy"] for r in rows])
        np.testing.assert_allclose(np.hypot(*s.T), e, atol=1e-12)   # the log's s*(t) is the error's
        return e, run.metrics["simulated_time_s"]

    alone, T = error_norm("controller.lambda=0", "controller.ki=0")
    assert alone.max() == pytest.approx(v * T, rel=0.03)
    assert np.sqrt(np.mean(alone ** 2)) == pytest.approx(v * T / math.sqrt(3), rel=0.03)
    vs, _ = error_norm()
    # Beyond the peak: the dead reckoning's few µm and the feedforward's held command along the curve.
    assert 0.8 * v / math.e < vs.max() < v / math.e + 15e-6
    assert np.sqrt(np.mean(vs ** 2)) < 0.05 * np.sqrt(np.mean(alone ** 2))


def test_a_run_with_a_moving_reference_converges_only_once_it_has_stopped():
    """At t = 0, e = s − s*(0) ≈ 0: a stop_error of 0.1 mm would end the scan at once. The spiral reaches its
    outer radius at its length over its speed, 11.44 s; the run may converge after that, not before."""
    m = shipped("confocal_mosaicking", "run.stop_error=1e-4", "run.duration=13").metrics
    assert m["status"] == "converged" and 11.4 < m["convergence_time_s"] < 13


def test_the_reference_moves_the_rows_it_names():
    """desired.trajectory.rows = [1, 0]: the spiral's x moves row 1 (s*_y) and its y row 0 (s*_x). The logged
    s* is the one of each row's error, taken when its image was: the spiral a few ticks back."""
    run = shipped("confocal_mosaicking", "desired.trajectory.rows=[1, 0]", "run.duration=2")
    with open(run.folder / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    dt = float(rows[1]["t"]) - float(rows[0]["t"])
    for r in rows[::7]:
        star = np.array([float(r["s_star_confocal_y"]), float(r["s_star_confocal_x"])])
        miss = min(np.abs(star - spiral(float(r["t"]) - lag * dt, 4e-4, 1e-3, 1.2e-3)[0]).max() for lag in range(4))
        assert miss < 1e-12


@pytest.mark.parametrize("overrides, field, words", [
    (["desired.trajectory=null"], "controller.type", "desired.trajectory"),
    (["desired.trajectory.rows=[0, 2]"], "desired.trajectory.rows", "rows of the task's 2"),
    (["desired.trajectory.rows=[1, 1]"], "desired.trajectory", "two different rows"),
    (["device.tissue_size_mm=20", "device.image_px=512"], "device", "8192 px"),
])
def test_a_reference_that_does_not_fit_and_a_tile_too_large_are_refused_with_their_field(overrides, field, words):
    from medvs.errors import ConfigError
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build

    path = SCENARIOS / "confocal_mosaicking.yaml"
    with pytest.raises(ConfigError) as exc:
        build(load_scenario(path, overrides), path.parent, str(path))
    assert exc.value.path == field and words in str(exc.value)
