"""Depths and planes in L come from the truth, the desired pose or an estimate, as the feature says."""
import numpy as np
import pytest

from medvs.geometry import T_from_pose
from medvs.scenario.load import validate_scenario
from medvs.sim.build import build
from scenarios_util import BASE, merge

START = T_from_pose([0.02, -0.01, 0.42], [np.pi - 0.2, 0.15, 0.3])


def _interaction(feature, noise=0.0, phantom="planar_4dots"):
    scn = validate_scenario(merge(BASE, {"phantom": phantom, "features": [feature],
                                         "device": {"pixel_noise": noise}}), "<test>")
    sim = build(scn)
    f = sim.stack.features[0]
    frame = sim.device.acquire(START, 0.0)
    s, data = f.measure(frame)
    return f, sim, frame, s, f.interaction(data)


def test_point_depth_desired_is_the_constant_depth_at_the_desired_pose():
    from medvs.feature.camera.point import point_interaction

    markers = ["P1", "P2", "P3", "P4"]
    f, sim, frame, s, L = _interaction({"type": "point", "markers": markers, "depth": "desired"})
    cdTo = sim.scenario.desired.cMo.T()
    Z_star = sim.phantom.points @ cdTo[2, :3] + cdTo[2, 3]
    assert np.allclose(L, point_interaction(s[0::2], s[1::2], Z_star), rtol=1e-12)
    ideal = point_interaction(s[0::2], s[1::2], frame.points_depth)
    assert not np.allclose(L, ideal, rtol=1e-3)  # the depths differ at the start pose: not the truth


@pytest.mark.parametrize("source", ["ideal", "desired", "pnp"])
def test_moment_plane_source(source):
    feature = {"type": "moment_centroid", "marker": "lesion", "plane": source}
    f, sim, frame, s, L = _interaction(feature, noise=0.3 if source == "pnp" else 0.0, phantom="liver")
    truth = _interaction({**feature, "plane": "ideal"}, phantom="liver")[4]
    if source == "ideal":
        assert np.allclose(L, truth)
    else:  # another pose: the translation columns (which carry 1/Z) differ from the truth's
        assert not np.allclose(L[:, :3], truth[:, :3], rtol=1e-4)
        assert np.allclose(L[:, :3], truth[:, :3], rtol=0.5)  # but a plane of the same patch, not nonsense
