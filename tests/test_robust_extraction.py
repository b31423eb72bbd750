"""Robust image processing under the tip light (issue 19): markers survive shading, noise, vignetting and
specular highlights where the naive colour threshold loses or biases them; on the flat image both agree
exactly.

The degraded images are built here from the flat render: a smooth multiplicative illumination field (the
coaxial tip light's fall-off on a plane facing the tip, ``ρ⁻⁷`` with ``ρ² = 1 + x² + y²``: ``cos θ / r²``
gives ``ρ⁻³``, natural vignetting ``cos⁴`` the rest), additive saturated highlight discs, and Gaussian
sensor noise.
"""
import numpy as np
import pytest

from medvs.feature.camera.template import TemplateFeature
from medvs.geometry import T_from_pose
from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
from medvs.modality.camera.extract import DARK_RATIO, MarkerTracker, highlight_mask
from medvs.modality.camera.frame import CameraFrame
from medvs.modality.camera.laser import Laser, beam_line, draw_spot, find_spot
from medvs.modality.camera.model import CameraModel
from medvs.modality.camera.render import render
from medvs.phantom import load_phantom
from medvs.scene.scene import PhantomScene

CAM = CameraModel(300, 300, 160, 120, 320, 240)
WALL = T_from_pose([0, 0, 0.04], [np.pi, 0, 0])        # the stomach wall 40 mm away, facing the tip
R_DOT = 1.2e-3 * 300 / 0.04                              # its dots' radius: 9 px


@pytest.fixture(scope="module")
def stomach():
    ph = load_phantom("stomach_wall")
    return ph, PhantomScene(ph)


def _uv_true(ph, cTo):
    return CAM.project(ph.points @ cTo[:3, :3].T + cTo[:3, 3])


def _extract(ph, image, cTo, extraction):
    """A fresh tracker (initialised on the true pixels) on one image."""
    uv_true = _uv_true(ph, cTo)
    tracker = MarkerTracker(ph, 0.0, None, extraction=extraction)
    return tracker.extract(image, uv_true, np.ones(len(uv_true), bool))


def _shading(peak=0.9):
    """The coaxial light's relative irradiance on a facing plane times vignetting, ``peak ρ⁻⁷``, (H, W)."""
    v, u = np.mgrid[0:CAM.height, 0:CAM.width]
    rho2 = 1 + ((u - CAM.cx) / CAM.fx) ** 2 + ((v - CAM.cy) / CAM.fy) ** 2
    return peak * rho2 ** -3.5


def _lit(flat, E, sigma=0.0, seed=0):
    out = flat * E[..., None] + (np.random.default_rng(seed).normal(0, sigma, flat.shape) if sigma else 0)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _highlight(image, centre, radius):
    """A saturated specular disc added to the image (sub-pixel centre, 1/16 px)."""
    import cv2

    out = image.copy()
    cv2.circle(out, tuple(int(round(c * 16)) for c in centre), int(round(radius * 16)), (255, 255, 255), -1,
               cv2.LINE_8, 4)
    return out


def _centroid(m):
    return np.array([m[1, 0], m[0, 1]]) / m[0, 0]


@pytest.mark.parametrize("name, cTo", [
    ("planar_4dots", T_from_pose([0.002, -0.001, 0.3], [np.pi, 0, 0])),
    ("planar_4dots", T_from_pose([0.01, 0.01, 0.28], [0.9 * np.pi, 0.2, 0.3])),
    ("stomach_wall", WALL),
    ("stomach_wall", T_from_pose([0.003, 0.002, 0.045], [np.pi + 0.3, 0.2, 0.1])),
    ("liver", T_from_pose([0, 0, 0.12], [np.pi, 0, 0])),
    ("liver", T_from_pose([0, 0, 0.25], [np.pi, 0, 0])),      # a darker tissue on the white background
    ("icaro_target", T_from_pose([0, 0, 0.2], [np.pi, 0, 0])),
])
def test_robust_equals_naive_on_the_flat_image(name, cTo):
    """Every flat pixel has exactly one phantom colour and every rival colour lies outside τ (or fails the
    darkness test): the two segmentations select the same pixels, hence bit-identical centroids and moments."""
    ph = load_phantom(name)
    image = render(PhantomScene(ph), CAM, cTo)
    (a, va, ma), (b, vb, mb) = (_extract(ph, image, cTo, e) for e in ("naive", "robust"))
    assert va.any() and np.array_equal(va, vb)
    assert np.array_equal(a[va], b[vb])
    assert ma.keys() == mb.keys() and any(m is not None for m in ma.values())
    for k in ma:
        assert (ma[k] is None) == (mb[k] is None)
        assert ma[k] is None or np.array_equal(ma[k], mb[k])


@pytest.mark.parametrize("color", [(60, 60, 60), (150, 150, 150), (30, 30, 160)])
def test_an_achromatic_patch_keeps_its_flat_colour_pixels(color):
    """A grey patch has the white background's colour direction (and the gel pad's, near enough): the robust
    segmentation cannot tell them apart by direction, so it keeps the flat-colour threshold for it and gives
    the naive moments; a chromatic patch (the pad's blue Q) is segmented by direction, with the same result."""
    import copy

    from medvs.phantom.phantom import Phantom, PhantomSpec

    ph0 = load_phantom("planar_4dots")
    d = copy.deepcopy(ph0.spec.model_dump())
    d["markers"]["patches"][0]["color"] = list(color)
    ph = Phantom(PhantomSpec.model_validate(d), ph0.base_dir)
    cTo = T_from_pose([0.002, -0.001, 0.3], [np.pi, 0, 0])
    image = render(PhantomScene(ph), CAM, cTo)
    (_, _, ma), (_, _, mb) = (_extract(ph, image, cTo, e) for e in ("naive", "robust"))
    assert ma["Q"] is not None and ma["Q"][0, 0] > 500         # the patch, ≈ 1150 px at 0.3 m
    assert np.array_equal(ma["Q"], mb["Q"])


@pytest.mark.parametrize("name, z, r_px", [("stomach_wall", 0.04, R_DOT), ("planar_4dots", 0.3, 4.0)])
def test_the_lit_image(name, z, r_px):
    """The tip light's image (render.LitView: fall-off, texture, highlights, Bayer noise, auto-exposure),
    after 10 frames of exposure control, the tip sliding and tilting: the naive threshold misses most
    dots (a lit dot is its flat colour ±10 only by chance); the robust one finds every dot within 0.5 px (the flat render's rasterisation, test_image_mode) +
    3 σ of the boundary-flip bound √(1/(2π r)) of test_shading_vignetting_and_noise, and the patch."""
    ph = load_phantom(name)
    cams = {e: Endoscope(EndoscopeParams(mode="image", appearance={"model": "lit"}, extraction=e), ph,
                         np.random.default_rng(0)) for e in ("naive", "robust")}
    bound = 0.5 + 3 * np.sqrt(1 / (2 * np.pi * r_px))
    naive = []
    for k in range(16):
        cTo = T_from_pose([0.002 + 2e-4 * k, 0.001, z], [np.pi, 0.01 * k, 0])
        frames = {e: cam.acquire(cTo, 0.04 * k) for e, cam in cams.items()}
        if k < 10:
            continue
        ideal = cams["robust"].acquire(cTo, 0.0, ideal=True)
        naive.append(frames["naive"].points_visible.mean())
        f = frames["robust"]
        assert f.points_visible.all()
        assert np.abs(f.points_px - ideal.points_px).max() < bound
        assert all(m is not None for m in f.patch_moments_px.values())
    assert np.mean(naive) < 0.34


def test_shading_vignetting_and_noise(stomach):
    """Under the light's fall-off (×0.9 at the centre, ×0.25 in the corners) and σ = 2 DN noise the naive
    threshold finds nothing; the robust one keeps every dot and the lesion.

    Bounds: a dot pixel flips when noise crosses a threshold; a flip of a boundary pixel moves the
    centroid by ≤ r/A, N_b ≈ 2πr boundary pixels flip independently with probability q, so the centroid's
    std is ≤ √(N_b q(1−q)) r/A ≤ √(2πr/4) r/(πr²) = √(1/(2πr)) = 0.13 px at r = 9 px: 0.6 px is 4.5 σ.
    The lesion (≈ 70 px across, A ≈ 3100 px²) the same way: std ≤ √(1/(2π R)) ≈ 0.07 px, and its area
    within 2 % (the boundary's 2πR ≈ 200 pixels out of 3100 would be 6 % if every one flipped one way).
    """
    ph, scene = stomach
    flat = render(scene, CAM, WALL)
    _, v0, m0 = _extract(ph, flat, WALL, "naive")
    uv0 = _extract(ph, flat, WALL, "naive")[0]
    image = _lit(flat, _shading(), sigma=2.0)
    _, vn, mn = _extract(ph, image, WALL, "naive")
    assert not vn.any() and (mn["lesion"] is None or mn["lesion"][0, 0] < 0.1 * m0["lesion"][0, 0])
    uv, v, m = _extract(ph, image, WALL, "robust")
    assert v.all() and v0.all()
    assert np.abs(uv - uv0).max() < 0.6
    assert np.linalg.norm(_centroid(m["lesion"]) - _centroid(m0["lesion"])) < 0.3
    assert m["lesion"][0, 0] == pytest.approx(m0["lesion"][0, 0], rel=0.02)


def test_dots_in_a_dim_corner(stomach):
    """A dot seen near the image corner, where the light gives a quarter of the centre's brightness: a
    threshold relative to the local mean still finds it (its ratio to the mucosa is 32/151 ≈ 0.21 <
    DARK_RATIO whatever the light), the naive one, at ±10 DN of the flat colour, does not."""
    ph, scene = stomach
    cTo = T_from_pose([-0.00667, -0.022, 0.04], [np.pi, 0, 0])       # D1 at (20, 15) px, near the corner
    uv_true = _uv_true(ph, cTo)
    assert np.abs(uv_true[0] - (20, 15)).max() < 0.1
    flat = render(scene, CAM, cTo)
    E = _shading(0.8)
    assert E[15, 20] < 0.3
    image = _lit(flat, E, sigma=1.0)
    assert not _extract(ph, image, cTo, "naive")[1][0]
    uv, v, _ = _extract(ph, image, cTo, "robust")
    assert v[0] and np.linalg.norm(uv[0] - _extract(ph, flat, cTo, "naive")[0][0]) < 0.6
    assert 32 / 151 < DARK_RATIO


@pytest.mark.parametrize("rh", [0.5 * R_DOT, R_DOT])
def test_highlight_bias_against_overlap(stomach, rh):
    """A saturated highlight of radius rh slides across dot D1 (centre distance d): the robust centroid
    moves less than the naive one at every overlap (up to 0.1 px: the convex hull of a digital disc holds
    a few pixels the disc does not, each 9/254 = 0.035 px of shift), and never more than losing the
    whole lens the highlight covers (the closed form of what naive loses: area A_L, centroid at d_L,
    shift A_L d_L / (A − A_L)); a highlight inside the dot costs nothing; one covering it loses it."""
    ph, scene = stomach
    flat = render(scene, CAM, WALL)
    uv0 = _extract(ph, flat, WALL, "naive")[0][0]
    r = R_DOT
    bitten = 0
    for d in np.linspace(0.0, r + rh, 9)[1:-1]:
        image = _highlight(flat, uv0 + (d, 0.0), rh)
        (un, vn, _), (ur, vr, _) = (_extract(ph, image, WALL, e) for e in ("naive", "robust"))
        assert vr[0]
        naive = np.linalg.norm(un[0] - uv0) if vn[0] else np.inf
        robust = np.linalg.norm(ur[0] - uv0)
        assert robust <= naive + 0.1
        # The lens of the two discs (radius +0.5 px for the raster), its area and its centroid's distance.
        R2 = rh + 0.5
        if d + R2 <= r:
            assert robust < 0.1          # inside: a hole, filled
            continue
        a1 = np.arccos(np.clip((d * d + r * r - R2 * R2) / (2 * d * r), -1, 1))
        a2 = np.arccos(np.clip((d * d + R2 * R2 - r * r) / (2 * d * R2), -1, 1))
        seg1, seg2 = r * r * (a1 - np.sin(a1) * np.cos(a1)), R2 * R2 * (a2 - np.sin(a2) * np.cos(a2))
        x1 = 2 * r * np.sin(a1) ** 3 / (3 * (a1 - np.sin(a1) * np.cos(a1)))             # from the dot centre
        x2 = d - 2 * R2 * np.sin(a2) ** 3 / (3 * (a2 - np.sin(a2) * np.cos(a2)))
        A_L = seg1 + seg2
        d_L = (seg1 * x1 + seg2 * x2) / A_L
        assert robust <= A_L * d_L / (np.pi * r * r - A_L) + 0.15
        bitten += robust < naive - 0.2
    assert bitten >= 2                   # the robust gain is real, not a tie
    assert not _extract(ph, _highlight(flat, uv0, r + 1), WALL, "robust")[1][0]


def test_highlight_inside_the_lesion(stomach):
    """A highlight inside the lesion punches a hole in its colour region: naive moments lose its area
    A_h and move the centroid away from it by A_h d / (A − A_h) (d: the hole's offset from the centroid);
    robust fills it (exact: the hole lies inside the outer contour)."""
    ph, scene = stomach
    flat = render(scene, CAM, WALL)
    m0 = _extract(ph, flat, WALL, "naive")[2]["lesion"]
    offset = np.array([8.0, 4.0])
    image = _highlight(flat, _centroid(m0) + offset, 10.0)
    mn, mr = (_extract(ph, image, WALL, e)[2]["lesion"] for e in ("naive", "robust"))
    A, A_h = m0[0, 0], m0[0, 0] - mn[0, 0]
    assert A_h == pytest.approx(np.pi * 10.0 ** 2, rel=0.1)
    shift = _centroid(mn) - _centroid(m0)
    assert shift == pytest.approx(-offset * A_h / (A - A_h), abs=0.05)
    assert np.array_equal(mr, m0)


def test_template_ignores_a_sliding_highlight(stomach):
    """The camera is still and a highlight slides across the lesion: the tracked point must not move. The
    template's own highlight (present at grab time) is left out of the correlation, the window's ones set
    to its median; the sub-pixel peak stays within 0.5 px (the template's texture is the lesion's outline)."""
    ph, scene = stomach
    flat = _lit(render(scene, CAM, WALL), _shading())
    m0 = MarkerTracker(ph, 0.0, None).extract(flat, _uv_true(ph, WALL), np.ones(3, bool))[2]
    c = _centroid(m0["lesion"])

    def frame(image):
        tracker = MarkerTracker(ph, 0.0, None)
        _, _, moments = tracker.extract(image, _uv_true(ph, WALL), np.ones(3, bool))
        return CameraFrame(0.0, WALL, CAM, ph, np.zeros((3, 2)), np.ones(3, bool), np.ones(3), moments,
                           None, image=image)

    f = TemplateFeature(TemplateFeature.Params(marker="lesion"), ph)
    s0, _ = f.measure(frame(_highlight(flat, c + (-20.0, 0.0), 4.0)))
    assert f._mask is not None and (f._mask == 0).any()
    for dx in np.linspace(-20, 20, 6):
        s, _ = f.measure(frame(_highlight(flat, c + (dx, 3.0), 6.0)))
        assert np.abs(s - s0).max() * CAM.fx < 0.5


def test_laser_spot_is_not_a_highlight():
    """A saturated highlight larger than the spot: without the beam's line the spot finder takes the
    highlight; restricted to the band around the line it keeps the spot, to the same sub-pixel centre."""
    beam = Laser(0.008, np.radians(72))
    line = beam_line(beam, CAM)
    Z = 0.04
    x = 0.008 / Z - 1 / np.tan(np.radians(72))                 # the spot on a plane 40 mm away
    uv = np.array([CAM.cx + CAM.fx * x, CAM.cy])
    im = np.full((240, 320, 3), 120, np.uint8)
    draw_spot(im, uv, 2.0, 1.0)
    alone = find_spot(im, line)
    im = _highlight(im, (250.0, 40.0), 6.0)
    assert np.linalg.norm(find_spot(im) - (250.0, 40.0)) < 1.0
    assert np.array_equal(find_spot(im, line), alone) and np.linalg.norm(alone - uv) < 0.2


def test_highlight_mask_and_extraction_setting():
    """The mask grows the saturated core by 2 px; the setting is checked."""
    im = np.full((20, 20, 3), 100, np.uint8)
    assert not highlight_mask(im).any()
    im[10, 10] = (250, 245, 241)
    assert (highlight_mask(im) > 0).sum() == 17
    im[10, 10] = (250, 245, 200)                               # a saturated red is not a highlight
    assert not highlight_mask(im).any()
    assert EndoscopeParams().extraction == "robust"
    with pytest.raises(ValueError):
        EndoscopeParams(extraction="otsu")
    with pytest.raises(ValueError):
        MarkerTracker(load_phantom("stomach_wall"), 0.0, None, extraction="otsu")


def test_the_unlit_floor_follows_the_sensors_black_level():
    """A sensor with a black level of 40 DN: the tracker's unlit floor is 40 + 3 DN (the default 7 DN would
    take its whole unlit background, ≈ 40 DN, for lit tissue), and the dots are found on the lit wall."""
    ph = load_phantom("stomach_wall")
    cam = Endoscope(EndoscopeParams(mode="image", appearance={"sensor": {"offset_dn": 40.0}}), ph,
                    np.random.default_rng(0))
    cTo = T_from_pose([0, 0, 0.04], [np.pi, 0, 0])
    frame = cam.acquire(cTo, 0.0)
    assert cam._tracker.floor_dn == 43.0
    ideal = cam.acquire(cTo, 0.0, ideal=True)
    assert frame.points_visible.all()
    assert np.abs(frame.points_px - ideal.points_px).max() < 1.0
