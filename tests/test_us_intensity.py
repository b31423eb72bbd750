"""Intensity-based ultrasound features (Nadeau & Krupa 2013): L against an analytic volume (closed form),
against finite differences of the simulator's own images in all six DOF, the in-plane rows against an
exactly translated image, the constant desired L, determinism and bad configurations."""
import numpy as np
import pytest
from pydantic import ValidationError

from medvs.errors import FeatureLost
from medvs.feature.ultrasound.intensity import UsIntensityFeature
from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.modality.ultrasound.frame import UsFrame
from medvs.phantom import load_phantom

PX = 2e-4
#: The probe at the top of the gel box, 2 mm in, 35 mm beside the inclusions: plain gel below it.
PLAIN = T_from_pose([0.035, -0.002, 0], [np.pi / 2, 0, 0])
#: A region 20 mm deep, 12 × 12 mm, sampled every 2 px.
ROI = {"center": [0.0, 0.02], "size": [0.012, 0.012], "step": 0.0004}


@pytest.fixture(scope="module")
def phantom():
    return load_phantom("gel_box")


#: The exact-transport premise of these tests: a lateral PSF the same at every depth (an axial move
#: would otherwise also change each scatterer's beam) and no wider than the 10 px kept from the
#: edges (the side lobes reach past them), no electronic noise (it does not move with the tissue)
#: and one ray per scan line (the apertures' rays reach beyond the image's lateral edges, where the
#: image has no tissue to carry along).
EXACT = {"focal_depth": None, "side_lobe_db": None, "noise_floor_db": None, "soft_shadows": False}


@pytest.fixture(scope="module")
def probe(phantom):
    return Us2d(Us2dParams(depth=0.03, width=0.02, **EXACT), phantom, np.random.default_rng(0))


def feature(phantom, **kw):
    return UsIntensityFeature(UsIntensityFeature.Params(**{"roi": ROI, **kw}), phantom)


def fd_columns(f, frame, steps):
    """Central differences of s over the probe moved by exp(±h_k e_k) in its own frame (as tests/fdcheck.py:
    the slice seen from there is ``frame.displaced(exp(h e_k))``), each divided by 2 h_k: shape (dim, 6)."""
    cols = []
    for k, h in enumerate(steps):
        xi = np.zeros(6)
        xi[k] = h
        sp, _ = f.measure(frame.displaced(exp_twist(xi)))
        sm, _ = f.measure(frame.displaced(exp_twist(-xi)))
        cols.append((sp - sm) / (2 * h))
    return np.column_stack(cols)


# -- closed form: an analytic intensity volume -------------------------------------------------

#: Two plane waves of 8 mm wavelength in the phantom frame, along directions with every component
#: non-zero, so that each of the six columns of L is exercised.
K1 = 2 * np.pi / 0.008 * np.array([0.6, 0.48, 0.64])
K2 = 2 * np.pi / 0.008 * np.array([-0.36, 0.8, 0.48])


def volume(P):
    """Intensity of the analytic volume at phantom-frame points P (3, …)."""
    return 128 + 60 * np.sin(np.tensordot(K1, P, 1) + 0.3) + 40 * np.cos(np.tensordot(K2, P, 1))


def volume_frame(cTo, shape=(150, 100)):
    """A UsFrame whose image is the volume on the plane z = 0 of the probe at cTo, and so are its
    displaced slices: the exact 'tissue intensity field' the row [∇x, ∇y, ∇z, y∇z, −x∇z, x∇y − y∇x]
    assumes."""
    H, W = shape
    cu = (W - 1) / 2
    v, u = np.mgrid[0:H, 0:W].astype(float)
    P = np.stack([(u - cu) * PX, v * PX, np.zeros_like(u), np.ones_like(u)])
    oTc = inverse(cTo)

    def images(frame, name):
        return volume(np.tensordot(oTc, P, 1)[:3]).astype(np.float32)

    return UsFrame(0.0, cTo, PX, shape, cu, images=images, displace=lambda cTc2: volume_frame(inverse(cTc2) @ cTo))


@pytest.mark.parametrize("sigma", [0.0, 0.0008])
@pytest.mark.parametrize("pose", [([0.002, -0.001, 0.003], [1.4, 0.2, -0.3]), ([-0.004, 0.002, 0.0], [1.7, -0.4, 0.5])])
def test_interaction_is_the_derivative_of_an_analytic_volume(phantom, sigma, pose):
    """On a smooth volume the only errors are the discretised gradients: Scharr's central difference
    over a pixel and ∇z's over ±dz, each ≈ (k h)²/6 of the column for the wavenumber k = 2π/8 mm
    (0.4 % at h = 0.2 mm, 0.6 % at dz = 0.25 mm). A wrong sign is an error of 200 % of its column,
    a missing lever arm (y∇z, −x∇z, x∇y − y∇x) of 100 %; at σ = 0.8 mm, leaving out the smoothing
    terms σ² ∂∇z of the ωx, ωy columns costs 6–8 % of the ωy column (2 % at σ = 0.4 mm)."""
    f = feature(phantom, sigma=sigma)
    frame = volume_frame(T_from_pose(*pose))
    _, data = f.measure(frame)
    L = f.interaction(data)
    # Steps of ≈ 10 µm: truncation (k h)²/6 ≈ 1e-5, and 1e3 × the float32 rounding of the image.
    Ln = fd_columns(f, frame, [1e-5] * 3 + [5e-4] * 3)
    err = np.linalg.norm(L - Ln, axis=0) / np.linalg.norm(Ln, axis=0)
    assert np.all(err < 0.02), err


# -- the simulator's images -------------------------------------------------------------------

def test_an_in_plane_probe_translation_of_one_pixel_translates_the_image_exactly(phantom, probe):
    """The premise of the next test: the scatterers are fixed in the tissue and splatted on the probe's
    pixel grid, so a probe translation by a whole pixel moves the envelope by one pixel, to float32
    rounding, away from the lateral edges (the PSF there sees scatterers that came in). Axially the
    tissue also comes one pixel nearer the face: the gel's attenuation α minus the TGC's α_tgc, over
    the round trip of one pixel, brightens it by 10^(2 (α − α_tgc) f0 Δ / 20) (0.5 %)."""
    a = probe.acquire(PLAIN, 0.0)
    env = a.image("envelope")
    p = probe.params
    alpha = phantom.spec.meshes[0].tissue.attenuation
    gain = {0: 1.0, 1: 10 ** (2 * (alpha - p.tgc_alpha) * p.f0_mhz * PX * 100 / 20)}
    inner = (slice(10, -10), slice(10, -10))
    for k, (du, dv) in ((0, (1, 0)), (1, (0, 1))):
        xi = np.zeros(6)
        xi[k] = PX
        b = a.displaced(exp_twist(xi)).image("envelope")
        # The probe moved by +1 px: the tissue moved by −1 px in the image.
        shifted = np.roll(env, (-dv, -du), axis=(0, 1))
        assert np.abs(b[inner] - gain[k] * shifted[inner]).max() < 1e-4 * env.max(), k


def test_in_plane_rows_match_the_exactly_translated_image(phantom, probe):
    """Over ±1 px of probe translation the image moves exactly, so the finite difference of s is the
    central difference of the smoothed image over one pixel; ∇x, ∇y are Scharr's, i.e. the same central
    difference smoothed across by [3, 10, 3]/16 (variance 0.375 px²) on an image already smoothed by
    σ = 2 px (variance 4 px²): a few % apart, 4 % and 8 % measured. The bound 15 % is far from the
    100 % of a missing column or a wrong pixel scale (50 % for a factor 2) and the 200 % of a sign."""
    f = feature(phantom)
    frame = probe.acquire(PLAIN, 0.0)
    _, data = f.measure(frame)
    L = f.interaction(data)
    Ln = fd_columns(f, frame, [PX, PX])
    err = np.linalg.norm(L[:, :2] - Ln, axis=0) / np.linalg.norm(Ln, axis=0)
    assert np.all(err < 0.15), err


def _agreement(pred, meas):
    """Correlation of the predicted and measured changes, and the slope of meas on pred."""
    return float(np.corrcoef(pred, meas)[0, 1]), float(pred @ meas / (pred @ pred))


#: Steps of about one pixel of motion of the region (0.2 mm): ωx and ωz about the probe face, 20 mm above
#: the region's centre; ωy about the probe axis, 6 mm from its sides.
STEPS = [PX, PX, PX, 0.01, 0.033, 0.01]
#: Lowest correlation per DOF. Translations: the image moves (nearly) rigidly, > 0.9. Rotations also
#: turn the PSF. About z (in plane) the lateral PSF turns: the scatterers across a resolution cell change
#: depth by θ·Δx, their echoes' phases by 2kθΔx, and the speckle partly decorrelates (0.86 measured).
#: About x the beam tilts in elevation: across the slice thickness (σ_e = 0.85 mm) the path lengths
#: change by θ·Δz, the phases by 2kθσ_e ≈ 0.24 rad at θ = 0.01 rad (2k = 28,600 /m at 3.5 MHz), a
#: decorrelation 1 − ρ ≈ 0.03, whose change is about as large as the predicted one (y θ ∇z, 0.2 mm of a
#: speckle that decorrelates over 0.85 mm): correlation ≈ 1/√2, 0.76 measured. About y the lever arm is
#: lateral and the PSF turns in the x–z plane (no depth change): 0.93 measured. The model
#: [∇x, ∇y, ∇z, y∇z, −x∇z, x∇y − y∇x] treats the image as a slice of a fixed volume and misses the
#: turning beam; a sign error would make every correlation negative.
MIN_CORR = [0.9, 0.9, 0.9, 0.55, 0.75, 0.7]


def test_all_six_columns_predict_the_simulator_image_change(phantom, probe):
    """Finite differences of the simulator's own B-mode slices (smoothed, σ = 0.4 mm), probe moved by
    about a pixel: each column's prediction L_k h_k correlates with the measured change and has a slope
    near 1 (1.02, 1.01, 1.03, 1.08, 1.09, 0.95 measured). Steps under a pixel would measure the bilinear
    splat of the scatterers instead: the image is only piecewise smooth in the sub-pixel pose."""
    f = feature(phantom)
    frame = probe.acquire(PLAIN, 0.0)
    _, data = f.measure(frame)
    L = f.interaction(data)
    Ln = fd_columns(f, frame, STEPS)
    got = [_agreement(L[:, k], Ln[:, k]) for k in range(6)]
    for k, (corr, slope) in enumerate(got):
        assert corr > MIN_CORR[k] and 0.8 < slope < 1.25, (k, got)


def test_a_pixel_roi_is_the_same_region_as_the_metric_one(phantom, probe):
    frame = probe.acquire(PLAIN, 0.0)
    cu = (probe.model.shape[1] - 1) / 2
    px = {"center": [cu + ROI["center"][0] / PX, ROI["center"][1] / PX], "size": [60, 60], "step": 2}
    a, b = feature(phantom), UsIntensityFeature(UsIntensityFeature.Params(roi_px=px), phantom)
    (sa, da), (sb, db) = a.measure(frame), b.measure(frame)
    assert a.dim == b.dim == 900
    np.testing.assert_allclose(sb, sa, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.interaction(db), a.interaction(da), rtol=1e-9, atol=1e-9)


def test_desired_gradient_keeps_the_desired_interaction_and_costs_one_slice(phantom):
    """gradient: desired measures s on the frame alone (no displaced slices) and gives the L of the
    desired frame whatever the frame."""
    star = volume_frame(T_from_pose([0.0, 0.0, 0.0], [1.5, 0.0, 0.0]))
    f = feature(phantom, gradient="desired")
    f.set_desired(star)
    _, d_star = feature(phantom).measure(star)
    cur = volume_frame(T_from_pose([0.001, 0.0, 0.0005], [1.5, 0.05, 0.0]))
    cur.displace = None                   # a displaced slice would raise KeyError
    s, data = f.measure(cur)
    np.testing.assert_array_equal(f.interaction(data), feature(phantom).interaction(d_star))
    assert s.shape == (900,)


def test_same_pose_same_features_from_another_probe(phantom, probe):
    other = Us2d(Us2dParams(depth=0.03, width=0.02, **EXACT), phantom, np.random.default_rng(7))
    f = feature(phantom)
    (s1, d1), (s2, d2) = f.measure(probe.acquire(PLAIN, 0.0)), f.measure(other.acquire(PLAIN, 0.0))
    assert np.array_equal(s1, s2) and np.array_equal(f.interaction(d1), f.interaction(d2))


def test_without_a_region_the_default_is_20_mm_square_20_mm_deep(phantom):
    f = UsIntensityFeature(UsIntensityFeature.Params(), phantom)
    x, y = f.grid
    assert f.dim == 2500 and np.allclose([x.min(), x.max(), y.min(), y.max()], [-0.0098, 0.0098, 0.0102, 0.0298])


def test_a_region_outside_the_image_is_lost(phantom, probe):
    f = feature(phantom, roi={"center": [0.0, 0.027], "size": [0.012, 0.012], "step": 0.0004})
    with pytest.raises(FeatureLost, match="outside the image"):
        f.measure(probe.acquire(PLAIN, 0.0))


@pytest.mark.parametrize("bad", [
    {"roi": ROI, "roi_px": {"center": [50, 50], "size": [20, 20]}},                 # two regions
    {"roi": {**ROI, "size": [0.0, 0.01]}},                                          # empty
    {"roi": {**ROI, "step": 1e-6}},                                                 # too many samples
    {"roi": ROI, "image": "labels"},                                                # not an intensity
    {"roi": ROI, "dz": 0.0},
    {"roi": ROI, "sigma": -1e-4},
    {"roi": {**ROI, "radius": 0.01}},                                               # unknown key
])
def test_bad_configurations_are_validation_errors(bad):
    with pytest.raises(ValidationError):
        UsIntensityFeature.Params(**bad)
