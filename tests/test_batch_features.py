"""The batched features (medvs/batch/features.py) against the one-by-one features and finite differences, and the
batched engine on scenarios with them against the one-by-one engine (docs/batch.md)."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

import medvs
from medvs.batch import batch_support, run_batch
from medvs.batch.features import BatchFeatures, features_reason
from medvs.errors import FeatureLost
from medvs.feature.camera.moments import _COLS, _ROWS, ORDERS, interaction_tensors, _MomentFeature
from medvs.geometry import T_from_pose, exp_twist, inverse

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
IBVS4 = SCENARIOS / "ibvs_4points.yaml"

#: One feature entry each, on planar_4dots (points P1–P4, lines L1, L2, the irregular patch Q).
FEATURES = {
    "point": {"type": "point", "markers": ["P1", "P3", "P4"]},
    "point_desired_depth": {"type": "point", "markers": ["P2", "P1"], "depth": "desired"},
    "line": {"type": "line", "markers": ["L1", "L2"]},
    "line_desired_plane": {"type": "line", "markers": ["L2"], "plane": "desired"},
    "moment_area": {"type": "moment_area", "marker": "Q"},
    "moment_centroid": {"type": "moment_centroid", "marker": "Q"},
    "moment_orientation": {"type": "moment_orientation", "marker": "Q"},
    "moment_normalized": {"type": "moment_normalized", "marker": "Q"},
    "moment_desired_plane": {"type": "moment_centroid", "marker": "Q", "plane": "desired"},
    "thetau": {"type": "thetau", "pose": "ideal"},
    "translation": {"type": "translation", "pose": "ideal"},
    "translation_object": {"type": "translation", "of": "object_in_camera", "pose": "ideal"},
}
#: The ones whose L is the derivative of their s (true depth, plane or pose; true intrinsics, no noise).
EXACT_L = [k for k in FEATURES if "desired" not in k]


def _device(features, over=None):
    sim = medvs.load(IBVS4, set={"features": features, **(over or {})}).build()
    (d,) = sim.devices.values()
    return d


def _poses(n, seed):
    """n poses of the phantom in the camera frame around the desired one (0, 0, 0.3 m, upside down); a few of them
    far enough that markers leave the image (the lost runs)."""
    rng = np.random.default_rng(seed)
    return np.stack([T_from_pose(np.array([0, 0, 0.3]) + rng.normal(0, [0.04, 0.04, 0.08]),
                                 np.array([np.pi, 0, 0]) + rng.normal(0, 0.25, 3)) for _ in range(n)])


def _one_by_one(d, f, cTo):
    """``(s, L, size)`` of the one-by-one feature f on the device's frame at ``cTo`` (its noise, its rng), or the
    words of its FeatureLost; and the noise that acquisition drew, in the order it drew it.

    ``size`` is the scale of the rounding of L: max(1, |L|), but for a moment feature the largest sum
    ``Σ_o |∂s/∂m_o| |L_m_o|`` of its chain rule ``L = (∂s/∂m) L_m``, whose terms cancel (an orientation's
    gradient is ≈ 1/μ20, its moments' rows ≈ μ20): two roundings of the same products (one by one they are
    BLAS's, fused or not) differ by ε that sum."""
    rng = copy.deepcopy(d.modality.rng)
    frame = d.modality.acquire(cTo, 0.0)
    try:
        s, data = f.measure(frame)
        L = f.interaction(data)
        size = max(1.0, np.abs(L).max())
        if isinstance(f, _MomentFeature):
            G, m, (A, B, C) = data
            T0, TA, TB, TC = interaction_tensors(ORDERS, 3)
            Lm = (T0 + A * TA + B * TB + C * TC) @ m.ravel()
            size = max(size, (np.abs(G[:, _ROWS, _COLS]) @ np.abs(Lm)).max())
        out = s.copy(), L, size
    except FeatureLost as lost:
        out = str(lost)
    drawn = d.modality.params.pixel_noise > 0
    return out, (rng.normal(0.0, d.modality.params.pixel_noise, (BatchFeatures(d).noise_pairs, 2)) if drawn else None)


@pytest.mark.parametrize("name", list(FEATURES))
def test_batched_feature_equals_one_by_one(name):
    """Noise, a calibration error: s and L of each of 40 random frames equal the one-by-one feature's, to 1e-12
    relative to their size (:func:`_one_by_one`); the runs it loses are the ones one by one loses."""
    d = _device([FEATURES[name]], {"device.pixel_noise": 0.7, "device.calibration_error.focal_scale": 0.04,
                                   "device.calibration_error.principal_point": [3.0, -2.0],
                                   "device.check_occlusion": True})
    (f,) = d.stack.features
    cTo = _poses(40, 1)
    ref, noise = zip(*[_one_by_one(d, f, T) for T in cTo])
    s, L, lost, why = BatchFeatures(d).measure(cTo, inverse(cTo)[:, :3, 3],
                                               None if noise[0] is None else np.stack(noise))
    assert lost.tolist() == [isinstance(r, str) for r in ref]
    assert [why(i) for i in np.flatnonzero(lost)] == [r for r in ref if isinstance(r, str)]  # the same words
    assert 0 < lost.sum() < len(cTo) or name.startswith(("thetau", "translation"))  # the test sees both outcomes
    for i, r in enumerate(ref):
        if not isinstance(r, str):
            assert np.abs(s[i] - r[0]).max() <= 1e-12 * max(1.0, np.abs(r[0]).max()), (name, i)
            assert np.abs(L[i] - r[1]).max() <= 1e-12 * r[2], (name, i)


def _moved(cTo, v, h):
    """The phantom's pose once the camera has moved along twist v (its frame) for h seconds: exp(v h)⁻¹ cTo."""
    return inverse(exp_twist(v, h)) @ cTo


@pytest.mark.parametrize("name", EXACT_L)
def test_batched_L_is_the_derivative_of_batched_s(name):
    """Central differences of the batched s along each twist axis equal L: their error, h² s‴/6 + ε/h with ε the
    rounding of s (the patch moments' normalisation cancels pixel moments of 1e10: ε ≈ 1e-12), stays near 1e-7
    at h = 1e-5, under the 1e-5 × |L| allowed; a sign or a factor off is of the size of L."""
    d = _device([FEATURES[name]])
    bf, h = BatchFeatures(d), 1e-5
    cTo = _poses(12, 2)
    s, L, lost, _ = bf.measure(cTo, inverse(cTo)[:, :3, 3], None)
    assert (~lost).sum() >= 6
    for j in range(6):
        v = np.eye(6)[j]
        sp = bf.measure(np.stack([_moved(T, v, h) for T in cTo]), np.zeros((len(cTo), 3)), None)[0]
        sm = bf.measure(np.stack([_moved(T, v, -h) for T in cTo]), np.zeros((len(cTo), 3)), None)[0]
        fd = bf.error(sp, sm) / (2 * h)  # angles through the feature's own wrap
        for i in np.flatnonzero(~lost):
            assert np.abs(fd[i] - L[i, :, j]).max() <= 1e-5 * max(1.0, np.abs(L[i]).max()), (name, i, j)


def test_stack_order_and_error():
    """Several features stacked: s and L are the FeatureStack's, and the error wraps each feature's angles as the
    FeatureStack does (θ of a line across ±π, α of an orientation modulo π)."""
    names = ["point", "line", "moment_orientation", "moment_area", "thetau", "translation"]
    d = _device([FEATURES[n] for n in names])
    cTo = _poses(30, 3)
    s, L, lost, _ = BatchFeatures(d).measure(cTo, inverse(cTo)[:, :3, 3], None)
    rng = np.random.default_rng(4)
    for i in np.flatnonzero(~lost):
        frame = d.modality.acquire(cTo[i], 0.0)
        s1, data = d.stack.measure(frame)
        assert np.abs(s[i] - s1).max() <= 1e-12 and np.abs(L[i] - d.stack.interaction(data)).max() <= 1e-12
        s_star = s1 + rng.uniform(-4, 4, len(s1))  # far enough that the angles wrap
        e = BatchFeatures(d).error(s[i:i + 1], s_star)[0]
        assert np.abs(e - d.stack.error(s1, s_star)).max() <= 1e-12
    assert (~lost).sum() >= 10


@pytest.mark.parametrize("entry, reason", [
    ({"type": "thetau"}, "thetau pose 'pnp': only the true pose"),
    ({"type": "translation", "pose": "homography"}, "translation pose 'homography': only the true pose"),
    ({"type": "point", "markers": ["P1"], "depth": "pnp"}, "point depth 'pnp'"),
    ({"type": "line", "markers": ["L1"], "plane": "homography"}, "line plane 'homography'"),
    ({"type": "moment_area", "marker": "Q", "plane": "pnp"}, "moment_area plane 'pnp'"),
    ({"type": "point", "markers": ["P1"], "optional": True}, "an optional point feature"),
    ({"type": "visible_centroid", "marker": "Q"}, "a visible_centroid feature"),
])
def test_refused_features(entry, reason):
    scn = medvs.load(IBVS4, set={"features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}, entry]})
    assert reason in features_reason(scn.model.features)
    assert reason in batch_support(scn)


#: End-to-end cases: (scenario, overrides). Each has pixel noise where its features read pixels (PBVS reads none).
END_TO_END = {
    # The breathing scenario still, under its P law, from 19 mm and 9° off: the lesion's centroid and area.
    "endoscope_breathing": ("endoscope_breathing.yaml", {
        "motion": [], "controllers": {}, "timing.delay_frames": 0, "run.duration": 10, "run.stop_error": 2e-4,
        "start.cMo.t_mm": [26, 0, 95], "start.cMo.rpy_deg": [175, 5, 10]}),
    # PBVS (c*t_c, θu) on the true pose (its PnP pose is refused).
    "pbvs": ("pbvs.yaml", {"features.0.pose": "ideal", "features.1.pose": "ideal"}),
    # Four points and two lines: 12 rows.
    "points_lines": ("ibvs_4points.yaml", {
        "features": [FEATURES["point"] | {"markers": ["P1", "P2", "P3", "P4"]}, FEATURES["line"]],
        "device.pixel_noise": 0.5, "run.stop_error": 2e-3}),
    # Four points, the patch's normalised area and centroid and its orientation: 12 rows.
    "points_moments": ("ibvs_4points.yaml", {
        "features": [FEATURES["point"] | {"markers": ["P1", "P2", "P3", "P4"]}, FEATURES["moment_normalized"],
                     FEATURES["moment_orientation"]],
        "device.pixel_noise": 0.5, "run.stop_error": 4e-3,
        "start.cMo.t_mm": [20, -10, 380], "start.cMo.rpy_deg": [175, 5, 20]}),
    # The desired depth and planes, L̂ the mean of L and L*: 14 rows.
    "desired_sources": ("ibvs_4points.yaml", {
        "features": [FEATURES["point_desired_depth"] | {"markers": ["P1", "P2", "P3", "P4"]},
                     FEATURES["line_desired_plane"] | {"markers": ["L1", "L2"]}, FEATURES["moment_desired_plane"]],
        "controller.interaction": "mean", "device.pixel_noise": 0.5, "run.stop_error": 3e-3}),
}


@pytest.mark.parametrize("case", list(END_TO_END))
def test_batch_equals_one_by_one(case):
    """Status, iterations, final error and convergence time of 5 seeds equal the one-by-one runs' (to 1e-9)."""
    name, over = END_TO_END[case]
    scn = medvs.load(SCENARIOS / name, set=over)
    assert batch_support(scn) is None
    seeds = list(range(5))
    batch = run_batch(scn, seeds)
    for i, seed in enumerate(seeds):
        m, b = medvs.load(SCENARIOS / name, set={**over, "seed": seed}).run().metrics, batch.metrics(i)
        assert (b["status"], b["iterations"]) == (m["status"], m["iterations"]), (case, seed)
        assert b["final_feature_error"] == pytest.approx(m["final_feature_error"], rel=1e-9, abs=1e-12), (case, seed)
        if m["convergence_time_s"] is None:
            assert b["convergence_time_s"] is None
        else:
            assert b["convergence_time_s"] == pytest.approx(m["convergence_time_s"], abs=1e-9)
        assert m["status"] == "converged" or case == "points_lines"
