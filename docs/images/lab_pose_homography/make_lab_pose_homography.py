"""The figure and tables of docs/labs/lab_pose_homography.md:
python docs/images/lab_pose_homography/make_lab_pose_homography.py

The endoscope of scenarios/pbvs.yaml sees planar_4dots (four dots, a 100 mm square) at a fixed pose;
each acquisition draws new pixel noise, and the pose is estimated from it by homography (normalised DLT,
medvs.geometry.homography) and by PnP (cv2.solvePnP, SQPnP then refined), the two `pose:` sources of
the pose features. Errors against the true pose: the translation's (mm) and the rotation's angle (°).
(a, b) against the pixel noise σ at 300 mm, face-on and tilted by 40°; (c, d) against the target's
apparent size, at σ = 0.5 px, the target moved away from 300 mm to 4.8 m along the optical axis.
"""
from pathlib import Path

import numpy as np

from medvs.figures.mpl import plain_log_ticks, pyplot, save_figure
from medvs.geometry import T_from_pose, rotation_from_rpy, thetau_from_rotation
from medvs.scenario.load import load_scenario
from medvs.sim.build import build

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[2] / "scenarios" / "pbvs.yaml"
N = 400                                  # noise draws per point of a curve
SIGMAS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
DEPTHS = (0.3, 0.45, 0.6, 0.9, 1.2, 1.8, 2.4, 3.6, 4.8)
METHODS = {"homography": "homography (DLT)", "pnp": "PnP (solvePnP)"}


def pose(depth, tilt_deg=0.0):
    """The phantom face-on (z_o towards the camera) at ``depth`` (m), tilted about its x axis."""
    return T_from_pose([0.0, 0.0, depth], thetau_from_rotation(rotation_from_rpy(np.radians([180 - tilt_deg, 0, 0]))))


def errors(camera, cTo, method, n=N):
    """(translation error (mm), rotation error (°)) of ``n`` noisy estimates, shape (n,) each."""
    dt, dr = [], []
    for _ in range(n):
        est = camera.acquire(cTo, 0.0).pose(method)
        dt.append(np.linalg.norm(est[:3, 3] - cTo[:3, 3]) * 1e3)
        c = (np.trace(cTo[:3, :3].T @ est[:3, :3]) - 1) / 2
        dr.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return np.array(dt), np.array(dr)


def camera(sigma):
    """The scenario's endoscope with pixel noise ``sigma`` (px), its noise stream seeded the same each time."""
    sim = build(load_scenario(SCENARIO, [f"device.pixel_noise={sigma}", "seed=7"]), SCENARIO.parent, str(SCENARIO))
    return sim.device


def sweep(xs, make):
    """{method: (median and 90th percentile of both errors, shape (len(xs), 2, 2))} over ``xs``."""
    out = {m: [] for m in METHODS}
    for x in xs:
        cam, cTo = make(x)
        for m in METHODS:
            dt, dr = errors(cam, cTo, m)
            out[m].append([[np.median(dt), np.percentile(dt, 90)], [np.median(dr), np.percentile(dr, 90)]])
    return {m: np.array(v) for m, v in out.items()}


def table(title, xs, xname, res):
    print(f"\n{title}\n\n| {xname} | " + " | ".join(f"{lab} t (mm) | {lab} R (°)" for lab in METHODS) + " |")
    print("|---" * (1 + 2 * len(METHODS)) + "|")
    for i, x in enumerate(xs):
        cells = [f"{res[m][i, 0, 0]:.3g} | {res[m][i, 1, 0]:.3g}" for m in METHODS]
        print(f"| {x:g} | " + " | ".join(cells) + " |")


def main():
    # A camera built afresh for every point of a curve: the same draws wherever σ and the pose are the same.
    noise = {tilt: sweep(SIGMAS, lambda s, tilt=tilt: (camera(s), pose(0.3, tilt))) for tilt in (0.0, 40.0)}
    size_px = [camera(0.0).camera.fx * 0.1 / d for d in DEPTHS]   # the square's side in the image
    far = sweep(DEPTHS, lambda d: (camera(0.5), pose(d, 40.0)))
    for tilt, res in noise.items():
        table(f"Median errors at 300 mm, tilt {tilt:g}°, against σ (px), {N} draws", SIGMAS, "σ (px)", res)
    table(f"Median errors at σ = 0.5 px, tilt 40°, against the depth (m), {N} draws", DEPTHS, "depth (m)", far)
    print("\napparent side (px): " + ", ".join(f"{p:.3g}" for p in size_px))

    from matplotlib.ticker import NullLocator

    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    styles = {"homography": ("C3", "o"), "pnp": ("C0", "s")}
    for col, (tilt, res) in enumerate(noise.items()):
        for row, unit in enumerate(("translation error (mm)", "rotation error (°)")):
            ax = axes[row, 0]
            for m, label in METHODS.items():
                c, mk = styles[m]
                ls = "-" if tilt == 40.0 else ":"
                ax.plot(SIGMAS, res[m][:, row, 0], ls, color=c, marker=mk, ms=4,
                        label=f"{label}, tilt {tilt:g}°")
            ax.set_xlabel("pixel noise σ (px)  [300 mm, the square 100 px wide]")
            ax.set_ylabel(f"median {unit}")
    for row, unit in enumerate(("translation error (mm)", "rotation error (°)")):
        ax = axes[row, 1]
        for m, label in METHODS.items():
            c, mk = styles[m]
            ax.loglog(size_px, far[m][:, row, 0], "-", color=c, marker=mk, ms=4, label=f"{label}: median")
            ax.loglog(size_px, far[m][:, row, 1], "--", color=c, lw=0.9, label=f"{label}: 90th percentile")
        ax.invert_xaxis()
        ax.set_xticks([100, 50, 25, 12.5, 6.25], ["100", "50", "25", "12.5", "6.25"])
        ax.xaxis.set_minor_locator(NullLocator())
        plain_log_ticks(ax.yaxis)
        ax.set_xlabel("side of the square in the image (px)  [σ = 0.5 px, tilt 40°]")
        ax.set_ylabel(unit)
    for ax, t in zip(axes.flat, ("(a) translation against noise", "(c) translation, the target moved 0.3 → 4.8 m",
                                 "(b) rotation against noise", "(d) rotation, the target moved 0.3 → 4.8 m")):
        ax.set_title(t, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(f"Pose of planar_4dots (4 dots) from noisy pixels: homography vs PnP ({N} draws a point)")
    save_figure(fig, HERE / "errors.png")


if __name__ == "__main__":
    main()
