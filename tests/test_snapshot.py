"""``medvs snapshot`` writes what each device sees, and it is what the run measures first."""
import json
from pathlib import Path

import numpy as np
import pytest

from medvs.cli import main
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name, overrides", [("ibvs_4points", ["device.pixel_noise=0.5"]),
                                             ("flexible_endoscope", ["jacobian.source=model"])])
def test_snapshot_features_equal_the_first_logged_measurement(tmp_path, name, overrides):
    path = ROOT / "scenarios" / f"{name}.yaml"
    sets = [a for o in overrides for a in ("--set", o)]
    assert main(["snapshot", str(path), "--out", str(tmp_path / "snap"), *sets]) == 0
    info = json.loads((tmp_path / "snap" / "frame.json").read_text())
    dev = info["devices"]["device"]
    assert (tmp_path / "snap" / "view.png").stat().st_size > 1000
    for f in dev["files"]:
        assert (tmp_path / "snap" / f).is_file()
    s = np.concatenate([f["s"] for f in dev["features"]])
    L = np.vstack([f["L"] for f in dev["features"]])
    # Only the first logged measurement is compared: a second of the run holds it.
    sim = build(load_scenario(path, [*overrides, "run.duration=1"]), path.parent, str(path))
    log = run(sim)
    assert np.array_equal(s, log.s[0])  # same seed, same first acquisition: bit for bit
    assert L.shape == (len(s), 6) and np.all(np.isfinite(L))
    assert np.allclose(np.concatenate([f["s_star"] for f in dev["features"]]), log.s_star[0])


def test_snapshot_at_the_desired_pose_measures_s_star(tmp_path):
    path = ROOT / "scenarios" / "ibvs_4points.yaml"
    assert main(["snapshot", str(path), "--at", "desired", "--out", str(tmp_path / "d")]) == 0
    f = json.loads((tmp_path / "d" / "frame.json").read_text())["devices"]["device"]["features"][0]
    assert np.allclose(f["s"], f["s_star"], atol=1e-12) and np.allclose(f["e"], 0, atol=1e-12)


def test_a_device_with_nothing_to_show_gets_no_folder(tmp_path):
    """needle_steering_3dus: the probe writes its volume and views; the tip tracker has no picture or array."""
    path = ROOT / "scenarios" / "needle_steering_3dus.yaml"
    assert main(["snapshot", str(path), "--out", str(tmp_path / "s"), "--quiet"]) == 0
    info = json.loads((tmp_path / "s" / "frame.json").read_text())
    assert info["devices"]["tip"]["files"] == [] and not (tmp_path / "s" / "tip").exists()
    assert info["devices"]["probe"]["files"] and (tmp_path / "s" / "probe").is_dir()
