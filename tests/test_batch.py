"""The batched engine against the one-by-one engine: each run, per seed, equal to 1e-9 (docs/batch.md)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

import medvs
from medvs.batch import batch_support, run_batch

IBVS4 = Path(__file__).resolve().parents[1] / "scenarios" / "ibvs_4points.yaml"
SEEDS = list(range(20))

CASES = {
    "no_noise": {},
    # A stop threshold above the noise floor: each seed converges at its own tick.
    "pixel_noise": {"device.pixel_noise": 0.5, "run.stop_error": 2e-3},
    "noise_L_star": {"device.pixel_noise": 1.0, "run.stop_error": 3e-3, "controller.interaction": "desired"},
    # The camera 20 mm off the effector, its rotation believed 5° off: eTc and W = cVe are no identities.
    "mounted": {"mount": {"type": "eye_in_hand", "eMc": {"t_mm": [20, 0, 10], "rpy_deg": [0, 0, 30]},
                          "error": {"thetau_deg": [5, 0, 0]}},
                "device.pixel_noise": 0.5, "run.stop_error": 2e-3},
    # λ Tc ≈ 2: the dots overshoot out of the image after a few ticks, each seed at its own.
    "target_lost": {"device.pixel_noise": 1.0, "controller.lambda": 62.0},
    # At the desired pose the error is the noise: 3 px grows past 2 × its first value on some seeds.
    "diverged": {"start.cMo.t_mm": [0, 0, 300], "start.cMo.rpy_deg": [180, 0, 0], "device.pixel_noise": 3.0,
                 "run.divergence_factor": 2.0},
    # cond(L) ≈ 77 at the start: the noise decides whether the first or the second tick exceeds it.
    "singular": {"device.pixel_noise": 3.0, "run.max_cond": 77.0},
    # The camera starts 5 mm inside the pad: the guard stops the run before the first image.
    "collision": {"start.cMo.t_mm": [0, 0, -5]},
    # Both saturations bind for the first second (the command is scaled as a whole).
    "saturated": {"robot": {"type": "ideal", "max_linear_velocity": 0.01, "max_angular_velocity": 0.1},
                  "device.pixel_noise": 0.5, "run.duration": 3.0},
    # A 0.2 s velocity loop and a robot 10 % fast, its twists turned 3° about x: the law never learns of either.
    "dynamics_kinematic_error": {"robot": {"type": "ideal", "dynamics": {"type": "first_order", "time_constant": 0.2},
                                           "kinematic_error": {"scale": 0.1, "rotation": [0.05, 0, 0]}},
                                 "device.pixel_noise": 0.5, "run.stop_error": 2e-3},
    "second_order": {"robot": {"type": "ideal", "dynamics": {"type": "second_order", "bandwidth": 2.0}},
                     "device.pixel_noise": 0.5, "run.duration": 3.0},
    # Two frames of latency: the law acts on the image of two ticks ago, the first two ticks not at all.
    "delayed": {"timing.delay_frames": 2, "device.pixel_noise": 0.5, "run.stop_error": 2e-3},
    # A latency longer than the run: no image is ever delivered, nothing is logged (completed, 0 iterations).
    "latency_past_the_end": {"timing.delay_frames": 10, "run.duration": 0.1, "device.pixel_noise": 0.5},
    # A 10 Hz camera under a 30 Hz law, one frame late: an image held three ticks; a high gain loses the dots,
    # the loss seen one frame after the image that lost them.
    "slow_delayed_lost": {"device.rate_hz": 10, "timing.delay_frames": 1, "device.pixel_noise": 1.0,
                          "controller.lambda": 25.0},
    # The phantom drifts 5 mm/s along x: the same pose at each tick for every run.
    "drift": {"motion": [{"type": "drift", "velocity_mm": [5, 0, 0]}], "device.pixel_noise": 0.5, "run.duration": 3.0},
    # Calibration errors: the focal believed 10 % long and the principal point 15 px off (camera_hat), the
    # camera's mount believed 3 mm and 2° off, and the robot's kinematics 5 % short.
    "calibration": {"device.calibration_error": {"focal_scale": 0.1, "principal_point": [15, -10]},
                    "mount": {"type": "eye_in_hand", "eMc": {"t_mm": [0, 0, 0], "rpy_deg": [0, 0, 0]},
                              "error": {"t_mm": [3, 0, 0], "rpy_deg": [0, 2, 0]}},
                    "robot": {"type": "ideal", "kinematic_error": {"scale": -0.05}},
                    "device.pixel_noise": 0.5, "run.stop_error": 2e-3},
    # The repetitive law at the period of a 2 Hz heartbeat (15 ticks), its memory of e and r a run's: after
    # one period the stored inputs come in.
    "repetitive": {"controller": {"type": "repetitive", "lambda": 1.0, "period": 0.5},
                   "motion": [{"type": "cardiac", "heart_rate": 2.0, "amplitudes": [[0, 0.003, 0]]}],
                   "device.pixel_noise": 0.3, "run.duration": 3.0},
    # The PI law's demand and last error, a state per run, one frame late.
    "pi": {"controller": {"type": "pi", "lambda": 0.8, "ki": 0.5}, "timing.delay_frames": 1,
           "device.pixel_noise": 0.5, "run.stop_error": 2e-3},
}


def _one_by_one(over, seed):
    return medvs.load(IBVS4, set={**over, "seed": seed}).run().metrics


#: Absolute floor of the comparison, in each metric's own unit (mm, deg, s, normalised image coordinates):
#: the engines sum and multiply in different orders, so a value that is zero up to rounding (a converged
#: pose error, a retreat of 1e-13 mm) differs by some 1e-13; 1e-9 mm is a picometre, nothing physical.
ABS = 1e-9


def assert_same_metrics(b, m, what):
    """Batched metrics ``b`` equal one-by-one metrics ``m``: the same keys in the same order, numbers to 1e-9."""
    assert list(b) == list(m), what
    for key, want in m.items():
        if key == "wall_time_s":
            continue
        got = b[key]
        if isinstance(want, float) and isinstance(got, float):
            assert got == pytest.approx(want, rel=1e-9, abs=ABS), (what, key)
        elif isinstance(want, list):
            assert got == pytest.approx(want, rel=1e-9, abs=ABS), (what, key)
        else:
            assert got == want, (what, key)


@pytest.mark.parametrize("case", list(CASES))
def test_batch_equals_one_by_one(case):
    over = CASES[case]
    seeds = SEEDS if case in ("no_noise", "pixel_noise") else SEEDS[:6]
    scn = medvs.load(IBVS4, set=over)
    assert batch_support(scn) is None
    batch = run_batch(scn, seeds)
    statuses = set()
    for i, seed in enumerate(seeds):
        m, b = _one_by_one(over, seed), batch.metrics(i)
        statuses.add(m["status"])
        assert (b["status"], b["iterations"], b["status_detail"]) == (m["status"], m["iterations"],
                                                                      m["status_detail"]), (case, seed)
        assert_same_metrics(b, m, (case, seed))
    expected = {"no_noise": "converged", "pixel_noise": "converged", "noise_L_star": "converged", "mounted": "converged",
                "target_lost": "target_lost", "diverged": "diverged", "singular": "singular", "collision": "collision",
                "saturated": "completed", "dynamics_kinematic_error": "converged", "second_order": "completed",
                "delayed": "converged", "latency_past_the_end": "completed", "slow_delayed_lost": "target_lost", "drift": "completed",
                "calibration": "converged", "pi": "converged", "repetitive": "completed"}[case]
    assert expected in statuses  # the case exercises the stop it is named for


def test_noise_streams_differ_per_seed():
    """With pixel noise the seeds' runs differ (the streams are the seeds'), without it they are one run."""
    noisy = run_batch(medvs.load(IBVS4, set=CASES["pixel_noise"]), SEEDS[:6])
    assert len(set(noisy.iterations.tolist())) > 1
    clean = run_batch(medvs.load(IBVS4), SEEDS[:3])
    assert len(set(clean.values["final_feature_error"].tolist())) == 1


@pytest.mark.parametrize("over, reason", [
    ({"device.mode": "image"}, "only the endoscope's ideal features"),
    ({"device.distortion": [-0.2, 0, 0, 0, 0]}, "lens distortion"),
    ({"controller.type": "repetitive"}, "the repetitive law with an online period estimate"),
    ({"controller.type": "smith"}, "the smith law: only P, PI and repetitive"),
    ({"controller.adaptive": {"lambda_0": 2.0, "lambda_inf": 0.4, "slope": 30.0}}, "an adaptive gain in the p law"),
    ({"motion": [{"type": "heart_breathing", "rate_variability": 0.05}]}, "cycle-to-cycle variability"),
    ({"robot": {"type": "arm"}}, "only the ideal 6-DOF carrier"),
])
def test_refused_scenarios_give_their_reason(over, reason):
    scn = medvs.load(IBVS4, set=over)
    why = batch_support(scn)
    assert why is not None and reason in why
    with pytest.raises(ValueError, match="does not cover"):
        run_batch(scn, [0])


def test_refuses_several_devices():
    from medvs.bench import breathing_scenario, stereo_scenario

    assert "several devices" in batch_support(stereo_scenario())
    # One device: the breathing lesion's moments, its motion and its latency are covered.
    assert batch_support(medvs.load(breathing_scenario())) is None


def test_every_run_stops_once():
    """Each run's stop tick is where its log ends: a finished run is frozen (its values never change after)."""
    r = run_batch(medvs.load(IBVS4, set=CASES["target_lost"]), SEEDS[:6])
    dt = 1 / 30
    for i in range(6):
        assert r.stop_tick[i] == r.iterations[i]  # every tick logs, the stopping one of a lost target excepted
        assert math.isclose(r.values["simulated_time_s"][i], (r.iterations[i] - 1) * dt, abs_tol=1e-12)


def test_pinv_step_is_the_pseudo_inverse():
    """Normal equations where cond(Ĵ) is small, the SVD elsewhere (rank-deficient Ĵ included): each run's
    Ĵ⁺c is numpy's pinv's, and cond(Ĵ) its SVD's (it decides the singular stop and max_cond_J)."""
    import numpy as np

    from medvs.batch.engine import _pinv_step

    rng = np.random.default_rng(1)
    U, _ = np.linalg.qr(rng.normal(size=(40, 8, 8)))
    V, _ = np.linalg.qr(rng.normal(size=(40, 6, 6)))
    conds = np.geomspace(1.0, 1e6, 40)
    sv = np.geomspace(1.0, 1.0 / conds[:, None], 6, axis=1)[..., 0]
    sv[-3:, -1] = 0.0  # rank 5
    J = U[:, :, :6] * sv[:, None, :] @ np.swapaxes(V, 1, 2)
    c = rng.normal(size=(40, 8))
    x, kappa = _pinv_step(J, c, 1e-10, 3e4)  # between two of the conds
    for i in range(40):
        ref = np.linalg.pinv(J[i], rcond=1e-10) @ c[i]
        assert np.allclose(x[i], ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        if sv[i, -1] == 0:  # rank 5: a rounding-level last singular value, cond(Ĵ) 1e15 or more
            assert kappa[i] > 1e12, i
        else:
            assert kappa[i] == pytest.approx(conds[i], rel=1e-9), i



SCENARIOS = IBVS4.parent
#: Longest run of the shipped-scenario check (ticks): shorter scenarios run whole, longer ones are cut
#: with run.duration (the equality holds tick by tick, so any length checks it).
MAX_TICKS = 300


def _variants(path):
    """``(name, overrides)`` of a shipped scenario as it is, then of each ``controllers:`` entry as
    ``medvs compare`` builds it (:func:`medvs.comparison.controller_variants`)."""
    from medvs.comparison import controller_variants

    scn = medvs.load(path)
    yield "", {}
    for name, params in controller_variants(scn.model, list(scn.model.controllers), str(path)):
        yield name, {"controller": params.model_dump(by_alias=True)}


@pytest.fixture(scope="module")
def shipped_support():
    """Every shipped scenario and variant, with batch_support's answer (None: accepted)."""
    out = []
    for path in sorted(SCENARIOS.glob("*.yaml")):
        for name, over in _variants(path):
            out.append((path.stem, name, over, batch_support(medvs.load(path, set=over))))
    return out


def support_table(support):
    """The markdown table of docs/batch.md between its ``<!-- support -->`` markers."""
    lines = ["| scenario | law (controllers:) | batched engine |", "|---|---|---|"]
    lines += [f"| {stem} | {name or '(its own)'} | {'yes' if why is None else why} |" for stem, name, _, why in support]
    return "\n".join(lines)


def test_docs_table_of_shipped_scenarios_is_the_engines_answer(shipped_support):
    text = (SCENARIOS.parent / "docs" / "batch.md").read_text()
    table = text.split("<!-- support -->")[1].strip()
    assert table == support_table(shipped_support), "docs/batch.md: the table between its support markers is stale"


def test_every_accepted_shipped_scenario_equals_its_one_by_one_runs(shipped_support):
    accepted = [(stem, name, over) for stem, name, over, why in shipped_support if why is None]
    print("accepted:", [f"{stem}{'/' + name if name else ''}" for stem, name, _ in accepted])
    assert len(accepted) >= 5 and {"ibvs_4points", "quickstart", "constant_velocity"} <= {a[0] for a in accepted}
    for stem, name, over in accepted:
        path = SCENARIOS / f"{stem}.yaml"
        scn = medvs.load(path, set=over)
        dt = scn.build().dt
        if scn.model.run.duration > MAX_TICKS * dt:
            over = {**over, "run.duration": MAX_TICKS * dt}
            scn = medvs.load(path, set=over)
        seeds = [scn.model.seed, scn.model.seed + 1, scn.model.seed + 2]
        batch = run_batch(scn, seeds)
        for i, seed in enumerate(seeds):
            m = medvs.load(path, set={**over, "seed": seed}).run().metrics
            assert_same_metrics(batch.metrics(i), m, (stem, name, seed))
