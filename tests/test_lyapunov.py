"""The sufficient condition L̂⁺L > 0 (course 002 §2.4, Chaumette & Hutchinson 2006) against closed forms."""
from pathlib import Path

import numpy as np
import pytest

from medvs.analysis.lyapunov import lyapunov_margin, lyapunov_matrix, run_condition
from medvs.feature.camera.point import point_interaction
from medvs.scenario.load import load_scenario, validate_scenario
from medvs.sim.build import build
from scenarios_util import BASE, merge

ROOT = Path(__file__).resolve().parents[1]
A, Z = 50 / 300, 0.3   # planar_4dots: a 100 mm square, here seen face-on at 300 mm (half side A, normalised)


def square(theta):
    """The four dots' normalised coordinates, the image turned by θ about the optical axis."""
    p = np.array([[-A, -A], [A, -A], [A, A], [-A, A]])
    c, s = np.cos(theta), np.sin(theta)
    return p @ np.array([[c, -s], [s, c]]).T


def closed_form(theta):
    """λ_min(sym(L*⁺ L)) for the square turned by θ, L* = L(s*, Z), every depth Z.

    With p = x + iy, V = vx + i vy, w = ωx + i ωy, a point's motion is
    ṗ = −V/Z + p vz/Z + i w − p Im(p̄ w) − i p ωz; on the square |p|² = 2A², so
    p Im(p̄ w) = −iA² w + (i/2) p² w̄ and ṗ = [−V/Z + i(1+A²)w] + p [vz/Z − i ωz] − (i/2) p² w̄.
    The current points are q = e^{iθ} p: q̇ has the same constant term, e^{iθ} on the p term and
    e^{2iθ} on the p² one. 1, p, p² are orthogonal over the four dots, so L*⁺L matches the three terms:
    w' = e^{−2iθ} w, (vz'/Z − i ωz') = e^{iθ}(vz/Z − i ωz), V' = V + iZ(1+A²)(e^{−2iθ} − 1) w.
    Its symmetric part splits into
    - (vz, ωz): [[cos θ, ½(Z − 1/Z) sin θ], [·, cos θ]], eigenvalues cos θ ± ½|Z − 1/Z||sin θ|;
    - (V, w): [[I, C/2], [Cᵀ/2, cos 2θ I]] with CᵀC = |c|² I, |c| = 2Z(1+A²)|sin θ|: double eigenvalues
      ½[(1 + cos 2θ) ± √((1 − cos 2θ)² + |c|²)].
    """
    c, s, c2 = np.cos(theta), np.sin(theta), np.cos(2 * theta)
    zw = c - 0.5 * abs(Z - 1 / Z) * abs(s)
    vw = 0.5 * ((1 + c2) - np.sqrt((1 - c2) ** 2 + (2 * Z * (1 + A * A) * s) ** 2))
    return min(zw, vw)


def L_of(theta):
    p = square(theta)
    return point_interaction(p[:, 0], p[:, 1], np.full(4, Z))


@pytest.mark.parametrize("deg", [0, 10, 30, 33, 34, 60, 80, 90, 120, 150, 180])
def test_pure_rotation_about_z_with_the_desired_L_matches_the_closed_form(deg):
    theta = np.radians(deg)
    assert lyapunov_margin(L_of(0.0), L_of(theta)) == pytest.approx(closed_form(theta), abs=1e-9)


def test_the_180_degree_case_by_hand():
    # θ = π: e^{iθ} = −1, e^{−2iθ} = 1, so L*⁺L = diag(1, 1, −1, 1, 1, −1): vz and ωz are reversed.
    M = lyapunov_matrix(L_of(0.0), L_of(np.pi))
    assert np.allclose(M, np.diag([1.0, 1, -1, 1, 1, -1]), atol=1e-12)
    assert lyapunov_margin(L_of(0.0), L_of(np.pi)) == pytest.approx(-1.0, abs=1e-12)
    # The mean L̂ = ½(L + L*) loses the vz and ωz columns there: singular, λ_min = 0.
    assert lyapunov_margin(0.5 * (L_of(0.0) + L_of(np.pi)), L_of(np.pi)) == pytest.approx(0.0, abs=1e-12)


def test_the_condition_is_lost_beyond_the_angle_the_closed_form_gives():
    # cos θ − ½|Z − 1/Z| sin θ = 0 at tan θ = 2 / |Z − 1/Z|: 33.4° here, the square's loss angle.
    lost = np.degrees(np.arctan(2 / abs(Z - 1 / Z)))
    assert 33.0 < lost < 34.0
    assert lyapunov_margin(L_of(0.0), L_of(np.radians(lost - 0.5))) > 0
    assert lyapunov_margin(L_of(0.0), L_of(np.radians(lost + 0.5))) < 0


def test_fewer_than_6_rows_take_L_Lhat_pinv():
    L = L_of(0.3)[:2]               # one point: k = 2, L̂⁺L has a 4-D null space
    assert lyapunov_margin(2 * L, L) == pytest.approx(0.5, abs=1e-12)        # L (2L)⁺ = I / 2
    assert lyapunov_margin(-L, L) == pytest.approx(-1.0, abs=1e-12)


def test_along_a_run_the_current_L_gives_1_and_the_start_matches_the_closed_form():
    # rotation_optical_axis: 80° about the optical axis at 300 mm, IBVS with L̂ = L(s, Z).
    sim = build(load_scenario(ROOT / "scenarios" / "rotation_optical_axis.yaml"))
    cond = run_condition(sim)
    assert cond["status"] == "converged" and cond["used"] == "current" and cond["k"] == 8
    # L by central differences of the simulator's features equals the point formula: L̂⁺L = I.
    assert np.abs(cond["current"] - 1.0).max() < 1e-6
    assert cond["desired"][0] == pytest.approx(closed_form(np.radians(80)), abs=1e-6)
    # Lost at the start with L*, regained once the remaining rotation is below 33.4°, then 1 at the goal.
    assert cond["desired"][0] < -1.0 and cond["desired"][-1] == pytest.approx(1.0, abs=1e-4)
    regained = cond["t"][np.argmax(cond["desired"] > 0)]
    assert 0.2 < regained < 3.0


def test_a_wrong_depth_in_L_hat_shows():
    # depth: desired at a start 1.5 times deeper, face-on: every translation column of L carries 1/Z, so
    # L̂ = L diag(1.5, 1.5, 1.5, 1, 1, 1) and L̂⁺L = diag(2/3, 2/3, 2/3, 1, 1, 1).
    scn = validate_scenario(merge(BASE, {"features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"],
                                                       "depth": "desired"}],
                                         "start": {"cMo": {"t_mm": [0, 0, 450], "rpy_deg": [180, 0, 0]}},
                                         "run": {"duration": 0.1}}), "<test>")
    cond = run_condition(build(scn))
    assert cond["current"][0] == pytest.approx(2 / 3, abs=1e-6)


def test_analyze_prints_the_condition_and_plots_it(tmp_path, capsys, monkeypatch):
    from medvs.cli import main

    monkeypatch.chdir(ROOT)
    code = main(["analyze", str(ROOT / "scenarios" / "rotation_optical_axis.yaml"),
                 "--set", "start.cMo.rpy_deg=[180, 0, 180]", "--set", "controller.interaction=desired",
                 "--out", str(tmp_path / "an")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "sufficient condition L̂⁺L (6 × 6) > 0" in out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("L(s*)"))
    assert "-1.000" in line and "lost" in line and "the run's law" in line
    assert (tmp_path / "an" / "lyapunov.png").stat().st_size > 10_000


def test_a_task_blind_to_a_twist_is_judged_on_the_range_of_L():
    L = L_of(0.3)
    L[:, 5] = 0.0            # no feature sees ωz: rank 5, L̂⁺L would have a null direction whatever L̂
    assert lyapunov_matrix(L, L).shape == (5, 5)
    assert lyapunov_margin(L, L) == pytest.approx(1.0, abs=1e-12)
    assert lyapunov_margin(2 * L, L) == pytest.approx(0.5, abs=1e-12)
    assert lyapunov_margin(-L, L) == pytest.approx(-1.0, abs=1e-12)


def test_features_without_a_derivative_at_the_step_are_refused():
    from medvs.analysis.lyapunov import NotDifferentiable, _check_differentiable

    L = L_of(0.3)
    _check_differentiable(L, L * (1 + 1e-6))            # smooth: h and 10 h agree
    with pytest.raises(NotDifferentiable, match="do not change smoothly"):
        _check_differentiable(L, 1.5 * L)               # pixel steps: they do not


def test_a_focal_error_shows_in_the_condition_as_the_closed_form_gives():
    """f̂ = (1 + ε) f: the loop reads x_b = c x, c = 1/(1 + ε), from the true x. At the goal of a
    Euclidean reference (s* = x* with the true camera) the true L of the measured features is
    c L(x*, Z*), so with L̂ = L* = L(x*, Z*): L̂⁺L = c I, λ_min = c exactly; with L̂ = L(s) = L(c x*, Z*)
    it is λ_min(sym(L(c x*, Z*)⁺ c L(x*, Z*))). Before the fix L was taken with the true camera (1.000)."""
    from medvs.analysis.lyapunov import measured_view, numeric_interaction, summary

    eps = 0.10
    scn = load_scenario(ROOT / "scenarios" / "ibvs_calibration_error.yaml",
                        ["desired.source=pose", f"device.calibration_error.focal_scale={eps}", "run.duration=0.1"])
    sim = build(scn)
    c, cdTo = 1 / (1 + eps), scn.desired.cMo.T()
    at = measured_view(sim.reference, 0)
    L = numeric_interaction(sim.stack, at, cdTo)
    x, y = sim.s_star[0::2], sim.s_star[1::2]
    Z_star = (cdTo[:3, :3] @ sim.phantom.points.T + cdTo[:3, 3:])[2]
    # central differences: truncation ~h² = 1e-12, rounding ~1e-16/h = 1e-10, relative to |L| ~ 3
    assert np.abs(L - c * point_interaction(x, y, Z_star)).max() < 1e-7
    assert lyapunov_margin(sim.L_star, L) == pytest.approx(c, abs=1e-7)
    L_hat = sim.stack.interaction(sim.stack.measure(at(cdTo))[1])
    assert np.abs(L_hat - point_interaction(c * x, c * y, Z_star)).max() < 1e-12
    M = np.linalg.pinv(point_interaction(c * x, c * y, Z_star)) @ (c * point_interaction(x, y, Z_star))
    assert lyapunov_margin(L_hat, L) == pytest.approx(np.linalg.eigvalsh(0.5 * (M + M.T))[0], abs=1e-7)
    assert abs(lyapunov_margin(L_hat, L) - 1) > 0.05
    note = summary(run_condition(sim)).splitlines()[-1]
    assert "believed camera" in note and "hand-eye error is not" in note
