"""Motions: Lujan breathing, cardiac / dual Fourier series, drift, step, recorded CSV."""
import pathlib
import re

import numpy as np
import pydantic
import pytest
import yaml

from medvs.errors import ConfigError
from medvs.geometry import thetau_from_rotation
from medvs.motion.base import compose
from medvs.motion.drift import Drift, Step
from medvs.motion.fourier import CardiacMotion, CardiacParams, HeartBreathing, HeartBreathingParams
from medvs.motion.lujan import LujanBreathing, LujanParams
from medvs.motion.recorded import RecordedMotion
from medvs.scenario.units import to_si

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs" / "motion.md"
CLASSES = {c.registered_name: c for c in (LujanBreathing, CardiacMotion, HeartBreathing, Drift, Step,
                                          RecordedMotion)}


def make(cls, seed=0, **kw):
    return cls(cls.Params(**kw), np.random.default_rng(seed))


def translations(m, times):
    return np.array([m.pose_at(t)[:3, 3] for t in times])


def spectrum(x, axis=0):
    """Single-sided amplitude spectrum of real samples over an integer number of periods."""
    X = np.fft.rfft(x, axis=axis)
    return 2.0 * np.abs(X) / x.shape[axis], X


# ---------------------------------------------------------------- Lujan breathing

def test_lujan_period_from_level_crossings():
    tau = 4.0
    m = make(LujanBreathing, period=tau, amplitude=0.015, phase=0.3, offset=0.002)
    t = np.arange(0.0, 10 * tau, 5e-3)
    z = translations(m, t)[:, 2] - (0.002 - 0.0075)      # mid level
    i = np.flatnonzero((z[:-1] < 0) & (z[1:] >= 0))
    crossings = t[i] - z[i] * (t[i + 1] - t[i]) / (z[i + 1] - z[i])
    assert len(crossings) >= 9
    np.testing.assert_allclose(np.diff(crossings), tau, rtol=1e-2)


@pytest.mark.parametrize("n", [1, 3])
def test_lujan_peak_to_peak_and_offset(n):
    m = make(LujanBreathing, period=3.0, amplitude=0.018, n=n, offset=0.01)
    z = translations(m, np.arange(0.0, 3.0, 1e-3))[:, 2]
    assert z.max() - z.min() == pytest.approx(0.018, rel=1e-3)
    assert z.max() == pytest.approx(0.01, abs=1e-12)       # exhale at z0


@pytest.mark.parametrize("n", [1, 2, 3])
def test_lujan_has_exactly_n_harmonics(n):
    tau, periods, N = 4.0, 4, 4096
    m = make(LujanBreathing, period=tau, amplitude=0.015, n=n, phase=0.7)
    t = np.arange(N) * (periods * tau / N)
    A, _ = spectrum(translations(m, t)[:, 2])
    harmonic_bins = [periods * k for k in range(1, n + 1)]
    fundamental = A[periods]
    assert fundamental > 1e-3
    assert A[periods * n] > 1e-3 * fundamental              # the n-th harmonic is there
    assert A[periods * (n + 1)] < 1e-9 * fundamental        # the (n+1)-th is not
    others = np.delete(A, [0] + harmonic_bins)
    assert others.max() < 1e-9 * fundamental
    assert m.harmonics_hz() == pytest.approx([k / tau for k in range(1, n + 1)])


def test_lujan_direction_is_normalised_and_honoured():
    m = make(LujanBreathing, direction=[3.0, 0.0, 4.0], amplitude=0.01)
    p = m.pose_at(0.0)                                        # full inhale: z = −b
    np.testing.assert_allclose(p[:3, 3], [-0.006, 0.0, -0.008], atol=1e-15)
    np.testing.assert_array_equal(p[:3, :3], np.eye(3))
    with pytest.raises(pydantic.ValidationError, match="direction"):
        LujanParams(direction=[0.0, 0.0, 0.0])


def test_lujan_rotation_about_center():
    c = np.array([0.0, 0.05, 0.1])
    m = make(LujanBreathing, amplitude=0.0, rotation_axis=[2.0, 0.0, 0.0], rotation_amplitude=0.1,
             rotation_center=c.tolist(), n=2, phase=0.0)
    D = m.pose_at(0.0)                                        # cos^{2n}(0) = 1: angle −θmax
    np.testing.assert_allclose(thetau_from_rotation(D[:3, :3]), [-0.1, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(D[:3, :3] @ c + D[:3, 3], c, atol=1e-15)   # the center is fixed
    half = m.pose_at(0.5)                                     # cos^4(π/8)
    assert thetau_from_rotation(half[:3, :3])[0] == pytest.approx(-0.1 * np.cos(np.pi / 8) ** 4, rel=1e-9)
    np.testing.assert_allclose(m.pose_at(2.0), np.eye(4), atol=1e-15)   # exhale: no rotation
    with pytest.raises(pydantic.ValidationError, match="rotation_axis"):
        LujanParams(rotation_amplitude=0.1)


VARIED = dict(period=4.0, amplitude=0.015, n=2, period_variability=0.15, amplitude_variability=0.2)


def test_lujan_variability_is_seeded_and_order_independent():
    t = np.arange(0.0, 40.0, 0.02)
    a = translations(make(LujanBreathing, 7, **VARIED), t)
    b_model = make(LujanBreathing, 7, **VARIED)
    b_model.pose_at(39.0)                                     # late query first
    b = translations(b_model, t[::-1])[::-1]
    np.testing.assert_array_equal(a, b)
    c = translations(make(LujanBreathing, 8, **VARIED), t)
    assert np.abs(a - c).max() > 1e-3
    plain = translations(make(LujanBreathing, 7, period=4.0, amplitude=0.015, n=2), t)
    assert np.abs(a - plain).max() > 1e-3


def test_lujan_period_variability_statistics():
    tau, sigma = 1.0, 0.1
    m = make(LujanBreathing, 3, period=tau, amplitude=0.01, period_variability=sigma)
    t = np.arange(0.0, 250.0 * tau, 2e-2)
    z = translations(m, t)[:, 2] + 0.005                      # crossings at u = 1/4 and 3/4 of a cycle
    cross = lambda i: t[i] - z[i] * (t[i + 1] - t[i]) / (z[i + 1] - z[i])  # noqa: E731
    down = cross(np.flatnonzero((z[:-1] >= 0) & (z[1:] < 0)))
    up = cross(np.flatnonzero((z[:-1] < 0) & (z[1:] >= 0)))
    up = up[up > down[0]][: len(down)]
    periods = 2.0 * (up - down[: len(up)])                   # τ_k = 2 (t_up − t_down)
    assert len(periods) > 200
    assert periods.mean() == pytest.approx(tau, rel=0.02)
    assert periods.std() / tau == pytest.approx(sigma, rel=0.2)


def test_lujan_amplitude_variability_statistics():
    tau, b, sigma = 1.0, 0.01, 0.2
    m = make(LujanBreathing, 5, period=tau, amplitude=b, amplitude_variability=sigma, phase=np.pi / 2)
    k = np.arange(300.0)                                      # phase π/2: cycle k starts at t = k
    depth = -translations(m, k + 0.5)[:, 2]                   # full inhale mid-cycle
    assert depth.mean() == pytest.approx(b, rel=0.05)
    assert depth.std() / b == pytest.approx(sigma, rel=0.2)
    np.testing.assert_allclose(translations(m, k)[:, 2], 0.0, atol=1e-12)   # exhale at the boundaries
    z = translations(m, np.arange(0.0, 3.0, 1e-3))[:, 2].reshape(3, -1)
    np.testing.assert_allclose(-z.min(axis=1), depth[:3], rtol=1e-9)      # the peak is mid-cycle


def test_lujan_continuous_across_varying_cycles():
    m = make(LujanBreathing, 11, period=4.0, amplitude=0.015, n=1, period_variability=0.1,
             amplitude_variability=0.3)
    z = translations(m, np.arange(0.0, 40.0, 2e-3))[:, 2]
    # Smooth motion: at most b·s·π/τ_k · 2 ms ≈ 0.06 mm per step; a jump at a
    # cycle boundary would be |b_k − b_{k+1}| ~ mm.
    assert np.abs(np.diff(z)).max() < 1e-4


# ---------------------------------------------------------------- Fourier series

CARDIAC_A = [[0.001, 0.0005, 0.004], [0.0, 0.0002, 0.0015], [0.0003, 0.0, 0.0006]]


def test_cardiac_spectrum_matches_amplitudes_and_phases():
    hr, beats, fs = 1.2, 12, 100.0                            # 10 s, 1000 samples
    phases = [0.3, -1.0, 2.0]
    m = make(CardiacMotion, heart_rate=hr, amplitudes=CARDIAC_A, phases=phases)
    N = int(round(beats / hr * fs))
    p = translations(m, np.arange(N) / fs)
    A, X = spectrum(p)
    norm = np.linalg.norm(A, axis=1)
    for k, a in enumerate(CARDIAC_A, start=1):
        assert norm[beats * k] == pytest.approx(np.linalg.norm(a), abs=1e-9)
        assert np.angle(X[beats * k, 2]) == pytest.approx(phases[k - 1], abs=1e-9)
    others = np.delete(norm, [0] + [beats * k for k in range(1, 4)])
    assert others.max() < 1e-12
    assert m.harmonics_hz() == pytest.approx([1.2, 2.4, 3.6])


def test_cardiac_default_is_about_10mm_mostly_z():
    m = make(CardiacMotion)
    p = translations(m, np.arange(0.0, 1 / 1.2, 1e-3))
    ptp = p.max(axis=0) - p.min(axis=0)
    assert 0.008 < ptp[2] < 0.012
    assert ptp[0] < ptp[2] / 2 and 0 < ptp[1] < ptp[2] / 2


def test_cardiac_length_mismatch_is_a_validation_error():
    with pytest.raises(pydantic.ValidationError, match="phases"):
        CardiacParams(amplitudes=[[0, 0, 0.004], [0, 0, 0.001]], phases=[0.0])
    with pytest.raises(pydantic.ValidationError, match="breathing_rotation_amplitudes"):
        HeartBreathingParams(breathing_rotation_amplitudes=[[0, 0, 0.01]] * 5)


def test_cardiac_rotation_harmonics():
    m = make(CardiacMotion, amplitudes=[[0, 0, 0]], rotation_amplitudes=[[0, 0.05, 0]],
             rotation_center=[0, 0, 0.1])
    D = m.pose_at(0.0)
    np.testing.assert_allclose(thetau_from_rotation(D[:3, :3]), [0, 0.05, 0], atol=1e-12)
    np.testing.assert_allclose(D[:3, :3] @ [0, 0, 0.1] + D[:3, 3], [0, 0, 0.1], atol=1e-15)


def test_heart_breathing_holds_both_series():
    fs, T = 50.0, 20.0                                        # 20 s = 5 breaths = 24 beats
    m = make(HeartBreathing, heart_rate=1.2, breathing_rate=0.25)
    A, _ = spectrum(translations(m, np.arange(int(T * fs)) / fs))
    norm = np.linalg.norm(A, axis=1)
    p = m.params
    expected = {5 * k: a for k, a in enumerate(p.breathing_amplitudes, start=1)}
    expected.update({24 * k: a for k, a in enumerate(p.amplitudes, start=1)})
    for b, a in expected.items():
        assert norm[b] == pytest.approx(np.linalg.norm(a), abs=1e-9)
    assert np.delete(norm, [0] + list(expected)).max() < 1e-12
    assert m.harmonics_hz() == pytest.approx([0.25, 0.5, 1.2, 2.4, 3.6, 4.8])


def test_fourier_rate_variability():
    kw = dict(rate_variability=0.1, breathing_rate_variability=0.2)
    t = np.arange(0.0, 12.0, 2e-3)
    a = translations(make(HeartBreathing, 1, **kw), t)
    late_first = make(HeartBreathing, 1, **kw)
    late_first.pose_at(11.0)
    np.testing.assert_array_equal(a[::10], translations(late_first, t[::10]))
    assert np.abs(a[::10] - translations(make(HeartBreathing, 2, **kw), t[::10])).max() > 1e-3
    # Continuous phase: steps stay within the slope bound (≈ 0.1 mm per ms); a
    # phase jump would move the heart by mm.
    assert np.abs(np.diff(a, axis=0)).max() < 4e-4
    # Beat periods vary: zero crossings of the cardiac-only motion are irregular.
    c = translations(make(CardiacMotion, 1, amplitudes=[[0, 0, 0.005]], rate_variability=0.1), t)[:, 2]
    up = t[np.flatnonzero((c[:-1] < 0) & (c[1:] >= 0))]
    assert np.diff(up).std() > 0.02 / 1.2


# ---------------------------------------------------------------- drift and step

def test_drift_is_velocity_times_elapsed_time():
    v = [0.001, -0.002, 0.0005]
    m = make(Drift, velocity=v, start_time=1.0)
    np.testing.assert_array_equal(m.pose_at(0.5), np.eye(4))
    np.testing.assert_array_equal(m.pose_at(3.5)[:3, 3], 2.5 * np.array(v))
    np.testing.assert_array_equal(m.pose_at(3.5)[:3, :3], np.eye(3))
    assert m.harmonics_hz() == []


def test_drift_rotation_about_center():
    c = np.array([0.01, 0.0, 0.2])
    m = make(Drift, angular_velocity=[0.0, 0.0, 0.1], center=c.tolist(), velocity=[0, 0, 0.001])
    D = m.pose_at(2.0)
    np.testing.assert_allclose(thetau_from_rotation(D[:3, :3]), [0, 0, 0.2], atol=1e-12)
    np.testing.assert_allclose(D[:3, :3] @ c + D[:3, 3], c + [0, 0, 0.002], atol=1e-15)


def test_step():
    m = make(Step, translation=[0, 0.005, 0], thetau=[0.02, 0, 0], time=2.0)
    np.testing.assert_array_equal(m.pose_at(1.999), np.eye(4))
    for t in (2.0, 10.0):
        D = m.pose_at(t)
        np.testing.assert_allclose(D[:3, 3], [0, 0.005, 0], atol=1e-15)
        np.testing.assert_allclose(thetau_from_rotation(D[:3, :3]), [0.02, 0, 0], atol=1e-12)


def test_motions_compose():
    drift = make(Drift, velocity=[0.001, 0, 0])
    step = make(Step, translation=[0, 0, 0.01], time=1.0)
    np.testing.assert_allclose(compose([drift, step], 2.0)[:3, 3], [0.002, 0, 0.01], atol=1e-15)


# ---------------------------------------------------------------- recorded

def write(tmp_path, text, name="traj.csv"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_recorded_interpolates_holds_and_loops(tmp_path):
    f = write(tmp_path, "# a ramp in mm\nt,x,y,z,note\n0,0,0,0,a\n1,1,2,3,b\n2,2,4,6,c\n")
    m = make(RecordedMotion, file=f, scale=0.001)
    for t in (0.25, 1.0, 1.6):
        np.testing.assert_allclose(m.pose_at(t)[:3, 3], [t * 1e-3, 2 * t * 1e-3, 3 * t * 1e-3], rtol=1e-14, atol=0)
    np.testing.assert_array_equal(m.pose_at(-1.0)[:3, 3], [0, 0, 0])
    np.testing.assert_allclose(m.pose_at(7.0)[:3, 3], [0.002, 0.004, 0.006], rtol=1e-14, atol=0)
    loop = make(RecordedMotion, file=f, scale=0.001, loop=True)
    np.testing.assert_allclose(loop.pose_at(2.5), m.pose_at(0.5), rtol=1e-14, atol=0)
    np.testing.assert_allclose(loop.pose_at(-0.5), m.pose_at(1.5), rtol=1e-14, atol=0)


def test_recorded_rotation_columns(tmp_path):
    f = write(tmp_path, "t,x,y,z,tux,tuy,tuz\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0.2\n")
    m = make(RecordedMotion, file=f, rotation_center=[0.1, 0, 0])
    D = m.pose_at(0.5)
    np.testing.assert_allclose(thetau_from_rotation(D[:3, :3]), [0, 0, 0.1], atol=1e-12)
    np.testing.assert_allclose(D[:3, :3] @ [0.1, 0, 0] + D[:3, 3], [0.1, 0, 0], atol=1e-15)


def test_recorded_sampling_matches_np_interp_and_slerp(tmp_path):
    """The sampling is hand-written for speed (see RecordedMotion.sample): np.interp and Slerp are the references."""
    from scipy.spatial.transform import Rotation, Slerp

    t = np.arange(81) * 0.05
    w = 2 * np.pi * t / 4.0
    v = np.column_stack([0.01 * np.sin(w), -0.004 * np.cos(w), 0.002 * np.sin(2 * w),
                         0.1 * np.sin(w), 0.05 * np.cos(w), 0.03 * np.sin(2 * w)])
    rows = "".join(",".join(repr(float(c)) for c in (ti, *vi)) + "\n" for ti, vi in zip(t, v))
    m = make(RecordedMotion, file=write(tmp_path, "t,x,y,z,tux,tuy,tuz\n" + rows))
    slerp = Slerp(t, Rotation.from_rotvec(v[:, 3:]))
    # θu interpolated per component agrees with the geodesic to second order (BCH): the difference
    # is third order, below θ² δθ with θ the largest angle and δθ the largest step between samples.
    bound = (np.linalg.norm(v[:, 3:], axis=1).max() ** 2
             * np.linalg.norm(np.diff(v[:, 3:], axis=0), axis=1).max())
    for tq in np.random.default_rng(2).uniform(-0.5, 4.5, 50):
        got = m.sample(tq)
        np.testing.assert_allclose(got[:3], [np.interp(tq, t, c) for c in v[:, :3].T], rtol=0, atol=1e-17)
        ref = slerp(min(max(tq, t[0]), t[-1]))
        assert (Rotation.from_rotvec(got[3:]).inv() * ref).magnitude() < bound


def test_recorded_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="motion.file: recording file not found"):
        make(RecordedMotion, file=str(tmp_path / "nope.csv"))


@pytest.mark.parametrize("text, message", [
    ("t,x,y\n0,0,0\n", r"traj\.csv: line 1 \(header\): expected a column 'z'"),
    ("t,x,y,z,tux\n0,0,0,0,0\n", r"column 'tuy'"),
    ("0,0,0,0\n1,0,0,0\n", r"column 't'"),
    ("t,x,y,z\n0,0,0,0\n1,0,abc,0\n", r"line 3, column 'y': expected a finite number, found 'abc'"),
    ("t,x,y,z\n0,0,0,0\n1,0,0,nan\n", r"line 3, column 'z'"),
    ("t,x,y,z\n0,0,0,0\n2,0,0,0\n2,0,0,0\n", r"line 4, column 't': expected a time greater"),
    ("t,x,y,z\n0,0,0,0\n1,0,0\n", r"line 3: expected 4 fields"),
    ("t,x,y,z\n", r"at least one data row"),
    ("", r"header"),
])
def test_recorded_bad_csv(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        make(RecordedMotion, file=write(tmp_path, text))


# ---------------------------------------------------------------- documentation

def test_docs_examples_validate():
    blocks = re.findall(r"```yaml\n(.*?)```", DOCS.read_text(), flags=re.S)
    entries = [e for b in blocks for e in to_si(yaml.safe_load(b))["motion"]]
    types = {e["type"] for e in entries}
    assert types == set(CLASSES)                              # every motion has an example
    for e in entries:
        params = CLASSES[e["type"]].Params(**e)
        if e["type"] != "recorded":                           # its file is the reader's
            CLASSES[e["type"]](params, np.random.default_rng(0)).pose_at(1.0)


def test_docs_list_every_parameter():
    text = DOCS.read_text()
    for name, cls in CLASSES.items():
        for field in cls.Params.model_fields:
            assert f"`{field}`" in text, f"{name}.{field} is not documented"
