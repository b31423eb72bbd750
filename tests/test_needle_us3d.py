"""The robot-inserted needle seen in the 3D ultrasound volume, and the tip-frame target measured there.

Truth: the needle robot's own tip pose and path (medvs/robot/needle.py), the phantom's target sphere.
"""
import functools
import math

import numpy as np
import pytest

from medvs.feature.sensor.needle_target import NeedleTargetFeature
from medvs.feature.ultrasound.needle3d import NeedleUs3dFeature
from medvs.geometry import T_from_pose, exp_twist, inverse
from medvs.modality.sensor.needle_tracker import NeedleTipFrame
from medvs.modality.ultrasound.us3d import Us3d, Us3dParams, tube_surface
from medvs.phantom import load_phantom
from medvs.robot.needle import Needle, NeedleParams
from medvs.sim.world import Mounted, World

VOX = 0.001
# The shipped scenario's probe: on the gel's side face (x = +60 mm), x lateral = world z, y depth = −x.
wTc = np.eye(4)
wTc[:3, :3] = [[0, -1, 0], [0, 0, -1], [1, 0, 0]]
wTc[:3, 3] = [0.059, -0.0045, -0.045]
# The axis is the last 8 mm chord of the fitted shaft: it lags the tangent by 8 mm / 2R = 2.3° (R = 10 cm),
# and its ends, each within half a voxel, turn it by up to atan(1 mm / 8 mm) = 7.1°.
AXIS_DEG = 2.3 + 7.1
PARAMS = Us3dParams(width=0.09, depth=0.064, elevation=0.016, voxel_size=VOX, f_number=1.0, rate_hz=4)


@functools.lru_cache(maxsize=None)
def phantom():
    return load_phantom("needle_gel")


def inserted(mm, spins=()):
    """The needle 10 mm in through its guide, then ``mm`` more at 2 mm/s, spun by ``angle`` at ``at_mm`` for
    each ``(at_mm, angle)`` of ``spins`` (a spin of π first turns the deflection from world +y to −y)."""
    r = Needle(NeedleParams(radius_of_curvature=0.1, start_depth=0.01), T_from_pose([0, 0, -0.01], [math.pi, 0, 0]),
               0.01)
    at = {int(round(a / 0.02)): angle for a, angle in spins}
    for k in range(int(round(mm / 0.02))):
        if k in at:                                   # spin in place, within the 20π rad/s limit
            n = math.ceil(abs(at[k]) / (0.01 * 20 * math.pi))
            for _ in range(n):
                r.command(np.array([0.0, at[k] / (n * 0.01)]))
                r.advance(0.01)
        r.command(np.array([0.002, 0.0]))
        r.advance(0.01)
    return r


def world_of(robot):
    return World({"needle": robot}, {"probe": Mounted("world", wTc)}, Mounted("world", np.eye(4)))


def volume(robot, t=1.0):
    probe = Us3d(PARAMS, phantom(), np.random.default_rng(0))
    w = world_of(robot)
    return probe, probe.acquire(w.poses("probe", t)[1], t, instruments=w.instruments("probe"))


def feature(**kw):
    return NeedleUs3dFeature(NeedleUs3dFeature.Params(target="target", entry=[1, 0, 0], threshold=215, **kw),
                             phantom())


def test_world_gives_the_needle_shaft_in_the_device_frame():
    r = inserted(20.0)
    ins = world_of(r).instruments("probe")
    assert len(ins) == 1
    cTw = inverse(wTc)
    # The shaft ends at the tip, its first point 10 mm straight above the start tip (the guide).
    np.testing.assert_allclose(ins[0].points[-1], (cTw @ r.wTe)[:3, 3], atol=1e-15)
    np.testing.assert_allclose(ins[0].tip, cTw @ r.wTe, atol=1e-15)
    np.testing.assert_allclose(wTc[:3, :3] @ ins[0].points[0] + wTc[:3, 3], [0, 0, 0], atol=1e-15)
    # Consecutive points no more than the polyline step apart along the path (0.5 mm + one 0.02 mm tick).
    gaps = np.linalg.norm(np.diff(ins[0].points[1:], axis=0), axis=1)
    assert gaps.max() < 0.00052


def test_tube_is_closed_and_its_normals_point_out():
    P = np.c_[np.zeros(30), np.zeros(30), np.linspace(0, 0.03, 30)]
    P[:, 0] = 0.1 - np.sqrt(0.1 ** 2 - P[:, 2] ** 2)      # an arc of 10 cm radius
    V, F, N = tube_surface(P, 0.0005)
    edges = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert set(counts.tolist()) == {2}                      # every edge shared by two faces: closed
    centre = V[F].mean(1)
    side = np.arange(len(F)) < (len(P) - 1) * 8 * 2
    # A side face's normal points away from the centre line (its nearest point).
    near = P[np.argmin(np.linalg.norm(centre[side][:, None] - P[None], axis=2), axis=1)]
    assert np.all(np.einsum("ij,ij->i", N[side], centre[side] - near) > 0)


def test_the_needle_is_in_the_label_volume_a_bright_line_with_its_shadow():
    r = inserted(30.0)
    probe, f = volume(r)
    lab, b = f.image("labels"), f.image("bmode")
    ins = f.instruments[0]
    assert (lab == f.instrument_label).sum() > 10
    # The voxels along the shaft inside the box, its axis (truth) in voxels.
    uvw = f.to_voxels(ins.points)
    inside = (uvw[:, 0] > 1) & (uvw[:, 0] < f.shape[2] - 2)
    u, v, w = np.rint(uvw[inside]).T.astype(int)
    # Bright: the brightest voxel of the column over the axis (its upper wall's echo) is near white.
    crest = np.array([b[wi, vi - 2:vi + 1, ui].max() for ui, vi, wi in zip(u, v, w)])
    assert np.median(crest) >= 230
    # Shadow: under the steel (attenuation 20 dB/cm/MHz, |R| = 0.93 at each wall) the column is black,
    # where the same depths beside the needle (5 mm off in elevation) keep the speckle.
    under = np.array([b[wi, vi + 2:vi + 5, ui].mean() for ui, vi, wi in zip(u, v, w)])
    beside = np.array([b[np.clip(wi + 5, 0, f.shape[0] - 1), vi + 2:vi + 5, ui].mean() for ui, vi, wi in zip(u, v, w)])
    assert np.median(under) < 20 < 80 < np.median(beside)
    # A probe that is not told about instruments (the desired view) shows none.
    g = probe.acquire(f.cTo, 0.0)
    assert g.instruments is None and not (g.image("labels") == f.instrument_label).any()


@pytest.mark.parametrize("source", ["image", "labels"])
# An arc in the probe's elevation plane (the shaft normal to the beam); then one that turns a quarter turn
# at 25 mm, the shaft tilting towards the probe by 17° at its tip (its echo weaker).
@pytest.mark.parametrize("mm,spins", [(20.0, [(0.0, math.pi)]), (55.0, [(0.0, math.pi), (25.0, -math.pi / 2)])])
def test_tip_found_in_the_volume_within_one_voxel(mm, spins, source):
    r = inserted(mm, spins)
    _, f = volume(r)
    p, d, R = feature(source=source).needle(f)
    tip = f.instruments[0].tip
    assert np.linalg.norm(p - tip[:3, 3]) < VOX
    assert math.degrees(math.acos(min(1.0, d @ tip[:3, 2]))) < AXIS_DEG
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R[:, 2], d)


def test_target_in_the_tip_frame_matches_the_ideal_tracker():
    r = inserted(55.0, [(0.0, math.pi), (25.0, -math.pi / 2)])
    _, f = volume(r)
    s, _ = feature().measure(f)
    ideal, _ = NeedleTargetFeature(NeedleTargetFeature.Params(marker="target"), phantom()).measure(
        NeedleTipFrame(0.0, inverse(r.wTe), np.zeros(3)))
    # Bound: the tip's voxel, plus the axis error (AXIS_DEG) over the target's distance, plus the
    # centroid's half voxel.
    bound = VOX + math.radians(AXIS_DEG) * np.linalg.norm(ideal) + VOX / 2
    assert np.linalg.norm(s - ideal) < bound, (s, ideal)


def test_desired_view_gives_the_target_at_the_tip():
    probe = Us3d(PARAMS, phantom(), np.random.default_rng(0))
    s, X = feature().measure(probe.acquire(inverse(wTc), 0.0))
    assert not s.any()
    np.testing.assert_array_equal(feature().interaction(X)[:, :3], -np.eye(3))


def test_interaction_is_the_finite_difference_of_the_tip_motion():
    # s = Rᵀ (c − p) with the tip frame (R, p) moved by the tip twist ξ (tip frame), the target c fixed:
    # ṡ = L ξ, L = [−I₃ | [s]×]. A sign error in either block is caught at 1e-6 of it.
    rng = np.random.default_rng(3)
    c = np.array([0.012, -0.009, -0.08])
    wTe = inserted(40.0, [(20.0, 1.0)]).wTe
    s = (inverse(wTe) @ np.append(c, 1.0))[:3]
    L = feature().interaction(s)
    for _ in range(5):
        xi = rng.normal(size=6)
        h = 1e-6
        sp = (inverse(wTe @ exp_twist(xi, h)) @ np.append(c, 1.0))[:3]
        sm = (inverse(wTe @ exp_twist(xi, -h)) @ np.append(c, 1.0))[:3]
        np.testing.assert_allclose((sp - sm) / (2 * h), L @ xi, rtol=0, atol=1e-9)


def test_same_time_same_volume_same_tip():
    r = inserted(30.0)
    a = feature().measure(volume(r)[1])[0]
    b = feature().measure(volume(r)[1])[0]
    np.testing.assert_array_equal(a, b)
