"""Figure of docs/scenarios/flexible_endoscope_depth_change.md: the homography's relative depth and the
adapted Ĵ against the truth, the bending tip held still while the wall breathes and the user withdraws.

Run from the repository root: ``python docs/images/flexible_endoscope_depth_change/make_depth.py``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from medvs.scenario.load import load_scenario
from medvs.sim.acquire import acquire
from medvs.sim.build import build
from medvs.sim.jacobian import JacobianEstimator, point_jacobian_fd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
DURATION = 16.0  # three breathing periods and the withdrawal at 10–14 s


def track(duration=DURATION):
    """Per frame: t, true Z/Z*, homography Z/Z*, ‖Ĵ − J‖/‖J‖ adapted and fixed (Frobenius)."""
    sim = build(load_scenario(ROOT / "scenarios" / "flexible_endoscope_depth_change.yaml"), ROOT / "scenarios")
    name, feature, est = sim.layout.reference, sim.stack.features[0], sim.jacobian
    fixed = JacobianEstimator(est.J, est.spec.model_copy(update={"depth": "fixed"}))
    # The lesion's reference point on the wall (z = 0), seen from the template's grab view (t = 0).
    oTc = np.linalg.inv(sim.world.poses(name, 0.0)[1])
    ray = oTc[:3, :3] @ (*sim.reference.frame_star.camera.normalize(feature._ref[None])[0], 1.0)
    oP = oTc[:3, 3] - oTc[2, 3] / ray[2] * ray
    depth0 = np.linalg.inv(oTc)[2] @ (*oP, 1.0)
    out = []
    for k in range(int(duration / sim.dt) + 1):
        t = k * sim.dt
        cTo = sim.world.poses(name, t)[1]
        _, data, _ = sim.stack.measure_available(acquire(sim.reference, k, cTo, sim.world))
        L, W, rho = sim.stack.interaction(data, None), sim.world.W_hat(name), feature.depth_ratio
        J = point_jacobian_fd(sim, t, oP)
        err = [np.linalg.norm(e.current(L, W, rho) - J) / np.linalg.norm(J) for e in (est, fixed)]
        out.append((t, (cTo[2] @ (*oP, 1.0)) / depth0, rho, *err))
    return np.array(out)


def main():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = track()
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True)
    a.plot(d[:, 0], d[:, 1], color="k", lw=2.5, alpha=0.35, label="true Z/Z* (simulator)")
    a.plot(d[:, 0], d[:, 2], color="tab:blue", lw=1, label="from the homography (ECC)")
    a.axvspan(10, 14, color="0.9", zorder=0, label="user withdraws 10 mm")
    a.set_ylabel("relative depth Z/Z*")
    a.set_title("Lesion depth from its homography, tip held still\n(Z* = 28 mm: the template's view, full inhale)")
    a.legend(loc="upper left", fontsize=8)
    b.plot(d[:, 0], 100 * d[:, 4], color="tab:red", label=f"Ĵ fixed (max {100 * d[:, 4].max():.1f} %)")
    b.plot(d[:, 0], 100 * d[:, 3], color="tab:green", label=f"Ĵ adapted (max {100 * d[:, 3].max():.2f} %)")
    b.axvspan(10, 14, color="0.9", zorder=0)
    b.set_ylabel("‖Ĵ − J‖ / ‖J‖ (%)")
    b.set_xlabel("time (s)")
    b.set_title("Error of Ĵ against J by finite differences of the kinematics and projection", fontsize=10)
    b.legend(loc="upper left", fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "depth_jacobian.png", dpi=110)
    print(f"max |ρ̂/ρ − 1| = {np.max(np.abs(d[:, 2] / d[:, 1] - 1)):.4f}, Z/Z* {d[:, 1].min():.3f}–{d[:, 1].max():.3f}; "
          f"Ĵ error: adapted max {d[:, 3].max():.4f}, fixed max {d[:, 4].max():.4f}")


if __name__ == "__main__":
    main()
