"""Ultrasound section moments: plane sections of meshes, interaction matrices against finite
differences of the section geometry, the sphere closed form and its rank loss at the equator."""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

from medvs.errors import ConfigError, FeatureLost
from medvs.feature.ultrasound.moments import (UsAreaFeature, UsCentroidFeature, UsInvariantsFeature, UsMomentsFeature,
                                      UsOrientationFeature, _polar_resample, section_moments)
from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.sections.coverage import polygon_coverage
from medvs.geometry.polygon import polygon_moments
from medvs.modality.ultrasound.frame import UsFrame
from medvs.sections.cut import plane_sections
from medvs.phantom.phantom import Phantom, PhantomSpec

R = 0.02          # sphere radius (m)
SUB = 5           # icosphere subdivisions: 20,480 faces
PIXEL = 2e-4      # image pixel (m): 512 × 512 pixels cover 102 mm × 102 mm


def _tilt(mesh_vertices, faces):
    T = T_from_pose([0.001, -0.002, 0.003], [0.4, -0.3, 0.7])
    return trimesh.Trimesh(mesh_vertices @ T[:3, :3].T + T[:3, 3], faces, process=False)


def ellipsoid(sub=SUB):
    """Icosphere scaled anisotropically and tilted (semi-axes 26, 16, 20 mm)."""
    m = trimesh.creation.icosphere(subdivisions=sub, radius=1.0)
    return _tilt(m.vertices * R * np.array([1.3, 0.8, 1.0]), m.faces)


def egg(sub=SUB):
    """The ellipsoid made egg-shaped (thicker at +x): its sections are not centrally symmetric."""
    m = trimesh.creation.icosphere(subdivisions=sub, radius=1.0)
    v = m.vertices.copy()
    v[:, 1:] *= 1 + 0.3 * v[:, :1]
    return _tilt(v * R * np.array([1.3, 0.8, 1.0]), m.faces)


@pytest.fixture(scope="module")
def phantom():
    spec = PhantomSpec(name="us_test", meshes=[
        {"name": "organ", "primitive": {"type": "box", "extents": [0.1, 0.1, 0.1]}},
        {"name": "lesion", "primitive": {"type": "sphere", "radius": R}}])
    return Phantom(spec, pathlib.Path("."))


@pytest.fixture(scope="module")
def meshes():
    return {"egg": egg(), "ellipsoid": ellipsoid(), "sphere": trimesh.creation.icosphere(SUB, R)}


def frame(mesh, cTo, images=False, shape=(512, 512)):
    """The frame a probe at ``cTo`` sees, the mesh standing for the phantom's 'lesion' (label 2)."""
    secs = plane_sections(mesh, cTo)
    cu = shape[1] / 2
    maps = {}
    if images:
        # Pixel (u, v) is labelled when its centre, to_metric(u, v), lies inside the section
        # (even-odd scanlines through the pixel centres).
        lab = np.zeros(shape, np.uint8)
        y = np.arange(shape[0]) * PIXEL
        xu = (np.arange(shape[1]) - cu) * PIXEL
        x0, y0 = np.concatenate([sec.xy for sec in secs]).T          # every loop's edges together
        x1, y1 = np.concatenate([np.roll(sec.xy, -1, axis=0) for sec in secs]).T
        for v in np.flatnonzero((y >= y0.min()) & (y <= y0.max())):
            hit = (y0 <= y[v]) != (y1 <= y[v])
            xs = np.sort(x0[hit] + (y[v] - y0[hit]) * (x1[hit] - x0[hit]) / (y1[hit] - y0[hit]))
            lab[v, (np.searchsorted(xs, xu) % 2).astype(bool)] = 2
        cov = np.zeros((2,) + shape)
        cov[1] = polygon_coverage([sec.xy for sec in secs], shape, PIXEL, cu)
        maps = {"labels": lab, "coverage": cov}
    return UsFrame(0.0, cTo, PIXEL, shape, cu, sections={"lesion": secs} if secs else {},
                   images=(lambda f, name: maps[name]) if images else None)


def numeric(feature, mesh, cTo, h, images=False):
    """Central differences of s for the probe twist: the probe moves by exp(±h e_k) in its own
    frame, so the phantom seen from the new probe frame is exp(±h e_k)⁻¹ cTo (as tests/fdcheck.py).
    ``h``: one step, or one per twist component."""
    cols = []
    for k, hk in enumerate(np.broadcast_to(h, 6)):
        xi = np.zeros(6)
        xi[k] = hk
        sp, _ = feature.measure(frame(mesh, inverse(exp_twist(xi)) @ cTo, images))
        sm, _ = feature.measure(frame(mesh, inverse(exp_twist(-xi)) @ cTo, images))
        d = sp - sm
        for i in feature.angular:
            d[i] = (d[i] + np.pi / 2) % np.pi - np.pi / 2   # α is defined modulo π
        cols.append(d / (2 * hk))
    return np.column_stack(cols)


def analytic(feature, mesh, cTo):
    _, data = feature.measure(frame(mesh, cTo))
    return feature.interaction(data)


def row_errors(L, Ln):
    """Per feature: max |L − Ln| over the row, relative to the row's largest |Ln|."""
    return np.abs(L - Ln).max(axis=1) / np.maximum(np.abs(Ln).max(axis=1), 1e-300)


# Probe poses: the plane cuts the object off-centre and obliquely, 40–55 mm deep.
POSES = [
    ([0.002, 0.04, 0.004], [0.1, 0.2, 0.3]),
    ([-0.003, 0.05, -0.008], [-0.5, 0.3, 1.2]),
    ([0.004, 0.045, 0.011], [0.9, -0.6, -0.4]),
]

# Finite-difference step and tolerance. The normals of plane_sections are the
# exact face normals of the crossed triangles, so the analytic L is the exact
# derivative of the polygonal section the simulator produces: the mesh's
# departure from a smooth ellipsoid does not enter this comparison. What does:
# - truncation within one smooth piece, O((h/r)²) with r ≈ 15 mm: ~1e-12;
# - kinks: the section moments of a polyhedron are C¹, but their second
#   derivative jumps when the plane sweeps over a mesh vertex. With N ≈ 300
#   edges crossing the plane and edges ℓ ≈ 1.1 R / 2^SUB ≈ 0.7 mm (SUB = 5),
#   one vertex changes s'' by ~ s'/(N ℓ), and a crossing within ±h costs up
#   to ~h/(N ℓ) of the row (≈ 1.4e-6 at h = 3e-7), times a shape factor: at
#   h = 1e-6 the worst row seen (φ1 on the ellipsoid, whose vz entry is itself
#   discretisation noise: parallel sections of an ellipsoid are homothetic) was
#   3.7e-5, i.e. a factor ≈ 8 — hence ~1e-5 at h = 3e-7;
# - round-off of the central moments (cancelling in μ and in φ2 ∝ a⁻⁵):
#   ~2e-9 / (h / 1e-7), 7e-9 at h = 3e-7.
# h = 3e-7 balances the two (kinks ∝ h, round-off ∝ 1/h). TOL = 2e-5 is
# twice the kink bound; a wrong term of L (a sign, K inverted, a missing
# in-plane term) is an O(1) error of its row.
H = 3e-7
TOL = 2e-5


@pytest.mark.parametrize("pose", POSES)
def test_six_features_match_finite_differences_on_an_egg(phantom, meshes, pose):
    f = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion"), phantom)
    cTo = T_from_pose(*pose)
    L, Ln = analytic(f, meshes["egg"], cTo), numeric(f, meshes["egg"], cTo, H)
    assert L.shape == (6, 6)
    err = row_errors(L, Ln)
    assert np.all(err < TOL), dict(zip(f.labels, err))
    # In plane and out of plane are both exercised: every feature moves out of plane.
    assert np.all(np.abs(Ln[:, 2:5]).max(axis=1) > 1e-3 * np.abs(Ln).max(axis=1))


@pytest.mark.parametrize("pose", POSES[:2])
def test_features_match_finite_differences_on_an_ellipsoid(phantom, meshes, pose):
    """Every section of an ellipsoid is an ellipse (centrally symmetric): φ2 ≡ 0 there, its row is
    round-off, so it is checked on the egg only."""
    cTo = T_from_pose(*pose)
    for cls in (UsCentroidFeature, UsOrientationFeature, UsAreaFeature):
        f = cls(cls.Params(marker="lesion"), phantom)
        err = row_errors(analytic(f, meshes["ellipsoid"], cTo), numeric(f, meshes["ellipsoid"], cTo, H))
        assert np.all(err < TOL), (cls.__name__, err)
    f = UsInvariantsFeature(UsInvariantsFeature.Params(marker="lesion"), phantom)
    L, Ln = analytic(f, meshes["ellipsoid"], cTo), numeric(f, meshes["ellipsoid"], cTo, H)
    assert row_errors(L[:1], Ln[:1])[0] < TOL
    s, _ = f.measure(frame(meshes["ellipsoid"], cTo))
    # Not exactly 0: the polygonal section of the (centrally symmetric) mesh by an off-centre
    # plane is not exactly symmetric; its asymmetry is O(sag / r) ≈ 3e-4, and φ2 is quadratic in it.
    assert s[1] < 1e-7 and np.abs(L[1]).max() < 1e-5 * np.abs(L[0]).max()


def test_separate_features_are_rows_of_the_six(phantom, meshes):
    cTo = T_from_pose(*POSES[0])
    six = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion"), phantom)
    L6 = analytic(six, meshes["egg"], cTo)
    parts = [analytic(c(c.Params(marker="lesion"), phantom), meshes["egg"], cTo)
             for c in (UsCentroidFeature, UsOrientationFeature, UsAreaFeature, UsInvariantsFeature)]
    np.testing.assert_allclose(np.vstack(parts), L6, rtol=0, atol=1e-12 * np.abs(L6).max())


def test_invariants_ignore_in_plane_motion(phantom, meshes):
    """φ1, φ2 are invariant to in-plane translation and rotation: zero vx, vy, ωz columns."""
    f = UsInvariantsFeature(UsInvariantsFeature.Params(marker="lesion"), phantom)
    L = analytic(f, meshes["egg"], T_from_pose(*POSES[1]))
    assert np.abs(L[:, [0, 1, 5]]).max() < 1e-9 * np.abs(L).max()


def test_orientation_turns_against_the_probe(phantom, meshes):
    """A probe rotation about its elevation axis turns the section the other way: ∂α/∂ωz = −1."""
    f = UsOrientationFeature(UsOrientationFeature.Params(marker="lesion"), phantom)
    L = analytic(f, meshes["egg"], T_from_pose(*POSES[2]))
    assert L[0, 5] == pytest.approx(-1.0, abs=1e-9)


# -- the sphere: closed form and rank loss ------------------------------------------------

def _sag(mesh):
    """How far the icosphere's faces sink below the sphere: R − min distance of a face centre."""
    return R - np.linalg.norm(mesh.triangles_center, axis=1).min()


def _face_angle(mesh):
    """Largest angular circumradius of a face (rad): how far a face normal is from the sphere's."""
    c = mesh.triangles_center / np.linalg.norm(mesh.triangles_center, axis=1)[:, None]
    v = mesh.triangles / R
    return np.arccos(np.clip(np.einsum("fk,fvk->fv", c, v), -1, 1)).max()


@pytest.mark.parametrize("centre", [[0.004, 0.04, 0.01], [-0.003, 0.05, -0.015], [0.006, 0.035, 0.005]])
def test_sphere_closed_form(phantom, meshes, centre):
    """Sphere of radius R, centre (xc, yc, zc) in the probe frame: a = π(R² − zc²),
    L_a = [0, 0, 2π zc, 2π zc yc, −2π zc xc, 0], L_xg = [−1, 0, 0, 0, −zc, yc],
    L_yg = [0, −1, 0, zc, 0, −xc]. zc is the sphere centre's z in the probe frame; with it the
    printed sign of L_a holds (the area grows when the probe moves towards the centre, vz zc > 0),
    and the finite differences of the simulator's own sections agree (checked below)."""
    mesh = meshes["sphere"]
    xc, yc, zc = centre
    cTo = T_from_pose(centre, [0.3, 0.5, -0.2])        # the sphere's own orientation is irrelevant
    r2 = R * R - zc * zc
    area = UsAreaFeature(UsAreaFeature.Params(marker="lesion"), phantom)
    cen = UsCentroidFeature(UsCentroidFeature.Params(marker="lesion"), phantom)
    fr = frame(mesh, cTo)
    m, c = area._section(fr)
    (s_area,), d = area.measure(fr)
    # Area of ∂(√a): L_a = 2√a L_√a.
    La = 2 * s_area * area.interaction(d)[0]
    La_cf = 2 * np.pi * zc * np.array([0, 0, 1, yc, -xc, 0])
    # The mesh lies between the spheres of radii R − sag and R: |δa| ≤ 2π R sag (+ its square).
    sag = _sag(mesh)
    assert abs(m[0, 0] - np.pi * r2) <= 2 * np.pi * R * sag * 1.05
    assert m[0, 0] < np.pi * r2                          # inscribed faces: always a little less
    # Out-of-plane column: K = −n_z/|n_xy| = zc/r on the sphere. A face normal is the sphere
    # normal at its circumcentre, at most ρ away from it along the contour; K errs by up to
    # ρ(1 + K²) = ρ R²/r², and to first order these errors cancel along the contour (they change
    # sign across each face), leaving O(ρ²): relative to 2π zc, ρ² R²/(r |zc|) times a constant.
    # The constant 10 is margin over the ~3 measured at SUB = 4, 5, 6; a sign error is 2.
    rho = _face_angle(mesh)
    tol = 10 * rho ** 2 * R * R / (np.sqrt(r2) * abs(zc))
    scale = 2 * np.pi * abs(zc) * np.array([1, 1, 1, abs(yc), abs(xc), 1])
    assert np.all(np.abs(La - La_cf)[2:5] <= tol * scale[2:5])
    assert np.all(La[[0, 1, 5]] == 0)
    Lc_cf = np.array([[-1, 0, 0, 0, -zc, yc], [0, -1, 0, zc, 0, -xc]])
    _, dc = cen.measure(fr)
    # The centroid of the polygonal section is the sphere's projection up to the mesh's
    # asymmetry around it, O(sag) over the section radius in its derivatives.
    np.testing.assert_allclose(cen.interaction(dc), Lc_cf, atol=20 * sag / np.sqrt(r2))
    # And the simulator's own sections agree with the analytic L (hence with the sign above).
    assert np.all(row_errors(area.interaction(d), numeric(area, mesh, cTo, H)) < TOL)


def test_sphere_equatorial_section_loses_rank(phantom, meshes):
    """Centre in the image plane (zc = 0): the section is the largest circle whatever the small
    out-of-plane motion, so the out-of-plane columns of xg, yg, a vanish and their stacked L has
    rank 2 (it is 3 off the equator)."""
    mesh = meshes["sphere"]
    feats = [UsCentroidFeature(UsCentroidFeature.Params(marker="lesion"), phantom),
             UsAreaFeature(UsAreaFeature.Params(marker="lesion"), phantom)]

    def stacked(zc):
        cTo = T_from_pose([0.004, 0.04, zc], [0.3, 0.5, -0.2])
        return np.vstack([analytic(f, mesh, cTo) for f in feats])

    L0, L1 = stacked(0.0), stacked(0.5 * R)
    rho = _face_angle(mesh)
    # On the mesh, the equatorial residue is the O(ρ²) discretisation term of the closed form test.
    assert np.abs(L0[:, 2:5]).max() <= rho ** 2 * np.abs(L1[:, 2:5]).max()
    sv0, sv1 = np.linalg.svd(L0, compute_uv=False), np.linalg.svd(L1, compute_uv=False)
    assert sv0[2] / sv0[0] < rho ** 2 and sv1[2] / sv1[0] > 0.1


# -- plane_sections ------------------------------------------------------------------------

def test_plane_sections_orientation_normals_and_holes():
    """Outer loops counter-clockwise, holes clockwise, normals outward along each edge."""
    torus = trimesh.creation.torus(major_radius=0.03, minor_radius=0.01, major_sections=64,
                                   minor_sections=32)
    secs = plane_sections(torus, T_from_pose([0.0, 0.05, 0.002], [0.0, 0.0, 0.0]))
    areas = sorted(0.5 * np.sum(s.xy[:, 0] * np.roll(s.xy[:, 1], -1) - np.roll(s.xy[:, 0], -1) * s.xy[:, 1])
                   for s in secs)
    assert len(secs) == 2 and areas[0] < 0 < areas[1]
    ring = section_moments(secs)[0, 0]
    assert ring == pytest.approx(abs(areas[1]) - abs(areas[0]), rel=1e-12)
    for mesh in (egg(3), torus):
        for s in plane_sections(mesh, T_from_pose([0.003, 0.05, 0.004], [0.4, 0.2, 0.1])):
            d = np.roll(s.xy, -1, axis=0) - s.xy
            out = np.column_stack([d[:, 1], -d[:, 0]])     # outward of a counter-clockwise edge
            keep = np.hypot(*d.T) > 1e-9
            area = polygon_moments(s.xy)[0, 0]
            sign = np.sign(np.dot(s.xy[:, 0], np.roll(s.xy[:, 1], -1)) - np.dot(np.roll(s.xy[:, 0], -1), s.xy[:, 1]))
            assert area > 0 and np.all(sign * np.einsum("nk,nk->n", out[keep], s.normals[keep, :2]) > 0)
            np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, rtol=1e-12)


def test_plane_sections_match_trimesh(meshes):
    """Same section as trimesh's own mesh–plane intersection (segments, summed as Green's integral)."""
    mesh = meshes["egg"]
    cTo = T_from_pose(*POSES[1])
    secs = plane_sections(mesh, cTo)
    moved = mesh.copy().apply_transform(cTo)
    seg = trimesh.intersections.mesh_plane(moved, [0, 0, 1], [0, 0, 0])
    # One trimesh segment per crossed face, one loop vertex per crossed face: the same points.
    P = np.concatenate([s.xy for s in secs])
    Q = seg.reshape(-1, 3)[:, :2]
    d = np.sqrt(((Q[:, None, :] - P[None]) ** 2).sum(-1)).min(axis=1)
    assert d.max() < 1e-12 and len(P) == len(seg)


def test_plane_misses_the_mesh(phantom, meshes):
    f = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion"), phantom)
    cTo = T_from_pose([0.0, 0.05, 0.03], [0.0, 0.0, 0.0])    # 30 mm off the plane, R = 20 mm
    assert plane_sections(meshes["sphere"], cTo) == []
    with pytest.raises(FeatureLost):
        f.measure(frame(meshes["sphere"], cTo))


def test_unknown_mesh_name(phantom):
    with pytest.raises(ConfigError):
        UsAreaFeature(UsAreaFeature.Params(marker="tumour"), phantom)
    assert UsAreaFeature(UsAreaFeature.Params(marker="lesion"), phantom).markers() == ["lesion"]


# -- from the image ------------------------------------------------------------------------

def test_image_source_agrees_with_ideal(phantom, meshes):
    """The label map's region at 0.2 mm pixels, against the exact section (r ≈ 15 mm).

    Moments come from the labelled pixels (cells cut by the contour err both ways): ~1e-3
    relative on the shape features. The contour integrals come from the smoothed pixel chain,
    within ~0.3 % of the exact ones; the rows of xg, yg, √a and φ1 follow. The out-of-plane
    entries of α and φ2 are small differences of contour integrals, dominated by the facets'
    normals (the ideal α_vz changes by a factor 4 between icosphere subdivisions 4 and 5):
    they are not compared here.
    """
    ideal = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion"), phantom)
    image = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion", source="image"), phantom)
    for pose in POSES:
        cTo = T_from_pose(*pose)
        s_i, d_i = ideal.measure(frame(meshes["egg"], cTo, images=True))
        s_m, d_m = image.measure(frame(meshes["egg"], cTo, images=True))
        np.testing.assert_allclose(s_m[[0, 1, 3]], s_i[[0, 1, 3]], rtol=0, atol=0.05 * PIXEL)
        assert abs(s_m[2] - s_i[2]) < 2e-3 and abs(s_m[4] / s_i[4] - 1) < 5e-3
        assert abs(s_m[5] / s_i[5] - 1) < 3e-2
        err = row_errors(image.interaction(d_m), ideal.interaction(d_i))
        assert np.all(err[[0, 1, 3]] < 1e-2) and err[4] < 0.1, err


def test_image_source_follows_sub_pixel_motion(phantom, meshes):
    """Moved by a tenth of a pixel, the image's features change as the exact section's do.

    Central differences of the features from the image (probe steps of 0.02 mm, and rotations
    moving points 50 mm away by as much) against those of the exact section at the same steps.
    The partial-area label map weighs each boundary pixel by its covered fraction but treats that
    part as spread over the whole pixel: its first moment is off by up to half a pixel, which moves
    with the boundary, an error of order pixel/r ≈ 1 % of a row (r ≈ 15 mm) on the moments of
    order ≤ 2 (measured ≤ 0.6 %). α and φ2 are small differences of such moments, whose
    out-of-plane entries are small beside their largest ones: ≤ 25 % measured, 50 % allowed. The
    labels of pixel centres alone change by whole pixels or not at all between two such steps:
    their differences are off by 4 % to 75 times the row.
    """
    ideal = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion"), phantom)
    image = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion", source="image"), phantom)
    h = np.array([0.1 * PIXEL] * 3 + [0.1 * PIXEL / 0.05] * 3)
    for pose in POSES:
        cTo = T_from_pose(*pose)
        err = row_errors(numeric(image, meshes["egg"], cTo, h, images=True),
                         numeric(ideal, meshes["egg"], cTo, h, images=True))
        assert np.all(err[[0, 1, 3, 4]] < 0.02) and np.all(err[[2, 5]] < 0.5), (pose, err)


def test_lesion_positioning_decays_exponentially():
    """The shipped us_lesion_positioning (image source) decays as its header says, to the stop.

    With L exact, e follows ``e_{k+1} = (1 − λ dt) e_k``: ‖e(t)‖ = ‖e(0)‖ exp(−r t) with
    r = −ln(1 − λ dt)/dt, the nonlinearity of the features over the 15 mm, 20° move aside
    (measured: within 0.90 … 1.0003 of it). From the labels of pixel centres, the error stalled
    near 1e-3 from 3 s to 5.3 s (21 times the exponential), then dropped to exactly 0 when the
    pixels matched those of the desired pose.
    """
    import yaml

    from shipped import SCENARIOS, shipped

    spec = yaml.safe_load((SCENARIOS / "us_lesion_positioning.yaml").read_text())
    lam, dt = spec["controller"]["lambda"], 1.0 / spec["device"]["rate_hz"]
    run = shipped("us_lesion_positioning")
    assert run.metrics["status"] == "converged"
    ts = np.genfromtxt(run.folder / "timeseries.csv", delimiter=",", names=True)
    ratio = ts["e_norm"] / (ts["e_norm"][0] * np.exp(np.log(1 - lam * dt) / dt * ts["t"]))
    assert 0.5 < ratio.min() and ratio.max() < 2.0, (ratio.min(), ratio.max())


def test_image_source_lost_when_the_section_leaves_the_image(phantom, meshes):
    """A section cut by the image border would give the moments of its visible part: lost instead."""
    f = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion", source="image"), phantom)
    cTo = T_from_pose(*POSES[0])                      # the section spans depths ≈ 18 … 63 mm
    with pytest.raises(FeatureLost, match="outside the image"):
        f.measure(frame(meshes["egg"], cTo, images=True, shape=(200, 512)))   # 40 mm deep: cut
    with pytest.raises(FeatureLost, match="not in the image"):
        f.measure(frame(meshes["egg"], cTo, images=True, shape=(80, 512)))    # 16 mm deep: above it


def test_image_source_with_a_hole(phantom):
    """A ring (a torus cut across its hole): the hole's contour counts negatively, in the
    moments and in the contour integrals alike."""
    torus = trimesh.creation.torus(major_radius=0.02, minor_radius=0.008, major_sections=128,
                                   minor_sections=64)
    cTo = T_from_pose([0.003, 0.05, 0.002], [0.15, -0.1, 0.3])
    ideal = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion"), phantom)
    image = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion", source="image"), phantom)
    fr = frame(torus, cTo, images=True)
    assert len(fr.sections["lesion"]) == 2
    s_i, d_i = ideal.measure(fr)
    s_m, d_m = image.measure(frame(torus, cTo, images=True))
    np.testing.assert_allclose(s_m[[0, 1, 3]], s_i[[0, 1, 3]], rtol=0, atol=0.05 * PIXEL)
    err = row_errors(image.interaction(d_m), ideal.interaction(d_i))
    assert np.all(err[[0, 1, 3]] < 1e-2), err


# -- normals estimated online -----------------------------------------------------------------

#: The probe's twist (m/s, rad/s, probe frame) for the estimation tests: out of plane along z and
#: about x and y (what the estimator needs), with some in-plane motion; 30 frames/s.
TWIST = np.array([0.002, 0.001, -0.01, 0.1, -0.15, 0.05])
DT = 1 / 30


def _quadric_K(name, cTo, xy):
    """The smooth surface's K at probe-frame points xy of the section: sphere or tilted ellipsoid."""
    P = np.column_stack([xy, np.zeros(len(xy))])
    oTc = inverse(cTo)
    X = P @ oTc[:3, :3].T + oTc[:3, 3]                  # phantom frame
    if name == "sphere":
        grad = X
    else:                                               # the ellipsoid() of this file: x_l = Tᵀ(X − t)
        T = T_from_pose([0.001, -0.002, 0.003], [0.4, -0.3, 0.7])
        A = np.diag(1 / (R * np.array([1.3, 0.8, 1.0])) ** 2)
        grad = ((X - T[:3, 3]) @ T[:3, :3] @ A) @ T[:3, :3].T
    n = grad @ cTo[:3, :3].T
    return -n[:, 2] / np.hypot(n[:, 0], n[:, 1])


def _sweep(feature, mesh, frames):
    """Measure ``frames`` successive frames of the probe moving at TWIST; yield (k, cTo, frame, data)."""
    cTo = T_from_pose([0.002, 0.04, 0.006], [0.1, 0.2, 0.3])
    for k in range(frames):
        fr = frame(mesh, cTo)
        fr.t = k * DT
        _, data = feature.measure(fr)
        yield k, cTo, fr, data
        cTo = inverse(exp_twist(TWIST * DT)) @ cTo


@pytest.mark.parametrize("name", ["sphere", "ellipsoid"])
def test_estimated_normals_converge_to_the_surface(phantom, meshes, name):
    """The estimated slope along the contour against the smooth surface's, as the angle of the
    normal out of the image plane, atan K.

    Window 10 slices (0.33 s: an elevation spread of ~3 mm at the contour). What limits the
    estimate: the quadratic model of the curve across slices leaves the third-order term,
    ~ (Δz/r)² (1 + K²) in K with Δz ≈ 3 mm, r ≥ 12 mm: ≈ 0.06 (1 + K²), ~2° in angle; the ridge
    towards the previous estimate lags K as it changes (K doubles over the sweep). Measured: at
    most 1.6° (sphere, ellipsoid) from frame 15 on; the tolerance is 3°. The prior (K = 0,
    normals in plane) is wrong by atan K, 17° (sphere) and 40° (ellipsoid) at the first frame,
    and a K of the wrong sign by twice that.
    """
    f = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion", normals="estimated", window=10), phantom)
    worst, prior_err = 0.0, None
    for k, cTo, fr, _ in _sweep(f, meshes[name], 40):
        m = section_moments(fr.sections["lesion"])
        g = np.array([m[1, 0], m[0, 1]]) / m[0, 0]
        p = _polar_resample(fr.sections["lesion"][0].xy, g, f.estimator.angles)
        err = np.degrees(np.abs(np.arctan(f.estimator.K) - np.arctan(_quadric_K(name, cTo, p))))
        if k == 0:
            prior_err = err.max()
        if k >= 15:
            worst = max(worst, err.max())
    assert prior_err > 15.0 and worst < 3.0, (prior_err, worst)


def test_interaction_from_estimated_normals_matches_finite_differences(phantom, meshes):
    """On the egg, after 20 slices: L with the estimated normals against the finite differences of
    the simulator's sections (which the mesh-normal L matches to 2e-5, above).

    The rows of xg, yg and √a follow from K through ∮ x^i y^j K dl: a K error of ≤ 3° in angle,
    ≤ 0.05 (1 + K²) with K ≤ 2.5 on this sweep, against ∮ |K| dl, gives ~5 % of the out-of-plane
    entries; measured 2.1, 1.4 and 3.0 %; the tolerance is 0.08. √a has no in-plane entries, so its row
    is all K: the prior (K = 0) misses it entirely (error 1). The α and φ rows are small
    differences of contour integrals (see test_image_source_agrees_with_ideal) and are not compared.
    """
    f = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion", normals="estimated", window=10), phantom)
    for k, cTo, fr, data in _sweep(f, meshes["egg"], 21):
        if k == 0:
            err0 = row_errors(f.interaction(data), numeric(UsMomentsFeature(
                UsMomentsFeature.Params(marker="lesion"), phantom), meshes["egg"], cTo, H))
    Ln = numeric(UsMomentsFeature(UsMomentsFeature.Params(marker="lesion"), phantom), meshes["egg"], cTo, H)
    err = row_errors(f.interaction(data), Ln)
    assert np.all(err[[0, 1, 3]] < 0.08) and err0[3] > 0.99, (err, err0)


def test_estimator_follows_the_sequence_only(phantom, meshes):
    """The desired frame and a frame measured twice do not enter the window; with the prior K = 0
    the out-of-plane columns are zero (L of rank 3: the probe would never leave the plane)."""
    f = UsMomentsFeature(UsMomentsFeature.Params(marker="lesion", normals="estimated"), phantom)
    star = frame(meshes["egg"], T_from_pose(*POSES[1]))
    f.set_desired(star)
    _, d = f.measure(star)
    assert f.estimator.past == [] and np.abs(f.interaction(d)[:, 2:5]).max() == 0.0
    assert np.linalg.matrix_rank(f.interaction(d)) == 3
    fr = frame(meshes["egg"], T_from_pose(*POSES[0]))
    f.measure(fr)
    f.measure(fr)
    assert len(f.estimator.past) == 1
