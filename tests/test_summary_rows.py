"""The terminal summary of ``medvs run`` shows the rows that fit the run's task (docs/results.md).

Each kind of run is read from the shipped scenario's own ``medvs run`` output
(tests/shipped.py), as a user sees it.
"""
import contextlib
import io
import re

import pytest

from medvs.cli import main
from medvs.metrics.summary import run_task
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from shipped import SCENARIOS, shipped


def rows(stdout):
    """Row names of a printed summary (two-space indent, name, two or more spaces, value)."""
    return [m.group(1) for m in re.finditer(r"^  (\S.*?)  +\S", stdout, re.M) if "results in" not in m.group(0)]


def task(name, *overrides):
    path = SCENARIOS / f"{name}.yaml"
    return run_task(build(load_scenario(path, overrides), path.parent, str(path)))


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
    assert {"targeting error, shaft angle", "insertion / needle path, spins"} <= set(r)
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
