"""The pictures of docs/scenarios/needle_steering_3dus.md: python docs/images/needle_steering_3dus/make_images.py

Runs the scenario in feedback and open loop (κ = 1.3 κ̂, the tip measured in the 3D volume), then draws
both tip paths over the B-mode slice that a linear probe on the skin sees in the vertical plane through
the entry point and the target; the 3D probe's slices through the measured tip at three times
(us3d_views.png); and the tip and target measured in the volumes against the truth (us3d_tip_error.png).
"""
from pathlib import Path

import numpy as np

from medvs.api import metrics_inputs
from medvs.geometry import inverse
from medvs.metrics.summary import summarize
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.figures.mpl import pyplot
from medvs.scenario.load import load_scenario
from medvs.sim.acquire import acquire
from medvs.sim.build import build
from medvs.sim.loop import run

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[2] / "scenarios" / "needle_steering_3dus.yaml"


def insertion(*overrides):
    sim = build(load_scenario(SCENARIO, overrides), SCENARIO.parent, str(SCENARIO))
    log = run(sim)
    return sim, summarize(log, **metrics_inputs(sim))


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
    volume_figures(sim, plt)


def volume_figures(sim, plt):
    """The 3D probe's views through the measured tip, and the measurement errors, of the feedback run."""
    d = sim.devices["probe"]
    probe, feature = d.modality, d.stack.features[0]
    # Each volume of the run again, with the instruments the probe saw then (the one acquisition path).
    frames = {d.clock.time(k): acquire(d, k, sim.world.poses("probe", d.clock.time(k))[1]) for k in d.seen.ticks}
    times = list(frames)
    fig, axes = plt.subplots(3, 1, figsize=(9.0, 10.5))   # each view shown at least pixel for pixel
    for ax, t in zip(axes, (times[0], times[len(times) // 2], times[-1])):
        ax.imshow(probe.view(frames[t], [feature], None), interpolation="nearest")
        ax.set_title(f"t = {t:.2f} s: slices x-y | z-y | x-z through the measured tip (green: tip, axis, "
                     "target centroid)", fontsize=8.5)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(HERE / "us3d_views.png", dpi=110)
    plt.close(fig)
    rows = []
    for t in times:
        f = frames[t]
        tip = f.instruments[0].tip
        p, axis, _ = feature.needle(f)
        s, _ = feature.measure(f)
        true = (inverse(tip) @ f.cTo @ np.r_[sim.phantom.points[0], 1.0])[:3]   # in the true tip frame
        rows.append([t, np.linalg.norm(p - tip[:3, 3]) * 1e3, np.degrees(np.arccos(min(1.0, axis @ tip[:3, 2]))),
                     np.hypot(*s[:2]) * 1e3, np.hypot(*true[:2]) * 1e3])
        f.cache.clear()                                      # one volume in memory at a time
    R = np.array(rows)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.2), sharex=True)
    a1.plot(R[:, 0], R[:, 1], ".-", ms=3, lw=0.8, label="tip position error (mm)")
    a1.axhline(1.0, color="k", lw=0.8, ls=":", label="one voxel (1 mm)")
    a1.set_ylabel("mm")
    a1b = a1.twinx()
    a1b.plot(R[:, 0], R[:, 2], ".", color="C1", ms=3, label="axis error (deg)")
    a1b.set_ylabel("deg")
    a1.legend(handles=a1.get_lines() + a1b.get_lines(), fontsize=8, loc="upper right")
    a1.set_title("the needle measured in each volume (4 Hz) against the robot's tip", fontsize=9)
    a1.grid(alpha=0.3)
    a2.plot(R[:, 0], R[:, 3], ".-", ms=3, lw=0.8, label="measured in the volume")
    a2.plot(R[:, 0], R[:, 4], lw=1.2, label="truth")
    a2.set_ylabel("target to the tip axis (mm)")
    a2.set_xlabel("t (s)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "us3d_tip_error.png", dpi=110)
    plt.close(fig)
    print(f"tip error: median {np.median(R[:, 1]):.2f} mm, max {R[:, 1].max():.2f} mm; axis error: median "
          f"{np.median(R[:, 2]):.2f}°, max {R[:, 2].max():.2f}°; {len(R)} volumes")


if __name__ == "__main__":
    main()
