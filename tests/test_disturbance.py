"""Disturbance rejection: closed forms, stability bounds from both sides, linear models vs code."""
import numpy as np
import pytest

from medvs.analysis.loop import delay_stability_bound, plant_tf, simulate_channel
from medvs.analysis.report import s_response
from medvs.controller.pi import PIParams, ProportionalIntegral
from medvs.controller.predictive import Predictive, PredictiveParams
from medvs.controller.proportional import Proportional, ProportionalParams
from medvs.controller.repetitive import Repetitive, RepetitiveParams
from medvs.controller.smith import Smith, SmithParams
from medvs.robot.dynamics import DynamicsParams
from scenarios_util import simulate

ON_TARGET = {"cMo": {"t_mm": [0, 0, 300], "rpy_deg": [180, 0, 0]}}
POINTS = [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}]


def steady(log, after):
    return log.t >= after


@pytest.mark.parametrize("delay", [0, 1])
def test_ramp_p_lags_by_theory_pi_does_not(delay):
    """Target at v = 5 mm/s across the image at Z = 0.3 m: P lags by ẋ/λ = v/(Zλ), PI by 0."""
    v, Z, lam = 0.005, 0.3, 2.0
    common = dict(features=POINTS, start=ON_TARGET, desired=ON_TARGET, timing={"delay_frames": delay},
                  motion=[{"type": "drift", "velocity": [v, 0, 0]}], run={"duration": 20.0, "stop_error": 0.0})
    p, _ = simulate(controller={"type": "p", "lambda": lam}, **common)
    pi, _ = simulate(controller={"type": "pi", "lambda": lam, "ki": 2.0}, **common)
    w = steady(p, 12.0)
    ex = p.e[w][:, 0::2]  # x coordinates of the 4 points
    np.testing.assert_allclose(ex.mean(), v / (Z * lam), rtol=0.02)
    assert np.abs(pi.e[steady(pi, 12.0)]).max() < 1e-3 * v / (Z * lam)


@pytest.mark.parametrize("d", [1, 2])
def test_delay_makes_the_loop_unstable_above_the_bound(d):
    """λTe < 2 sin(π/(2(2d+1))): 1 for d = 1, 0.618 for d = 2, checked 5 % below and above."""
    bound = delay_stability_bound(d)
    status = {}
    for side, factor in (("below", 0.95), ("above", 1.05)):
        log, _ = simulate(features=[{"type": "translation", "pose": "ideal"}],
                          controller={"type": "p", "lambda": factor * bound * 30.0},
                          timing={"delay_frames": d},
                          start={"cMo": {"t_mm": [20, -10, 320], "rpy_deg": [180, 0, 0]}},
                          run={"duration": 60.0, "stop_error": 1e-7, "divergence_factor": 50.0})
        status[side] = log.status
    assert status == {"below": "converged", "above": "diverged"}


def test_smith_predictor_restores_the_delay_free_bound():
    """With D = 2 a P gain of λTe = 1.5 diverges; the Smith predictor keeps it stable."""
    common = dict(features=[{"type": "translation", "pose": "ideal"}], timing={"delay_frames": 2},
                  start={"cMo": {"t_mm": [20, -10, 320], "rpy_deg": [180, 0, 0]}},
                  run={"duration": 20.0, "stop_error": 1e-7, "divergence_factor": 50.0})
    assert simulate(controller={"type": "p", "lambda": 45.0}, **common)[0].status == "diverged"
    assert simulate(controller={"type": "smith", "lambda": 45.0}, **common)[0].status == "converged"


def test_repetitive_cuts_periodic_error_tenfold_against_p():
    common = dict(features=[{"type": "point", "markers": ["P1"]}], start=ON_TARGET, desired=ON_TARGET,
                  timing={"delay_frames": 1},
                  motion=[{"type": "lujan", "period": 4.0, "amplitude": 0.015, "n": 2, "direction": [1, 0, 0]}],
                  run={"duration": 40.0, "stop_error": 0.0})
    rms = {}
    for name, ctrl in (("p", {"type": "p", "lambda": 2.0}),
                       ("repetitive", {"type": "repetitive", "lambda": 2.0, "period": 4.0}),
                       ("repetitive_wrong_period", {"type": "repetitive", "lambda": 2.0, "period": 3.6})):
        log, _ = simulate(controller=ctrl, **common)
        rms[name] = np.sqrt(np.mean(log.enorm[steady(log, 24.0)] ** 2))
    assert rms["p"] / rms["repetitive"] >= 10.0
    # A wrong period loses most of the benefit (the internal model sits between the harmonics).
    assert rms["repetitive_wrong_period"] > 3 * rms["repetitive"]


def test_repetitive_with_online_period_estimate_finds_the_period():
    log, sim = simulate(features=[{"type": "point", "markers": ["P1"]}], start=ON_TARGET, desired=ON_TARGET,
                        controller={"type": "repetitive", "lambda": 2.0, "period_range": [1.0, 6.0]},
                        motion=[{"type": "lujan", "period": 4.0, "amplitude": 0.015, "n": 1}],
                        run={"duration": 40.0, "stop_error": 0.0})
    assert abs(sim.controller.N * sim.dt - 4.0) <= 2 * sim.dt


def _lti_vs_code(make, dt, delay, freq, dynamics=None):
    t = np.arange(int(round(60.0 / dt))) * dt
    e = simulate_channel(make(), dt, delay, np.sin(2 * np.pi * freq * t), dynamics)
    # Amplitude of the steady response at freq, by least squares (no window bias).
    w = t > 30.0
    basis = np.column_stack([np.sin(2 * np.pi * freq * t[w]), np.cos(2 * np.pi * freq * t[w])])
    simulated = float(np.hypot(*np.linalg.lstsq(basis, e[w], rcond=None)[0]))
    c = make()
    c.reset(dt, delay, 1, 1, dynamics)
    c.settle()
    return simulated, abs(s_response(c.loop_controller(dt), plant_tf(dt, delay, dynamics), [freq], dt)[0])


SECOND_ORDER = DynamicsParams(type="second_order", bandwidth=8.0, damping=0.7)
LAWS = {
    "p": lambda: Proportional(ProportionalParams(**{"lambda": 4.0})),
    "pi_feedforward": lambda: ProportionalIntegral(PIParams(**{"lambda": 4.0, "ki": 4.0, "feedforward": True})),
    "repetitive": lambda: Repetitive(RepetitiveParams(**{"lambda": 4.0, "period": 4.0, "q": 0.95})),
    "smith": lambda: Smith(SmithParams(**{"lambda": 4.0})),
    "predictive": lambda: Predictive(PredictiveParams(**{"lambda": 4.0, "period": 4.0, "harmonics": 2,
                                                          "measurement_noise": 1e-5})),
}


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("delay,dynamics", [(1, None), (3, SECOND_ORDER)])
def test_linear_model_matches_the_controller_code(law, delay, dynamics):
    """|S| from python-control equals the attenuation the controller object achieves in simulation."""
    for freq in (0.25, 0.6):  # on and off the periodic controllers' harmonics
        simulated, model = _lti_vs_code(LAWS[law], 1 / 30, delay, freq, dynamics)
        assert simulated == pytest.approx(model, rel=2e-3, abs=1e-6), (freq, simulated, model)


def test_estimated_jacobian_matches_the_model():
    """Ĵ = ΔF ΔR⁺ from exploratory motions ≈ L W eJe (ideal features, small motions)."""
    log, sim = simulate(jacobian={"source": "estimated", "moves": 8, "amplitude": 1e-4},
                        run={"duration": 0.1, "stop_error": 0.0})
    L = sim.stack.interaction(sim.stack.measure(sim.device.acquire(log.cTo[0], 0.0, ideal=True))[1])
    # The estimate was taken before the first command: compare at the start pose.
    J_model = L @ sim.world.W_hat(sim.layout.reference)  # eye-in-hand: W does not depend on the pose
    J = sim.jacobian.J
    assert np.abs(J - J_model).max() < 0.02 * np.abs(J_model).max()


def test_broyden_update_rescues_a_jacobian_estimated_far_from_the_goal():
    """Ĵ estimated at the start only (large displacement): IBVS stalls; Broyden updates converge."""
    kw = dict(run={"duration": 30.0, "stop_error": 1e-4})
    fixed, _ = simulate(jacobian={"source": "estimated", "moves": 8, "amplitude": 1e-3}, **kw)
    updated, _ = simulate(jacobian={"source": "estimated", "moves": 8, "amplitude": 1e-3, "broyden": True}, **kw)
    assert fixed.status == "completed" and fixed.enorm[-1] > 1e-3
    assert updated.status == "converged"


def test_same_seed_same_tracking_result():
    kw = dict(features=[{"type": "point", "markers": ["P1"]}], start=ON_TARGET, desired=ON_TARGET,
              device={"pixel_noise": 0.3},
              motion=[{"type": "lujan", "period": 4.0, "amplitude": 0.01, "period_variability": 0.05,
                       "amplitude_variability": 0.1}],
              controller={"type": "predictive", "lambda": 2.0, "period": 4.0}, run={"duration": 10.0, "stop_error": 0.0})
    a, _ = simulate(seed=3, **kw)
    b, _ = simulate(seed=3, **kw)
    c, _ = simulate(seed=4, **kw)
    np.testing.assert_array_equal(a.e, b.e)
    assert np.abs(a.e - c.e).max() > 1e-6


@pytest.mark.parametrize("law", ["p", "repetitive"])
def test_margins_respect_the_modulus_margin_bounds(law):
    """GM ≥ 1/(1 − Mm) and PM ≥ 2 asin(Mm/2), for any loop (|1 + L| ≥ Mm at both crossings).

    beating_heart's repetitive loop turns its phase by tens of degrees between grid points; reading the
    gain margin at the grid point before the real-axis crossing gave 0.76 dB where Mm = 0.519 bounds it
    from below by 6.4 dB.
    """
    from medvs.analysis.report import loop_analysis

    dt, D = 0.002, 2
    robot = DynamicsParams(type="second_order", bandwidth=30.0, damping=0.7)
    ctrl = (Repetitive(RepetitiveParams(**{"lambda": 30.0, "period": 1 / 1.2})) if law == "repetitive"
            else Proportional(ProportionalParams(**{"lambda": 30.0})))
    ctrl.reset(dt, D, 1, 1, robot)
    ctrl.settle()
    r = loop_analysis(ctrl, dt, D, robot, [])
    Mm = r["modulus_margin"]
    assert 0.3 < Mm < 1
    assert r["gain_margin_db"] >= -20 * np.log10(1 - Mm) - 1e-6
    assert r["phase_margin_deg"] >= np.degrees(2 * np.arcsin(Mm / 2)) - 1e-6
