"""Every picture under docs/images/, made again from the current code.

Run from the repository root (about ten minutes on two cores)::

    python docs/images/make_images.py               # all of them
    python docs/images/make_images.py us2d pbvs     # the folders named only

``IMAGES`` records where each picture comes from: the commands, typed as a user would (``medvs``
with the scenario and its ``--set`` overrides, or a script of the picture's own folder), and the
file of their output that becomes the picture. The commands of one picture run in an empty folder
holding links to scenarios/, phantoms/, docs/ and studies/, and the page's ``first.yaml``
(docs/first-scenario.md); ``--out out`` is added to each medvs command. Commands shared by several
pictures run once. ``tests/test_docs_images.py`` holds this list and the pages' references equal.
"""
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
MEDVS = str(Path(sys.executable).with_name("medvs"))

# The abdomen's transverse slice y = 0, 2 mm into the skin, as docs/ultrasound.md describes it.
ABDOMEN = ("medvs snapshot scenarios/us_lesion_positioning.yaml --set phantom=abdomen "
           "--set 'features=[{type: us_moments, marker: lesion}]' "
           "--set 'start.cMo={t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}' --set device.f0_mhz=3.5")
# phantoms/us3d_needle.yaml under the probe its description names, seen at 5 MHz as docs/us3d.md says.
NEEDLE_5MHZ = ("medvs snapshot scenarios/us3d_target_positioning.yaml --set phantom=us3d_needle "
               "--set 'features=[{type: us3d_needle, marker: needle, source: image}]' "
               "--set 'start.cMo={t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}' --set device.f0_mhz=5 "
               "--set device.f_number=2 --set device.elevation_fwhm_mm=1")
NEEDLE_US = "medvs run scenarios/needle_steering_3dus.yaml --set phantom=needle_gel_vessel " \
            "--set 'features=[{type: needle_target, device: tip, marker: target}]'"
LAB2_Q = ("medvs analyze scenarios/endoscope_breathing.yaml --controllers p,repetitive,rep_fir0 "
          "--set 'controllers.rep_q90={type: repetitive, lambda: 4, period: 4, q: 0.9}' "
          "--set 'controllers.rep_q99={type: repetitive, lambda: 4, period: 4, q: 0.99}' "
          "--set 'controllers.rep_fir0={type: repetitive, lambda: 4, period: 4, q_lowpass: 0}'")
ARM_JL = ("medvs run scenarios/arm_endoscope_ibvs_joint_limits.yaml --out results/arm_avoid",
          "medvs run scenarios/arm_endoscope_ibvs_joint_limits.yaml --set controller.secondary=null "
          "--out results/arm_plain",
          "python docs/images/arm_endoscope_ibvs_joint_limits/make_figures.py")
USIG = ("medvs run scenarios/us_instrument_guidance.yaml --out results/us_instrument_guidance",
        "medvs snapshot scenarios/us_instrument_guidance.yaml --out results/usig_start",
        "medvs snapshot scenarios/us_instrument_guidance.yaml --at desired --out results/usig_desired",
        "python docs/images/us_instrument_guidance/make_figures.py")
REPORT = ("medvs run scenarios/quickstart.yaml --video --report --out results/quickstart",
          "medvs compare scenarios/constant_velocity.yaml --controllers p,pi --report "
          "--out results/constant_velocity_compare",
          "python docs/images/report/make_figures.py")



def _run(name, *sets):
    """The command ``medvs run scenarios/NAME.yaml --set SET ...``."""
    return ("medvs run " + " ".join([f"scenarios/{name}.yaml"] + [f"--set {shlex.quote(s)}" for s in sets]),)


def _plots(name, *plots):
    """The pictures ``NAME/PLOT`` copied from the plots/ of a plain run of the shipped scenario NAME."""
    return {f"{name}/{p}": (_run(name), f"out/plots/{p}") for p in plots}


def _script(folder, *pictures):
    """The pictures that ``python docs/images/FOLDER/SCRIPT`` draws in its own folder."""
    script = next((HERE / folder).glob("make_*.py")).name
    return {f"{folder}/{p}": ((f"python docs/images/{folder}/{script}",), None) for p in pictures}


IMAGES = {
    **_plots("quickstart", "error_norm.png", "image_trajectories.png"),
    **_plots("ibvs_4points", "error_norm.png", "image_trajectories.png"),
    **_plots("ibvs_calibration_error", "error_norm.png", "image_trajectories.png"),
    **_plots("pbvs", "error_norm.png", "image_trajectories.png"),
    **_plots("pbvs_calibration_error", "error_norm.png", "image_trajectories.png"),
    **_plots("look_then_move", "error_norm.png", "image_trajectories.png"),
    **_plots("servo_2_5d", "error_norm.png", "image_trajectories.png"),
    **_plots("eye_to_hand_instrument", "trajectory_3d.png", "image_trajectories.png"),
    **_plots("laparoscope_rcm", "image_trajectories.png"),
    **_plots("laparoscope_rcm_instrument", "image_trajectories.png"),
    "laparoscope_rcm/shaft.png": (("python docs/images/laparoscope_rcm/make_figures.py",), None),
    "laparoscope_rcm_instrument/shaft.png": (("python docs/images/laparoscope_rcm/make_figures.py",), None),
    **_plots("slice_rods_ibvs", "error_norm.png", "slice.png"),
    **_plots("slice_rods_look_then_move", "error_norm.png", "slice.png"),
    **_plots("us3d_target_positioning", "error_norm.png", "bmode.png"),
    **_plots("us_intensity_positioning", "error_norm.png", "bmode.png"),
    "us_lesion_positioning/error.png": (_run("us_lesion_positioning"), "out/plots/error_norm.png"),
    "us_lesion_positioning/bmode.png": (_run("us_lesion_positioning"), "out/plots/bmode.png"),
    "rotation_optical_axis/trajectory_3d_current.png": (_run("rotation_optical_axis"), "out/plots/trajectory_3d.png"),
    "rotation_optical_axis/trajectory_3d_desired.png": (_run("rotation_optical_axis", "controller.interaction=desired"),
                                                        "out/plots/trajectory_3d.png"),
    "rotation_optical_axis/image_trajectories_mean.png": (_run("rotation_optical_axis", "controller.interaction=mean"),
                                                          "out/plots/image_trajectories.png"),
    "stereo_ibvs/stereo_left.png": (_run("stereo_ibvs"), "out/plots/image_trajectories_left.png"),
    "stereo_ibvs/stereo_right.png": (_run("stereo_ibvs"), "out/plots/image_trajectories_right.png"),
    "stereo_ibvs/left_alone.png": (_run("stereo_ibvs", "features=[{type: point, device: left, markers: [P1, P2, P3, P4]}]"),
                                   "out/plots/image_trajectories_left.png"),
    "us_force_pressing/force_soft.png": (_run("us_force_pressing"), "out/plots/force.png"),
    "us_force_pressing/force_stiff.png": (_run("us_force_pressing", "phantom=force_pad_stiff"), "out/plots/force.png"),
    "needle_duty_cycle_curvature/needle_dc_0.5.png": (_run("needle_duty_cycle_curvature", "controller.duty_cycle=0.5"),
                                                      "out/plots/needle.png"),
    "needle_obstacle/needle.png": ((NEEDLE_US,), "out/plots/needle_tip.png"),
    "first_scenario/bmode.png": (("medvs run first.yaml",), "out/plots/bmode.png"),
    "first_scenario/error_norm.png": (("medvs run first.yaml",), "out/plots/error_norm.png"),
    "slice_rods_ibvs/snapshot_start.png": (("medvs snapshot scenarios/slice_rods_ibvs.yaml",), "out/view.png"),
    "slice_rods_look_then_move/view_start.png": (("medvs snapshot scenarios/slice_rods_look_then_move.yaml",),
                                                 "out/view.png"),
    "us3d_target_positioning/snapshot_start.png": (("medvs snapshot scenarios/us3d_target_positioning.yaml",),
                                                   "out/view.png"),
    "us3d_target_positioning/needle_5mhz.png": ((NEEDLE_5MHZ,), "out/view.png"),
    "us_hifu_motion_compensation/bmode_reference.png": (
        ("medvs snapshot scenarios/us_hifu_motion_compensation.yaml",), "out/view.png"),
    "eye_to_hand_instrument/start_view_image_mode.png": (
        ("medvs snapshot scenarios/eye_to_hand_instrument.yaml --set devices.lap.mode=image",), "out/view.png"),
    "us2d/abdomen_linear.png": ((ABDOMEN,), "out/view.png"),
    "us2d/abdomen_convex.png": ((ABDOMEN + " --set device.geometry=convex --set device.radius_mm=50 "
                                 "--set device.fov_deg=60 --set device.depth_mm=70",), "out/view.png"),
    "beating_heart/comparison.png": (
        ("medvs compare scenarios/beating_heart.yaml --controllers p,repetitive,predictive,pi,smith,gpc",),
                                     "out/comparison.png"),
    "beating_heart/sensitivity.png": (("medvs analyze scenarios/beating_heart.yaml",), "out/sensitivity.png"),
    "endoscope_breathing/comparison.png": (
        ("medvs compare scenarios/endoscope_breathing.yaml --controllers p,pi,repetitive,predictive",),
        "out/comparison.png"),
    "endoscope_breathing/sensitivity.png": (("medvs analyze scenarios/endoscope_breathing.yaml",), "out/sensitivity.png"),
    "endoscope_breathing/sensitivity_q_filter.png": ((LAB2_Q,), "out/sensitivity.png"),
    "constant_velocity/comparison.png": (("medvs compare scenarios/constant_velocity.yaml --controllers p,pi",),
                                         "out/comparison.png"),
    "flexible_endoscope/comparison.png": (
        ("medvs compare scenarios/flexible_endoscope.yaml --controllers p,pi,repetitive",), "out/comparison.png"),
    "us_hifu_motion_compensation/comparison.png": (
        ("medvs compare scenarios/us_hifu_motion_compensation.yaml --controllers p,repetitive",), "out/comparison.png"),
    **_script("needle_duty_cycle_curvature", "curvature_vs_dc.png"),
    **_script("needle_steering_3dus", "bmode_paths.png", "us3d_views.png", "us3d_tip_error.png"),
    **_script("us_force_scanning", "bmode_confidence.png", "tasks.png", "force_soft_stiff.png"),
    **{f"us_instrument_guidance/{p}": (USIG, None) for p in ("bmode_points.png", "errors.png")},
    **_script("laser", "traj_good.png", "traj_badcalib.png", "traj_180.png", "depth.png"),
    "arm_endoscope_ibvs_joint_limits/joint_limit.png": (ARM_JL, None),
    **_script("icaro", "motion_slow.png", "motion_fast.png", "plan_error.png", "moving_target.png", "table1.png"),
    **_plots("icaro_pbvs_vs_ibvs", "velocity.png", "image_trajectories.png"),
    **_plots("icaro_pbvs_vs_ibvs_fast", "velocity.png"),
    **_plots("icaro_pbvs_vs_ibvs_moving_target", "trajectory_3d.png"),
    **_plots("flexible_endoscope_depth_change", "error_norm.png"),
    "flexible_endoscope_depth_change/error_norm_fixed.png": (
        _run("flexible_endoscope_depth_change", "jacobian.depth=fixed", "controller.depth_correction=false"),
        "out/plots/error_norm.png"),
    **_script("flexible_endoscope_depth_change", "depth_jacobian.png"),
    **_script("confocal_mosaicking", "mosaics.png", "paths.png"),
    "confocal_mosaicking/snapshot_start.png": (("medvs snapshot scenarios/confocal_mosaicking.yaml",), "out/view.png"),
    **_script("lab_pose_homography", "errors.png"),
    **_script("partitioned_camera_oct", "pose_error.png"),
    "partitioned_camera_oct/bscan_start.png": (("medvs snapshot scenarios/partitioned_camera_oct.yaml",),
                                               "out/oct/view.png"),
    "lab5/calibration_views.png": (
        ("medvs calibrate scenarios/pbvs.yaml --set 'device.distortion=[-0.25,0.08,0.001,-0.002,0]' "
         "--set 'mount.eMc.t_mm=[10,-20,30]' --set 'mount.eMc.rpy_deg=[5,-8,12]'",), "out/views.png"),
    **{f"report/{p}": (REPORT, None) for p in ("report_run.png", "report_compare.png")},
    "us3d_target_positioning/pyramid_start.png": (
        ("medvs snapshot scenarios/us3d_target_positioning.yaml --set device.fov_shape=pyramid "
         "--set device.apex_offset_mm=10",), "out/view.png"),
    **_script("endoscope_specular_highlights", "masks.png"),
}


def first_yaml():
    """The scenario that docs/first-scenario.md builds: its ``<!-- whole first.yaml -->`` block (str)."""
    page = (ROOT / "docs" / "first-scenario.md").read_text()
    return re.search(r"<!-- whole first.yaml -->\s*```yaml\n(.*?)```", page, re.S).group(1)


def _argv(command):
    """A command line of IMAGES as the argv that runs it with this Python's medvs."""
    argv = shlex.split(command)
    if argv[0] == "python":
        return [sys.executable] + argv[1:]
    return [MEDVS] + argv[1:] + ([] if "--out" in argv else ["--out", "out"]) + ["--quiet"]


def make(commands, folder):
    """Run COMMANDS (tuple of str) in FOLDER, a new empty folder readied as the module docstring says."""
    for name in ("scenarios", "phantoms", "docs", "studies"):
        (folder / name).symlink_to(ROOT / name)
    (folder / "first.yaml").write_text(first_yaml())
    for command in commands:
        print("   ", command, flush=True)
        subprocess.run(_argv(command), cwd=folder, check=True)


def main(only=()):
    """Make the pictures of IMAGES whose folder is in ONLY (all when empty)."""
    todo = {k: v for k, v in IMAGES.items() if not only or k.split("/")[0] in only}
    for commands in dict.fromkeys(c for c, _ in todo.values()):
        with tempfile.TemporaryDirectory() as tmp:
            make(commands, Path(tmp))
            for picture, (c, made) in todo.items():
                if c == commands and made is not None:
                    shutil.copyfile(Path(tmp) / made, HERE / picture)
                    print("  ->", picture, flush=True)


def _studies():
    """The pictures of docs/studies/: the plots/ of ``medvs sweep studies/NAME.yaml`` and each page's own script."""
    def sweep_then_script(name):
        return (f"medvs sweep studies/{name}.yaml --out results/{name}", f"python docs/images/{name}/make_figures.py")

    bgd, uss = sweep_then_script("breathing_gain_delay"), sweep_then_script("us_scanning_stiffness")
    return {
        "breathing_gain_delay/heatmap_controller_lambda__timing_delay_frames.png": (
            bgd, "results/breathing_gain_delay/plots/heatmap_controller_lambda__timing_delay_frames.png"),
        "breathing_gain_delay/delay_margin.png": (bgd, None),
        **{f"{name}/{plot}": ((f"medvs sweep studies/{name}.yaml",), f"out/plots/{plot}")
           for name, plot in (("ibvs4_seeds", "cdf.png"), ("ibvs4_seeds", "vs_controller_lambda.png"))},
        "us_scanning_stiffness/heatmap_features_0_stiffness__phantom.png": (
            uss, "results/us_scanning_stiffness/plots/heatmap_features_0_stiffness__phantom.png"),
        "us_scanning_stiffness/force_and_image.png": (uss, None),
    }


IMAGES.update(_studies())


if __name__ == "__main__":
    main(sys.argv[1:])
