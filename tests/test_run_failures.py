"""Trouble at run time ends the run with a named status, and the outputs stay valid."""
import json
from pathlib import Path

import numpy as np

from medvs.cli import main
from medvs.feature.camera.point import PointFeature
from scenarios_util import simulate

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "scenarios" / "quickstart.yaml"


def strict_json(path):
    def refuse(name):
        raise AssertionError(f"{name} in {path}")

    return json.loads(Path(path).read_text(), parse_constant=refuse)


def test_an_exception_inside_a_component_is_status_error(monkeypatch):
    calls = {"n": 0}
    real = PointFeature.interaction

    def failing(self, data):
        calls["n"] += 1
        if calls["n"] > 5:
            raise RuntimeError("OpenCV(5.1) assertion failed\nin some function")
        return real(self, data)

    monkeypatch.setattr(PointFeature, "interaction", failing)
    log, _ = simulate()
    assert log.status == "error"
    assert "RuntimeError" in log.status_detail and "\n" not in log.status_detail
    assert log.n >= 3 and np.all(np.isfinite(log.e))


def test_a_diverging_run_writes_valid_metrics(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["run", str(QUICK), "--out", str(out), "--quiet", "--set", "controller.lambda=1e308",
               "--set", "run.divergence_factor=1e300"])
    assert rc == 0, capsys.readouterr().err
    m = strict_json(out / "metrics.json")
    assert m["status"] == "diverged"
    assert "nan" not in (out / "timeseries.csv").read_text().lower()
    assert "inf" not in (out / "timeseries.csv").read_text().lower()
