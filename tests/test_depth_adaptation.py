"""Depth-change adaptation of the flexible endoscope (Ott et al. 2011): relative depth from the
homography, Ĵ rescaled for it, and the repetitive memory corrected for it."""
import numpy as np
import pytest

from medvs.controller.base import TaskState
from medvs.controller.repetitive import Repetitive, RepetitiveParams
from medvs.errors import ConfigError
from medvs.scenario.load import load_scenario
from medvs.sim.acquire import acquire
from medvs.sim.build import build
from medvs.sim.jacobian import JacobianEstimator, point_jacobian_fd

SCENARIO = "scenarios/flexible_endoscope_depth_change.yaml"
PERIOD = 4.0


@pytest.fixture(scope="module")
def cycle():
    """One breathing cycle with the joints held: (true Z/Z*, measured ρ, true J, adapted Ĵ, fixed Ĵ) per frame."""
    sim = build(load_scenario(SCENARIO), ".")
    dev, feature = sim.reference, sim.stack.features[0]
    est = sim.jacobian
    fixed = JacobianEstimator(est.J, est.spec.model_copy(update={"depth": "fixed"}))
    cam = dev.frame_star.camera
    # The tracked tissue point: the template's reference pixel, back-projected onto the wall (z = 0)
    # in the view it was grabbed from, the first rendered one (the exploration's, at t = 0).
    cTo_star = sim.world.poses(sim.layout.reference, 0.0)[1]
    x_star = cam.normalize(feature._ref[None])[0]
    oTc = np.linalg.inv(cTo_star)
    ray = oTc[:3, :3] @ np.array([*x_star, 1.0])
    oP = oTc[:3, 3] - oTc[2, 3] / ray[2] * ray
    Z_star = (cTo_star[:3, :3] @ oP + cTo_star[:3, 3])[2]
    rows = []
    for k in range(int(PERIOD / sim.dt) + 1):
        t = k * sim.dt
        _, cTo = sim.world.poses(sim.layout.reference, t)
        s, data, _ = sim.stack.measure_available(acquire(dev, k, cTo, sim.world))
        L, W = sim.stack.interaction(data, None), sim.world.W_hat(sim.layout.reference)
        Z = (cTo[:3, :3] @ oP + cTo[:3, 3])[2]
        rows.append((Z / Z_star, feature.depth_ratio, point_jacobian_fd(sim, t, oP), est.current(L, W, feature.depth_ratio),
                     fixed.current(L, W, None)))
    return rows


def test_depth_ratio_from_the_homography_follows_the_true_depth(cycle):
    true, measured = (np.array([r[i] for r in cycle]) for i in (0, 1))
    assert true.max() / true.min() > 1.25  # the wall's depth does swing by tens of percent
    # relative_depth is exact for a plane (its doctest: 1e-12); what is left is ECC's registration:
    # 0.4 px at the edge of a patch 42 px from its centre is 1 %.
    np.testing.assert_allclose(measured, true, rtol=0.01)


def _rel(A, B):
    return np.linalg.norm(A - B) / np.linalg.norm(B)


def test_depth_update_keeps_J_within_2_percent_over_a_breathing_cycle(cycle):
    adapted = [_rel(r[3], r[2]) for r in cycle]
    fixed = [_rel(r[4], r[2]) for r in cycle]
    assert max(adapted) < 0.02
    # Without the update the estimate at 40 mm is off by the 1/Z change of its translational third.
    assert max(fixed) > 0.05


def test_repetitive_depth_correction_is_equivariant():
    """Image signals seen at a depth ρ are e₀/ρ: the corrected law's demand is then c₀/ρ exactly,
    c₀ being the plain law's demand on e₀ at constant depth (and the uncorrected law's is not)."""
    rng = np.random.default_rng(3)
    n, N, dt = 120, 20, 0.05
    e0 = np.sin(2 * np.pi * np.arange(n)[:, None] / N + [0.0, 1.0]) + 0.1 * rng.normal(size=(n, 2))
    rho = np.where(np.arange(n) < 50, 1.0, 1.6) * (1 + 0.2 * np.sin(np.arange(n) / 7.0))

    def demands(correction, e, depth):
        c = Repetitive(RepetitiveParams(period=N * dt, depth_correction=correction, lead=2, **{"lambda": 2.0}))
        c.reset(dt, 1, 2, 2)
        J = np.eye(2)
        return np.array([-c.step(TaskState(k * dt, dt, e[k], np.zeros((2, 6)), np.zeros((2, 6)), np.zeros((6, 2)),
                                           J=J, depth_ratio=depth[k])) for k in range(n)])

    c0 = demands(False, e0, np.ones(n))
    seen = e0 / rho[:, None]
    np.testing.assert_allclose(demands(True, seen, rho) * rho[:, None], c0, rtol=0, atol=1e-12)
    assert np.max(np.abs(demands(False, seen, rho) * rho[:, None] - c0)) > 0.1


@pytest.mark.parametrize("overrides", [["device.mode=ideal"], ["features.0.warp=translation"]])
def test_depth_update_without_a_depth_estimate_is_refused_at_build(overrides):
    with pytest.raises(ConfigError) as exc:
        build(load_scenario(SCENARIO, overrides), ".")
    assert exc.value.path == "jacobian.depth"


def test_depth_update_excludes_broyden():
    with pytest.raises(ConfigError) as exc:
        load_scenario(SCENARIO, ["jacobian.broyden=true"])
    assert "jacobian" in str(exc.value)


@pytest.mark.parametrize("where", ["controller", "controllers.repetitive"])
def test_depth_correction_without_a_depth_estimate_is_refused_at_build(where):
    """ρ = 1 pushed at every tick would make the correction a silent no-op: refused, as jacobian.depth is."""
    overrides = ["features.0.warp=translation", "jacobian.depth=fixed"]
    if where == "controllers.repetitive":
        overrides.append("controller.depth_correction=false")
    with pytest.raises(ConfigError) as exc:
        build(load_scenario(SCENARIO, overrides), ".")
    assert exc.value.path == f"{where}.depth_correction"


def test_depth_correction_on_points_is_refused_at_build():
    scn = load_scenario("scenarios/ibvs_4points.yaml", ["controller.type=repetitive", "controller.period=2",
                                                        "controller.depth_correction=true"])
    with pytest.raises(ConfigError) as exc:
        build(scn, ".")
    assert exc.value.path == "controller.depth_correction"
