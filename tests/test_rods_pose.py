"""Pose of a fiducial frame from the points where a slice crosses its rods: least squares and the
N-localizer's distance ratios, recovery of known poses, noise, rank loss, and the Jacobian against
finite differences of the crossings."""
import numpy as np
import pytest

from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.sections.rods import _jacobian, crossings, pose_from_n_localizer, pose_from_rods


def n_localizer(half=0.035, gap=0.025, h=0.03):
    """Three N's on three faces of a box (the Brown–Roberts–Wells layout): diagonal ends (3, 2, 3), rods."""
    ends = np.array([[[-half, -gap, -h], [-half, gap, h]],
                     [[-gap, half, -h], [gap, half, h]],
                     [[half, gap, -h], [half, -gap, h]]])
    z = np.array([0.0, 0.0, 1.0])
    p0 = np.concatenate([[e0, e0, e1] for e0, e1 in ends])
    d = np.concatenate([[z, e1 - e0, z] for e0, e1 in ends])
    return ends, p0, d / np.linalg.norm(d, axis=1, keepdims=True)


ENDS, P0, D = n_localizer()


def random_poses(k, seed=0):
    """Slices through the frame's middle, tilted up to ~20° from its z axis (all nine rods cut, none grazing)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(k):
        fTs = T_from_pose(rng.uniform(-0.01, 0.01, 3), rng.uniform(-0.2, 0.2, 3))
        out.append(inverse(fTs))
    return out


def pose_error(T, T_true):
    """Translation error (m) and rotation error (rad) of T against T_true."""
    E = inverse(T_true) @ T
    return float(np.linalg.norm(T[:3, 3] - T_true[:3, 3])), float(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2,
                                                                                     -1, 1)))


@pytest.mark.parametrize("sTf", random_poses(5))
def test_noise_free_recovery(sTf):
    q = crossings(sTf, P0, D)[0]
    r = pose_from_rods(q, P0, D)
    assert r.status == "ok" and r.rank == 6 and r.rms < 1e-12
    assert np.abs(r.sTf - sTf).max() < 1e-9
    n = pose_from_n_localizer(q.reshape(3, 3, 2), ENDS)
    assert n.status == "ok" and n.rank == 6
    assert np.abs(n.sTf - sTf).max() < 1e-9


def test_jacobian_against_finite_differences():
    """The crossings' Jacobian w.r.t. sTf ← exp(δ) sTf, against central differences of crossings()."""
    sTf, h = random_poses(1, seed=3)[0], 1e-7
    c, ds = crossings(sTf, P0, D)
    J = _jacobian(c, ds)
    Jn = np.column_stack([(crossings(exp_twist(h * e) @ sTf, P0, D)[0] - crossings(exp_twist(-h * e) @ sTf, P0, D)[0])
                          .reshape(-1) / (2 * h) for e in np.eye(6)])
    # A sign error in any column, or the direction's rotation forgotten, is O(1) of the entries.
    assert np.abs(J - Jn).max() < 1e-6 * np.abs(Jn).max()


def test_noise_grows_linearly():
    """Pixel noise σ on the points: the pose error is ∝ σ (first order), for both methods."""
    rng = np.random.default_rng(1)
    sTf = random_poses(1, seed=5)[0]
    q0 = crossings(sTf, P0, D)[0]
    sigmas = np.array([0.05e-3, 0.1e-3, 0.2e-3])
    err = {"ls": [], "n": []}
    for s in sigmas:
        e_ls, e_n = [], []
        for _ in range(200):
            q = q0 + rng.normal(0, s, q0.shape)
            e_ls.append(pose_error(pose_from_rods(q, P0, D).sTf, sTf)[0])
            e_n.append(pose_error(pose_from_n_localizer(q.reshape(3, 3, 2), ENDS).sTf, sTf)[0])
        err["ls"].append(np.sqrt(np.mean(np.square(e_ls))))
        err["n"].append(np.sqrt(np.mean(np.square(e_n))))
    for k, e in err.items():
        slope = np.array(e) / sigmas
        # Linear in σ: the slope (m of pose per m of point noise) is constant to the Monte-Carlo
        # scatter of 200 trials (~5 % a standard deviation), and of order one (not blown up).
        assert slope.max() / slope.min() < 1.25, (k, slope)
        assert 0.3 < slope.mean() < 30, (k, slope)
    # Least squares uses all 18 coordinates, the ratio method 3 ratios and 3 points: it is no worse.
    assert np.mean(err["ls"]) < np.mean(err["n"])


def test_too_few_and_parallel_rods():
    """Each rod removes two degrees of freedom (rank 2n up to 6); parallel rods keep the slide along them."""
    sTf = random_poses(1, seed=2)[0]
    q = crossings(sTf, P0, D)[0]
    for idx in ([0, 2], [0, 1]):                        # two parallels, a parallel and its diagonal
        r = pose_from_rods(q[idx], P0[idx], D[idx], init=sTf)
        assert r.status == "rank_deficient" and r.rank == 4 and r.sTf is None
    for idx in ([0, 1, 4], [1, 4, 7]):                  # three rods: rank 6, but no redundancy
        r = pose_from_rods(q[idx], P0[idx], D[idx], init=sTf)
        assert r.rank == 6 and r.status == "too_few_rods" and r.sTf is None
    idx = [0, 1, 2, 4]
    r = pose_from_rods(q[idx], P0[idx], D[idx], init=sTf)
    assert r.status == "ok" and np.abs(r.sTf - sTf).max() < 1e-9
    par = [0, 2, 3, 5, 6, 8]                            # the six parallels: translation along z lost
    r = pose_from_rods(q[par], P0[par], D[par], init=sTf)
    assert r.rank == 5 and r.status == "rank_deficient" and r.sTf is None
    r = pose_from_rods(q[par], P0[par], D[par])
    assert r.status == "no_start" and r.sTf is None
    # One N given three times: the matched points coincide, absolute orientation is not defined.
    qn = q.reshape(3, 3, 2)
    r = pose_from_n_localizer(qn[[0, 0, 0]], ENDS[[0, 0, 0]])
    assert r.status == "rank_deficient" and r.rank == 3 and r.sTf is None


def test_n_localizer_against_least_squares():
    """With noise, the ratio method and least squares agree to within their own error scale."""
    rng = np.random.default_rng(4)
    for sTf in random_poses(3, seed=7):
        q = crossings(sTf, P0, D)[0] + rng.normal(0, 0.1e-3, (9, 2))
        a, b = pose_from_rods(q, P0, D), pose_from_n_localizer(q.reshape(3, 3, 2), ENDS)
        et, er = pose_error(a.sTf, b.sTf)
        # σ = 0.1 mm on the points: both are within ~1 mm / 1° of the truth (slope of the test above).
        assert et < 2e-3 and er < np.radians(2)
        assert a.rms < 3 * 0.1e-3


# -- the rod_pose feature on the simulated slice ---------------------------------------------------------

N_RODS = [f"n{i}{c}" for i in (1, 2, 3) for c in "adb"]


@pytest.fixture(scope="module")
def scanner():
    from medvs.modality.slice.scanner import Slice, SliceParams
    from medvs.phantom import load_phantom

    ph = load_phantom("n_localizer")
    return ph, Slice(SliceParams(mode="ideal", width=0.1, height=0.1), ph, np.random.default_rng(0))


def feature(ph, **kw):
    from medvs.feature.slice.rod_pose import RodPoseFeature

    return RodPoseFeature(RodPoseFeature.Params(**{"markers": N_RODS, "source": "ideal", **kw}), ph)


CTO_STAR = T_from_pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
CTO = T_from_pose([0.004, -0.003, -0.006], [0.08, -0.06, 0.1])


@pytest.mark.parametrize("method", ["least_squares", "n_localizer"])
def test_feature_interaction_against_finite_differences(scanner, method):
    """s of slices acquired from displaced scanner poses (the simulator's own geometry) against L."""
    ph, sc = scanner
    f = feature(ph, method=method)
    f.set_desired(sc.acquire(CTO_STAR, 0.0, ideal=True))
    s, data = f.measure(sc.acquire(CTO, 0.0, ideal=True))
    h = 1e-5
    Ln = np.column_stack([(f.measure(sc.acquire(inverse(exp_twist(h * e)) @ CTO, 0.0, ideal=True))[0]
                           - f.measure(sc.acquire(inverse(exp_twist(-h * e)) @ CTO, 0.0, ideal=True))[0]) / (2 * h)
                          for e in np.eye(6)])
    L = f.interaction(data)
    # The section centroids are the exact crossings, so s is the true c*Tc to rounding; a sign or
    # a transposed c*Rc is an O(1) error of the entries (L's entries are O(1), its rotation part ~1e-1).
    assert np.abs(L - Ln).max() < 1e-5, np.abs(L - Ln).max()
    # And s is the true pose error: c*Tc = c*To cTo⁻¹.
    assert np.abs(s[:3] - (CTO_STAR @ inverse(CTO))[:3, 3]).max() < 1e-9


def test_feature_image_points_and_lost(scanner):
    from medvs.errors import FeatureLost
    from medvs.modality.slice.scanner import Slice, SliceParams

    ph, sc = scanner
    noisy = Slice(SliceParams(width=0.1, height=0.1), ph, np.random.default_rng(1))   # 10 HU noise
    f = feature(ph, source="image")
    f.set_desired(noisy.acquire(CTO_STAR, 0.0))
    s = f.measure(noisy.acquire(CTO, 0.0))[0]
    s_true = feature(ph)
    s_true.set_desired(sc.acquire(CTO_STAR, 0.0, ideal=True))
    d = s - s_true.measure(sc.acquire(CTO, 0.0, ideal=True))[0]
    # Blob centroids within ~0.1 px (0.05 mm) of the crossings (0.02 mm here): by the noise slopes of
    # test_noise_grows_linearly (~1 mm/mm, ~2.2°/mm) ≤ 0.05 mm and ≤ 2 mrad on the pose; a blob
    # given to the wrong rod is millimetres off.
    assert np.abs(d[:3]).max() < 0.3e-3 and np.abs(d[3:]).max() < 2e-3, d
    frame = sc.acquire(CTO, 0.0, ideal=True)
    par = feature(ph, markers=[n for n in N_RODS if n[2] != "d"])   # the six parallels only
    with pytest.raises(FeatureLost, match="no_start"):
        par.pose(frame)
    par._last = CTO                                                   # even from a start at the truth
    with pytest.raises(FeatureLost, match="rank 5"):
        par.pose(frame)
    three = feature(ph, markers=["n1d", "n2d", "n3d"])
    three._last = CTO
    with pytest.raises(FeatureLost, match="too_few_rods"):
        three.pose(frame)


@pytest.mark.parametrize("frame", ["n_localizer", "z_frame"])
def test_blobs_are_labelled_by_the_frame_pattern_alone(frame):
    """identify_rods on shuffled noisy crossings at random poses finds every rod, with no pose given;
    the frames are half-turn symmetric, so ``up`` reversed picks the other labelling."""
    from medvs.sections.crossings import thin_axes
    from medvs.sections.rods import identify_rods
    from medvs.phantom import load_phantom

    ph = load_phantom(frame)
    axes = thin_axes(ph, [m.name for m in ph.spec.meshes if m.name[0] in "nz"], "a rod")
    p0, d = np.array([a[0] for a in axes]), np.array([a[1] for a in axes])
    rng = np.random.default_rng(3)
    for sTf in random_poses(20, seed=5):
        q = crossings(sTf, p0, d)[0] + rng.normal(0, 5e-5, (len(p0), 2))   # 0.1 px blob noise
        shuffle = rng.permutation(len(p0))
        order, fit = identify_rods(q[shuffle], p0, d, tol=0.003, up=[0, 0, 1])
        assert order is not None, fit
        assert (shuffle[order] == np.arange(len(p0))).all()
        assert pose_error(fit.sTf, sTf)[0] < 1e-3
        other, fit = identify_rods(q[shuffle], p0, d, tol=0.003, up=[0, 0, -1])
        assert other is not None and not (shuffle[other] == np.arange(len(p0))).all()
        assert pose_error(fit.sTf, sTf)[1] > 3.0                            # half a turn away
        assert identify_rods(q[shuffle], p0, d, tol=0.003)[0] is None      # ambiguous without up


def test_a_first_slice_is_labelled_from_its_image_without_the_pose(scanner):
    """The labelled blobs of rendered noisy slices are the rods' crossings (within a pixel), so the
    pose a first slice gives does not come from the truth."""
    from medvs.modality.slice.scanner import Slice, SliceParams

    ph, _ = scanner
    noisy = Slice(SliceParams(width=0.1, height=0.1), ph, np.random.default_rng(1))
    for cTo in random_poses(5, seed=9):
        f = noisy.acquire(cTo, 0.0)
        assert np.abs(f.rod_points(N_RODS, "image") - f.rod_points(N_RODS, "ideal")).max() < f.pixel_size
