"""The pictures of docs/scenarios/needle_duty_cycle_curvature.md:
python docs/images/needle_duty_cycle_curvature/make_images.py

One run of the scenario per duty cycle (--set controller.duty_cycle=DC), a circle fitted to each tip
path, the fitted curvature against DC beside the law κ (1 − DC), and the paths themselves.
"""
from pathlib import Path

import numpy as np

from medvs.figures.mpl import pyplot
from medvs.robot.needle import fit_circle
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[2] / "scenarios" / "needle_duty_cycle_curvature.yaml"
DCS = (0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9, 1.0)


def sagitta_curvature(P):
    """2h / (c²/4 + h²): the circle through both ends of the path and its farthest point from the chord c."""
    a, b = P[0], P[-1]
    d = (b - a) / np.linalg.norm(b - a)
    r = (P - a) - np.outer((P - a) @ d, d)
    h, c = np.linalg.norm(r, axis=1).max(), np.linalg.norm(b - a)
    return 2 * h / (c * c / 4 + h * h)


def main():
    paths, fitted, sagitta = {}, {}, {}
    for dc in DCS:
        sim = build(load_scenario(SCENARIO, [f"controller.duty_cycle={dc}"]), SCENARIO.parent, str(SCENARIO))
        log = run(sim)
        paths[dc] = sim.robot.path
        # A straight path (DC = 1) has no circle to fit: only the sagitta estimate is drawn there.
        fitted[dc] = 1.0 / fit_circle(paths[dc])[1] if dc < 1 else None
        sagitta[dc] = sagitta_curvature(paths[dc])
        kappa = sim.robot.kappa
        law = kappa * (1 - dc)
        rel = f"{fitted[dc] / law - 1:+.2e}" if law > 0 else "—"
        fit = f"{fitted[dc]:8.5f}" if fitted[dc] is not None else "       —"
        print(f"DC {dc:4.2f}  fitted κ {fit} /m  sagitta κ {sagitta[dc]:8.5f} /m  law {law:6.3f} /m  "
              f"relative {rel}  {log.status}")
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.6))
    grid = np.linspace(0, 1, 50)
    a1.plot(grid, kappa * (1 - grid), "k-", lw=1, label="law κ (1 − DC), κ = 10 /m")
    a1.plot([k for k, v in fitted.items() if v is not None], [v for v in fitted.values() if v is not None], "o",
            color="C3", ms=7, label="least-squares circle fitted to the simulated path")
    a1.plot(list(sagitta), list(sagitta.values()), "x", color="C0", ms=7,
            label="circle through the path's ends and its sagitta")
    a1.set_xlabel("duty cycle DC")
    a1.set_ylabel("path curvature (1/m)")
    a1.set_title("curvature against duty cycle (60 mm insertions)")
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    cmap = plt.get_cmap("viridis")
    for i, (dc, P) in enumerate(paths.items()):
        # The bevel never turns: each path lies in the plane y–z of the entry frame (deflection towards +y).
        a2.plot(P[:, 1] * 1e3, P[:, 2] * 1e3, color=cmap(i / (len(paths) - 1)), lw=1.4, label=f"DC = {dc:g}")
    a2.set_xlabel("world y (mm)")
    a2.set_ylabel("world z (mm)")
    a2.set_aspect("equal", adjustable="datalim")
    a2.set_title("tip paths (entry at the origin, pointing down)")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(HERE / "curvature_vs_dc.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
