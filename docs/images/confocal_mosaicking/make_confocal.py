"""Figures of docs/scenarios/confocal_mosaicking.md: both mosaics and both scan paths, robot alone and VS.

Run from the repository root: ``python docs/images/confocal_mosaicking/make_confocal.py``.
"""
from __future__ import annotations

from functools import partial
from pathlib import Path

from medvs.modality.confocal.mosaic import plot_mosaic, plot_paths, scan
from medvs.report.video import video_frame
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[2] / "scenarios" / "confocal_mosaicking.yaml"
RUNS = {"robot alone": ["controller.lambda=0", "controller.ki=0"], "VS (feedforward + PI)": []}


def _scan(overrides):
    sim = build(load_scenario(SCENARIO, overrides), SCENARIO.parent, str(SCENARIO))
    log = run(sim)
    d = sim.reference
    return scan(d.modality, log, d.name, d.frame_star, partial(video_frame, log, d))


def main():
    scans = [(label, _scan(o)) for label, o in RUNS.items()]
    plot_mosaic(scans, "confocal_mosaicking: mosaics of a spiral on drifting tissue", HERE / "mosaics.png")
    plot_paths(scans, "confocal_mosaicking: where the probe was on the tissue", HERE / "paths.png")


if __name__ == "__main__":
    main()
