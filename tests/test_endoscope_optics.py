"""The lit endoscope image against closed forms: fall-off, highlight, normals, texture, sensor (issue 19 §1).

Noise, auto-exposure and texture are off unless the test is about them; the
linear digital numbers (before quantisation) are compared with the equations of
docs/devices.md, "Tip light, tissue optics and sensor".
"""
from pathlib import Path

import numpy as np
import pytest

from medvs.errors import ConfigError
from medvs.geometry import T_from_pose
from medvs.modality.camera.model import CameraModel
from medvs.modality.camera.optics import TipLight, normals_from_depth, pixel_rays, shade
from medvs.modality.camera.render import Appearance, LitView, render_buffers
from medvs.modality.camera.sensor import Sensor
from medvs.modality.camera.texture import albedo
from medvs.phantom.phantom import Phantom, PhantomSpec
from medvs.scene.scene import PhantomScene

CAM = CameraModel(300, 300, 160, 120, 320, 240)
FACING = T_from_pose([0, 0, 0.04], [np.pi, 0, 0])   # the tip 40 mm above the surface z = 0, looking down


def wall(optics=None, color=(200, 200, 200), primitive=None):
    """A phantom that is one big box (or ``primitive``) whose top face is z = 0, no markers."""
    prim = primitive or {"type": "box", "extents": [0.4, 0.4, 0.01]}
    pose = {"t": [0, 0, -0.005]} if primitive is None else {}
    tissue = {"name": "wall", "color": list(color),
              "optics": optics or {"specular": 0.0, "texture": {"kind": "none"}}}
    spec = PhantomSpec.model_validate({"name": "wall", "meshes": [{"name": "wall", "primitive": prim,
                                                                    "pose": pose, "tissue": tissue}]})
    return PhantomScene(Phantom(spec, Path(".")))


def tilted(D, beta):
    """The wall tilted by ``beta`` about its x axis through the point the tip faces, D away."""
    return T_from_pose([0, 0, D], [np.pi, 0, 0]) @ T_from_pose([0, 0, 0], [beta, 0, 0])


def lit(**kw):
    base = {"model": "lit", "lights": [{"lobe": 0.0}], "auto_exposure": False, "texture": False,
            "exposure_ms": 5.0, "sensor": {"noise": False}}
    return Appearance.model_validate({**base, **kw})


def eroded(mask, px=3):
    import cv2

    return cv2.erode(mask.astype(np.uint8), np.ones((2 * px + 1, 2 * px + 1), np.uint8)).astype(bool)


@pytest.mark.parametrize("D, beta_deg", [(0.03, 0), (0.04, 0), (0.06, 0), (0.04, 30), (0.04, 60)])
def test_fall_off_in_distance_and_angle(D, beta_deg):
    """DN − b = g κ t ρ_d cos θ_i /(π r²) · cos⁴θ_c on a matte wall (lobe 0), every pixel 3 px inside it."""
    scene, app = wall(), lit()
    cTo = tilted(D, np.radians(beta_deg))
    view = LitView(app, CAM, seed=0)
    radiance, b = view.radiance(scene, cTo)
    DN = view.sensor.expose(radiance, 0.0) - app.sensor.offset_dn
    n, delta = cTo[:3, 2], cTo[:3, 2] @ cTo[:3, 3]          # the plane n·P = δ in the camera frame
    x, y = pixel_rays(CAM)
    Z = delta / (n[0] * x + n[1] * y + n[2])
    r = Z * np.sqrt(1 + x * x + y * y)
    cos_i = -delta / r
    lam = app.sensor.responsivity * app.exposure_ms * (200 / 255) * cos_i / (np.pi * r * r) / (1 + x * x + y * y) ** 2
    assert lam.max() < app.sensor.full_well_e          # before saturation
    inside = eroded(b.seg >= 0)
    assert inside.mean() > 0.3
    ratio = DN[inside] / (app.sensor.gain * lam[inside])
    assert np.abs(ratio - 1).max() < 0.05, (ratio.min(), ratio.max())


def test_centre_brightness_goes_as_the_inverse_square_of_the_distance():
    scene, app = wall(), lit()
    centre = []
    for D in (0.03, 0.06):
        view = LitView(app, CAM, seed=0)
        radiance, _ = view.radiance(scene, tilted(D, 0))
        centre.append(float(view.sensor.expose(radiance, 0.0)[120, 160]) - app.sensor.offset_dn)
    assert centre[0] / centre[1] == pytest.approx(4.0, rel=0.05)


def test_highlight_where_the_normal_bisects_light_and_view():
    """The peak of max(0, n·h)^m on a tilted plane with an offset light is the mirror point of the light."""
    from medvs.feature.base import parabola_peak

    scene = wall()
    cTo = tilted(0.04, np.radians(20))
    b = render_buffers(scene, CAM, cTo)
    L = np.array([0.003, 0.0, 0.0])
    ones = np.ones(b.Z.shape, np.float32)
    s = shade(b.Z, b.seg, CAM, [TipLight(position=L.tolist())], 0.02 * ones, 198.0 * ones)   # α = 0.1
    n, delta = cTo[:3, 2], cTo[:3, 2] @ cTo[:3, 3]
    L_mirror = L - 2 * (n @ L - delta) * n
    P_star = delta / (n @ L_mirror) * L_mirror              # where the ray O → L' meets the plane
    u_star = CAM.project(P_star[None])[0]
    lobe = s.lobe.astype(float)
    v, u = np.unravel_index(np.argmax(lobe), lobe.shape)
    peak = (u + parabola_peak(lobe[v, u - 1], lobe[v, u], lobe[v, u + 1]),
            v + parabola_peak(lobe[v - 1, u], lobe[v, u], lobe[v + 1, u]))
    assert np.hypot(*(np.array(peak) - u_star)) < 0.5, (peak, u_star)
    # at the peak the reconstructed normal bisects the directions to the light and to the lens
    A, B, C = normals_from_depth(b.Z, b.seg, CAM)
    N = -np.array([A[v, u], B[v, u], C[v, u]], float)
    x, y = pixel_rays(CAM)
    P = b.Z[v, u] * np.array([x[v, u], y[v, u], 1.0])
    h = (L - P) / np.linalg.norm(L - P) - P / np.linalg.norm(P)
    assert np.degrees(np.arccos(N @ h / np.linalg.norm(N) / np.linalg.norm(h))) < 1.0


def test_normals_from_depth_exact_on_a_rendered_plane():
    cTo = tilted(0.05, np.radians(25))
    b = render_buffers(wall(), CAM, cTo)
    A, B, C = normals_from_depth(b.Z, b.seg, CAM)
    N = -np.stack([A, B, C], -1)
    N /= np.linalg.norm(N, axis=-1, keepdims=True)
    inside = eroded(b.seg >= 0, 1)
    angle = np.arccos(np.clip(N[inside] @ cTo[:3, 2], -1, 1))
    assert angle.max() < 1e-3, angle.max()       # float32 depth: ~1e-4 rad
    x, y = pixel_rays(CAM)                        # and the identity N·P = 1
    assert np.allclose((b.Z * (A * x + B * y + C))[inside], 1.0, atol=1e-5)


def test_normals_from_depth_on_a_sphere_match_its_facets_and_its_analytic_normal():
    """The icosphere is faceted: away from facet edges the normal from depth is the facet's (pybullet's
    ray normal), and that is within the facet's angular size of the sphere's analytic normal."""
    R = 0.02
    scene = wall(primitive={"type": "sphere", "radius": R})
    cTo = T_from_pose([0, 0, 0.06], [np.pi, 0, 0])
    cam = CameraModel(600, 600, 80, 60, 160, 120)
    b = render_buffers(scene, cam, cTo)
    A, B, C = normals_from_depth(b.Z, b.seg, cam)
    x, y = pixel_rays(cam)
    oTc = np.linalg.inv(cTo)
    eye = oTc[:3, 3]
    rays = np.stack([x, y, np.ones_like(x)], -1).reshape(-1, 3) * 0.2 @ oTc[:3, :3].T + eye
    hits = [h for i in range(0, len(rays), 4096)      # pybullet's batch limit
            for h in scene.pb.rayTestBatch([eye.tolist()] * len(rays[i:i + 4096]), rays[i:i + 4096].tolist(),
                                           physicsClientId=scene.client)]
    facet = (np.array([h[4] for h in hits]) @ oTc[:3, :3].T).reshape(120, 160, 3)   # camera frame
    same = np.ones((120, 160), bool)                # the pixel and its 4 neighbours see one facet
    for axis in (0, 1):
        for k in (1, -1):
            same &= np.all(np.abs(np.roll(facet, k, axis) - facet) < 1e-6, axis=-1)
    interior = eroded(b.seg >= 0, 1) & same
    assert interior.mean() > 0.2
    N = -np.stack([A, B, C], -1)[interior]
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    err = np.degrees(np.arccos(np.clip((N * facet[interior]).sum(1), -1, 1)))
    assert err.max() < 0.05, err.max()
    P = b.Z[interior, None] * np.stack([x, y, np.ones_like(x)], -1)[interior]
    analytic = (P - cTo[:3, 3]) / R
    sphere_err = np.degrees(np.arccos(np.clip((N * analytic).sum(1) / np.linalg.norm(analytic, axis=1), -1, 1)))
    assert sphere_err.max() < 5.0 and np.median(sphere_err) < 3.0   # subdivisions 3: facets of ≈ 7.5°


def test_texture_is_fixed_in_the_tissue():
    """A tissue point's albedo is the same in two views after a tip motion and after a phantom motion
    (NCC > 0.9); with a texture fixed to the camera, or the wrong pose, it is not (NCC < 0.5)."""
    import cv2

    scene = wall(optics={"texture": {"kind": "mucosa"}})
    cTo1 = FACING
    tip_moved = T_from_pose([0.005, 0, 0], [0, np.radians(10), 0]) @ cTo1     # the tip moves
    phantom_moved = cTo1 @ T_from_pose([0.004, -0.003, 0.001], [0, 0, np.radians(8)])   # the tissue moves
    b1 = render_buffers(scene, CAM, cTo1)
    rho1 = albedo(scene, b1.Z, b1.seg, CAM, cTo1, channel=0)
    x, y = pixel_rays(CAM)
    P1 = np.stack([b1.Z * x, b1.Z * y, b1.Z], -1).reshape(-1, 3)

    def ncc(a, c):
        a, c = a - a.mean(), c - c.mean()
        return float((a * c).sum() / np.sqrt((a * a).sum() * (c * c).sum()))

    def warped(cTo2, believed):
        b2 = render_buffers(scene, CAM, cTo2)
        rho2 = albedo(scene, b2.Z, b2.seg, CAM, cTo2, channel=0)
        X_o = (P1 - cTo1[:3, 3]) @ cTo1[:3, :3]              # oTc1 P1
        uv = CAM.project(X_o @ believed[:3, :3].T + believed[:3, 3]).reshape(240, 320, 2).astype(np.float32)
        return cv2.remap(rho2, uv[..., 0], uv[..., 1], cv2.INTER_LINEAR)[88:152, 128:192], rho2

    window = rho1[88:152, 128:192]
    for cTo2 in (tip_moved, phantom_moved):
        match, rho2 = warped(cTo2, cTo2)
        assert ncc(window, match) > 0.9
        assert ncc(window, rho2[88:152, 128:192]) < 0.5          # camera-fixed: the same pixels
        assert ncc(window, warped(cTo2, cTo2 @ T_from_pose([0.003, 0, 0], [0, 0, 0]))[0]) < 0.5   # wrong pose


def test_photon_transfer_line():
    """Var[DN] = g (E[DN] − b) + g² σ_r² over the linear output of 50 frames, slope and intercept within 5 %."""
    app = lit(sensor={"gain": 0.2, "read_noise_e": 20.0}, vignetting={"natural": False})
    sensor = Sensor(app, CAM, seed=3)
    means, variances = [], []
    for L in (5.0, 50.0, 150.0, 300.0):
        frames = np.stack([sensor.expose(np.full((240, 320), L, np.float32), k / 30)[:64, :64] for k in range(50)])
        means.append(frames.mean())
        variances.append(frames.var(axis=0, ddof=1).mean())
    slope, intercept = np.polyfit(np.array(means) - app.sensor.offset_dn, variances, 1)
    g, s_r = 0.2, 20.0
    assert slope == pytest.approx(g, rel=0.05)
    assert intercept == pytest.approx(g * g * s_r * s_r, rel=0.05)


@pytest.mark.parametrize("gamma", [0.5, 1.0])
def test_auto_exposure_converges_by_its_law(gamma):
    """On a static unsaturated scene D̄ ∝ t: log(D̄_k/D*) = (1 − γ)^k log(D̄_0/D*), D̄ to its quantisation."""
    app = lit(auto_exposure={"gamma": gamma, "target": 0.4, "settled_start": False}, exposure_ms=1.0,
              vignetting={"natural": False})
    sensor = Sensor(app, CAM, seed=0)
    L = np.full((240, 320), 40.0, np.float32)
    per_ms = app.sensor.gain * app.sensor.responsivity * 40.0          # DN above b per ms of exposure
    D_star = 0.4 * (255 - app.sensor.offset_dn)
    t = [sensor.exposure_ms]
    for k in range(6):
        sensor.capture(L, k / 30)
        t.append(sensor.exposure_ms)
    D = np.array(t) * per_ms
    err = np.log(D / D_star)
    for k in range(6):   # D̄_k is a mean of rounded DN: ±0.5 DN
        assert err[k + 1] == pytest.approx((1 - gamma) * err[k], abs=gamma * 0.5 / D[k] + 1e-9)


def test_the_first_frame_is_exposed_as_if_auto_exposure_had_settled():
    app = lit(auto_exposure=True, exposure_ms=0.1, vignetting={"natural": False})
    sensor = Sensor(app, CAM, seed=0)
    img = sensor.capture(np.full((240, 320), 40.0, np.float32), 0.0)
    assert img.mean() - app.sensor.offset_dn == pytest.approx(0.4 * (255 - app.sensor.offset_dn), abs=1.0)


def test_background_is_dark_and_the_lit_tissue_bright():
    scene = PhantomScene(__import__("medvs.phantom", fromlist=["load_phantom"]).load_phantom("planar_4dots"))
    app = Appearance(model="lit", auto_exposure=False, lights=[{"intensity": 20.0}])
    view = LitView(app, CAM, seed=1)
    cTo = T_from_pose([0, 0, 0.3], [np.pi, 0.3, 0])
    img = view(scene, cTo, 0.0)
    b = render_buffers(scene, CAM, cTo)
    far = eroded(b.seg < 0, 2)
    assert far.mean() > 0.2
    s = app.sensor
    assert img[far].max() <= s.offset_dn + 4 * s.read_noise_e * s.gain + 0.5
    assert np.median(img[eroded(b.seg >= 0, 2)]) > 5 * s.offset_dn


@pytest.mark.parametrize("color", [(200, 30, 30), (30, 200, 30), (30, 30, 200)])
def test_a_flat_colour_demosaics_to_itself(color):
    """The mosaic's layout and OpenCV's pattern name agree: a flat red, green or blue wall stays that colour."""
    scene = wall(color=color)
    app = lit(vignetting={"natural": False}, exposure_ms=8.0)
    view = LitView(app, CAM, seed=0)
    img = view(scene, FACING, 0.0).astype(float)
    centre = img[100:140, 140:180].reshape(-1, 3).mean(0)
    assert np.argmax(centre) == np.argmax(color)
    assert np.allclose(centre / centre.max(), np.array(color) / max(color), atol=0.05)


def test_same_seed_same_image_and_noise_changes_with_the_frame():
    scene = wall(optics={"texture": {"kind": "mucosa"}})
    app = Appearance(model="lit")
    a, b = LitView(app, CAM, seed=5), LitView(app, CAM, seed=5)
    assert np.array_equal(a(scene, FACING, 0.1), b(scene, FACING, 0.1))
    assert not np.array_equal(a(scene, FACING, 0.1), a(scene, FACING, 0.2))      # the next frame's noise
    assert not np.array_equal(a(scene, FACING, 0.2), LitView(app, CAM, seed=6)(scene, FACING, 0.2))


def test_motion_blur_follows_the_image_motion_of_the_centre():
    """A sideways tip speed v at depth D moves the image by f v / D per second: the blur is f v τ / D px."""
    scene = wall(optics={"texture": {"kind": "mucosa"}})
    view = LitView(lit(motion_blur=True, exposure_ms=20.0), CAM, seed=0)
    view(scene, FACING, 0.0)
    moved = T_from_pose([-0.002, 0, 0], [0, 0, 0]) @ FACING           # the tip 2 mm along +x in 1/30 s
    b = render_buffers(scene, CAM, moved)
    shift = view._image_motion(b, moved, 1 / 30)
    assert shift == pytest.approx([-300 * 0.060 * 0.020 / 0.04, 0.0], abs=0.05)   # v = 60 mm/s, τ = 20 ms
    from medvs.modality.camera.sensor import _line_kernel

    for shift in ([9.0, 0.0], [6.0, -8.0]):   # a uniform smear of length ℓ, bilinear: variance ℓ²/12 + 1/6
        k = _line_kernel(np.array(shift))
        c = np.arange(len(k)) - len(k) // 2
        mean = np.array([(k.sum(0) * c).sum(), (k.sum(1) * c).sum()])
        along = np.array(shift) / np.hypot(*shift)
        var = (k * ((c[None, :] * along[0] + c[:, None] * along[1]) ** 2)).sum()
        assert k.sum() == pytest.approx(1.0) and np.allclose(mean, 0, atol=1e-6)
        assert var == pytest.approx(np.hypot(*shift) ** 2 / 12 + 1 / 6, rel=0.02)


def test_appearance_is_validated_with_the_field_path():
    import medvs
    from medvs.bench import bench_mapping

    with pytest.raises(ConfigError, match="appearance.model"):
        medvs.load(bench_mapping("image"), set={"device.appearance.model": "shiny"})
    with pytest.raises(ConfigError, match="read_noise_e"):
        medvs.load(bench_mapping("image"), set={"device.appearance.sensor.read_noise_e": -1})
    assert medvs.load(bench_mapping("image"), set={"device.appearance.auto_exposure": False}) \
        .model.device.appearance.auto_exposure.enabled is False


def test_a_distorted_lens_sees_the_lit_scene_where_it_sees_the_flat_one():
    """Shaded on the pinhole canvas, then remapped through the lens: the pad, its dots and the dark
    surround fall on the flat (exact) image's pixels."""
    import cv2

    from medvs.modality.camera.render import render
    from medvs.phantom import load_phantom

    cam = CameraModel(300, 300, 160, 120, 320, 240, (-0.3, 0.05, 0.0, 0.0, 0.0))
    scene = PhantomScene(load_phantom("planar_4dots"))
    cTo = T_from_pose([0, 0, 0.3], [np.pi, 0.3, 0])
    flat = render(scene, cam, cTo)
    img = LitView(Appearance(model="lit", lights=[{"intensity": 20.0}]), cam, seed=0)(scene, cTo, 0.0).mean(-1)
    pad = (flat != 255).any(-1)
    dots = cv2.inRange(flat, (10, 10, 10), (30, 30, 30)) > 0
    bright = np.median(img[eroded(pad & ~dots, 3)])
    assert np.median(img[eroded(~pad, 3)]) < 0.1 * bright
    assert np.median(img[eroded(dots, 2)]) < 0.3 * bright


def test_an_off_axis_light_with_an_emission_lobe_shades_as_the_per_pixel_equations():
    """A light off the optical axis and in front of the lens (L_z ≠ 0), emission lobe cos²ψ, on a tilted plane:
    diffuse ``I cos^m_e ψ (n·l)/(π r²)`` and specular ``I cos^m_e ψ (n·l) F0 (m+8)/(8π) (n·h)^m / r²``, from the
    plane's own geometry in float64 (P = Z (x, y, 1), n the plane's normal towards the lens), pixel by pixel."""
    x, y = pixel_rays(CAM)
    n = np.array([0.2, -0.4, -1.0]) / np.linalg.norm([0.2, -0.4, -1.0])       # n·P = δ, facing the lens
    delta, L, lobe, F0, m = -0.04, np.array([0.003, -0.002, 0.004]), 2.0, 0.02, 50.0
    Z = (delta / (n[0] * x + n[1] * y + n[2])).astype(np.float32)
    s = shade(Z, np.zeros(Z.shape, np.int32), CAM, [TipLight(position=L.tolist(), lobe=lobe, intensity=1.0)],
              np.full(Z.shape, F0, np.float32), np.full(Z.shape, m, np.float32))
    P = np.stack([Z * x, Z * y, Z], -1).astype(float)
    d = L - P
    r = np.linalg.norm(d, axis=-1)
    l, v = d / r[..., None], -P / np.linalg.norm(P, axis=-1)[..., None]
    h = (l + v) / np.linalg.norm(l + v, axis=-1)[..., None]
    E = np.maximum(-d[..., 2] / r, 0) ** lobe / r ** 2 * np.maximum(l @ n, 0)
    diffuse, specular = E / np.pi, E * F0 * (m + 8) / (8 * np.pi) * np.maximum(h @ n, 0) ** m
    inner = (slice(5, -5), slice(5, -5))
    assert np.abs(s.diffuse[inner] / diffuse[inner] - 1).max() < 1e-3
    assert np.abs(s.specular - specular)[inner].max() < 1e-3 * specular.max()
    assert specular.max() > 0.1 * diffuse.max()                               # a highlight to test
