"""The pictures of docs/scenarios/needle_steering_3dus.md: python docs/images/needle_steering_3dus/make_images.py

Runs the scenario in feedback and open loop (κ = 1.3 κ̂), then draws both tip paths over the B-mode
slice that a linear probe on the skin sees in the vertical plane through the entry point and the target.
"""
from pathlib import Path

import numpy as np

from medvs.geometry import inverse
from medvs.metrics.summary import summarize
from medvs.modality.us2d import Us2d, Us2dParams
from medvs.report.mpl import pyplot
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[2] / "scenarios" / "needle_steering_3dus.yaml"


def insertion(*overrides):
    sim = build(load_scenario(SCENARIO, overrides), SCENARIO.parent, str(SCENARIO))
    log = run(sim)
    return sim, summarize(log, sim)


def main():
    runs = {"feedback": insertion(), "open loop": insertion("controller.mode=open_loop")}
    sim = runs["feedback"][0]
    target = sim.phantom.points[0]
    # Probe on the skin above the entry point: x lateral towards the target, y depth (−z of the gel).
    d = np.r_[target[:2] / np.linalg.norm(target[:2]), 0.0]
    down = np.array([0.0, 0.0, -1.0])
    wTc = np.eye(4)
    wTc[:3, :3] = np.c_[d, down, np.cross(d, down)]
    wTc[:3, 3] = [0.0, 0.0, -0.0005]  # 0.5 mm into the gel: in contact
    probe = Us2d(Us2dParams(mode="image", depth=0.1, width=0.06, pixel_size=0.0003, f0_mhz=5.0,
                            elevation_fwhm=0.002), sim.phantom, np.random.default_rng(0))
    frame = probe.acquire(inverse(wTc), 0.0)
    img = frame.image("bmode")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 8))
    h, w = img.shape[:2]
    x0 = frame.to_metric(np.array([[0.0, 0.0], [w, h]])) * 1e3
    ax.imshow(img, cmap="gray", extent=(x0[0, 0], x0[1, 0], x0[1, 1] + 0.5, 0.5), vmin=0, vmax=255)
    for (name, (s, m)), color in zip(runs.items(), ("C2", "C1")):
        P = (inverse(wTc) @ np.c_[s.robot.path, np.ones(len(s.robot.path))].T)[:3].T * 1e3
        ax.plot(P[:, 0], P[:, 1] + 0.5, color=color, lw=1.6,
                label=f"{name}: targeting error {m['targeting_error_mm']:.2f} mm "
                      f"(max {np.abs(P[:, 2]).max():.1f} mm off the plane)")
        ax.plot(P[-1, 0], P[-1, 1] + 0.5, "o", color=color, ms=4)
    t = (inverse(wTc) @ np.r_[target, 1.0])[:3] * 1e3
    ax.add_patch(plt.Circle((t[0], t[1] + 0.5), 2.5, fill=False, color="C3", lw=1.2, ls="--",
                            label="5 mm target"))
    ax.set_xlabel("lateral (mm)")
    ax.set_ylabel("depth below the skin (mm)")
    ax.set_title("B-mode in the plane entry–target, 5 MHz linear probe;\nneedle tip paths projected on it")
    ax.legend(fontsize=7.5, loc="lower left")
    fig.tight_layout()
    fig.savefig(HERE / "bmode_paths.png", dpi=110)
    plt.close(fig)
    for name, (s, m) in runs.items():
        print(name, m["status_detail"], f"targeting error {m['targeting_error_mm']:.3f} mm", m["robot_info"])


if __name__ == "__main__":
    main()
