"""GPC (medvs/controller/gpc.py) against closed forms, its own linear model and the simulation; and the
stability verdict of ``medvs analyze`` on the modes the error sees."""
import control
import numpy as np
import pytest

from medvs.analysis.loop import plant_tf, seen_poles, simulate_channel, verdict
from medvs.analysis.report import loop_analysis
from medvs.controller.gpc import Gpc, GpcParams
from medvs.controller.predictive import Predictive, PredictiveParams
from medvs.controller.proportional import Proportional, ProportionalParams
from medvs.robot.dynamics import DynamicsParams

ROBOT = DynamicsParams(type="second_order", bandwidth=30.0, damping=0.7)   # beating_heart's velocity loop


def gpc(dt, delay, dynamics=None, **kw):
    kw = {"observer": 0.0, "lambda": 0.0, **kw}     # the closed forms' T = 1 and no weight unless given
    c = Gpc(GpcParams(**kw))
    c.reset(dt, delay, 1, 1, dynamics)
    return c


@pytest.mark.parametrize("lam", [0.0, 1.0, 3.0])
def test_one_step_horizon_on_an_integrator_is_the_closed_form_law(lam):
    """N1 = N2 = Nu = 1 on y(k+1) = y(k) + Te u(k) with Δ: minimise ŷ(k+1)² + λ (Te Δu)².

    ŷ(k+1) = 2 y(k) − y(k−1) + Te Δu(k) (the noise model extrapolates the last change), so
    Δu = −(2 y(k) − y(k−1)) / (Te (1 + λ)), and the closed loop's characteristic polynomial is
    z² − 2z + 1 + a (2z − 1), a = 1 / (1 + λ): deadbeat (z² = 0) at λ = 0.
    """
    dt = 0.01
    c = gpc(dt, 0, n1=1, n2=1, nu=1, **{"lambda": lam})
    np.testing.assert_allclose(c._S, np.array([2.0, -1.0]) / (dt * (1 + lam)), rtol=1e-12)
    np.testing.assert_allclose(c._P, [1.0, -1.0], atol=1e-15)          # R = 1, Dn = Δ
    a = 1.0 / (1 + lam)
    expected = np.roots([1.0, -2.0 + 2 * a, 1.0 - a])
    seen, _ = seen_poles(c.loop_controller(dt), plant_tf(dt, 0))
    np.testing.assert_allclose(np.sort(np.abs(seen)), np.sort(np.abs(expected)), atol=1e-6)


def test_minimum_horizon_through_latency_and_robot_is_deadbeat():
    """N1 = N2 = Nu = 1 counted from the first tick a command reaches, λ = 0, T = 1: minimum-variance
    control of an exactly known plant (D = 2, the 30 Hz second-order robot) places the closed-loop
    poles at z = 0 and on the plant's zeros, which it cancels (Åström's minimum-variance law): here
    the zero-order hold's zero of the velocity loop, z = −0.838. A sign error leaves poles elsewhere."""
    dt = 0.002
    G = plant_tf(dt, 2, ROBOT)
    c = gpc(dt, 2, ROBOT, n1=1, n2=1, nu=1)
    poles = np.concatenate(seen_poles(c.loop_controller(dt), G))
    zeros = np.roots(G.num[0][0])
    zero = zeros[np.argmax(np.abs(zeros))]               # the other is z = 0 (the robot's output after its update)
    assert -0.9 < zero.real < -0.8
    near = np.abs(poles - zero) < 1e-6
    assert near.sum() == 1
    assert np.abs(poles[~near]).max() < 0.05   # a nilpotent block of order k ≤ 9: eigenvalues at eps^(1/k)
    e = simulate_channel(gpc(dt, 2, ROBOT, n1=1, n2=1, nu=1), dt, 2, np.r_[np.zeros(5), np.ones(60)], ROBOT)
    assert abs(e[-1]) < 1e-9 and abs(e[20]) < 1e-9   # a step rejected in finitely many ticks


@pytest.mark.parametrize("kw", [dict(n2=30, nu=3, observer=0.95, **{"lambda": 1000.0}),
                                dict(n2=30, nu=3, observer=0.95, period=0.1, **{"lambda": 1000.0})])
def test_the_controller_code_equals_its_python_control_closed_loop(kw):
    """The RST difference equation that runs (simulate_channel: the controller object on the linear
    channel) equals S = 1 / (1 + C G) of the law's transfer function, simulated by python-control."""
    dt, D = 0.002, 2
    rng = np.random.default_rng(0)
    p = np.r_[np.zeros(D + 1), np.cumsum(rng.normal(0.0, 1e-3, 1500))]  # zero before the loop sees it
    e_code = simulate_channel(gpc(dt, D, ROBOT, **kw), dt, D, p, ROBOT)
    C = gpc(dt, D, ROBOT, **kw).loop_controller(dt)
    S = control.feedback(1, control.ss(C) * control.ss(plant_tf(dt, D, ROBOT)))
    e_model = control.forced_response(S, U=p).outputs
    assert np.abs(e_code - e_model).max() < 1e-9 * np.abs(p).max()


def test_the_dominant_pole_from_analyze_is_the_simulated_decay_rate():
    """After a disturbance step the simulated error's tail is the dominant pole pair's ring: a
    second-order recurrence fitted to it (Prony) has roots of the modulus ``analyze`` reports."""
    dt, D = 0.002, 2
    kw = dict(n2=30, nu=3, observer=0.95, **{"lambda": 1e5})
    r = loop_analysis(gpc(dt, D, ROBOT, **kw), dt, D, ROBOT, [])
    rho = r["max_pole_modulus"]
    assert r["stability"] == "stable" and 0.96 < rho < 0.98
    e = simulate_channel(gpc(dt, D, ROBOT, **kw), dt, D, np.r_[np.zeros(D + 1), np.ones(900)], ROBOT)
    # Ticks 500…800: the next poles (0.95, double) are 1e-5 of the ring there, rounding 1e-6.
    k = np.arange(500, 800)
    a = np.linalg.lstsq(np.c_[e[k - 1], e[k - 2]], e[k], rcond=None)[0]
    assert np.abs(np.roots([1.0, -a[0], -a[1]])) == pytest.approx([rho, rho], abs=1e-4)


def test_periodic_noise_model_rejects_the_harmonics_it_models():
    """With (1 − Q z^−N), |S| at the harmonics of 1/(N Te) is far below the same GPC's without it,
    and between two harmonics it is not."""
    dt, D = 0.002, 2
    kw = dict(n2=30, nu=3, observer=0.95, **{"lambda": 1000.0})
    harm = [1.2, 2.4, 3.6]
    rep = loop_analysis(gpc(dt, D, ROBOT, period=1 / 1.2, **kw), dt, D, ROBOT, harm)
    plain = loop_analysis(gpc(dt, D, ROBOT, **kw), dt, D, ROBOT, harm)
    assert rep["stability"] == plain["stability"] == "stable"
    assert all(a < b / 5 for a, b in zip(rep["S_at_harmonics"], plain["S_at_harmonics"]))


def test_gpc_rejects_the_heartbeat_better_than_p_in_the_simulation():
    """beating_heart, full simulation: GPC leaves under a fifth of P's RMS error (its |S| is 1/50 of P's
    at the fundamental and 1/30 at 2.4 Hz; the noise floor, 0.0005, is 1/30 of P's error)."""
    from test_shipped_scenarios import compare_rms

    r = compare_rms("beating_heart", ["p", "gpc"], "run.duration=8", "run.steady_after=5")
    assert r["gpc"] < r["p"] / 5, r


def test_a_gpc_on_a_slower_device_rate_is_refused():
    assert GpcParams().setup_problems(6, 2)[0][0] == "type"
    with pytest.raises(ValueError, match="n2"):
        GpcParams(n1=5, n2=3)


def test_the_predictors_unit_pole_is_a_mode_the_error_never_sees():
    """endoscope_breathing's predictive law: the closed loop has an eigenvalue at exactly 1 (the own-motion
    accumulator and the bias estimate moving together), invisible at the error; without it the loop is
    stable with ρ = 0.9844, and a disturbance step is rejected at that rate (no marginal mode)."""
    dt, D = 1 / 30, 1
    params = PredictiveParams(**{"lambda": 4.0}, period=4.0, harmonics=3, measurement_noise=1e-7)
    c = Predictive(params)
    c.reset(dt, D, 1, 1)
    seen, hidden = seen_poles(c.loop_controller(dt), plant_tf(dt, D))
    assert np.abs(np.abs(hidden) - 1.0).min() < 1e-9
    rho = np.abs(seen).max()
    assert verdict(rho) == "stable" and rho == pytest.approx(0.9844, abs=1e-4)
    e = simulate_channel(Predictive(params), dt, D, np.r_[np.zeros(D + 1), np.ones(1200)])
    assert np.abs(e[-100:]).max() < 1e-5     # a marginal mode the error saw would leave an offset or a ring


@pytest.mark.parametrize("lam_dt, expected", [(1.9, "stable"), (2.0, "marginal"), (2.1, "unstable")])
def test_p_at_the_delay_free_bound_is_marginal(lam_dt, expected):
    """P without latency: the closed-loop pole is 1 − λ Te, on the unit circle at λ Te = 2."""
    dt = 0.01
    c = Proportional(ProportionalParams(**{"lambda": lam_dt / dt}))
    c.reset(dt, 0, 1, 1)
    assert loop_analysis(c, dt, 0, None, [])["stability"] == expected


def test_a_cancellation_between_law_and_plant_is_judged_not_hidden():
    """Internal stability: C = 5(z − 1)/(z − 0.5) cancels the plant's integrator, so 1/(1 + CG) never shows it,
    but an input disturbance drifts on it: the pole at 1 stays in, marginal. A law with an unstable mode of its
    own (at 1.5, seen at its output) is unstable, whatever S shows."""
    import control

    dt = 0.1
    cancel = control.tf([5.0, -5.0], [1.0, -0.5], dt)
    seen, _ = seen_poles(cancel, plant_tf(dt))
    assert verdict(np.abs(seen).max()) == "marginal"
    unstable_inside = control.ss([[1.5]], [[1.0]], [[1.0]], [[2.0]], dt)
    seen, _ = seen_poles(unstable_inside, plant_tf(dt))
    assert verdict(np.abs(seen).max()) == "unstable"
    # A mode at 1.5 the loop never shows (no input reaches it) still grows inside the law: not removed.
    unreached = control.ss([[1.5, 0.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 1.0]], [[2.0]], dt)
    seen, hidden = seen_poles(unreached, plant_tf(dt))
    assert verdict(np.abs(seen).max()) == "unstable" and len(hidden) == 0


@pytest.mark.parametrize("law", ["repetitive", "gpc", "predictive"])
def test_the_hidden_mode_threshold_sits_decades_from_both_sides(law):
    """On beating_heart's loops with the weakest couplings (orders 23 to 428): every mode that shows couples
    at least 100 × HIDDEN_TOL, every hidden one (a mode of C or G alone) at most HIDDEN_TOL / 100."""
    from medvs.analysis.loop import HIDDEN_TOL, loop_modes
    from medvs.controller.repetitive import Repetitive, RepetitiveParams

    dt, D = 0.002, 2
    if law == "gpc":
        c = gpc(dt, D, ROBOT, **{"period": 0.8333333, "observer": 0.95, "lambda": 1000.0, "n2": 30, "nu": 3})
    else:
        cls, P = (Repetitive, RepetitiveParams) if law == "repetitive" else (Predictive, PredictiveParams)
        kw = {"harmonics": 4} if law == "predictive" else {}
        c = cls(P(**{"lambda": 30.0}, period=0.8333333, **kw))
        c.reset(dt, D, 1, 1, ROBOT)
        c.settle()
    _, coupling = loop_modes(c.loop_controller(dt), plant_tf(dt, D, ROBOT))
    shown, hidden = coupling[coupling > HIDDEN_TOL], coupling[coupling <= HIDDEN_TOL]
    assert shown.min() > 100 * HIDDEN_TOL
    assert len(hidden) == 0 or hidden.max() < HIDDEN_TOL / 100
