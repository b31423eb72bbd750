"""Speckle tracking features: the rigid fit, the in-plane motion against the exact rigid motion of the
probe and against finite differences of the simulator's own slices, patch rejection, and the
self-calibrated elevation decorrelation curve and its inversion."""
import numpy as np
import pytest

from medvs.errors import FeatureLost
from medvs.feature.ultrasound.speckle_track import SpeckleElevationFeature, SpeckleInPlaneFeature, rigid_fit
from medvs.geometry import T_from_pose, exp_twist
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.phantom import load_phantom

PX = 0.0002
#: The probe at the top of a phantom whose skin is z = 0, looking along −z, 2 mm into the tissue.
PRESS = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
ROI = {"center": [0.003, 0.01], "size": [0.016, 0.012]}          # 16 × 12 mm of plain gel above the inclusions, centre x = 3 mm
#: Bound on one patch's sub-pixel peak error (px): tests/test_us2d.py measures ≤ 0.15 px on this speckle.
EPS_PX = 0.15


@pytest.fixture(scope="module")
def gel():
    ph = load_phantom("gel_box")
    # The depth-invariant lateral PSF on which EPS_PX was measured (a focal zone widens the speckle
    # away from the focus, and with it a patch's peak error).
    return ph, Us2d(Us2dParams(depth=0.0256, width=0.0256, pixel_size=PX, focal_depth=None), ph,
                    np.random.default_rng(0))


def inplane(ph, frame, **kw):
    f = SpeckleInPlaneFeature(SpeckleInPlaneFeature.Params(roi=ROI, **kw), ph)
    f.set_desired(frame)
    return f


def measure_from(f, frame, start=(np.zeros(2), 0.0)):
    """``s`` measured with the search predicted at ``start`` (a fresh track, whatever came before)."""
    f.last = start
    return f.measure(frame)[0]


def rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def r_rms(f):
    """RMS distance (m) of the patch centres to their mean: the lever arm of the rotation estimate."""
    a = f.patches.p - f.patches.p.mean(0)
    return float(np.sqrt(np.mean(np.sum(a * a, axis=1))))


def test_rigid_fit_recovers_an_exact_rigid_motion_and_ignores_the_centre_choice():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(7, 2))
    c = np.array([0.3, -0.2])
    t, theta = np.array([0.4, -1.1]), 0.7
    t_hat, th_hat = rigid_fit(p, c + t + (p - c) @ rot(theta).T, c)
    assert th_hat == pytest.approx(theta, abs=1e-12) and np.allclose(t_hat, t, atol=1e-12)
    # A scaled copy is not a rigid motion: the angle stays, no scale is absorbed into t.
    assert rigid_fit(p, 2.0 * p, np.zeros(2))[1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("image", ["bmode", "envelope"])
@pytest.mark.parametrize("d_px", [(1.7, 1.3), (-0.4, 2.6), (3.25, -0.8)])
def test_an_in_plane_translation_gives_the_tissue_displacement_within_half_a_pixel(gel, image, d_px):
    ph, probe = gel
    f = inplane(ph, probe.acquire(PRESS, 0.0), image=image)
    d = np.array(d_px) * PX
    s = measure_from(f, probe.acquire(PRESS, 0.0).displaced(T_from_pose([d[0], d[1], 0], [0, 0, 0])))
    # The probe moved by +d: the tissue moved by −d in the probe frame, without turning.
    assert np.all(np.abs(s[:2] + d) < 0.5 * PX), (s[:2] / PX, d_px)
    assert abs(s[2]) < EPS_PX * PX / r_rms(f)


@pytest.mark.parametrize("phi", [0.02, -0.04])
def test_an_in_plane_rotation_turns_the_tissue_the_other_way_about_the_roi_centre(gel, phi):
    ph, probe = gel
    ref = probe.acquire(PRESS, 0.0)
    f = inplane(ph, ref)
    s = measure_from(f, ref.displaced(T_from_pose([0, 0, 0], [0, 0, phi])))
    c = f.patches.c
    # Probe turned by φ about its z axis (through the probe face's centre): tissue points p → R(−φ) p,
    # so the ROI centre moves by R(−φ)c − c and the region turns by −φ.
    assert s[2] == pytest.approx(-phi, abs=EPS_PX * PX / r_rms(f))
    # The patch centroid is the ROI centre (a symmetric grid): the angle error does not leak into t.
    assert np.all(np.abs(s[:2] - (rot(-phi) @ c - c)) < EPS_PX * PX)


#: Steps of the finite differences: a few pixels of motion (vx, vy), 0.3 mm out of plane (vz),
#: 2-3° of rotation (a few pixels at the ROI).
STEPS = np.array([3 * PX, 3 * PX, 0.3e-3, 0.03, 0.03, 0.04])


@pytest.mark.parametrize("base", [np.zeros(6), np.array([1e-3, -0.6e-3, 0.0, 0.0, 0.0, 0.03])])
def test_interaction_matches_finite_differences_of_the_simulator_slices(gel, base):
    ph, probe = gel
    ref = probe.acquire(PRESS, 0.0)
    f = inplane(ph, ref)
    at = ref.displaced(exp_twist(base))          # the probe moved by the base twist from the reference
    s0, data = f.measure(at)
    L = f.interaction(data)
    Ln = np.column_stack([(measure_from(f, at.displaced(exp_twist(h * e)), (s0[:2], s0[2]))
                           - measure_from(f, at.displaced(exp_twist(-h * e)), (s0[:2], s0[2]))) / (2 * h)
                          for h, e in zip(STEPS, np.eye(6))])
    # Each measured s is within EPS_PX of the exact motion in translation, EPS_PX/r_rms in angle:
    # a central difference is then within (bound)/h of the derivative.
    bound = np.array([EPS_PX * PX, EPS_PX * PX, EPS_PX * PX / r_rms(f)])
    tol = bound[:, None] / STEPS[None, :]
    assert np.all(np.abs(L - Ln) < tol), (L, Ln, tol)
    # The tolerances catch the terms: flipping the sign of any entry of L (or dropping it) is outside them.
    assert np.all(tol[L != 0] < np.abs(L[L != 0])), (L, tol)


def test_patches_in_an_anechoic_lumen_are_dropped_and_a_roi_inside_it_is_lost():
    ph = load_phantom("abdomen")
    probe = Us2d(Us2dParams(depth=0.04, width=0.04, pixel_size=PX), ph, np.random.default_rng(0))
    ref = probe.acquire(PRESS, 0.0)
    # The vessel (4.5 mm radius, centre x = −18 mm, depth 26 − 2 = 24 mm) is off this 40 mm image's
    # side; a probe 12 mm to −x brings it to x = −6 mm.
    ref = ref.displaced(T_from_pose([-0.012, 0, 0], [0, 0, 0]))
    lumen = ref.image("labels") == probe.mesh_names.index("vessel") + 1
    params = dict(roi={"center": [-0.006, 0.024], "size": [0.014, 0.014]}, grid=[6, 6], patch=12)
    every = SpeckleInPlaneFeature(SpeckleInPlaneFeature.Params(min_std=0.0, **params), ph)
    every.set_desired(ref)
    f = SpeckleInPlaneFeature(SpeckleInPlaneFeature.Params(**params), ph)
    f.set_desired(ref)
    in_lumen = {(u, v) for u, v in every.patches.corners if lumen[v:v + 12, u:u + 12].all()}
    kept = {(u, v) for u, v in f.patches.corners}
    assert len(every.patches.corners) == 36 and len(in_lumen) >= 4
    assert not kept & in_lumen, "a patch inside the lumen was kept"
    assert len(kept) >= 36 - len(in_lumen) - 6       # at most a few more: the calcification's shadow
    lumen = {"center": [-0.006, 0.024], "size": [0.004, 0.004]}
    inside = SpeckleInPlaneFeature(SpeckleInPlaneFeature.Params(roi=lumen, grid=[2, 2],
                                                                patch=8), ph)
    with pytest.raises(FeatureLost, match="textured patches"):
        inside.set_desired(ref)


def test_a_motion_beyond_the_search_window_loses_the_region(gel):
    ph, probe = gel
    ref = probe.acquire(PRESS, 0.0)
    f = inplane(ph, ref, search=4)
    with pytest.raises(FeatureLost, match="patches matched"):
        measure_from(f, ref.displaced(T_from_pose([10 * PX, 0, 0], [0, 0, 0])))
    with pytest.raises(FeatureLost, match="outside the image"):
        off = {"center": [-0.01, 0.007], "size": [0.02, 0.006]}      # its left edge 20 mm out, past the image's
        SpeckleInPlaneFeature(SpeckleInPlaneFeature.Params(roi=off), ph).set_desired(ref)


def test_bad_roi_is_a_validation_error():
    with pytest.raises(ValueError, match="greater than 0"):
        SpeckleInPlaneFeature.Params(roi={"center": [0.005, 0.007], "size": [-0.01, 0.006]})
    with pytest.raises(ValueError, match="below the probe face"):     # its top 1 mm above the face
        SpeckleInPlaneFeature.Params(roi={"center": [0.005, 0.001], "size": [0.01, 0.004]})


def elevation(ph, frame, **kw):
    f = SpeckleElevationFeature(SpeckleElevationFeature.Params(roi=ROI, grid=[5, 4], **kw), ph)
    f.set_desired(frame)
    return f


def test_the_calibrated_decorrelation_falls_monotonically_along_the_beam_profile(gel):
    ph, probe = gel
    f = elevation(ph, probe.acquire(PRESS, 0.0))
    sigma = probe.params.elevation_fwhm / 2.3548
    d, rho = f.curve["d"], f.curve["rho"]
    assert rho[0] == pytest.approx(1.0, abs=1e-6) and np.all(np.diff(rho) < 0)
    # Near the reference the peak correlation follows the envelope's exp(−d²/2σ²) (test_us2d.py: within
    # 0.15 at 1 σ); farther out it levels at the peak of uncorrelated speckle, above zero.
    assert np.interp(sigma, d, rho) == pytest.approx(np.exp(-0.5), abs=0.15)


@pytest.mark.parametrize("d_sigma", [0.6, 1.0, 1.5])
def test_the_inversion_recovers_the_elevation_distance_of_other_tissue(gel, d_sigma):
    ph, probe = gel
    sigma = probe.params.elevation_fwhm / 2.3548
    calib = elevation(ph, probe.acquire(PRESS, 0.0))
    # Another tissue region (the probe 3 mm along the elevation axis): other scatterers, the same curve.
    other = probe.acquire(PRESS, 0.0).displaced(T_from_pose([0, 0, 0.003], [0, 0, 0]))
    f = elevation(ph, other, calibration_steps=3)
    f.curve = calib.curve
    d = d_sigma * sigma
    s = f.measure(other.displaced(T_from_pose([0, 0, -d], [0, 0, 0])))[0][0]
    # The mean of N patch correlations scatters by σ_ρ/√N; through the slope ρ'(d) of the curve that is
    # σ_ρ/(√N |ρ'|) in distance: 3 of those.
    cd, crho, cstd = calib.curve["d"], calib.curve["rho"], calib.curve["rho_std"]
    slope = np.interp(d, 0.5 * (cd[1:] + cd[:-1]), np.diff(crho) / np.diff(cd))
    tol = 3 * np.interp(d, cd, cstd) / np.sqrt(len(f.patches.p)) / abs(slope)
    assert abs(s - d) < tol, (s, d, tol)
    assert tol < 0.5 * d                      # the tolerance is tight enough to mean something
    L = f.interaction(f.measure(other)[1])
    assert L[0, 2] == -1.0 and L[0, 3] == pytest.approx(-f.patches.c[1])
