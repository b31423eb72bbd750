"""Ultrasound confidence: the ray-wise map, the barycentre's interaction (closed forms, a synthetic
transport, finite differences of the simulator's images) and the force-scanning scenarios."""
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import numpy as np
import pytest

pytest.importorskip("trimesh")
pytest.importorskip("cv2")

from fdcheck import relative_error

from medvs.feature.ultrasound.confidence import (UsConfidenceFeature, UsTargetAngleFeature, barycentre_interaction,
                                         confidence_map)
from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.phantom import load_phantom
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

SCENARIOS = pathlib.Path(__file__).resolve().parents[1] / "scenarios"
RADIUS, FOV = 0.03, math.radians(50)
#: The probe of scenarios/us_force_scanning.yaml.
PROBE = dict(geometry="convex", radius=RADIUS, fov=FOV, depth=0.045, pixel_size=0.0003)
#: The probe pressed 2 mm into the skin, its image plane the phantom's y = 0.
REST = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
#: A rotation about the convex array's centre (y = −radius), as a twist at the probe origin.
ABOUT_CENTRE = np.array([-RADIUS, 0, 0, 0, 0, 1.0])


@pytest.fixture(scope="module")
def scan():
    ph = load_phantom("scan_soft")
    probe = Us2d(Us2dParams(**PROBE), ph, np.random.default_rng(0))
    feature = UsConfidenceFeature(UsConfidenceFeature.Params(), ph)
    return probe, feature


def _pose(x_mm, angle_deg):
    """The probe slid by x and turned about its contact point (the apex of the array)."""
    return inverse(exp_twist([x_mm * 1e-3, 0, 0, 0, 0, math.radians(angle_deg)])) @ REST


def _slope(probe, feature, cTo, xi, span):
    """ds/dh along the twist ξ: a least-squares line through s at h = −span … span (5 poses).

    A fit over a span of several scan lines, not a two-point difference: the barycentre is an
    image statistic, and a shadow edge snaps to the label map's pixels (±½ px, ±0.2° at 40 mm).
    """
    hs = span * np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    s = [feature.measure(probe.acquire(inverse(exp_twist(h * xi)) @ cTo, 0.0))[0][0] for h in hs]
    return float(np.polyfit(hs, s, 1)[0])


# -- the map and the barycentre, closed forms -----------------------------------------------------

def test_confidence_map_falls_along_each_line_and_drops_in_a_shadow(scan):
    probe, feature = scan
    frame = probe.acquire(_pose(-4.0, 0.0), 0.0)
    sc = feature.scan(frame)
    c, theta, valid = sc["c"], sc["theta"], sc["valid"]
    # Non-increasing along every line, from 1 above the image (the fan's upper corners are cut).
    assert np.all(np.diff(np.where(valid, c, 1.0), axis=0) <= 1e-12)
    assert c.max() <= 1.0 and c.min() >= 0.0
    # The probe 4 mm left of the vessel looks through the window between the ribs (−12° … 17°); at
    # 25 mm deep the lines under a rib (−20°) have lost their energy, those in the window not.
    row = int(round(0.025 / frame.pixel_size))
    shadow, lit = np.argmin(np.abs(theta + math.radians(20))), np.argmin(np.abs(theta - math.radians(8)))
    assert valid[row, shadow] and valid[row, lit]
    assert c[row, shadow] < 0.05 < 0.2 < c[row, lit]
    # Over the vessel (x = 0) the window lies left of the axis: θq < 0, s = θt − θq > 0.
    s, _ = feature.measure(probe.acquire(REST, 0.0))
    assert s[0] > 0.03


def test_uniform_tissue_keeps_the_barycentre_on_the_axis():
    ph = load_phantom("gel_box")                 # homogeneous gel at the top, inclusions deeper
    probe = Us2d(Us2dParams(**{**PROBE, "depth": 0.012}), ph, np.random.default_rng(0))
    f = UsConfidenceFeature(UsConfidenceFeature.Params(), ph)
    s, data = f.measure(probe.acquire(REST, 0.0))
    L = f.interaction(data)[0]
    # Speckle alone: a few hundredths of the fan's half-angle (0.44 rad) at most, and a rotation
    # about the array's centre barely moves it (it is 1 − 1 for a uniform map).
    assert abs(s[0]) < 0.02
    assert abs(L @ ABOUT_CENTRE) < 0.1


def test_barycentre_interaction_matches_a_synthetic_transport():
    """A smooth pattern carried at a rate g(θ) that varies across the fan (and is not zero at its
    edges): the formula, integrated by parts, against the barycentre of the moved pattern."""
    theta = np.linspace(-0.4, 0.4, 4001)
    pattern = lambda t: 1.0 + 0.6 * np.exp(-((t + 0.15) / 0.05) ** 2) - 0.8 * np.exp(-((t - 0.3) / 0.08) ** 2)
    rate = lambda t: 0.7 - 0.5 * np.cos(t) + 0.3 * t            # any smooth g
    drate = lambda t: 0.5 * np.sin(t) + 0.3
    g, dg = np.zeros((len(theta), 6)), np.zeros((len(theta), 6))
    g[:, 2], dg[:, 2] = rate(theta), drate(theta)
    w = pattern(theta)
    q, L = barycentre_interaction(theta, w, g, dg)

    def bary(h):   # the pattern moved for a time h: w(θ − h g(θ)) to first order
        moved = pattern(theta - h * rate(theta))
        tw = moved.copy()
        tw[[0, -1]] *= 0.5
        return np.dot(theta, tw) / tw.sum()

    h = 1e-5
    numeric = (bary(h) - bary(-h)) / (2 * h)
    assert abs(q - bary(0.0)) < 1e-12
    assert abs(L[2] - numeric) < 1e-5 * abs(numeric)
    assert np.all(L[[0, 1, 3, 4, 5]] == 0.0)


def test_confidence_map_of_a_line_without_echo_is_zero():
    env = np.zeros((5, 3))
    env[:, 1] = 1.0
    c = confidence_map(env)
    assert np.all(c[:, [0, 2]] == 0.0) and c[0, 1] == 0.8


# -- the interaction against finite differences of the simulator's images ------------------------

#: Poses (x mm, rotation deg) looking through the window between the ribs, as the scanning
#: scenario does: its edges (about ±14°) stay 8° or more inside the fan's (±25°) over the fitted
#: span. Where a shadow's edge crosses an edge of the fan, θq has a kink, and L is one side's slope.
POSES = [(-2.0, 0.0), (-2.0, 3.0), (-1.0, -2.0)]


@pytest.mark.parametrize("x_mm,angle_deg", POSES)
def test_rotation_about_the_array_centre_matches_finite_differences(scan, x_mm, angle_deg):
    """The exact case: the scan lines turn onto themselves and the ray-wise map turns with the tissue.

    Bound: what is left is not the model's but the images': the label map lives on the probe's
    Cartesian pixels, so each shadow edge sits within ½ px (0.15 mm, 0.004 rad at 40 mm) of its
    true place at each of the fitted poses, i.e. ±16 % of the ±0.025 rad span per edge, which
    the five-pose fit averages down; speckle moves the barycentre by ~1e-3 rad. 25 % covers both; a sign error is off by 200 %, and
    dropping the edge term of L (L = 1 here, against ≈ 0.35) by 180 %.
    """
    probe, feature = scan
    cTo = _pose(x_mm, angle_deg)
    _, data = feature.measure(probe.acquire(cTo, 0.0))
    analytic = float(feature.interaction(data)[0] @ ABOUT_CENTRE)
    numeric = _slope(probe, feature, cTo, ABOUT_CENTRE, 0.025)
    assert abs(numeric) > 0.2                                    # the shadow does move the barycentre
    assert abs(analytic - numeric) < 0.25 * abs(numeric), (analytic, numeric)


@pytest.mark.parametrize("x_mm,angle_deg", POSES)
def test_in_plane_columns_match_finite_differences(scan, x_mm, angle_deg):
    """vx and ωz (about the contact point), the columns the hierarchy uses.

    The translations move the rays through the tissue: the map is taken to move as a pattern at
    one effective radius (where the shadow edges are made), a model, not an identity. Its error
    here: L_vx is 20–25 % short (16 rad/m where the images give 20–22), and L_ωz, the small
    difference of the exact rotation and radius · L_vx, is twice the images' (−0.25 for −0.13):
    the block ``[radius · L_vx, L_ωz]`` agrees within 26 % of its largest entry; the bound is
    35 %, the model's error plus the pixel snapping of the exact case. A sign error in either
    column is off by 200 % of that entry (vx) or 60 % and more (ωz); the vx sign is also checked.
    """
    probe, feature = scan
    cTo = _pose(x_mm, angle_deg)
    _, data = feature.measure(probe.acquire(cTo, 0.0))
    L = feature.interaction(data)[0]
    vx, wz = np.eye(6)[0], np.eye(6)[5]
    numeric = np.array([RADIUS * _slope(probe, feature, cTo, vx, 1.5e-3), _slope(probe, feature, cTo, wz, 0.025)])
    analytic = np.array([RADIUS * L[0], L[5]])
    assert relative_error(analytic, numeric) < 0.35, (analytic, numeric)
    assert np.sign(analytic[0]) == np.sign(numeric[0])
    assert np.all(L[2:5] == 0.0)                                 # no out-of-plane model


@pytest.mark.parametrize("x_mm", [0.0, -2.0])
def test_linear_probe_lateral_slide_matches_finite_differences(x_mm):
    """A linear probe's lines are parallel: a lateral slide carries the ray-wise map rigidly
    (``g_vx = −1``). Same bound as the convex rotation (pixel snapping of the shadow edges over
    a ±1.5 mm span, speckle): 25 %; a sign error is off by 200 %."""
    ph = load_phantom("scan_soft")
    probe = Us2d(Us2dParams(geometry="linear", width=0.05, depth=0.03, pixel_size=0.0003), ph,
                 np.random.default_rng(0))
    f = UsConfidenceFeature(UsConfidenceFeature.Params(), ph)
    cTo = _pose(x_mm, 0.0)
    _, data = f.measure(probe.acquire(cTo, 0.0))
    analytic = float(f.interaction(data)[0, 0])
    numeric = _slope(probe, f, cTo, np.eye(6)[0], 1.5e-3)
    assert abs(numeric) > 0.2
    assert abs(analytic - numeric) < 0.25 * abs(numeric), (analytic, numeric)


def test_target_angle_matches_finite_differences_of_the_sections(scan):
    """θt of a section's centroid: the chain rule on exact section moments, to 1e-5."""
    probe, _ = scan
    ph = load_phantom("scan_soft")
    f = UsTargetAngleFeature(UsTargetAngleFeature.Params(marker="vessel"), ph)
    cTo = _pose(3.0, 4.0) @ T_from_pose([0, 0, 0], [0.2, 0.1, 0])     # tilted out of plane too
    _, data = f.measure(probe.acquire(cTo, 0.0, ideal=True))
    L = f.interaction(data)[0]
    h = 1e-6
    num = []
    for k in range(6):
        xi = np.zeros(6)
        xi[k] = h
        sp = f.measure(probe.acquire(inverse(exp_twist(xi)) @ cTo, 0.0, ideal=True))[0][0]
        sm = f.measure(probe.acquire(inverse(exp_twist(-xi)) @ cTo, 0.0, ideal=True))[0][0]
        num.append((sp - sm) / (2 * h))
    assert relative_error(L, np.array(num)) < 1e-5


def test_measured_target_gives_the_papers_feature(scan):
    """``target_marker``: s = θt − θq and L = L_θt − L_θq, θt measured on the target's section."""
    probe, feature = scan
    ph = load_phantom("scan_soft")
    both = UsConfidenceFeature(UsConfidenceFeature.Params(target_marker="vessel"), ph)
    angle = UsTargetAngleFeature(UsTargetAngleFeature.Params(marker="vessel"), ph)
    frame = probe.acquire(_pose(3.0, 4.0), 0.0)
    s, d = both.measure(frame)
    s_q, d_q = feature.measure(frame)
    s_t, d_t = angle.measure(frame)
    assert s[0] == pytest.approx(s_t[0] + s_q[0], abs=1e-12)
    assert np.allclose(both.interaction(d), angle.interaction(d_t) + feature.interaction(d_q), atol=1e-12)
    assert both.markers() == ["vessel"] and feature.markers() == []


def test_the_geometry_comes_from_the_probe():
    """The scan lines are the device's: a target angle on a linear probe is refused at run time."""
    from medvs.errors import StopRun

    ph = load_phantom("scan_soft")
    with pytest.raises(ValueError, match="target_marker"):
        UsConfidenceFeature.Params(target=0.1, target_marker="vessel")
    linear = Us2d(Us2dParams(geometry="linear", width=0.05, depth=0.03, pixel_size=0.0003), ph,
                  np.random.default_rng(0))
    with pytest.raises(StopRun, match="convex"):
        UsTargetAngleFeature(UsTargetAngleFeature.Params(marker="vessel"), ph).measure(linear.acquire(REST, 0.0))


# -- the scenarios ---------------------------------------------------------------------------------

def _run(name, *overrides):
    path = SCENARIOS / f"{name}.yaml"
    sim = build(load_scenario(path, overrides), path.parent, str(path))
    return run(sim)


def test_scanning_on_soft_tissue_holds_the_force_centres_the_vessel_and_the_confidence():
    log = _run("us_force_scanning")
    assert log.status == "completed"
    t, s = log.t[:log.n], log.s[:log.n]
    F, theta_t, s_qual = s[:, 0], s[:, 1], s[:, 2]
    late = t > 1.0
    # The priority task holds while the secondary one turns the probe and the tissue slides by 20 mm.
    assert np.max(np.abs(F[late] - 2.0)) < 0.1
    assert np.max(np.abs(theta_t[late])) < math.radians(0.2)
    # The confidence barycentre starts 2.4° off the axis (the window between the ribs lies left
    # of the vessel) and is brought back by turning the probe about the vessel; then the ribs
    # slide across the image (4 mm/s · tan 25°) and the P law trails them: within 1° from 1 s on.
    assert abs(s_qual[0]) > math.radians(2)
    assert np.max(np.abs(s_qual[late])) < math.radians(1.0)
    assert np.max(np.abs(log.u[:log.n, 5])) > 0.05


def test_the_same_gain_on_stiff_tissue_loses_the_contact():
    """λ1 Te k/k̂ = 20 · 0.01 · 12000/1000 = 2.4 > 2: the force loop's pole is 1 − 2.4 = −1.4.

    The force error alternates in sign and grows until the probe bounces off, by 1.4 a tick on
    average. Not exactly 1.4 each tick: turning the probe about the vessel, 30 mm under its face,
    lifts the face by 30 mm · (1 − cos φ), a change of the penetration that the force's
    L = [0, k̂, 0, 0, 0, 0] leaves out (measured: 1.37 … 1.47).
    """
    log = _run("us_force_scanning_stiff")
    assert log.status == "contact_lost" and log.t[log.n - 1] < 0.2
    e = log.e[:log.n, 0]
    ratios = e[1:] / e[:-1]
    assert len(ratios) >= 3 and np.all(ratios < -1.2), ratios
    assert abs(np.exp(np.mean(np.log(-ratios))) - 1.4) < 0.05, ratios


def test_believing_the_stiff_tissue_stiffness_makes_the_scan_stable():
    """k̂ = k (``stiffness: ideal``): the pole is 1 − λ1 Te = 0.8 again, as on the soft tissue."""
    log = _run("us_force_scanning_stiff", "features.0.stiffness=ideal", "run.duration=2")
    assert log.status == "completed"
    late = log.t[:log.n] > 1.0
    assert np.max(np.abs(log.s[:log.n, 0][late] - 2.0)) < 0.1
