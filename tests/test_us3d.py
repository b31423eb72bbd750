"""3D ultrasound: the volume (same tissue as the 2D probe, labels, needle echo and shadow, contact) and the
interaction matrices of its features against finite differences of the simulator's own volumes."""
import numpy as np
import pytest

from medvs.errors import StopRun
from medvs.feature.ultrasound.volume import Us3dIntensityFeature, Us3dNeedleFeature, Us3dTargetFeature
from medvs.geometry import T_from_pose, exp_twist
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.modality.ultrasound.us3d import Us3d, Us3dParams
from medvs.modality.ultrasound.frame3d import Us3dFrame
from medvs.modality.ultrasound.speckle import cell_hash
from medvs.sections.cut import plane_segments
from medvs.sections.labels import fill_labels
from medvs.phantom import load_phantom

VOX = 0.0005
ON_SKIN = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])       # the probe 2 mm into the skin, looking down


@pytest.fixture(scope="module")
def lesion():
    ph = load_phantom("lesion_gel")
    return ph, Us3d(Us3dParams(width=0.04, depth=0.04, elevation=0.04, voxel_size=VOX), ph, None)


@pytest.fixture(scope="module")
def needle():
    ph = load_phantom("us3d_needle")
    # A needle-guidance probe: 5 MHz, lateral FWHM 0.62 mm, elevation 1 mm (the default 2.5 MHz probe's
    # 1.8 mm lateral blur along the shaft puts the tip 1–2 voxels off).
    return ph, Us3d(Us3dParams(width=0.04, depth=0.04, elevation=0.04, voxel_size=VOX, f0_mhz=5.0, f_number=2.0,
                               elevation_fwhm=0.001), ph, None)


def numeric_L(feature, frame, steps):
    """Central differences of s under the probe twists exp(±h e_k) (h = steps[k]), from displaced volumes."""
    cols = []
    for k, h in enumerate(steps):
        xi = np.zeros(6)
        xi[k] = h
        sp = feature.measure(frame.displaced(exp_twist(xi)))[0]
        sm = feature.measure(frame.displaced(exp_twist(-xi)))[0]
        cols.append((sp - sm) / (2 * h))
    return np.column_stack(cols)


def test_same_scatterers_as_the_2d_probe(lesion):
    """The hash a 3D probe uses gives, cell for cell, the bits of the 2D probe's scatterers (same tissue)."""
    ph, _ = lesion
    m = Us2d(Us2dParams(depth=0.02, width=0.02), ph, None).model
    cTo = T_from_pose([0.001, -0.002, 0.0005], [1.5, 0.1, -0.2])
    X, Y, Z, bits, *_, inside = m.scatterers(cTo)
    P = (np.column_stack([X, Y, Z])[inside] - cTo[:3, 3]) @ cTo[:3, :3]    # phantom frame
    I = np.floor(P / m.cell).astype(np.int32)
    assert len(I) > 10000
    assert np.array_equal(cell_hash(I[:, 0], I[:, 1], I[:, 2], m.seed), bits[inside])


@pytest.mark.parametrize("rot", [[np.pi / 2, 0, 0], [1.2, 0.4, -0.3], [0.3, 2.0, 0.9]])
def test_the_volume_adds_the_scatterers_of_cell_hash(lesion, rot):
    """The 3D probe's scatterers, cell by cell those of cell_hash (the 2D probe's, above), each added
    trilinearly to the eight voxels around it (issue 19: sub-voxel splatting), with the label of its nearest
    voxel: against every cell of the lattice around the box, summed by numpy in float64."""
    ph, _ = lesion
    m = Us3d(Us3dParams(width=0.012, depth=0.008, elevation=0.005, voxel_size=VOX), ph, None).model
    cTo = T_from_pose([0.001, -0.002, 0.0005], rot)
    lab, _ = m.labels(cTo)
    R, t, h, (nz, ny, nx) = cTo[:3, :3], cTo[:3, 3], m.tissue.cell, m.shape
    pad = 2
    iq = np.zeros((nz, ny + 2 * pad, nx, 2), np.float32)
    m._scatterers(cTo, lab, iq, pad)
    got = iq[:, pad:pad + ny, :, 0] + 1j * iq[:, pad:pad + ny, :, 1]
    box = np.array([[-m.cu - 1, -1, -m.cw - 1], [nx - m.cu, ny, nz - m.cw]]) * VOX
    co = (np.array([[x, y, z] for x in box[:, 0] for y in box[:, 1] for z in box[:, 2]]) - t) @ R
    I = np.stack(np.meshgrid(*(np.arange(np.floor(lo / h) - 2, np.ceil(hi / h) + 3)
                               for lo, hi in zip(co.min(0), co.max(0))), indexing="ij")).reshape(3, -1)
    I = I.astype(np.int32)
    bits = cell_hash(I[0], I[1], I[2], m.tissue.seed32)
    P = np.stack([(I[j] + (((bits >> np.uint32(8 * j)) & np.uint32(255)) + 0.5) / 256) * h for j in range(3)])
    g = (R @ P + t[:, None]) / VOX + np.array([m.cu, 0.0, m.cw])[:, None]
    n = np.array([nx, ny, nz])[:, None]
    ok = np.all((g > -1) & (g < n), axis=0)
    assert ok.sum() > 3000
    g, bits = g[:, ok], bits[ok]
    u, v, w = (np.clip(np.floor(g[k] + 0.5), 0, n[k] - 1).astype(np.int64) for k in range(3))
    amp = ((bits >> np.uint32(24)) * (2 * np.sqrt(3.0) / 255) - np.sqrt(3.0)) * m.tissue.echo[lab[w, v, u]]
    a = amp * np.exp(-1j * m.k2 * g[1] * VOX)
    ref = np.zeros((nz, ny, nx), complex)
    i0 = np.floor(g).astype(np.int64)
    for d in np.ndindex(2, 2, 2):
        j = i0 + np.array(d)[:, None]
        wt = np.prod(1 - np.abs(g - j), axis=0)
        inb = np.all((j >= 0) & (j < n), axis=0)
        np.add.at(ref, (j[2, inb], j[1, inb], j[0, inb]), wt[inb] * a[inb])
    # float32 sums of ~ 10 terms of |a| ≤ √3 (rounding ~ 1e-6); nearest-voxel binning is off by ~ 1.
    assert np.abs(got - ref).max() < 1e-5 * np.sqrt(3.0)
    assert np.abs(ref).max() > 1.0


def test_labels_match_the_2d_fill(lesion):
    """Ray-parity labels along y against the 2D probe's plane cut and scanline fill (along x) of every slice."""
    ph, probe = lesion
    cTo = T_from_pose([0.003, -0.003, -0.002], [1.45, 0.15, 0.2])
    lab = probe._frame(cTo, 0.0, 0.002).image("labels")
    m = probe.model
    V, F, N = m.meshes[1]
    bad = inside = 0
    for w in range(lab.shape[0]):
        ref = np.zeros(lab.shape[1:], np.uint8)
        P, Q, _ = plane_segments(V, F, N, T_from_pose([0, 0, -(w - m.cw) * VOX], [0, 0, 0]) @ cTo)
        if len(P):
            fill_labels(ref, P, Q, 1, VOX, m.cu)
        got = lab[w] == 2
        inside += int(ref.sum())
        diff = got != (ref == 1)
        bad += int(diff.sum())
        # A disagreement is a voxel at the edge of the region (its centre within a voxel of the contour).
        if diff.any():
            edge = (ref == 1) ^ (np.roll(ref, 1, 0) == 1) | (ref == 1) ^ (np.roll(ref, -1, 0) == 1) \
                | (ref == 1) ^ (np.roll(ref, 1, 1) == 1) | (ref == 1) ^ (np.roll(ref, -1, 1) == 1)
            assert edge[diff].all()
    assert inside > 10000 and bad < 0.01 * inside


def test_volume_is_deterministic(lesion):
    ph, probe = lesion
    other = Us3d(Us3dParams(width=0.04, depth=0.04, elevation=0.04, voxel_size=VOX), ph, None)
    a = probe._frame(ON_SKIN, 0.0, 0.002).image("bmode")
    b = other._frame(ON_SKIN, 0.0, 0.002).image("bmode")
    assert np.array_equal(a, b)


def test_needle_echo_and_shadow(needle):
    """The needle is brighter than the gel, and the gel under it darker than beside it."""
    ph, probe = needle
    f = probe._frame(ON_SKIN, 0.0, 0.002)
    b, lab = f.image("bmode").astype(float), f.image("labels")
    w, v, u = np.nonzero(lab == 2)
    assert np.median(b[w, np.maximum(v - 1, 0), u]) > 240          # the echo of its upper wall
    below = b[w, np.minimum(v + 8, b.shape[1] - 1), u]              # 4 mm under it
    beside = b[np.clip(w + 10, 0, b.shape[0] - 1), np.minimum(v + 8, b.shape[1] - 1), u]   # 5 mm aside
    assert np.median(below) < np.median(beside) - 60


def test_too_many_voxels_is_a_config_error():
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        Us3dParams(width=0.2, depth=0.2, elevation=0.2, voxel_size=0.0005)      # 400³


def test_no_contact_no_volume(lesion):
    _, probe = lesion
    with pytest.raises(StopRun) as e:
        probe.acquire(T_from_pose([0, 0.003, 0], [np.pi / 2, 0, 0]), 0.0)
    assert e.value.status == "contact_lost"


@pytest.mark.parametrize("source", ["labels", "image"])
def test_target_interaction_fd(lesion, source):
    """L = [−I | [p]×] of the centroid against finite differences of the measured centroid."""
    ph, probe = lesion
    feat = Us3dTargetFeature(Us3dTargetFeature.Params(marker="lesion", source=source), ph)
    f = probe._frame(T_from_pose([0.002, -0.002, 0.001], [1.5, 0.05, 0.1]), 0.0, 0.002)
    s, data = feat.measure(f)
    L = feat.interaction(data)
    # The image's region changes its shape through the speckle as the probe turns (the speckle decorrelates
    # over a few hundredths of a radian at the lesion's 20 mm): its rotation differences over 0.06 rad
    # average that noise (the truncation error, ~ h²|p|/6 ≈ 1e-5 m, is far below the tolerance).
    Ln = numeric_L(feat, f, [0.001] * 3 + [0.03 if source == "labels" else 0.06] * 3)
    # Translations: −1 on the diagonal; a centroid of ~3000 voxels moves by the step within a few
    # hundredths of a voxel, so 0.1 catches a sign or a factor; rotations: |[p]×| ≈ 0.02 m, and a
    # sign error is 2·|[p]×|. A thresholded region's shape also changes as the PSF turns with the
    # probe through the speckle: 30 % there.
    assert np.abs(L[:, :3] - Ln[:, :3]).max() < 0.1
    tol = 0.1 if source == "labels" else 0.3
    assert np.abs(L[:, 3:] - Ln[:, 3:]).max() < tol * np.abs(L[:, 3:]).max()


POSES = [np.r_[np.random.default_rng(k).uniform(-0.003, 0.003, 3), np.random.default_rng(k + 99).uniform(-0.06, 0.06, 3)]
         for k in range(6)] + [np.r_[0.001, 0, -0.002, 0.08, 0.0, 0.1], np.r_[0, 0, 0, 0, 0, 0.15]]


def test_needle_tip_within_a_voxel(needle):
    """The tip found in the volume against the mesh's tip, within a voxel at 8 poses, from the labels and
    from the B-mode (RANSAC line on the voxels ≥ 230, the end where the echo falls to half its plateau)."""
    ph, probe = needle
    err = {"labels": [], "image": []}
    for dp in POSES:
        cTo = np.linalg.solve(T_from_pose(dp[:3], dp[3:]), ON_SKIN)
        f = probe._frame(cTo, 0.0, 0.002)
        tip = cTo[:3, :3] @ [0.006, 0.004, -0.022] + cTo[:3, 3]
        for src in err:
            s, _ = Us3dNeedleFeature(Us3dNeedleFeature.Params(marker="needle", source=src, entry=[-1, 0, 0]),
                                     ph).measure(f)
            err[src].append(np.linalg.norm(s[:3] - tip) / VOX)
            axis = cTo[:3, :3] @ np.array([31.0, 16.0, -1.2]) / np.linalg.norm([31.0, 16.0, -1.2])
            assert s[3:] @ axis > np.cos(np.radians(3))
    assert max(err["labels"]) < 1.0 and max(err["image"]) < 1.0, err


def test_needle_interaction_fd(needle):
    ph, probe = needle
    feat = Us3dNeedleFeature(Us3dNeedleFeature.Params(marker="needle", source="labels", entry=[-1, 0, 0]), ph)
    f = probe._frame(ON_SKIN, 0.0, 0.002)
    s, data = feat.measure(f)
    L = feat.interaction(data)
    Ln = numeric_L(feat, f, [0.001] * 3 + [0.02] * 3)
    # The tip is the last inlier voxel: it moves by whole voxels, ±0.5 voxel over a 2 mm span.
    assert np.abs(L[:3, :3] - Ln[:3, :3]).max() < 0.3
    assert np.abs(L[3:, 3:] - Ln[3:, 3:]).max() < 0.15       # the axis, from the line fit
    assert np.abs(L[:3, 3:] - Ln[:3, 3:]).max() < 0.3 * np.abs(L[:3, 3:]).max()


class _AnalyticFrame(Us3dFrame):
    """A volume sampling a smooth tissue-fixed field I(p_o) (no speckle): its displaced volumes are exact."""

    def __init__(self, cTo):
        super().__init__(0.0, cTo, VOX, (64, 64, 64), 31.5, 31.5)
        w, v, u = np.meshgrid(*(np.arange(64.0),) * 3, indexing="ij")
        p = self.to_metric(np.column_stack([u.ravel(), v.ravel(), w.ravel()]))
        po = (p - cTo[:3, 3]) @ cTo[:3, :3]
        k = 2 * np.pi / 0.012                                       # a 12 mm wavelength
        I = 120 + 40 * np.sin(k * po[:, 0] + 0.3) * np.cos(0.8 * k * po[:, 1]) + 30 * np.sin(0.9 * k * po[:, 2])
        self.cache["bmode"] = I.reshape(self.shape).astype(np.float32)
        self.displace = lambda cTc2: _AnalyticFrame(np.linalg.solve(cTc2, cTo))


def test_intensity_interaction_analytic():
    """Every column of [∇I | p × ∇I] against finite differences of a smooth field carried by the tissue:
    a sign error in a column is a relative error of 2."""
    feat = Us3dIntensityFeature(Us3dIntensityFeature.Params(center=[0.002, 0.008, -0.001], half=[3, 3, 3],
                                                            step=3, sigma=1.0), None)
    f = _AnalyticFrame(T_from_pose([0.001, -0.003, 0.002], [1.5, 0.2, -0.1]))
    L = feat.interaction(feat.measure(f)[1])
    Ln = numeric_L(feat, f, [1e-5] * 3 + [5e-4] * 3)
    for k in range(6):
        assert np.abs(L[:, k] - Ln[:, k]).max() < 0.05 * np.abs(Ln[:, k]).max(), k


def test_intensity_interaction_fd_translations(lesion):
    """The translation columns against the simulator's own speckle volumes: a probe shift of one voxel
    moves every scatterer by one voxel, so the finite difference is that of the transported volume."""
    ph, probe = lesion
    feat = Us3dIntensityFeature(Us3dIntensityFeature.Params(center=[0.001, 0.02, 0.0], half=[4, 4, 4], step=2,
                                                            sigma=2.0), ph)
    f = probe._frame(ON_SKIN, 0.0, 0.002)
    L = feat.interaction(feat.measure(f)[1])
    Ln = numeric_L(feat, f, [VOX] * 3)
    for k in range(3):
        r = np.corrcoef(L[:, k], Ln[:, k])[0, 1]
        gain = (L[:, k] @ Ln[:, k]) / (L[:, k] @ L[:, k])
        assert r > 0.9 and 0.8 < gain < 1.2, (k, r, gain)


@pytest.fixture(scope="module")
def gel_volumes():
    """Envelope volumes of plain gel (24³ voxels of 0.5 mm, above the lesion) with the probe moved by d voxels
    along x, y and z (the phantom's pose in the probe frame moved by −d): {(axis, d): volume}."""
    ph = load_phantom("lesion_gel")
    probe = Us3d(Us3dParams(width=0.012, depth=0.012, elevation=0.012, voxel_size=VOX), ph, None)
    out = {}
    for k in range(3):
        for d in (0.0, 0.05, 0.1, 0.25, 0.5):
            out[k, d] = probe._frame(T_from_pose(-np.eye(3)[k] * d * VOX, [0, 0, 0]) @ ON_SKIN, 0.0, 0.002).image("envelope")
    return out


def _rho(a, b):
    """Pearson correlation of two volumes' interiors (3 voxels off each face: what moves in from outside)."""
    c = (slice(3, -3),) * 3
    return float(np.corrcoef(a[c].ravel(), b[c].ravel())[0, 1])


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_a_quarter_voxel_move_keeps_the_volume_correlated_and_the_change_is_smooth(gel_volumes, axis):
    """Issue 19, sub-voxel splatting: volumes 0.25 voxel apart correlate > 0.9 along x, y and z. A continuous
    splat moves every scatterer's contribution smoothly: 1 − ρ(d) ∝ d² for small d. Nearest-voxel binning
    makes a share d of the scatterers jump a voxel: 1 − ρ ∝ d, the exponent 1, which this fit rejects.
    The closed form for a Gaussian PSF of σ (voxels) after a linear splat: the intensity correlation
    exp(−d²/(2 σ_eff²)), σ_eff² = σ² + 1/6 (σ ≥ 0.6 axially, 1.57 laterally, 1.70 in elevation at the
    defaults): ≥ 0.94 at 0.25 voxel."""
    ds = np.array([0.05, 0.1, 0.25, 0.5])
    one_minus = np.array([1.0 - _rho(gel_volumes[axis, 0.0], gel_volumes[axis, d]) for d in ds])
    assert 1.0 - one_minus[2] > 0.9, one_minus
    slope = np.polyfit(np.log(ds), np.log(one_minus), 1)[0]
    assert abs(slope - 2.0) < 0.3, (slope, one_minus)


def test_the_volume_of_the_same_pose_is_the_same_after_another_pose(lesion):
    """The accumulator is kept across volumes: nothing of the last volume stays in the next one."""
    ph, _ = lesion
    probe = Us3d(Us3dParams(width=0.01, depth=0.01, elevation=0.01, voxel_size=VOX), ph, None)
    a = probe._frame(ON_SKIN, 0.0, 0.002).image("envelope")
    probe._frame(T_from_pose([-0.0013, -0.0002, 0.0007], [0, 0, 0]) @ ON_SKIN, 0.0, 0.002).image("envelope")
    b = probe._frame(ON_SKIN, 0.0, 0.002).image("envelope")
    assert np.array_equal(a, b)


def test_the_lesion_centroid_in_the_image_follows_the_probe_continuously():
    """Issue 19: with sub-voxel splatting the B-mode (and the thresholded region) changes continuously with
    the pose. The probe swept 2 voxels along x in 40 steps of 0.05 voxel (1 mm voxels, the coarse case): the
    centroid of the lesion found in the image moves by −1 × the probe's motion (a linear fit within 2 %;
    nearest-voxel binning gave −0.94 here), and no step is voxel-sized: within 0.3 voxel of the mean step.
    The region is thresholded, so its rim's voxels flip in and out one by one as the grey levels drift
    (each ~ 0.003 voxel of centroid for ~ 3000 voxels): steps scatter by a tenth or two of a voxel."""
    ph = load_phantom("lesion_gel")
    vox = 0.001
    probe = Us3d(Us3dParams(width=0.04, depth=0.04, elevation=0.04, voxel_size=vox), ph, None)
    feat = Us3dTargetFeature(Us3dTargetFeature.Params(marker="lesion", source="image"), ph)
    cTo = T_from_pose([0.002, -0.002, 0.001], [1.5, 0.05, 0.1])
    d = np.arange(41) * 0.05 * vox
    x = np.array([feat.measure(probe._frame(T_from_pose([-di, 0, 0], [0, 0, 0]) @ cTo, 0.0, 0.002))[0][0] for di in d])
    slope = np.polyfit(d, x, 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.02)
    steps = np.diff(x) / vox
    assert np.abs(steps - steps.mean()).max() < 0.3, steps
