"""``medvs bench``: medians of closed-loop timings on this machine.

Figures
-------
ibvs4_ideal_step_us
    One closed-loop iteration of 4-point IBVS with ideal features (planar
    target, no pixel noise, no occlusion rays): acquire, measure, L, control
    law with SVD, robot integration and logging.
stereo_step_us
    One closed-loop iteration of stereo IBVS (:func:`stereo_scenario`): two
    cameras on one robot, 4 points in each, ideal features as above, the
    16-row stacked law ``[L_l lVe; L_r rVe]``.
arm_ibvs_step_ms
    One 25 Hz vision step of 4-point IBVS (ideal features, as above) commanding a KUKA iiwa in
    pybullet DIRECT mode (:func:`arm_scenario`): the law through eJe, then its 40 steps of the
    1 kHz joint loop and the forward kinematics that moves the camera. Target ≤ 5 ms.
ibvs4_ideal_occlusion_step_us
    The same with the default occlusion check (pybullet ray batch).
endoscope_render_step_ms
    One iteration with a rendered 320×240 image, lit (:data:`LIT_BENCH`): pybullet TinyRenderer's
    colour, depth and body id, the tip light's shading (normals from depth, 1/r², Lambert,
    Blinn–Phong) on 2×2 blocks, the pad's texture, the Bayer sensor with noise and auto-exposure,
    demosaic, then OpenCV blob extraction (:func:`endoscope_render_step_time`).
us2d_slice_ms
    One 256×256 B-mode slice (0.2 mm pixels, 3.5 MHz linear probe) with coherent speckle
    from the abdomen phantom (20,500 faces): plane cuts, label map, tissue-fixed scatterers,
    IQ splat, PSF, envelope, log compression (:func:`us2d_slice_time`). The probe moves by
    a fraction of a pixel between slices, so no frame is a repeat.
us2d_step_ms
    One closed-loop iteration with that probe (:func:`us2d_scenario`): contact, sections,
    the B-mode slice with speckle, the centroid and area of the lesion's section from the
    image (``source: image``), L, the control law and the robot step. The B-mode is made
    every frame, as a scanner makes it, though these features read only the label map.
laser_spot_us
    One laser-spot ray hit on the liver phantom (:func:`laser_spot_time`): the beam of paper
    004's pointer (d = 8 mm, α = 72°) cast through the shared pybullet scene, the hit and its
    normal moved into the camera frame. Target ≤ 200 µs.
compare_breathing_s
    Wall time of ``compare`` with p, pi, repetitive and predictive on a 60 s
    breathing scenario with ideal features (:func:`breathing_scenario`), in a
    fresh process, so the one-time imports (filterpy, ...) are counted; the
    interpreter start and the plot are not.
rcm_ibvs_step_us
    One closed-loop iteration of ``scenarios/laparoscope_rcm.yaml`` (:func:`rcm_step_time`): 4-point
    IBVS with ideal features through the 4-DOF RCM holder, ``Ŵ = cVe eJe`` (6×4) every tick, the
    8×4 least-squares law, the joint integration and its limit checks, logging.
icaro_tick_us
    One 100 Hz control period of ICaRo (:func:`icaro_tick_time`): the ``bezier`` law
    (replanning at every 4th tick, a 25 Hz image) and the robot's ten 1 kHz PD steps.
homography_depth_ms
    One frame of the ``template`` feature with ``warp: homography`` (:func:`homography_depth_time`): ECC
    on the 8 parameters of the lesion's homography (an 84×89 px patch of a rendered 320×240 image of
    the stomach wall, the wall moving towards the camera), ``s`` and the relative depth Z/Z*. The
    rendering is not counted.
cli_run_quickstart_s
    Wall time of ``medvs run scenarios/quickstart.yaml`` as a whole process
    (``python -m medvs.cli``, into a temporary folder): interpreter start,
    imports, validation, world, the 10 s run, metrics, CSV and the four plots.
cli_validate_s
    Wall time of ``medvs validate scenarios/quickstart.yaml`` as a whole process:
    interpreter start, imports, validation and the world built (its mesh read).
homography_pose_us
    One pose of planar_4dots from its four measured dots by homography (:func:`homography_pose_time`):
    the normalised DLT (a 8×9 SVD), the decomposition and the SVD orthonormalisation, what a
    ``pose: homography`` feature adds to a frame.
gym_step_us
    One ``medvs.gym.ScenarioEnv.step`` of the 4-point IBVS benchmark with ideal features and a fixed
    twist action (:func:`gym_step_time`): the twist solved into the command, the tick of
    ``ibvs4_ideal_step_us`` with cond(Ĵ) from the singular values in place of the law, the
    observation and the reward. Target ≤ 100 µs.
gym_us_step_ms
    One env step of the 2D ultrasound benchmark (:func:`gym_us_step_time`): the ``us2d_step_ms`` tick
    with the B-mode picture and the features observed. Target ≤ 10 ms.
gym_vector_speedup
    Time per step of gymnasium's ``SyncVectorEnv`` over that of ``medvs.gym.ScenarioVectorEnv``, each
    over 8 copies of the 4-point IBVS benchmark env: the fastest of five alternated runs of each
    (:func:`gym_vector_speedup`).

sweep1000_ibvs4_s
    The whole ``medvs.sweep`` of 1000 seeds × 150 control ticks of the 4-point IBVS (:func:`bench_scenario`) with 0.2 px
    pixel noise on the batched engine (:func:`sweep_time`, :mod:`medvs.batch`), a job per core: study
    expansion, noise draws, the loop, every metric, the Parquet tables (not the plots). Target ≤ 0.5 s; one by
    one the same sweep takes 1000 × 150 × ``ibvs4_ideal_step_us``.
batch1000_moments_s
    1000 seeds × 150 control ticks of the liver lesion's centroid and area (:func:`breathing_scenario` still,
    without latency, under its P law, from 19 mm and 9° off, 0.1 px of noise on the contour) through the batched
    engine (:func:`batch_moments_time`): the patch moments of every run, the noise streams drawn included.
sweep_scaling
    The local pool's speed-up from one worker to two on a rendered-image study (:func:`sweep_scaling`):
    9 runs of 1 s of the 4-point IBVS (:func:`bench_scenario`) with 320×240 rendered images. Target ≥ 1.6×
    on an idle 2-core machine; docs/sweeps.md says how it scales with more cores.
dask_overhead_ms_per_run
    What a Dask LocalCluster of two worker processes adds per run to the local pool of two workers
    (:func:`dask_overhead`), on 4-tick runs; None without the optional ``distributed``.
us2d_artefacts_ms
    What the 2D B-mode artefacts add to ``us2d_slice_ms`` (:func:`us2d_artefacts_time`): the focal zone's
    banded lateral PSF with side lobes, the soft shadows, the reverberation and the noise floor, the
    slice with the defaults less the slice with every artefact off. Budget ≤ 1 ms.
extract_robust_extra_ms
    What the robust marker extraction adds to the naive colour threshold on one lit 320×240 image of the
    stomach wall, its lesion under the tip light's highlight (:func:`extract_robust_extra`). Target ≈ 0.5 ms.
The two ``cli_`` figures, ``rcm_ibvs_step_us``, ``sweep_ibvs4_runs_per_s`` and ``dask_overhead_ms_per_run`` need the repository's
``scenarios/`` beside the package; they are None in an install without it.
"""
from __future__ import annotations

import importlib.util
import math
import statistics
import time
from pathlib import Path

__all__ = ["run_benchmarks", "bench_scenario", "stereo_scenario", "arm_scenario", "breathing_scenario",
           "us2d_scenario", "us2d_slice_time", "us3d_volume_time", "needle_step_time", "rcm_step_time",
           "laser_spot_time", "icaro_tick_time", "cli_time", "QUICKSTART", "homography_depth_time", "homography_pose_time",
           "gym_step_time", "gym_us_step_time", "gym_vector_speedup", "sweep_study", "sweep_time", "sweep_rate",
           "scaling_study", "sweep_scaling", "dask_overhead", "bench_file", "bench_mapping",
           "us3d_pyramid_time", "us2d_artefacts_time", "US2D_PLAIN"]

#: The quickstart of the repository (absent from an install of the package alone).
QUICKSTART = Path(__file__).resolve().parents[1] / "scenarios" / "quickstart.yaml"
#: The laparoscope servoed about its trocar, beside it.
LAPAROSCOPE_RCM = QUICKSTART.with_name("laparoscope_rcm.yaml")


#: The lit image of ``endoscope_render_step_ms``: the default tip light, 20 times brighter (a laparoscope's
#: light source, for the 0.3 m working distance), texture, noise and auto-exposure on.
LIT_BENCH = {"model": "lit", "lights": [{"intensity": 20.0}]}


def bench_scenario(mode="ideal", duration=20.0, check_occlusion=False, appearance=None):
    """The benchmark scenario: 4-point IBVS on the planar target at 30 Hz (``appearance``: the image's)."""
    from .scenario.load import validate_scenario

    mapping = bench_mapping(mode, duration, check_occlusion)
    if appearance is not None:
        mapping["device"]["appearance"] = appearance
    return validate_scenario(mapping, "<bench>")


def bench_file(folder, mode="ideal", duration=20.0) -> Path:
    """:func:`bench_scenario` as a scenario file in ``folder`` (a study names its scenario by file), its path.

    Examples
    --------
    >>> import tempfile, medvs
    >>> medvs.load(bench_file(tempfile.mkdtemp(), "image")).model.device.mode
    'image'
    """
    import yaml

    path = Path(folder) / f"bench_{mode}.yaml"
    path.write_text(yaml.safe_dump(bench_mapping(mode, duration)))
    return path


def bench_mapping(mode="ideal", duration=20.0, check_occlusion=False) -> dict:
    """:func:`bench_scenario`'s mapping, as a scenario file holds it.

    Examples
    --------
    >>> bench_mapping()["features"]
    [{'type': 'point', 'markers': ['P1', 'P2', 'P3', 'P4']}]
    """
    return {
        "name": f"bench_{mode}",
        "phantom": "planar_4dots",
        "device": {"type": "endoscope", "mode": mode, "rate_hz": 30.0,
                   "check_occlusion": check_occlusion},
        "features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}],
        "controller": {"type": "p", "lambda": 0.5},
        "start": {"cMo": {"t_mm": [20, -10, 350], "thetau_deg": [170, 10, 25]}},
        "desired": {"cMo": {"t_mm": [0, 0, 300], "thetau_deg": [180, 0, 0]}},
        "run": {"duration": duration, "stop_error": 0.0},
    }


def stereo_scenario(duration=20.0):
    """The stereo benchmark: scenarios/stereo_ibvs.yaml with ideal features (no occlusion rays), 30 Hz."""
    from .scenario.load import validate_scenario

    cam = {"type": "endoscope", "mode": "ideal", "rate_hz": 30.0, "check_occlusion": False, "on": "rig"}
    return validate_scenario({
        "name": "bench_stereo",
        "phantom": "planar_4dots",
        "robots": {"rig": {"type": "ideal"}},
        "devices": {"left": {**cam, "pose": {"t_mm": [-40, 0, 0]}},
                    "right": {**cam, "pose": {"t_mm": [40, 0, 0]}}},
        "features": [{"type": "point", "device": "left", "markers": ["P1", "P2", "P3", "P4"]},
                     {"type": "point", "device": "right", "markers": ["P1", "P2", "P3", "P4"]}],
        "controller": {"type": "p", "robot": "rig", "lambda": 0.8, "interaction": "desired"},
        "start": {"device": "left", "cMo": {"t_mm": [40, 0, 460], "rpy_deg": [180, 0, -112]}},
        "desired": {"cMo": {"t_mm": [40, 0, 300], "rpy_deg": [180, 0, 0]}},
        "run": {"duration": duration, "stop_error": 0.0},
    }, "<bench>")


def us2d_scenario(duration=2.0):
    """The ultrasound benchmark: a 2D probe on the abdomen, lesion centroid and area from the image, 30 Hz.

    Examples
    --------
    >>> scn = us2d_scenario(duration=0.1)
    >>> scn.device.type, [f.type for f in scn.features], scn.features[0].source
    ('us2d', ['us_centroid', 'us_area'], 'image')
    """
    from .scenario.load import validate_scenario

    return validate_scenario({
        "name": "bench_us2d",
        "phantom": "abdomen",
        "device": {"type": "us2d", "rate_hz": 30.0},
        "features": [{"type": "us_centroid", "marker": "lesion", "source": "image"},
                     {"type": "us_area", "marker": "lesion", "source": "image"}],
        "controller": {"type": "p", "lambda": 1.0},
        # 3 mm beside and 1.5 mm in elevation from the lesion's equator: the area has an out-of-plane term.
        "start": {"cMo": {"t_mm": [3, -2, 1.5], "thetau_deg": [90, 0, 0]}},
        "desired": {"cMo": {"t_mm": [0, -2, 0], "thetau_deg": [90, 0, 0]}},
        "run": {"duration": duration, "stop_error": 0.0},
    }, "<bench>")


def arm_scenario(duration=4.0):
    """The arm benchmark: 4-point IBVS at 25 Hz from an endoscope on the iiwa, a 1 kHz joint loop.

    Examples
    --------
    >>> arm_scenario().robots["iiwa"].physics_hz
    1000.0
    """
    from .scenario.load import validate_scenario

    return validate_scenario({
        "name": "bench_arm", "phantom": "planar_4dots",
        "robots": {"iiwa": {"type": "arm", "urdf": "kuka_iiwa", "base": {"t_mm": [-500, 0, 0]},
                            "q0_deg": [0, 30, 0, -60, 0, 90, 0], "physics_hz": 1000}},
        "devices": {"cam": {"type": "endoscope", "mode": "ideal", "rate_hz": 25.0, "on": "iiwa"}},
        "features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}],
        "controller": {"type": "p", "lambda": 0.8},
        "start": {"cMo": {"t_mm": [40, -30, 450], "rpy_deg": [165, 15, 40]}},
        "desired": {"cMo": {"t_mm": [0, 0, 300], "rpy_deg": [180, 0, 0]}},
        "run": {"duration": duration, "stop_error": 0.0},
    }, "<bench>")


def breathing_scenario():
    """The compare benchmark: a liver lesion under Lujan breathing, 30 Hz, 1 frame latency, 60 s."""
    return {
        "name": "bench_breathing",
        "phantom": "liver",
        "device": {"type": "endoscope", "mode": "ideal", "rate_hz": 30.0, "pixel_noise": 0.1},
        "timing": {"delay_frames": 1},
        "motion": [{"type": "lujan", "period": 4.0, "amplitude": 0.015, "n": 2, "direction": [1, 0, 0.3]}],
        "features": [{"type": "moment_centroid", "marker": "lesion"}, {"type": "moment_area", "marker": "lesion"}],
        "controller": {"type": "p", "lambda": 4.0},
        "controllers": {"pi": {"type": "pi", "lambda": 4.0, "ki": 4.0},
                        "repetitive": {"type": "repetitive", "lambda": 4.0, "period": 4.0},
                        "predictive": {"type": "predictive", "lambda": 4.0, "period": 4.0}},
        "start": {"cMo": {"t_mm": [18, 8, 80], "rpy_deg": [180, 0, 0]}},
        "desired": {"cMo": {"t_mm": [18, 8, 80], "rpy_deg": [180, 0, 0]}},
        "run": {"duration": 60.0, "stop_error": 0.0, "steady_after": 30.0},
    }


_COMPARE_ONCE = """
import time
t0 = time.perf_counter()
from medvs.bench import breathing_scenario
from medvs.comparison import compare
from medvs.scenario.load import validate_scenario
rows, _ = compare(validate_scenario(breathing_scenario(), "<bench>"), ["p", "pi", "repetitive", "predictive"])
assert all(r["statuses"] == "completed" for r in rows), rows
print(time.perf_counter() - t0)
"""


def _compare_time():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _COMPARE_ONCE], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def cli_time(*args, repeat=5):
    """Median wall time (s) of ``medvs ARGS`` as a whole process, run ``repeat`` times in a temporary folder.

    Examples
    --------
    >>> cli_time("--version", repeat=1) < 60
    True
    """
    import subprocess
    import sys
    import tempfile

    times = []
    with tempfile.TemporaryDirectory(prefix="medvs-bench-") as tmp:
        for _ in range(repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "medvs.cli", *map(str, args)], cwd=tmp, check=True,
                           stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _with_images(modality, names):
    """Make ``modality`` synthesise the images ``names`` of every frame it acquires."""
    acquire = modality.acquire

    def acquire_with_images(cTo, t, ideal=False):
        frame = acquire(cTo, t, ideal)
        for name in names:
            frame.image(name)
        return frame

    modality.acquire = acquire_with_images


def _step_time(scn, repeat, images=()):
    from .sim.build import build
    from .sim.loop import run

    times = []
    for _ in range(repeat):
        sim = build(scn)
        if images:
            for d in sim.devices.values():
                _with_images(d.modality, images)
        t0 = time.perf_counter()
        log = run(sim)
        times.append((time.perf_counter() - t0) / log.n)
        if log.status not in ("completed", "converged"):
            raise RuntimeError(f"benchmark run ended {log.status}: {log.status_detail}")
    return statistics.median(times)


def endoscope_render_step_time(repeat=5) -> float:
    """Median time (s) of one closed-loop step of the 4-point IBVS with the lit 320×240 image (:data:`LIT_BENCH`)."""
    return _step_time(bench_scenario("image", duration=3.0, appearance=LIT_BENCH), repeat)


def us2d_slice_time(repeat=5, frames=20, params=None):
    """Median time (s) of one 256×256 B-mode slice of the abdomen phantom, over ``repeat`` runs of ``frames``
    (``params``: more fields of the probe's :class:`~medvs.modality.ultrasound.us2d.Us2dParams`)."""
    import numpy as np

    from .geometry import T_from_pose
    from .modality.ultrasound.us2d import Us2d, Us2dParams
    from .phantom import load_phantom

    phantom = load_phantom("abdomen")
    probe = Us2d(Us2dParams(depth=0.0512, width=0.0512, pixel_size=0.0002, **(params or {})), phantom,
                 np.random.default_rng(0))
    assert sum(len(m.faces) for m, _ in phantom.meshes()) >= 20_000
    probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0).image("bmode")  # warm up
    times = []
    for r in range(repeat):
        t0 = time.perf_counter()
        for k in range(frames):
            f = probe.acquire(T_from_pose([1e-5 * k, -0.002, 1e-5 * r], [np.pi / 2, 0, 0]), 0.0)
            f.image("bmode")
        times.append((time.perf_counter() - t0) / frames)
    return statistics.median(times)


#: The 2D probe with every issue-19 artefact off: depth-invariant PSF, one ray a line, no reverberation or noise.
US2D_PLAIN = {"focal_depth": None, "side_lobe_db": None, "soft_shadows": False, "face_reflection": None,
              "noise_floor_db": None}


def us2d_artefacts_time(repeat=5, frames=20):
    """What the 2D artefacts (focal zone, side lobes, soft shadows, reverberation, noise) add to one
    :func:`us2d_slice_time` slice (s): the median with the defaults less the median with ``US2D_PLAIN``,
    over ``repeat`` alternated pairs of runs.

    Examples
    --------
    >>> us2d_artefacts_time(1, 1) < 1.0
    True
    """
    on, off = [], []
    for _ in range(repeat):
        on.append(us2d_slice_time(1, frames))
        off.append(us2d_slice_time(1, frames, US2D_PLAIN))
    return statistics.median(on) - statistics.median(off)


def needle_step_time(steps: int = 2000) -> float:
    """Mean wall time (µs) of one needle step: ideal tip measurement, the steering law and the kinematics.

    What ``medvs bench`` reports as ``needle_step_us`` (target ≤ 200 µs).

    Examples
    --------
    >>> needle_step_time(50) > 0
    True
    """
    import numpy as np

    from .controller.base import TaskState
    from .controller.needle_steering import NeedleSteering
    from .feature.sensor.needle_target import NeedleTargetFeature
    from .geometry import T_from_pose, inverse
    from .modality.sensor.needle_tracker import NeedleTipFrame
    from .phantom import load_phantom
    from .robot.needle import Needle, NeedleParams

    dt = 0.01
    # The shipped steering set-up: the tip at the gel surface, pointing down (−z of the phantom).
    robot = Needle(NeedleParams(), T_from_pose([0, 0, 0], [math.pi, 0, 0]), dt)
    ctrl = NeedleSteering(NeedleSteering.Params(radius_of_curvature=0.12))
    ctrl.reset(dt, 0, 3, 2)
    feature = NeedleTargetFeature(NeedleTargetFeature.Params(marker="target"), load_phantom("needle_gel"))
    W = robot.jacobian()
    t0 = time.perf_counter()
    for k in range(steps):
        s, X = feature.measure(NeedleTipFrame(k * dt, inverse(robot.wTe), np.zeros(3)))
        if s[2] <= 0.0:
            break
        robot.command(ctrl.step(TaskState(k * dt, dt, s, feature.interaction(X), None, W)))
        robot.advance(dt)
    return (time.perf_counter() - t0) / (k + 1) * 1e6


def icaro_tick_time(ticks: int = 400) -> float:
    """Mean wall time (µs) of one 100 Hz ICaRo control period: the Bézier law and ten inner PD steps.

    PBVS-like: the target 0.3 m away along a diagonal and swaying by 10 mm (so that the law keeps
    replanning and never ends the run on arrival), seen every 4th tick (a 25 Hz image).

    Examples
    --------
    >>> icaro_tick_time(20) > 0
    True
    """
    import numpy as np

    from .controller.base import TaskState
    from .controller.bezier import BezierParams, BezierPlanner
    from .robot.icaro import ICaRo, ICaRoParams

    dt = 0.01
    robot = ICaRo(ICaRoParams(), np.eye(4), dt)
    ctrl = BezierPlanner(BezierParams(vmax=0.1, amax=0.5))
    ctrl.reset(dt, 0, 3, 3)
    L = np.hstack([-np.eye(3), np.zeros((3, 3))])  # ct_o of the target, the camera aligned with the base
    W = np.vstack([np.eye(3), np.zeros((3, 3))])
    target = np.array([0.1, -0.1, -0.25])
    t0 = time.perf_counter()
    for k in range(ticks):
        age = k % 4
        if age == 0:
            e = target + [0.01 * math.sin(k * dt), 0.0, 0.0] - robot.x
        robot.command(ctrl.step(TaskState(k * dt, dt, e, L, L, W, age, joints=robot.joints())))
        robot.advance(dt)
    return (time.perf_counter() - t0) / ticks * 1e6


def us3d_volume_time(n: int = 96, repeats: int = 5, **fov) -> float:
    """Median wall time (s) to synthesise one n³ B-mode volume of 0.5 mm voxels in the ``lesion_gel`` phantom.

    Labels, scatterers, PSF, shadowing and log compression; the probe on the skin above the lesion, with
    the field of view ``fov`` (:class:`~medvs.modality.ultrasound.us3d.Us3dParams` fields; default: the box).

    Examples
    --------
    >>> us3d_volume_time(16, 1) > 0
    True
    """
    import numpy as np

    from .geometry import T_from_pose
    from .modality.ultrasound.us3d import Us3dParams, VolumeModel
    from .phantom import load_phantom

    e = n * 0.0005
    model = VolumeModel(Us3dParams(width=e, depth=e, elevation=e, **fov), load_phantom("lesion_gel").meshes(), 1)
    cTo = T_from_pose([0.0, -0.002, 0.0], [np.pi / 2, 0.0, 0.0])
    times = []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        lab, hits = model.labels(cTo)
        model.synth(cTo, lab, hits)
        times.append(time.perf_counter() - t0)
    return float(np.median(times[1:]))


def rcm_step_time(repeat=5) -> float:
    """Median time (s) of one closed-loop iteration of ``scenarios/laparoscope_rcm.yaml``, over ``repeat`` runs."""
    from .scenario.load import load_scenario

    return _step_time(load_scenario(LAPAROSCOPE_RCM), repeat)


def laser_spot_time(hits: int = 2000) -> float:
    """Mean wall time (µs) of one laser-spot hit on the liver phantom, the camera sweeping over the dome.

    What ``medvs bench`` reports as ``laser_spot_us`` (target ≤ 200 µs).

    Examples
    --------
    >>> laser_spot_time(20) > 0
    True
    """
    import numpy as np

    from .geometry import T_from_pose
    from .modality.camera.laser import Laser
    from .phantom import load_phantom
    from .scene.scene import PhantomScene

    scene = PhantomScene(load_phantom("liver"))
    beam = Laser(0.008, math.radians(72.0))
    poses = [T_from_pose([0.03 * math.cos(a), 0.02 * math.sin(a), 0.06], [math.pi, 0, a])
             for a in np.linspace(0, 2 * math.pi, 50)]
    beam.hit(scene, poses[0])   # the scene's first ray builds pybullet's tree
    t0 = time.perf_counter()
    for k in range(hits):
        beam.hit(scene, poses[k % len(poses)])
    return (time.perf_counter() - t0) / hits * 1e6


def homography_depth_time(frames: int = 25) -> float:
    """Mean wall time (ms) of one homography-tracking frame of the lesion, with its relative depth.

    What ``medvs bench`` reports as ``homography_depth_ms``.

    Examples
    --------
    >>> homography_depth_time(3) > 0
    True
    """
    import numpy as np

    from .feature.camera.template import TemplateFeature
    from .geometry import T_from_pose
    from .modality.camera.endoscope import Endoscope, EndoscopeParams
    from .phantom import load_phantom

    phantom = load_phantom("stomach_wall")
    camera = Endoscope(EndoscopeParams(mode="image"), phantom, np.random.default_rng(0))
    feature = TemplateFeature(TemplateFeature.Params(marker="lesion", warp="homography"), phantom)
    # The wall comes 0.4 mm closer and slides 0.1 mm a frame (a breathing 12 mm along the optical axis).
    views = [camera.acquire(T_from_pose([1e-4 * k, 0, 0.04 - 4e-4 * k], [math.pi, 0, 0]), 0.0)
             for k in range(frames + 1)]
    feature.measure(views[0])   # grabs the template
    t0 = time.perf_counter()
    for frame in views[1:]:
        feature.measure(frame)
    return (time.perf_counter() - t0) / frames * 1e3


def confocal_step_time(steps: int = 200) -> float:
    """Mean wall time (ms) of one mosaicking step: a confocal image and its phase correlation, integrated.

    What ``medvs bench`` reports as ``confocal_step_ms`` (target ≤ 5 ms): the probe runs along a circle
    of 0.4 mm at 16 px a frame on the 240 px default probe, noise on.

    Examples
    --------
    >>> confocal_step_time(5) > 0
    True
    """
    import numpy as np

    from .feature.confocal.position import ConfocalPositionFeature
    from .geometry import T_from_pose
    from .modality.confocal.probe import Confocal, ConfocalParams
    from .phantom import load_phantom

    ph = load_phantom("stomach_wall")
    probe = Confocal(ConfocalParams(tissue_size=0.002), ph, np.random.default_rng(0))
    feature = ConfocalPositionFeature(ConfocalPositionFeature.Params(), ph)
    poses = [T_from_pose([-4e-4 * math.cos(a), 4e-4 * math.sin(a), 0], [math.pi, 0, 0])
             for a in np.arange(steps) * 0.083]
    feature.set_desired(probe.acquire(poses[0], 0.0))
    t0 = time.perf_counter()
    for k, cTo in enumerate(poses):
        feature.measure(probe.acquire(cTo, k / 30))
    return (time.perf_counter() - t0) / steps * 1e3


def gpc_step_time(ticks: int = 2000) -> float:
    """Mean wall time (µs) of one GPC control tick at 500 Hz: beating_heart's law on its 8 feature rows.

    What ``medvs bench`` reports as ``gpc_step_us`` (target ≤ 100 µs): the whole ``step``, the RST
    difference equation (a period of 417 ticks in its memory) and ``u = −Ĵ⁺ c``.

    Examples
    --------
    >>> gpc_step_time(20) > 0
    True
    """
    import numpy as np

    from .controller.base import TaskState
    from .controller.gpc import Gpc, GpcParams
    from .robot.dynamics import DynamicsParams

    dt = 0.002
    ctrl = Gpc(GpcParams(period=0.8333333, n2=30, nu=3, observer=0.95, **{"lambda": 1000.0}))
    ctrl.reset(dt, 2, 8, 6, DynamicsParams(type="second_order", bandwidth=30.0, damping=0.7))
    L = np.random.default_rng(0).normal(size=(8, 6))
    W = np.eye(6)
    e = 1e-3 * np.sin(2 * np.pi * 1.2 * dt * np.arange(ticks))[:, None] * np.ones(8)
    t0 = time.perf_counter()
    for k in range(ticks):
        ctrl.step(TaskState(k * dt, dt, e[k], L, L, W, 2))
    return (time.perf_counter() - t0) / ticks * 1e6


def homography_pose_time(poses: int = 2000) -> float:
    """Mean wall time (µs) of one homography pose from 4 noisy dots, the frames made beforehand.

    What ``medvs bench`` reports as ``homography_pose_us``.

    Examples
    --------
    >>> homography_pose_time(20) > 0
    True
    """
    import numpy as np

    from .geometry import T_from_pose
    from .modality.camera.endoscope import Endoscope, EndoscopeParams
    from .phantom import load_phantom

    cam = Endoscope(EndoscopeParams(pixel_noise=0.5, check_occlusion=False), load_phantom("planar_4dots"),
                    np.random.default_rng(0))
    frames = [cam.acquire(T_from_pose([0.01, -0.02, 0.3], [math.pi - 0.3, 0.1, 0.2]), 0.0) for _ in range(poses)]
    t0 = time.perf_counter()
    for f in frames:
        f.pose("homography")
    return (time.perf_counter() - t0) / poses * 1e6


def partitioned_oct_step_time(repeat=5) -> float:
    """Median time (s) of one closed-loop iteration of ``scenarios/partitioned_camera_oct.yaml``: an OCT
    section and profile, four camera points and the partitioned law, over ``repeat`` runs."""
    from .scenario.load import load_scenario

    return _step_time(load_scenario(QUICKSTART.with_name("partitioned_camera_oct.yaml")), repeat)


def undistort_time(points: int = 100, calls: int = 2000) -> float:
    """Mean wall time (µs) of ``CameraModel.normalize`` of ``points`` pixels through a barrel lens (k1 = −0.3).

    What ``medvs bench`` reports as ``undistort_100_us``: every camera feature pays it each frame.

    Examples
    --------
    >>> undistort_time(10, 20) > 0
    True
    """
    import numpy as np

    from .modality.camera.model import CameraModel

    cam = CameraModel(300, 300, 160, 120, 320, 240, (-0.3, 0.1, 0.001, -0.002, 0.0))
    uv = np.random.default_rng(0).uniform((0, 0), (319, 239), (points, 2))
    t0 = time.perf_counter()
    for _ in range(calls):
        cam.normalize(uv)
    return (time.perf_counter() - t0) / calls * 1e6


def calibration_view_time(views: int = 5) -> float:
    """Mean wall time (ms) of one ``medvs calibrate`` view: the 3 × 3 supersampled checkerboard render through a
    distorted lens and its corners found (``calibrate_view_ms``).

    Examples
    --------
    >>> calibration_view_time(1) > 0
    True
    """
    import numpy as np

    from .calibration.board import BOARD
    from .calibration.calibrate import board_views, render_view
    from .modality.camera.model import CameraModel
    from .phantom import load_phantom
    from .scene.scene import PhantomScene

    cam = CameraModel(300, 300, 160, 120, 320, 240, (-0.25, 0.08, 0.001, -0.002, 0.0))
    scene = PhantomScene(load_phantom("checkerboard"))
    poses = board_views(cam, views + 1, np.random.default_rng(0))
    render_view(scene, cam, poses[0])   # the lens's remap tables are built once
    t0 = time.perf_counter()
    for cTo in poses[1:]:
        BOARD.find_corners(render_view(scene, cam, cTo))
    return (time.perf_counter() - t0) / views * 1e3


def verify_time(repeat=2) -> float:
    """Median wall time (s) of ``medvs verify -q`` as a whole process: every reference case, imports included.

    It exits 0 only when every case passes (``cli_time`` checks the exit code).
    """
    return cli_time("verify", "-q", repeat=repeat)


def run_benchmarks(repeat=5) -> dict:
    """Run every benchmark ``repeat`` times and return the medians.

    Returns
    -------
    dict
        Figure name → value (units in the name).
    """
    return {
        "ibvs4_ideal_step_us": round(_step_time(bench_scenario(), repeat) * 1e6, 1),
        "stereo_step_us": round(_step_time(stereo_scenario(), repeat) * 1e6, 1),
        "ibvs4_ideal_occlusion_step_us": round(
            _step_time(bench_scenario(check_occlusion=True), repeat) * 1e6, 1),
        "arm_ibvs_step_ms": round(_step_time(arm_scenario(), repeat) * 1e3, 2),
        "endoscope_render_step_ms": round(endoscope_render_step_time(repeat) * 1e3, 2),
        "us2d_slice_ms": round(us2d_slice_time(repeat) * 1e3, 2),
        "us2d_step_ms": round(_step_time(us2d_scenario(), repeat, images=("bmode",)) * 1e3, 2),
        "us3d_volume_ms": round(us3d_volume_time(96) * 1e3, 1),
        "needle_step_us": round(statistics.median(needle_step_time() for _ in range(repeat)), 1),
        "rcm_ibvs_step_us": round(rcm_step_time(repeat) * 1e6, 1) if LAPAROSCOPE_RCM.is_file() else None,
        "laser_spot_us": round(statistics.median(laser_spot_time() for _ in range(repeat)), 1),
        "icaro_tick_us": round(statistics.median(icaro_tick_time() for _ in range(repeat)), 1),
        "compare_breathing_s": round(statistics.median(_compare_time() for _ in range(max(1, repeat // 2))), 2),
        "homography_depth_ms": round(statistics.median(homography_depth_time() for _ in range(repeat)), 2),
        "cli_run_quickstart_s": round(cli_time("run", QUICKSTART, "--out", "out", "--force", "-q",
                                               repeat=repeat), 2) if QUICKSTART.is_file() else None,
        "cli_validate_s": round(cli_time("validate", QUICKSTART, "-q", repeat=repeat), 2)
        if QUICKSTART.is_file() else None,
        "confocal_step_ms": round(statistics.median(confocal_step_time() for _ in range(repeat)), 2),
        "gpc_step_us": round(statistics.median(gpc_step_time() for _ in range(repeat)), 1),
        "homography_pose_us": round(statistics.median(homography_pose_time() for _ in range(repeat)), 1),
        "partitioned_oct_step_us": round(partitioned_oct_step_time(repeat) * 1e6, 1)
        if QUICKSTART.is_file() else None,
        "undistort_100_us": round(statistics.median(undistort_time() for _ in range(repeat)), 1),
        "calibrate_view_ms": round(statistics.median(calibration_view_time() for _ in range(repeat)), 1),
        "verify_s": round(verify_time(max(1, repeat // 2)), 2),
        "gym_step_us": round(statistics.median(gym_step_time() for _ in range(repeat)), 1),
        "gym_us_step_ms": round(statistics.median(gym_us_step_time() for _ in range(repeat)), 2),
        "gym_vector_speedup": round(gym_vector_speedup(), 2),
        "sweep1000_ibvs4_s": round(statistics.median(sweep_time() for _ in range(repeat)), 3),
        "sweep_ibvs4_runs_per_s": round(statistics.median(sweep_rate() for _ in range(max(1, repeat // 2))), 1)
        if QUICKSTART.is_file() else None,
        "batch1000_moments_s": round(statistics.median(batch_moments_time() for _ in range(repeat)), 3),
        "sweep_scaling": round(sweep_scaling(max(1, repeat // 2)), 2),
        "dask_overhead_ms_per_run": round(dask_overhead(max(1, repeat // 2)), 1)
        if QUICKSTART.is_file() and importlib.util.find_spec("distributed") else None,
        "us3d_pyramid_ms": round(us3d_pyramid_time(96) * 1e3, 1),
        "us2d_artefacts_ms": round(us2d_artefacts_time(repeat) * 1e3, 2),
        "extract_robust_extra_ms": round(statistics.median(extract_robust_extra() for _ in range(repeat)), 2),
    }


def _env_step_time(env, action, steps: int) -> float:
    """Seconds per ``env.step(action)`` over ``steps`` steps after a reset (the episode must last them)."""
    env.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    if env.loop.done:
        raise RuntimeError(f"benchmark episode ended {env.loop.status}: {env.loop.detail}")
    return (time.perf_counter() - t0) / steps


def gym_step_time(steps: int = 2000) -> float:
    """One ``ScenarioEnv.step`` (µs) of the 4-point IBVS benchmark, ideal features, a fixed twist action."""
    import numpy as np

    from .gym import ScenarioEnv

    env = ScenarioEnv(bench_scenario(duration=steps / 30.0 + 1.0))
    return _env_step_time(env, np.zeros(6), steps) * 1e6


def gym_us_step_time(steps: int = 40) -> float:
    """One ``ScenarioEnv.step`` (ms) of the 2D ultrasound benchmark: lesion features from the B-mode
    image, the image and the features observed."""
    import numpy as np

    from .gym import ScenarioEnv

    env = ScenarioEnv(us2d_scenario(duration=steps / 30.0 + 1.0), observation="both")
    return _env_step_time(env, np.zeros(6), steps) * 1e3


def gym_vector_speedup(num_envs: int = 8, steps: int = 300) -> float:
    """Time per step of ``gymnasium.vector.SyncVectorEnv`` over that of
    :class:`~medvs.gym.vector.ScenarioVectorEnv`, ``num_envs`` copies of the 4-point IBVS benchmark."""
    import gymnasium as gym
    import numpy as np

    from .gym import ScenarioEnv, ScenarioVectorEnv

    scn = bench_scenario(duration=steps / 30.0 + 1.0)
    actions = np.zeros((num_envs, 6))

    def per_step(envs):
        envs.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            envs.step(actions)
        return (time.perf_counter() - t0) / steps

    sync = gym.vector.SyncVectorEnv([lambda: ScenarioEnv(scn) for _ in range(num_envs)])
    ours = ScenarioVectorEnv(scn, num_envs)
    # Alternated, and the fastest of each: a load on the (shared) machine slows a run, never speeds it.
    t_sync, t_ours = [], []
    for _ in range(5):
        t_sync.append(per_step(sync))
        t_ours.append(per_step(ours))
    return min(t_sync) / min(t_ours)


def sweep_study(folder, runs: int = 1000, steps: int = 150) -> dict:
    """The sweep benchmark's study: the 4-point IBVS of :func:`bench_scenario` (its file written into
    ``folder``) with studies/ibvs4_seeds.yaml's pixel noise (0.2 px), one gain, ``runs`` seeds of ``steps``
    control ticks each (no early stop).

    Examples
    --------
    >>> import tempfile
    >>> sweep_study(tempfile.mkdtemp(), 10)["seeds"]
    10
    """
    return {"name": "sweep_bench", "scenario": str(bench_file(folder)), "seeds": runs,
            "parameters": {"controller.lambda": {"values": [0.8]}, "device.pixel_noise": {"values": [0.2]},
                           "run.duration": {"values": [(steps - 1) / 30.0]}, "run.stop_error": {"values": [0.0]}}}


def sweep_time(runs: int = 1000, steps: int = 150) -> float:
    """Seconds of the whole ``medvs.sweep`` of :func:`sweep_study` (``runs`` seeds × ``steps`` ticks) on the
    batched engine, one job per core: study expansion, noise draws, the loop, metrics, Parquet tables.

    Examples
    --------
    >>> sweep_time(runs=4, steps=3) > 0
    True
    """
    import contextlib
    import io
    import tempfile

    from .api import sweep

    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(io.StringIO()) as err:
        t0 = time.perf_counter()
        # The engine's figure: the plots of the study's metric (one CDF, ≈ 0.4 s of matplotlib) are not timed.
        table = sweep(sweep_study(tmp, runs, steps), out=Path(tmp) / "out", engine="batch", plots=False)
        took = time.perf_counter() - t0
    if not (table["status"] == "completed").all() or not (table["iterations"] == steps).all():
        raise RuntimeError("sweep benchmark: a run stopped before its last tick")
    if "batched engine" not in err.getvalue():
        raise RuntimeError(f"sweep benchmark: not batched ({err.getvalue().strip()})")
    return took


def sweep_rate(seeds: int = 16) -> float:
    """Runs per second of ``medvs.sweep`` on the local pool (one worker per core): ``seeds`` seeds of
    scenarios/ibvs_4points.yaml, 5 s at 30 Hz (150 steps, no early stop) each, Parquet chunks and tables included."""
    import contextlib
    import io
    import tempfile

    from .api import sweep

    study = {"scenario": str(QUICKSTART.parent / "ibvs_4points.yaml"), "seeds": seeds,
             "parameters": {"run.duration": {"values": [5.0]}, "run.stop_error": {"values": [0.0]}}}
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(io.StringIO()):
        t0 = time.perf_counter()
        sweep(study, out=Path(tmp) / "out", engine="pool")  # the pool's rate: this scenario would be batched
        return seeds / (time.perf_counter() - t0)


def batch_moments_time(runs: int = 1000, steps: int = 150) -> float:
    """Seconds for ``runs`` seeds × ``steps`` ticks of :func:`breathing_scenario`'s moment features (centroid and
    area of the lesion), still and without latency, through :func:`medvs.batch.run_batch`.

    Examples
    --------
    >>> batch_moments_time(runs=4, steps=3) > 0
    True
    """
    from .api import load
    from .batch import run_batch

    scn = load(breathing_scenario(), set={
        "motion": [], "controllers": {}, "timing.delay_frames": 0, "run.duration": (steps - 1) / 30.0,
        "run.stop_error": 0.0, "start.cMo.t_mm": [26, 0, 95], "start.cMo.rpy_deg": [175, 5, 10]})
    t0 = time.perf_counter()
    r = run_batch(scn, range(runs))
    took = time.perf_counter() - t0
    if not (r.iterations == steps).all():
        raise RuntimeError("moments benchmark: a run stopped before its last tick")
    return took


def _sweep_wall_time(study, **options) -> float:
    """Seconds of one ``medvs.sweep(study, **options)`` into a temporary folder, tables included."""
    import contextlib
    import io
    import tempfile

    from .api import sweep

    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(io.StringIO()):  # its engine line
        t0 = time.perf_counter()
        sweep(study, out=Path(tmp) / "out", plots=False, **options)
        return time.perf_counter() - t0


def scaling_study(folder, runs: int = 8, duration: float = 1.0) -> dict:
    """The study of :func:`sweep_scaling`: ``runs`` seeds of :func:`bench_scenario` with rendered 320×240
    images (pybullet TinyRenderer, OpenCV blobs; its file written into ``folder``), ``duration`` s at 30 Hz
    each, no early stop.

    Examples
    --------
    >>> import tempfile
    >>> from medvs.study import expand, load_study
    >>> study, _, base = load_study(scaling_study(tempfile.mkdtemp(), 4))
    >>> len(expand(study, base)), base.model.device.mode
    (4, 'image')
    """
    return {"scenario": str(bench_file(folder, "image", duration)), "seeds": runs}


def sweep_scaling(repeat: int = 3, runs: int = 9) -> float:
    """Wall time of :func:`scaling_study` with one local worker over that with two: medians of ``repeat``
    alternated sweeps each (a load on the shared machine then slows both alike).

    Nine runs: the study's first runs in the parent, to warm it for the forks (docs/sweeps.md), then
    eight go two at a time; with eight runs of equal length, four rounds would follow the first and the
    ratio could not pass 8/5 = 1.6 even with nothing else to do.
    """
    import tempfile

    one, two = [], []
    with tempfile.TemporaryDirectory() as folder:  # the scenario file the sweeps' runs read
        study = scaling_study(folder, runs)
        for _ in range(repeat):
            one.append(_sweep_wall_time(study, workers=1))
            two.append(_sweep_wall_time(study, workers=2))
    return statistics.median(one) / statistics.median(two)


def dask_overhead(repeat: int = 3, runs: int = 32) -> float:
    """Milliseconds per run that a Dask ``LocalCluster`` (two worker processes on loopback) adds to the
    local pool of two workers, over ``runs`` tiny runs (4 ticks of the quickstart): medians of ``repeat``
    alternated sweeps, the cluster started and its workers warm (medvs imported) before."""
    from distributed import LocalCluster

    import os

    # One by one (engine="pool"): the quickstart's ideal runs would otherwise go to the batched engine.
    study = {"scenario": str(QUICKSTART), "seeds": runs, "parameters": {"run.duration": {"values": [0.1]}}}
    environ = dict(os.environ)
    try:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=":0") as cluster:
            address = cluster.scheduler_address.replace("tcp://", "dask://")
            _sweep_wall_time(study, executor=address, engine="pool")
            on_dask, local = [], []
            for _ in range(repeat):
                on_dask.append(_sweep_wall_time(study, executor=address, engine="pool"))
                local.append(_sweep_wall_time(study, workers=2, engine="pool"))
    finally:  # its nannies leave OMP_NUM_THREADS=1, PYTHONHASHSEED, … in os.environ
        os.environ.clear()
        os.environ.update(environ)
    return (statistics.median(on_dask) - statistics.median(local)) / runs * 1e3


def us3d_pyramid_time(n: int = 96, repeats: int = 5) -> float:
    """:func:`us3d_volume_time` with a 60° × 60° pyramidal field of view, its apex 10 mm behind the face
    (the transmission along the rays from the apex; the volume outside the pyramid masked).

    Examples
    --------
    >>> us3d_pyramid_time(16, 1) > 0
    True
    """
    return us3d_volume_time(n, repeats, fov_shape="pyramid", apex_offset=0.01)


def extract_robust_extra(frames: int = 100) -> float:
    """Milliseconds the robust extraction adds to the naive one on a lit 320 × 240 image: the stomach
    wall 40 mm away (three ink dots, the lesion under the tip light's highlight), markers and the visible
    lesion's moments, medians of ``frames`` extractions of each (issue 19's budget: ≈ 0.5 ms).

    Examples
    --------
    >>> extract_robust_extra(3) > -5.0
    True
    """
    import numpy as np

    from .geometry import T_from_pose
    from .modality.camera.endoscope import Endoscope, EndoscopeParams
    from .modality.camera.extract import MarkerTracker
    from .phantom import load_phantom

    phantom = load_phantom("stomach_wall")
    camera = Endoscope(EndoscopeParams(mode="image", appearance={"model": "lit"}), phantom, np.random.default_rng(0))
    cTo = T_from_pose([0.002, 0.001, 0.04], [math.pi, 0, 0])
    image, ideal = camera.acquire(cTo, 0.0).image, camera.acquire(cTo, 0.0, ideal=True)
    front = np.ones(len(ideal.points_px), bool)
    cost = {}
    for extraction in ("naive", "robust"):
        tracker = MarkerTracker(phantom, 0.0, None, extraction=extraction)
        tracker.extract(image, ideal.points_px, front)
        times = []
        for _ in range(frames):
            frame = image.copy()   # a new image: nothing of the last one's maps is reused
            t0 = time.perf_counter()
            tracker.extract(frame, None, None)
            tracker.visible_moments(frame, "lesion")
            times.append(time.perf_counter() - t0)
        cost[extraction] = statistics.median(times)
    return (cost["robust"] - cost["naive"]) * 1e3
