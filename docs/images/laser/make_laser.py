"""Figures of docs/laser.md: paper 004's Fig. 7 (image paths by stage) and Fig. 8 (laser depth), from medvs runs.

Run from the repository root: ``python docs/images/laser/make_laser.py``.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
MEDVS = str(Path(sys.executable).with_name("medvs"))
RUNS = {"good": "laser_switching_ibvs", "badcalib": "laser_switching_ibvs_badcalib", "180": "laser_switching_ibvs_180"}
COLORS = {"1B": "tab:orange", "1A": "tab:blue", "2": "tab:green", "3": "tab:red"}


def _run(name, out):
    subprocess.run([MEDVS, "run", str(ROOT / "scenarios" / f"{name}.yaml"), "--out", str(out), "--quiet"], check=True)
    rows = list(csv.DictReader(open(out / "timeseries.csv")))
    cols = {k: np.array([float(r[k]) if r[k] not in ("", "nan") else np.nan for r in rows]) for k in rows[0]}
    return cols, json.loads((out / "metrics.json").read_text())


def _stage_of(t, switches):
    """The stage at each time of ``t``, from the law's switching times."""
    out = np.empty(len(t), dtype=object)
    for sw in switches:
        out[t >= sw["t"] - 1e-9] = sw["stage"]
    return out


def trajectories(cols, metrics, title, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stage = _stage_of(cols["t"], metrics["controller_info"]["stages"])
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    for name in ["P1", "P2", "P3", "P4", "spot"]:
        u, v = cols[f"px_{name}_u"], cols[f"px_{name}_v"]
        for st, c in COLORS.items():
            k = stage == st
            ax.plot(np.where(k, u, np.nan), np.where(k, v, np.nan), "-" if name != "spot" else ":", color=c, lw=1.6,
                    label=st if name == "P1" else None)
        ok = np.flatnonzero(np.isfinite(u))
        if ok.size:
            ax.plot(u[ok[0]], v[ok[0]], "o", mfc="none", color="k", ms=6)
            ax.plot(u[ok[-1]], v[ok[-1]], "x", color="k", ms=7)
            ax.annotate(name, (u[ok[-1]], v[ok[-1]]), xytext=(4, 4), textcoords="offset points", fontsize=8)
    ax.plot([], [], ":", color="grey", label="laser spot")
    ax.set_xlim(0, 640), ax.set_ylim(480, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)"), ax.set_ylabel("v (px)")
    ax.set_title(title, fontsize=10)
    ax.legend(title="stage", fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def depth(runs, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for (label, (cols, _m)), c in zip(runs.items(), ("tab:blue", "tab:red", "tab:green")):
        ax.plot(cols["t"], cols["laser_Z_hat"] * 1e3, "-", color=c, label=f"{label}: triangulated")
        ax.plot(cols["t"], cols["laser_Z"] * 1e3, "--", color=c, lw=1, label=f"{label}: ray-cast truth")
    ax.set_xlabel("t (s)"), ax.set_ylabel("depth of the laser spot (mm)")
    ax.set_title("Laser depth estimate against the truth (paper 004, Fig. 8)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main():
    with tempfile.TemporaryDirectory() as tmp:
        runs = {k: _run(name, Path(tmp) / k) for k, name in RUNS.items()}
    titles = {"good": "good calibration", "badcalib": "bad calibration (Table I)", "180": "180° about the optical axis"}
    for k, (cols, m) in runs.items():
        trajectories(cols, m, f"{RUNS[k]}: {titles[k]}\n○ start, × end; solid corners, dotted spot", HERE / f"traj_{k}.png")
    depth({k: runs[k] for k in ("good", "badcalib")}, HERE / "depth.png")


if __name__ == "__main__":
    main()
