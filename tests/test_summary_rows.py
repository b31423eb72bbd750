"""The terminal summary of ``medvs run`` shows the rows that fit the run's task (docs/results.md).

Each kind of run is read from the shipped scenario's own ``medvs run`` output
(tests/shipped.py), as a user sees it.
"""
import contextlib
import csv
import doctest
import io
import math
import re

import pytest

from medvs.cli import main
import medvs.metrics.summary
from medvs.metrics.summary import run_task
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from shipped import SCENARIOS, shipped


def rows(stdout):
    """Row names of a printed summary (two-space indent, name, two or more spaces, value)."""
    return [m.group(1) for m in re.finditer(r"^  (\S.*?)  +\S", stdout, re.M) if "results in" not in m.group(0)]


def task(name, *overrides):
    path = SCENARIOS / f"{name}.yaml"
    sim = build(load_scenario(path, overrides), path.parent, str(path))
    return run_task(sim.layout, sim.robot, sim.controller, sim.stack.features)


@pytest.mark.parametrize("name, kind, moves", [
    ("quickstart", "positioning", True),
    ("endoscope_breathing", "positioning", True),          # tracking a moving target is positioning
    ("eye_to_hand_instrument", "positioning", False),      # the laparoscope's holder is not commanded
    ("slice_rods_ibvs", "positioning", False),             # the scanner is fixed in the world
    ("us_force_scanning", "scanning", True),
    ("us_force_pressing", "scanning", True),               # a force alone pins no place either
    ("needle_steering_3dus", "insertion", True),
    ("needle_duty_cycle_curvature", "sweep", True),
])
def test_each_shipped_kind_of_run_gets_its_task(name, kind, moves):
    assert task(name) == (kind, moves)


def test_the_rule_follows_what_the_scenario_declares():
    # A needle law told to hold a fixed duty cycle aims at nothing; one that steers aims.
    assert task("needle_steering_3dus", "controller.mode=fixed")[0] == "sweep"
    assert task("needle_duty_cycle_curvature", "controller.mode=feedback")[0] == "insertion"


def test_a_positioning_prints_its_pose_error_and_path():
    r = rows(shipped("quickstart").stdout)
    assert {"final pose error", "device path / straight line", "max retreat along viewing axis"} <= set(r)
    assert "targeting error, shaft angle" not in r


def test_a_scan_over_drifting_tissue_prints_no_pose_error():
    out = shipped("us_force_scanning").stdout
    assert "final pose error" not in rows(out) and "max retreat along viewing axis" not in rows(out)
    assert "device path / straight line" in rows(out)  # how far the probe went is the scan


def test_an_insertion_prints_its_targeting_error_and_needle():
    s = shipped("needle_steering_3dus")
    r = rows(s.stdout)
    assert {"targeting error, shaft angle", "shaft in tissue (start depth included) / tip path, spins"} <= set(r)
    assert "final pose error" not in r and "device path / straight line" not in r
    assert f"{s.metrics['targeting_error_mm']:.4g} mm" in s.stdout


def test_a_curvature_sweep_prints_no_targeting_error():
    s = shipped("needle_duty_cycle_curvature")
    r = rows(s.stdout)
    assert "targeting error, shaft angle" not in r and "final pose error" not in r
    assert "feature error ‖e‖ initial → final" not in r  # the distance to a marker nothing aims at
    # κ (1 − DC) from the needle's κ = 10 /m and the scenario's DC = 0.5
    assert re.search(r"duty cycle, κ \(1 − DC\) +0\.5, 5 /m", s.stdout)


def test_a_fixed_device_prints_no_path():
    for name in ("eye_to_hand_instrument", "slice_rods_ibvs"):
        r = rows(shipped(name).stdout)
        assert "device path / straight line" not in r and "max retreat along viewing axis" not in r
        assert "final pose error" in r


def test_the_compare_header_says_its_time_is_wall_time(tmp_path):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        code = main(["compare", str(SCENARIOS / "quickstart.yaml"), "--controllers", "p", "--jobs", "1",
                     "--set", "run.duration=0.2", "--out", str(tmp_path / "c")])
    assert code == 0
    assert re.search(r"steady window from 0\.1 s, \d+\.\d s wall time$", out.getvalue().splitlines()[0])


def _final_norms(folder, units):
    """‖e‖₂ of the last logged tick's e_* columns of timeseries.csv, per unit (``units``: column → factor)."""
    with open(folder / "timeseries.csv") as fh:
        last = list(csv.DictReader(fh))[-1]
    return {u: math.sqrt(sum((float(last[c]) * k) ** 2 for c in cols)) for u, (k, cols) in units.items()}


def test_a_scan_prints_its_feature_error_per_unit_labelled():
    s = shipped("us_force_scanning")  # a force (N) and two angles (rad): their sum has no unit
    r = rows(s.stdout)
    assert not {"convergence time", "settling time (2 %)", "feature error ‖e‖ initial → final",
                "RMS feature error"} & set(r)
    assert "feature error ‖e‖ in N: initial → final, RMS" in r
    assert "feature error ‖e‖ in deg: initial → final, RMS" in r
    # the final values are the norms of the log's last e, N apart from rad (shown in deg)
    with open(s.folder / "timeseries.csv") as fh:
        cols = [c for c in next(csv.reader(fh)) if c.startswith("e_") and c != "e_norm"]
    force = ["e_force_F"]  # the force sensor's one component
    assert set(force) < set(cols)
    want = _final_norms(s.folder, {"N": (1.0, force), "deg": (180 / math.pi, [c for c in cols if c not in force])})
    for unit, value in want.items():
        shown = re.search(rf"feature error ‖e‖ in {unit}: initial → final, RMS +\S+ → (\S+),", s.stdout).group(1)
        assert math.isclose(float(shown), value, rel_tol=5e-4, abs_tol=1e-12), (unit, shown, value)  # 4 digits


def test_a_single_unit_run_keeps_its_norm_rows():
    r = rows(shipped("quickstart").stdout)  # four points, normalised image coordinates only
    assert {"convergence time", "settling time (2 %)", "feature error ‖e‖ initial → final"} <= set(r)
    assert not [n for n in r if n.startswith("feature error ‖e‖ in ")]


def test_a_converged_force_press_keeps_its_convergence_time():
    r = rows(shipped("us_force_pressing").stdout)  # a scan by the rule, but it converges on its one unit
    assert "convergence time" in r and "feature error ‖e‖ initial → final" in r


def test_the_insertion_row_says_the_start_depth_is_in_it():
    s = shipped("needle_steering_3dus")
    r = s.metrics["robot_info"]
    assert r["insertion_mm"] > r["path_length_mm"]  # the shaft behind the start tip is counted, not walked
    assert re.search(r"shaft in tissue \(start depth included\) / tip path, spins +"
                     rf"{r['insertion_mm']:.4g} mm / {r['path_length_mm']:.4g} mm", s.stdout)


def test_run_tasks_example_runs_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    finder = doctest.DocTestFinder()
    test, = [t for t in finder.find(medvs.metrics.summary) if t.name.endswith(".run_task")]
    result = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE).run(test, out=lambda _: None)
    assert result.failed == 0 and result.attempted >= 4  # its imports, scenario and task
