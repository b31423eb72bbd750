"""The fast paths of the B-mode synthesiser give what the plain formulas give.

Speed itself is measured by ``medvs bench`` (us2d_slice_ms, us2d_step_ms), never here.
"""
import numpy as np
import pytest
import trimesh

from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.us2d import Us2dParams
from medvs.modality.ultrasound.speckle import SpeckleModel
from medvs.sections.cut import MeshCut, plane_sections, plane_segments
from medvs.sections.labels import fill_labels, label_map
from medvs.phantom.phantom import Tissue

#: The probe 2 mm into a phantom whose skin is z = 0, imaging the plane y = 0.
PRESS = T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0])
EPS32 = float(np.finfo(np.float32).eps)


def box(extents, centre):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(centre)
    return m


def test_plane_segments_are_the_faces_trimesh_cuts_with_the_same_ends_and_normals():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.01)
    mesh.apply_transform(T_from_pose([0.001, 0.002, -0.003], [0.3, -0.2, 0.5]))
    cTo = T_from_pose([0.0005, -0.001, 0.002], [1.1, 0.4, -0.2])
    P, Q, n = plane_segments(mesh.vertices, mesh.faces, mesh.face_normals, cTo)
    oTc = np.linalg.inv(cTo)        # the plane z = 0 of the probe, in the phantom frame
    lines, faces = trimesh.intersections.mesh_plane(mesh, oTc[:3, 2], oTc[:3, 3], return_faces=True)
    order = np.argsort(faces)       # plane_segments keeps the faces in index order
    lines, faces = lines[order], faces[order]
    assert len(P) == len(lines) > 20
    ends = lines @ cTo[:3, :3].T + cTo[:3, 3]
    assert np.abs(ends[..., 2]).max() < 1e-12
    # Each segment is an unordered pair of ends: 1 nm catches a wrong vertex pair (mm away).
    ours = np.stack([P, Q], axis=1)
    same = np.minimum(np.abs(ours - ends[..., :2]).max(axis=(1, 2)),
                      np.abs(ours[:, ::-1] - ends[..., :2]).max(axis=(1, 2)))
    assert same.max() < 1e-9
    assert np.allclose(n, mesh.face_normals[faces] @ cTo[:3, :3].T, atol=1e-12)


def crossing_number_inside(poly, u, v):
    """Even-odd rule: crossings of the row y = v by the polygon's edges at x ≤ u (the half-open rows of fill_labels)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    crosses = (a[:, 1][:, None, None] <= v) != (b[:, 1][:, None, None] <= v)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a[:, 0][:, None, None] + (v - a[:, 1][:, None, None]) / (b[:, 1] - a[:, 1])[:, None, None] \
            * (b[:, 0] - a[:, 0])[:, None, None]
    return ((crosses & (x <= u)).sum(0) % 2).astype(bool)


def test_fill_labels_is_the_even_odd_rule_also_with_hundreds_of_crossings_in_a_row():
    # A comb of 130 teeth: rows 3 … 10 cross its contour 260 times (a count that wraps a byte).
    teeth = 130
    top = []
    for k in reversed(range(teeth)):
        top += [(4 * k + 2.5, 10.5), (4 * k + 2.5, 2.5), (4 * k + 0.5, 2.5), (4 * k + 0.5, 10.5)]
    poly = np.array([(0.25, 15.5), (4 * teeth + 0.5, 15.5), (4 * teeth + 0.5, 10.5)] + top + [(0.25, 10.5)])
    out = np.zeros((17, 4 * teeth + 8), np.uint8)
    fill_labels(out, poly, np.roll(poly, -1, axis=0), 3, 1.0, 0.0)
    v, u = np.mgrid[0:out.shape[0], 0:out.shape[1]]
    expected = crossing_number_inside(poly, u, v)
    assert expected[5].sum() == 2 * teeth     # two pixels inside each tooth on a row through them
    assert np.array_equal(out == 3, expected)
    assert set(np.unique(out)) == {0, 3}


def test_label_map_paints_what_fill_labels_paints_mesh_after_mesh_also_past_eight_and_open():
    # Eleven overlapping stars (two groups of 8 bits) and two open polylines (odd crossings in a row).
    rng = np.random.default_rng(5)
    cuts = []
    for k in range(13):
        n = int(rng.integers(5, 40))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(2, 14, n)
        poly = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]) + rng.uniform([-10, 5], [10, 25])
        P, Q = (poly[:-1], poly[1:]) if k in (4, 9) else (poly, np.roll(poly, -1, axis=0))
        cuts.append((P * 1e-3, Q * 1e-3, None))
    cuts.insert(3, (np.zeros((0, 2)), np.zeros((0, 2)), None))          # a mesh the plane misses
    expected = np.zeros((30, 40), np.uint8)
    for i, (P, Q, _n) in enumerate(cuts):
        if len(P):
            fill_labels(expected, P, Q, i + 1, 1e-3, 19.5)
    assert len(np.unique(expected)) > 8
    assert np.array_equal(label_map(expected.shape, cuts, 1e-3, 19.5), expected)


def test_one_cut_of_all_the_meshes_gives_each_mesh_its_own_sections_and_segments():
    # An icosphere whose equator lies in the plane (vertices at z = 0: the two conventions differ)
    # beside a tilted box, cut as one concatenation.
    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.01)
    bx = box([0.02, 0.01, 0.015], [0.03, 0.0, 0.001])
    bx.apply_transform(T_from_pose([0, 0, 0], [0.3, 0.2, 0.1]))
    meshes = [ico, bx]
    assert (ico.vertices[:, 2] == 0).any()
    offs = [0, len(ico.vertices)]
    cut = MeshCut(np.vstack([m.vertices for m in meshes]), np.vstack([m.faces + o for m, o in zip(meshes, offs)]),
                  np.vstack([m.face_normals for m in meshes]), np.eye(4),
                  parts=[0, len(ico.faces), len(ico.faces) + len(bx.faces)])
    for m, secs, segs in zip(meshes, cut.sections(), cut.segments()):
        one = plane_sections(m, np.eye(4))
        assert len(secs) == len(one) >= 1
        assert all(np.array_equal(a.xy, b.xy) and np.array_equal(a.normals, b.normals) for a, b in zip(secs, one))
        ref = plane_segments(m.vertices, m.faces, m.face_normals, np.eye(4))
        assert all(np.array_equal(a, b) for a, b in zip(segs, ref))


def model(tissues, boxes, **params):
    p = Us2dParams(**{"depth": 0.02, "width": 0.02, **params})
    return SpeckleModel(p, [(box(e, c), t) for (e, c), t in zip(boxes, tissues)], seed=11)


def test_the_transmission_is_the_attenuation_and_boundary_losses_down_each_scan_line():
    tissues = [Tissue(attenuation=0.5, impedance=1.5), Tissue(attenuation=2.0, impedance=1.7),
               Tissue(attenuation=0.1, impedance=3.0)]
    # One ray per scan line: the column law (the soft shadows average it over the apertures' rays,
    # tests/test_us_artefacts.py).
    m = model(tissues, [((0.01, 0.01, 0.01), (0, 0, k * 0.02)) for k in range(3)], soft_shadows=False)
    rng = np.random.default_rng(3)
    ns, nl = m.n_samples, m.n_lines
    # Runs of random tissues down each line (label 0 = the coupling water) with many boundaries.
    lab = np.repeat(rng.integers(0, 4, (ns // 8 + 1, nl)), 8, axis=0)[:ns].astype(np.uint8)
    alpha = np.array([0.0] + [t.attenuation for t in tissues]) * m.p.f0_mhz * 100.0 * np.log(10) / 20
    Z = np.array([1.48] + [t.impedance for t in tissues])
    R = np.zeros(lab.shape)
    R[1:] = (Z[lab[1:]] - Z[lab[:-1]]) / (Z[lab[1:]] + Z[lab[:-1]])
    loss = np.cumsum(2 * alpha[lab] * m.dr - np.log(1 - R ** 2), axis=0)
    expected = np.exp(-loss)
    got = m._transmission(lab)
    assert got.shape == (ns, nl) and got.dtype == np.float32
    assert np.abs(R).max() > 0.3 and loss.max() > 1.0
    # float32 sums of ns terms: relative error ≤ ns ε |loss| (and ε for the exp), with a factor 4.
    assert np.allclose(got, expected, rtol=4 * (ns * EPS32 * loss.max() + EPS32), atol=0)


def test_a_tissue_sparser_than_the_lattice_echoes_the_power_of_its_share_of_scatterers():
    dense, sparse = Tissue(scatterer_density=10.0, attenuation=0.0), Tissue(scatterer_density=2.5, attenuation=0.0)
    # Left half dense, right half sparse; same echogenicity and impedance: no boundary echo.
    m = model([dense, sparse], [((0.02, 0.04, 0.04), (-0.01, 0, -0.02)), ((0.02, 0.04, 0.04), (0.01, 0, -0.02))],
              width=0.04, tgc=False)
    assert m.sparse
    env = np.zeros(m.shape)
    power = []
    for d in (0.0, 0.004):            # two slices 2 elevation FWHM apart: independent speckle
        cuts = m.cuts(T_from_pose([0, -0.002, d], [np.pi / 2, 0, 0]))
        env, _ = m.synth(T_from_pose([0, -0.002, d], [np.pi / 2, 0, 0]), cuts, m.labels(cuts))
        power.append([np.mean(env[20:90, 10:90] ** 2), np.mean(env[20:90, -90:-10] ** 2)])
    left, right = np.mean(power, axis=0)
    # Power ∝ scatterers per volume: a share 2.5/10 of the cells. ~1500 speckle cells a side:
    # a few % of scatter; keeping all (1) or the square of the share (1/16) is far off.
    assert right / left == pytest.approx(0.25, rel=0.2)


@pytest.mark.parametrize("centre, cut", [((0, 0.05, -0.01), False),    # 5 cm out of the plane
                                         ((0.05, 0, -0.01), True)])    # cut, 5 cm beside the image
def test_no_tissue_in_the_field_of_view_gives_a_black_image(centre, cut):
    m = model([Tissue()], [((0.01, 0.01, 0.01), centre)], noise_floor_db=None)     # black: no electronic noise
    cuts = m.cuts(PRESS)
    assert any(len(P) for P, _, _ in cuts) == cut
    env, bmode = m.synth(PRESS, cuts, m.labels(cuts))
    assert env.shape == bmode.shape == m.shape
    assert not env.any() and not bmode.any()


def test_the_buffers_kept_across_frames_give_each_pose_its_own_image_bit_for_bit():
    # A first image (its buffers made), an oblique one (more scatterers), then the first pose again.
    m = model([Tissue(), Tissue(echogenicity=0.3, attenuation=2.0, impedance=1.8)],
              [((0.03, 0.03, 0.03), (0, 0, -0.015)), ((0.006, 0.006, 0.006), (0.001, 0, -0.008))])
    poses = [PRESS, T_from_pose([0.001, -0.002, 0.001], [np.pi / 2 + 0.6, 0.3, 0.2]), PRESS]
    images = []
    for cTo in poses:
        cuts = m.cuts(cTo)
        env, bmode = m.synth(cTo, cuts, m.labels(cuts))
        images.append((env.copy(), bmode.copy()))
    assert not np.array_equal(images[0][0], images[1][0])
    assert np.array_equal(images[0][0], images[2][0]) and np.array_equal(images[0][1], images[2][1])
    # A label map of another shape than the scan grid gets its own transmission array.
    lab = np.ones((7, 5), np.uint8)
    got = m._transmission(lab)
    assert got.shape == (7, 5) and got is not m._transmission(np.ones(m.shape, np.uint8))
    assert np.allclose(got[:, 0], np.exp(-np.cumsum(np.full(7, m.att_lut[1], np.float32))))
