"""The pose-estimation spread against distance, as in Table 1 of Palmieri et al. (2012).

A camera looks straight down at the ICaRo target (phantoms/icaro_target.yaml)
from a depth ``z``. One image is taken, the target is moved by a 7 mm step
along each of its axes (the paper's micrometric stage), and 100 images are
taken after the step; each gives a pose by PnP on the four circles'
centroids, which carry the endoscope's pixel noise. The displacement is
the difference between each pose after and the pose before, in the target's
own frame. Its spread follows from the linearised PnP least squares: on a
square seen face-on, the Jacobian of the pixels is homogeneous in depth (the
columns of tx, ty and θz scale as 1/z, those of tz, θx and θy as 1/z²), so
``σ_x, σ_y ∝ z`` and ``σ_z ∝ z²`` exactly in the linear regime.

Examples
--------
>>> r = step_spread(0.15, n=20)
>>> bool(abs(r["mean_mm"][0] - 7.0) < 0.1), r["samples_mm"].shape
(True, (20, 3))
"""
from __future__ import annotations

import numpy as np

__all__ = ["step_spread", "table1", "PAPER_TABLE1", "INTRINSICS", "PIXEL_NOISE"]

#: The camera of the ICaRo scenarios (scenarios/icaro_pbvs_vs_ibvs.yaml).
INTRINSICS = {"fx": 600.0, "fy": 600.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480}
#: The std (px) of a circle's centroid in those scenarios. 0.012 px would give the paper's σ_x at 500 mm,
#: 0.028 px its σ_z (the paper's pattern is smaller relative to z than this one): a value between.
PIXEL_NOISE = 0.02
#: Table 1 of the paper: depth (mm) → mean and std (mm) of the measured 7 mm step along x, y, z.
PAPER_TABLE1 = {500: {"mean": (7.021, 7.081, 6.710), "std": (0.007, 0.009, 0.134)},
                150: {"mean": (6.967, 7.108, 6.810), "std": (0.001, 0.001, 0.007)}}


def step_spread(depth, step=(0.007, 0.007, 0.007), n=100, pixel_noise=PIXEL_NOISE, seed=0):
    """The measured step, ``n`` times, from PnP on the ICaRo target seen face-on at ``depth``.

    Parameters
    ----------
    depth : float
        Distance from the camera to the target's top face before the step (m).
    step : sequence of 3 float
        The step of the target along its own x, y, z (m); +z comes towards the camera.
    n : int
        Images after the step.
    pixel_noise : float
        Std of the Gaussian noise on each circle's centroid (px).
    seed : int
        Seed of the noise.

    Returns
    -------
    dict
        ``samples_mm`` (n, 3): the measured steps in the target frame (mm);
        ``mean_mm``, ``std_mm`` (3,); ``depth_after`` (m), the depth after the step.
    """
    from ..geometry import T_from_pose, inverse
    from ..modality.camera.endoscope import Endoscope, EndoscopeParams
    from ..phantom import load_phantom

    cam = Endoscope(EndoscopeParams(intrinsics=INTRINSICS, pixel_noise=pixel_noise, check_occlusion=False),
                    load_phantom("icaro_target"), np.random.default_rng(seed))
    before = T_from_pose([0.0, 0.0, depth], [np.pi, 0.0, 0.0])  # looking straight down at the top face
    after = before @ T_from_pose(list(step), [0.0, 0.0, 0.0])
    pose0 = cam.acquire(before, 0.0).pose("pnp")
    oTc0 = inverse(pose0)
    samples = np.array([(oTc0 @ cam.acquire(after, 0.0).pose("pnp"))[:3, 3] for _ in range(n)]) * 1e3
    return {"samples_mm": samples, "mean_mm": samples.mean(axis=0), "std_mm": samples.std(axis=0, ddof=1),
            "depth_after": float(after[2, 3])}


def table1(n=100, pixel_noise=PIXEL_NOISE, seed=0):
    """medvs's Table 1: :func:`step_spread` at the paper's two depths, 500 and 150 mm.

    Returns
    -------
    dict
        Depth (mm) → the :func:`step_spread` result.

    Examples
    --------
    >>> t = table1(n=10)
    >>> sorted(t), bool(t[500]["std_mm"][2] > t[150]["std_mm"][2])
    ([150, 500], True)
    """
    return {d: step_spread(d * 1e-3, n=n, pixel_noise=pixel_noise, seed=seed) for d in (500, 150)}
