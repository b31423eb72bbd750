"""The 3D probe's pyramidal field of view: what lies outside is not imaged and has no label, and the
transmission runs along the rays from the apex (a shadow widens and moves out with depth)."""
import math
import pathlib

import numpy as np
import pytest

from medvs.errors import ConfigError
from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.us3d import Us3d, Us3dParams
from medvs.phantom.phantom import Phantom, PhantomSpec

VOX = 0.0005
ON_SKIN = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])       # the probe 2 mm into the skin, looking down
APEX = 0.010                                                   # the apex 10 mm behind the face
HALF = math.radians(30.0)                                      # a 60° pyramid


def in_probe(p_c):
    """The phantom-frame point that the probe at ON_SKIN sees at ``p_c`` (probe frame, m)."""
    return (ON_SKIN[:3, :3].T @ (np.asarray(p_c, float) - ON_SKIN[:3, 3])).tolist()


def gel_with_sphere(centre_c, radius, tissue, gel_echo=1.0):
    """A 100 mm gel box under the skin (z ≤ 0) and one sphere at ``centre_c`` in the probe frame (m)."""
    spec = PhantomSpec(name="fov_sphere", meshes=[
        {"name": "gel", "primitive": {"type": "box", "extents": [0.1, 0.1, 0.06]}, "pose": {"t": [0, 0, -0.03]},
         "tissue": {"name": "gel", "echogenicity": gel_echo, "attenuation": 0.5, "impedance": 1.55}},
        {"name": "sphere", "primitive": {"type": "sphere", "radius": radius}, "pose": {"t": in_probe(centre_c)},
         "tissue": {"name": "sphere", **tissue}}])
    return Phantom(spec, pathlib.Path("."))


def probe(ph, **kw):
    return Us3d(Us3dParams(width=0.04, depth=0.04, elevation=0.008, voxel_size=VOX, fov_shape="pyramid",
                           fov_lateral=2 * HALF, apex_offset=APEX, **kw), ph, None)


@pytest.mark.parametrize("side", [-1.0, 1.0])      # 1.5 mm inside the pyramid's edge, 1.5 mm beyond it
def test_a_point_target_at_the_edge_is_imaged_inside_and_not_beyond(side):
    depth, radius = 0.016, 0.0008
    edge = (depth + APEX) * math.tan(HALF)                     # the edge's x at that depth: 15.0 mm
    # Beyond the edge by 1.5 mm along x, its nearest point is 1.5·cos 30° − 0.8 = 0.5 mm out of the pyramid.
    ph = gel_with_sphere([edge + side * 0.0015, depth, 0.0], radius, {"echogenicity": 4.0}, gel_echo=0.0)
    p = probe(ph)
    f = p.acquire(ON_SKIN, 0.0)
    lab, env = f.image("labels"), f.image("envelope")
    inside = p.model.inside
    assert not lab[~inside].any() and not env[~inside].any()       # outside: no label, no echo at all
    sphere = lab == 2
    near = np.zeros_like(inside)
    w, v, u = np.round(f.to_voxels(np.array([[edge + side * 0.0015, depth, 0.0]]))[0][[2, 1, 0]]).astype(int)
    near[max(w - 6, 0):w + 7, v - 6:v + 7, u - 6:u + 7] = True     # 3 mm around the target's centre
    if side < 0:
        assert sphere.sum() > 0.8 * 4 / 3 * np.pi * (radius / VOX) ** 3   # whole in the labels
        assert env[near].max() > 30 * p.model.ref * 0.01           # an echo (the gel around is anechoic)
    else:
        assert not sphere.any() and not env[near].any()


def shadow_centre(T, row, cu):
    """The centre x (voxels from the axis) of the shadow in ``T``'s slice z = 0 at ``row``: where the
    transmission is under half that of the unshadowed tissue beside it."""
    line = T[T.shape[0] // 2, row]
    dark = np.flatnonzero((line < 0.5 * np.median(line[line > 0])) & (line > 0))
    return (dark.min() + dark.max()) / 2 - cu, dark.max() - dark.min() + 1


def test_a_shadow_radiates_from_the_apex():
    """An absorbing sphere at x0 = 6 mm, y0 = 10 mm: the rays through it leave the apex (0, −a), so its
    shadow at depth y is centred at x0 (y + a)/(y0 + a) and as wide as 2 r (y + a)/(y0 + a); in a box it
    stays at x0, as wide as the sphere."""
    x0, y0, radius = 0.006, 0.010, 0.002
    ph = gel_with_sphere([x0, y0, 0.0], radius, {"attenuation": 100.0, "impedance": 7.8})
    pyr, box = probe(ph), Us3d(Us3dParams(width=0.04, depth=0.04, elevation=0.008, voxel_size=VOX), ph, None)
    for y in (0.020, 0.030):
        row = round(y / VOX)
        grow = (y + APEX) / (y0 + APEX)
        lab = pyr.model.labels(ON_SKIN)[0]
        c, width = shadow_centre(pyr.model._transmission(lab), row, pyr.model.cu)
        # Within a voxel and a ray (the rays are a voxel apart at half the depth, 1.5 voxels here at most).
        assert abs(c * VOX - x0 * grow) < 1.5 * VOX
        assert abs(width * VOX - 2 * radius * grow) < 3 * VOX
        c_box, width_box = shadow_centre(box.model._transmission(box.model.labels(ON_SKIN)[0]), row, box.model.cu)
        assert abs(c_box * VOX - x0) < VOX and abs(width_box * VOX - 2 * radius) < 3 * VOX
    # The B-mode shows it: under the sphere at 30 mm, along the ray, the envelope is ≥ 20 dB darker.
    env = pyr.acquire(ON_SKIN, 0.0).image("envelope")
    row, cu = round(0.030 / VOX), pyr.model.cu
    mid = env[env.shape[0] // 2 - 2:env.shape[0] // 2 + 3, row - 4:row + 5]
    u_s = round(cu + x0 * (0.030 + APEX) / (y0 + APEX) / VOX)
    u_b = round(cu - x0 * (0.030 + APEX) / (y0 + APEX) / VOX)    # the mirror image: no shadow there
    assert mid[..., u_s - 3:u_s + 4].mean() < 0.1 * mid[..., u_b - 3:u_b + 4].mean()


def test_the_box_is_every_voxel_and_the_pyramid_a_fan_of_the_given_angles():
    from medvs.phantom import load_phantom

    ph = load_phantom("gel_box")
    assert Us3d(Us3dParams(width=0.016, depth=0.016, elevation=0.016), ph, None).model.inside is None   # default
    m = Us3d(Us3dParams(width=0.04, depth=0.02, elevation=0.04, fov_shape="pyramid", fov_lateral=math.pi / 2,
                        fov_elevation=math.radians(40.0)), ph, None).model
    nz, ny, nx = m.shape
    # The deepest row's voxel centres (from the apex at the face): |x| ≤ y tan 45°, |z| ≤ y tan 20°.
    y = ny - 1
    cols = np.flatnonzero(m.inside[nz // 2, y]) - m.cu
    rows = np.flatnonzero(m.inside[:, y, nx // 2]) - m.cw
    assert np.abs(cols).max() <= y < np.abs(cols).max() + 1
    assert np.abs(rows).max() <= y * math.tan(math.radians(20)) < np.abs(rows).max() + 1
    assert m.inside[:, 0].sum() <= 1                            # the apex: one voxel at most


@pytest.mark.parametrize("field, value", [("fov_lateral_deg", 180), ("fov_elevation_deg", 0),
                                          ("fov_lateral_deg", -30), ("apex_offset_mm", -1)])
def test_a_bad_pyramid_is_refused_with_its_field(field, value):
    import medvs

    with pytest.raises(ConfigError) as e:
        medvs.load("scenarios/us3d_target_positioning.yaml", set={"device.fov_shape": "pyramid",
                                                                   f"device.{field}": value}).build()
    assert field.rsplit("_", 1)[0] in str(e.value)


def test_a_fan_too_wide_for_its_ray_grid_is_refused_before_it_is_built():
    """At 170° × 170° with the apex at the face the ray grid would hold 905² rays × 80 rows (0.5 GB of indices):
    refused with the count; 60° × 60° (39² rays) and a box need no such grid."""
    import medvs

    wide = {"device.fov_shape": "pyramid", "device.fov_lateral_deg": 170, "device.fov_elevation_deg": 170}
    with pytest.raises(ConfigError, match="rays a voxel column"):
        medvs.load("scenarios/us3d_target_positioning.yaml", set=wide)
    medvs.load("scenarios/us3d_target_positioning.yaml", set={**wide, "device.fov_shape": "box"})
    medvs.load("scenarios/us3d_target_positioning.yaml", set={"device.fov_shape": "pyramid"})


def test_a_pyramidal_volume_is_deterministic_and_finite():
    ph = gel_with_sphere([0.004, 0.012, 0.001], 0.002, {"attenuation": 20.0, "impedance": 7.8})
    a, b = (probe(ph).acquire(ON_SKIN, 0.0) for _ in range(2))
    for name in ("labels", "envelope", "bmode"):
        assert np.array_equal(a.image(name), b.image(name))
    assert np.isfinite(a.image("envelope")).all() and a.image("envelope").max() > 0


def test_the_pyramid_fields_leave_a_box_untouched():
    """A box probe given pyramid angles and an apex makes, bit for bit, the default box's volume: the box
    path is the one before the pyramid (the shipped 3D scenarios' fixtures hold it too)."""
    ph = gel_with_sphere([0.004, 0.012, 0.001], 0.002, {"attenuation": 20.0, "impedance": 7.8})
    kw = dict(width=0.02, depth=0.02, elevation=0.008, voxel_size=VOX)
    a = Us3d(Us3dParams(**kw), ph, None).acquire(ON_SKIN, 0.0)
    b = Us3d(Us3dParams(fov_shape="box", fov_lateral=0.3, fov_elevation=0.2, apex_offset=0.05, **kw), ph,
             None).acquire(ON_SKIN, 0.0)
    for name in ("labels", "envelope", "bmode"):
        assert np.array_equal(a.image(name), b.image(name))
    assert np.all(a.image("envelope") > 0)                      # every voxel of a box is imaged


def test_a_boundary_of_equal_impedances_makes_no_echo_at_the_fans_edge():
    """R = 0 between two anechoic tissues of one impedance: nothing to echo, in the box and in the pyramid. The
    boundary's outer side, one voxel above its crossing, lies outside the fan near its edge: read from the
    masked labels it was water (1.48 against 1.55 MRayl: R = 0.023), a false echo along the fan's edge."""
    tissue = {"echogenicity": 0.0, "attenuation": 0.5, "impedance": 1.55}
    spec = PhantomSpec(name="equal", meshes=[
        {"name": "gel", "primitive": {"type": "box", "extents": [0.1, 0.1, 0.06]}, "pose": {"t": [0, 0, -0.03]},
         "tissue": {"name": "gel", **tissue}},
        {"name": "in", "primitive": {"type": "box", "extents": [0.09, 0.09, 0.03]},
         "pose": {"t": [0, 0, -0.002 - 0.0109 - 0.015]}, "tissue": {"name": "in", **tissue}}])
    ph = Phantom(spec, pathlib.Path("."))
    for shape in ("box", "pyramid"):
        p = Us3d(Us3dParams(width=0.04, depth=0.02, elevation=0.008, fov_shape=shape), ph, None)
        assert p.acquire(ON_SKIN, 0.0).image("envelope").max() < 1e-6 * p.model.ref
