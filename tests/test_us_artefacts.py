"""The 2D B-mode's artefacts, each against the closed form of its model (docs/ultrasound.md).

Boundary echoes linear in R, posterior enhancement exp(2Δα f0 chord), the focal zone's lateral
speckle size from the kernel applied at each depth, the side lobes of the beam, soft shadow edges
from the apertures' rays, the electronic noise floor, reverberation replicas at n·d.
"""
import math

import numpy as np
import pytest
from trimesh.creation import box

from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.speckle import SPECULAR_GAIN, SpeckleModel
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.phantom import load_phantom
from medvs.phantom.phantom import Phantom, PhantomSpec, Tissue
from medvs.verify.ultrasound import SPECKLE_BLOCK

#: The probe 2 mm into a phantom whose skin is z = 0, imaging the plane y = 0.
PRESS = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
PX = 0.0002
#: Every artefact off: each test turns on the one it checks.
PLAIN = {"focal_depth": None, "side_lobe_db": None, "soft_shadows": False, "face_reflection": None,
         "noise_floor_db": None, "tgc": False}


def at_elevation(z):
    return T_from_pose([0, -0.002, z], [np.pi / 2, 0, 0])


def layered(z_top, z_bottom, depth_mm=8.0, echo=0.0):
    """A lossless block of impedance ``z_top`` over one of ``z_bottom`` from ``depth_mm`` under the skin
    (the lower one nested in the upper: one boundary), both of echogenicity ``echo``."""
    tissue = {"echogenicity": echo, "scatterer_density": 10.0, "attenuation": 0.0}
    spec = {"name": "layers", "meshes": [
        {"name": "top", "primitive": {"type": "box", "extents": [0.1, 0.08, 0.08]}, "pose": {"t": [0, 0, -0.04]},
         "tissue": {**tissue, "impedance": z_top}},
        {"name": "bottom", "primitive": {"type": "box", "extents": [0.09, 0.07, 0.06]},
         "pose": {"t": [0, 0, -0.002 - depth_mm * 1e-3 - 0.03]}, "tissue": {**tissue, "impedance": z_bottom}}]}
    return Phantom(PhantomSpec(**spec), ".")


def probe(phantom, **params):
    return Us2d(Us2dParams(**{**PLAIN, **params}), phantom, np.random.default_rng(0))


# -- boundary echoes ---------------------------------------------------------------------------------
@pytest.mark.parametrize("R", [0.02, 0.1, 0.6, 0.9])
def test_a_boundary_at_normal_incidence_echoes_linearly_in_the_amplitude_reflection_coefficient(R):
    """Peak / ref = SPECULAR_GAIN·R: the amplitude coefficient |Z₂ − Z₁|/(Z₂ + Z₁), not its square
    (the intensity coefficient, R times weaker), and not dimmed by its own boundary's 1 − R² loss (the
    loss applies below the echo: 19 % off at R = 0.9)."""
    z1 = 1.5
    z2 = z1 * (1 + R) / (1 - R)
    p = probe(layered(z1, z2))
    env = p.acquire(PRESS, 0.0).image("envelope")
    cols = slice(40, -40)                       # away from the lateral edges and the box's sides
    row = 40                                    # the boundary, 8 mm deep: on a row, the pulse's peak
    assert int(np.argmax(env[:, 128])) == row
    peak = env[row, cols] / p.model.ref
    assert peak.std() < 1e-3 * peak.mean()      # laterally uniform (unit-sum lateral kernel)
    assert peak.mean() == pytest.approx(SPECULAR_GAIN * R, rel=0.005)


def test_a_tilted_boundary_fades_by_coherent_cancellation_past_asin_1_over_2_f_number():
    """Sources along a boundary tilted by θ (the probe turned in plane) reach a pixel with phases ramping
    by 2k·sinθ per unit length, through the lateral and axial Gaussians: the continuous sum gives
    ``cos²θ · exp(−(2k sinθ)²/(2A)) / (σ_lat √A)``, ``A = cos²θ/σ_lat² + sin²θ/σ_ax²``, re normal incidence.
    The image samples the pulse (σ_ax 0.7 px) off its peak where the boundary crosses rows between
    samples: measured within −30 % / +5 % of the sum; gone (< 5 %) past asin(1/(2F#)) = 14°."""
    from medvs.modality.ultrasound.speckle import axial_sigma

    R = 0.1
    p = probe(layered(1.5, 1.5 * (1 + R) / (1 - R), depth_mm=20.0))
    m = p.model
    s_lat, s_ax = m.sigma_lat, axial_sigma(p.params.f0_mhz, p.params.bandwidth)
    peaks = []
    for deg in (0, 5, 10, 20):
        th = np.radians(deg)
        env = p.acquire(T_from_pose([0, 0, 0], [0, 0, th]) @ PRESS, 0.0).image("envelope").astype(float)
        peaks.append(np.median(env[60:200, 100:156].max(axis=0)))      # along the boundary, centre columns
        a = np.cos(th) ** 2 / s_lat ** 2 + np.sin(th) ** 2 / s_ax ** 2
        b = m.k2 * np.sin(th)
        predicted = np.cos(th) ** 2 * np.exp(-b * b / (2 * a)) / (s_lat * np.sqrt(a))
        ratio = peaks[-1] / peaks[0]
        if deg < 14:
            assert 0.7 * predicted <= ratio <= 1.05 * predicted, (deg, ratio, predicted)
        else:
            assert ratio < 0.05, (deg, ratio)
    assert np.all(np.diff(peaks) < 0)


def test_the_abdomen_lesion_has_a_bright_capsule_where_the_beam_meets_it_square():
    """The lesion's capsule (2.0 MRayl in liver of 1.65: R = 0.096, ≈ 8.6× the speckle's RMS before the
    losses) stands out of the lesion's own speckle (echogenicity 2.2) at the top of its section: the
    brightest of 5 rows about the contour, median over the columns within 0.7 mm of its apex, against
    the same statistic 2–8 mm deeper inside it."""
    p = Us2d(Us2dParams(), load_phantom("abdomen"), np.random.default_rng(0))
    env = p.acquire(PRESS, 0.0).image("envelope").astype(float)
    cu = p.model.cu
    cols = slice(int(round(cu + 7.3e-3 / PX)), int(round(cu + 8.7e-3 / PX)) + 1)   # the lesion at x = 8 mm
    top = int(round(27e-3 / PX))                 # its apex, 36 − 7 − 2 mm under the face
    def stat(r):
        return np.median(env[r - 2:r + 3, cols].max(axis=0))
    inside = max(stat(top + d) for d in range(10, 45, 5))
    assert stat(top) > 1.5 * inside


# -- posterior enhancement ---------------------------------------------------------------------------
@pytest.mark.parametrize("soft", [False, True])
def test_tissue_under_a_lossless_cyst_is_brighter_by_the_attenuation_it_did_not_suffer(soft):
    """Mean envelope 2–10 mm under the cyst, central third of its width, over that beside it at the same
    depths: ⟨exp(2 (α_gel − α_cyst) chord(x))⟩ (α in Np/m at f0, round trip; TGC cancels at one depth).
    With soft shadows the enhancement spreads over the receive cone (w_rx ≈ 6–10 mm here) and the
    centre loses a little of it: still within the issue's 20 %."""
    ph = load_phantom("cyst_gel")
    p = probe(ph, soft_shadows=soft, tgc=True)
    m = p.model
    a = ph.spec.meshes[1].primitive.radius
    depth_c = 0.018 - 0.002                     # the cyst's axis under the probe face
    x = (np.arange(m.shape[1]) - m.cu) * PX
    y = (np.arange(m.shape[0]) + 0.5) * PX
    rows = (y > depth_c + a + 0.002) & (y < depth_c + a + 0.010)
    below = np.abs(x) < a / 3
    beside = (np.abs(x) > 2 * a) & (np.abs(x) < 0.025 - 0.002)
    under, side = [], []
    for z in (-0.015, -0.005, 0.005, 0.015):   # 10 mm apart: independent speckle
        env = p.acquire(at_elevation(z), 0.0).image("envelope").astype(float)
        under.append(env[np.ix_(rows, below)].mean())
        side.append(env[np.ix_(rows, beside)].mean())
    measured = np.mean(under) / np.mean(side)
    d_alpha = m.tissue.alpha_np[1] - m.tissue.alpha_np[2]
    chord = 2 * np.sqrt(a * a - x[below] ** 2)
    expected = np.mean(np.exp(2 * d_alpha * chord))
    assert expected > 2.0                         # a visible enhancement (≈ +6.5 dB)
    assert measured == pytest.approx(expected, rel=0.2)
    assert measured > 1 + 0.5 * (expected - 1)    # a shadow (a sign error) fails by far


# -- focal zone ---------------------------------------------------------------------------------------
def lateral_acf(I, lags):
    """Intensity autocorrelation coefficient along the rows of I (n_rows, n_cols) at each lag (the band's
    mean removed: a row's own mean would bias ρ down by ≈ the correlation length over the row's)."""
    I = I - I.mean()
    var = (I * I).mean()
    return np.array([(I[:, :-k] * I[:, k:]).mean() / var if k else 1.0 for k in lags])


def fwhm(rho, lags):
    """Full width at half maximum of a decreasing ρ(lag), linear between lags."""
    k = int(np.argmax(rho < 0.5))
    return 2 * (lags[k - 1] + (rho[k - 1] - 0.5) / (rho[k - 1] - rho[k]))


def predicted_acf(kernel, lags):
    """ρ_I(Δ) = |C(Δ)|²/|C(0)|² of the field made by the lateral kernel from white scatterers splatted
    bilinearly (their own lateral correlation [1/6, 2/3, 1/6])."""
    c = np.correlate(kernel.astype(float), kernel.astype(float), "full")
    c = np.convolve(c, [1 / 6, 2 / 3, 1 / 6])
    mid = len(c) // 2
    return np.array([(c[mid + k] / c[mid]) ** 2 for k in lags])


@pytest.fixture(scope="module")
def focused_block():
    ph = Phantom(PhantomSpec(**SPECKLE_BLOCK), ".")
    p = probe(ph, focal_depth=0.02, depth=0.04, width=0.02)
    return p, [p.acquire(at_elevation(z), 0.0).image("envelope").astype(float) ** 2
               for z in (-0.015, -0.005, 0.005, 0.015)]


def test_the_beam_width_follows_the_gaussian_beam_closed_form():
    """Transmit waist σ0 = √2 σ_f focused at z_f and a dynamic receive of σ_rx = σ0: at z_f ± z_R, where the
    transmit beam is √2 σ0 wide (z_R = 2π σ0²/λ, the Rayleigh range of its 1/e² radius √2 σ0), the two-way
    σ is (1/(2σ0²) + 1/σ0²)^(−1/2) = √(4/3) σ_f; at z_f σ_f; far away √2 σ_f (the receive beam alone)."""
    from medvs.modality.ultrasound.speckle import lateral_sigma

    sf, lam, zf = 3.7e-4, 4.4e-4, 0.025
    z_r = 2 * math.pi * 2 * sf ** 2 / lam
    s = lateral_sigma(np.array([zf, zf - z_r, zf + z_r, zf + 100 * z_r]), sf, zf, lam) / sf
    assert s == pytest.approx([1.0, math.sqrt(4 / 3), math.sqrt(4 / 3), math.sqrt(2)], rel=1e-4)


def test_lateral_speckle_is_finest_at_the_focal_depth_and_grows_as_the_applied_kernels_say(focused_block):
    p, images = focused_block
    m = p.model
    lags = np.arange(8)
    band = 20                                   # 4 mm bands
    measured, predicted, depths = [], [], []
    for r0 in range(20, m.shape[0] - band, band):
        I = np.concatenate([im[r0:r0 + band, 8:-8] for im in images])
        measured.append(fwhm(lateral_acf(I, lags), lags))
        rho = np.mean([predicted_acf(m.lateral_kernel_at(r), lags) for r in range(r0, r0 + band)], axis=0)
        predicted.append(fwhm(rho, lags))
        depths.append((r0 + band / 2) * PX)
    measured, predicted, depths = map(np.array, (measured, predicted, depths))
    # Estimator spread: ≈ 1/√N of ρ over N ≈ 1,400 speckle cells a band (≈ 3 % of the width); 10 %.
    assert np.allclose(measured, predicted, rtol=0.1), (measured, predicted)
    focus = int(np.argmin(predicted))
    assert abs(depths[focus] - 0.02) <= 0.002 and int(np.argmin(measured)) == focus, (measured, depths)
    # Far from the focus the beam is up to √2 wider (dynamic receive focus): the speckle with it.
    assert measured[-1] > 1.15 * measured[focus] and measured[0] > 1.1 * measured[focus]


def test_the_beam_has_sinc_squared_side_lobes_at_1_43_lambda_f_number():
    """The lateral response to a point at the focus: main lobe FWHM λ·F#, first lobes at ±1.43 λF#
    at side_lobe_db (−26.5 dB, the rectangular aperture's sinc²), within the sampling of the lobe."""
    import cv2

    p = probe(load_phantom("gel_box"), focal_depth=0.02, side_lobe_db=-26.5)
    m = p.model
    iq = np.zeros((m.n_samples, m.n_lines, 2), np.float32)
    row, col = 100, 128
    iq[row, col, 0] = 1.0
    out = m._psf(iq, np.zeros_like(iq))
    prof = cv2.magnitude(out[row, :, 0], out[row, :, 1]).ravel()
    prof = prof / prof.max()
    lam_f = m.wavelength * p.params.f_number / PX            # λ·F# in pixels
    side = np.arange(col + int(1.2 * lam_f), col + int(2 * lam_f) + 1)      # past the main lobe's tail
    k = side[np.argmax(prof[side])]
    assert prof[k - 1] < prof[k] > prof[k + 1]                                # a lobe, not a tail
    assert abs(k - col - 1.43 * lam_f) <= 0.5 + 0.02 * lam_f          # the nearest column
    assert 20 * np.log10(prof[k]) == pytest.approx(-26.5, abs=1.0)
    half = np.flatnonzero(prof[col:] < 0.5)[0]
    assert 2 * (half - 0.5) == pytest.approx(lam_f, abs=1.0)            # main lobe unchanged
    p0 = probe(load_phantom("gel_box"), focal_depth=0.02)
    out0 = p0.model._psf(iq, np.zeros_like(iq))
    prof0 = cv2.magnitude(out0[row, :, 0], out0[row, :, 1]).ravel()
    assert prof0[k] / prof0.max() < 0.2 * prof[k]            # without lobes: the main lobe's tail only


# -- soft shadows --------------------------------------------------------------------------------------
@pytest.mark.parametrize("focal_mm", [25.0, 10.1])
def test_a_shadow_edge_ramps_over_the_transmit_and_receive_cones(focal_mm):
    """Behind a thin edge of one-way transmission τ at depth z' (for x < x_e), at lateral distance e and
    depth z: T = [τ + (1 − τ) f_tx(e)]·[τ + (1 − τ) f_rx(e)], f(e) = clip(½ + e/w, 0, 1),
    w_tx = |z_f − z'|/F#, w_rx = (z − z')/F# (at least a pixel): the box means of the one-way
    transmission over the rays of each aperture. With the focus at the obstacle the transmit
    beam is a step."""
    gel, bone = Tissue(attenuation=0.0, impedance=1.5), Tissue(attenuation=100.0, impedance=1.5)
    p = Us2dParams(**{**PLAIN, "soft_shadows": True, "focal_depth": focal_mm * 1e-3, "depth": 0.04, "width": 0.04})
    m = SpeckleModel(p, [(box(extents=(0.1, 0.1, 0.1)), gel), (box(extents=(0.01, 0.01, 0.01)), bone)], seed=1)
    lab = np.ones(m.shape, np.uint8)
    k, xe = 50, 100                                # the obstacle: row 50 (10.1 mm), columns < 100
    lab[k, :xe] = 2
    T = m._transmission(lab).astype(float)
    tau = math.exp(-0.5 * float(m.att_lut[2]))      # one way through the obstacle's row
    F, zp = p.f_number, (k + 0.5) * PX
    e = (np.arange(m.shape[1]) + 0.5 - xe) * PX
    for row in (80, 130, 190):
        z = (row + 0.5) * PX
        f = [tau + (1 - tau) * np.clip(0.5 + e / max(w, PX), 0, 1) for w in (abs(p.focal_depth - zp) / F, (z - zp) / F)]
        assert np.abs(T[row] - f[0] * f[1]).max() < 1e-4, row
    assert T[190, :10].max() == pytest.approx(tau * tau, rel=1e-4)       # wholly behind it
    jump = T[190, xe] - T[190, xe - 1]
    if focal_mm == 10.1:                           # focus at the obstacle: the profile jumps at the edge
        assert jump > 0.4 * (1 - tau)
    else:
        assert jump < 0.1 * (1 - tau)


# -- noise floor ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lumen():
    """An anechoic tank: no scatterer echoes, no boundary in the image; only the electronic noise."""
    spec = {"name": "tank", "meshes": [{"name": "water", "primitive": {"type": "box", "extents": [0.1, 0.08, 0.08]},
                                         "pose": {"t": [0, 0, -0.04]},
                                         "tissue": {"echogenicity": 0.0, "impedance": 1.48, "attenuation": 0.002}}]}
    return probe(Phantom(PhantomSpec(**spec), "."), noise_floor_db=-45.0, tgc=True, depth=0.03, width=0.03)


def test_the_noise_floor_is_a_rayleigh_envelope_of_the_set_level_under_the_display_black(lumen):
    m = lumen.model
    f = lumen.acquire(PRESS, 0.0)
    env = f.image("envelope").astype(float)[12:, :]      # under the skin's echo
    sigma_n = m.ref * 10 ** (-45 / 20)
    N = env.size                                          # white noise: independent pixels
    # Rayleigh of E|n|² = σ_n²: mean σ_n √π/2, relative spread √(4/π − 1)/√N of the mean.
    assert env.mean() == pytest.approx(sigma_n * math.sqrt(math.pi) / 2, rel=3 * 0.523 / math.sqrt(N))
    assert (env ** 2).mean() == pytest.approx(sigma_n ** 2, rel=3 / math.sqrt(N))
    # Black sits at 20 − DR = −40 dB: 5 dB above the floor, P(|n| > 10^(5/20) σ_n) = exp(−10^0.5).
    lit = float((f.image("bmode")[12:, :] > 0).mean())
    q = math.exp(-10 ** 0.5)
    assert lit == pytest.approx(q, abs=4 * math.sqrt(q * (1 - q) / N))


def test_the_noise_is_the_same_for_the_same_pose_and_time_and_new_for_another(lumen):
    a = lumen.acquire(PRESS, 0.0).image("envelope")
    b = lumen.acquire(PRESS, 0.0).image("envelope")
    assert np.array_equal(a, b)
    N = a.size
    for other in (lumen.acquire(PRESS, 0.1).image("envelope"),                       # later
                  lumen.acquire(PRESS, 0.0).displaced(T_from_pose([0, 0, 1e-6], [0, 0, 0])).image("envelope")):
        assert abs(np.corrcoef(a.ravel(), other.ravel())[0, 1]) < 4 / math.sqrt(N)


# -- reverberation -------------------------------------------------------------------------------------
def test_a_strong_near_field_interface_reverberates_at_multiples_of_its_depth():
    """Replica n at n·d of amplitude A₁ (R R_f T(d))^(n − 1), T(d) the round trip above the boundary (1
    with no attenuation): A_n/A₁ = (R R_f)^(n − 1), and nothing between the replicas."""
    R, rf = 0.6, 0.5
    z1 = 1.5
    p = probe(layered(z1, z1 * (1 + R) / (1 - R)), face_reflection=rf)
    env = p.acquire(PRESS, 0.0).image("envelope")[:, 128].astype(float)
    g = R * rf                                      # T(d) = 1 above the lossless boundary
    a1 = env[40]
    for n in (2, 3, 4):
        seg = env[40 * n - 5:40 * n + 6]
        assert int(np.argmax(seg)) == 5, n                          # at n·d
        assert seg.max() / a1 == pytest.approx(g ** (n - 1), rel=0.02), n
    assert env[60] < 1e-3 * a1                                      # nothing between


def test_a_weak_interface_does_not_reverberate():
    R = 0.02
    p = probe(layered(1.5, 1.5 * (1 + R) / (1 - R)), face_reflection=0.5)
    env = p.acquire(PRESS, 0.0).image("envelope")[:, 128].astype(float)
    assert env[80] < 1e-6 * env[40]
