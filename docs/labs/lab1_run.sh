#!/usr/bin/env bash
# Lab 1 — look-then-move vs PBVS vs IBVS (docs/labs/lab1_ltm_pbvs_ibvs.md).
#
# Runs every case of the lab with `medvs` (must be on PATH) using only --set
# overrides of the shipped scenarios, then prints the results tables in
# Markdown. Usage, from anywhere:
#
#   bash docs/labs/lab1_run.sh              # results in results/lab1/, tables on stdout
#   OUT=/tmp/lab1 NSEEDS=10 bash docs/labs/lab1_run.sh
#
# Environment: OUT (results folder, default results/lab1), SCN (folder of the
# shipped scenarios, default the repository's scenarios/), NSEEDS (noise runs
# per method, default 5). About 45 runs, 2-3 minutes on a laptop.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
SCN=${SCN:-$here/../../scenarios}
OUT=${OUT:-results/lab1}
NSEEDS=${NSEEDS:-5}
LAB=lab1_run.sh
. "$here/lab_common.sh"

# The look-then-move scenario ships with a robot kinematic-model error
# (15 %, 5° about x); PERFECT removes it wherever that error is not the subject.
PERFECT=(--set robot.kinematic_error.scale=0 --set "robot.kinematic_error.rotation_deg=[0,0,0]")
FOCAL=(--set device.calibration_error.focal_scale=0.1)
HANDEYE=(--set "mount.error.thetau_deg=[25,0,25]")
# (robot.type=ideal: pbvs.yaml and ibvs_4points.yaml have no robot section, and a
# robot section created by --set needs its type.)
KIN=(--set robot.type=ideal --set robot.kinematic_error.scale=0.15 --set "robot.kinematic_error.rotation_deg=[5,0,0]")
KIN_STRONG=(--set robot.type=ideal --set robot.kinematic_error.scale=0.5 --set "robot.kinematic_error.rotation_deg=[30,0,0]")

# 0. Baselines: no error at all (also used for the 2D / 3D motion row).
run ltm_base  look_then_move "${PERFECT[@]}"
run pbvs_base pbvs
run ibvs_base ibvs_4points

# 1. Sensor calibration: focal lengths +10 %, with a Euclidean reference
#    (desired.source=pose) and with a reference taught in the image (teach).
for src in pose teach; do
    run "ltm_focal_$src"  look_then_move "${PERFECT[@]}" "${FOCAL[@]}" --set desired.source=$src
    run "pbvs_focal_$src" pbvs           "${FOCAL[@]}" --set desired.source=$src
    run "ibvs_focal_$src" ibvs_4points   "${FOCAL[@]}" --set desired.source=$src
done

# 1b. Sensor calibration: hand-eye rotation error 25° about x and z (30 s for all).
run ltm_handeye  look_then_move "${PERFECT[@]}" "${HANDEYE[@]}" --set run.duration=30
run pbvs_handeye pbvs           "${HANDEYE[@]}" --set run.duration=30
run ibvs_handeye ibvs_4points   "${HANDEYE[@]}" --set run.duration=30

# 2. Robot calibration (kinematic model): mild (15 %, 5°) and strong (50 %, 30°).
run ltm_kin         look_then_move "${KIN[@]}"
run pbvs_kin        pbvs           "${KIN[@]}"
run ibvs_kin        ibvs_4points   "${KIN[@]}"
run ltm_kin_strong  look_then_move "${KIN_STRONG[@]}" --set run.duration=30
run pbvs_kin_strong pbvs           "${KIN_STRONG[@]}"
run ibvs_kin_strong ibvs_4points   "${KIN_STRONG[@]}"

# 3. Measurement noise: 1 px Gaussian on every dot, never stop early, several seeds.
#    (look_then_move.yaml lasts 12 s = 10 looks, the others 20 s.)
NOISE=(--set device.pixel_noise=1.0 --set run.stop_error=0)
for ((seed = 0; seed < NSEEDS; seed++)); do
    run "ltm_noise_$seed"  look_then_move "${PERFECT[@]}" "${NOISE[@]}" --set seed=$seed
    run "pbvs_noise_$seed" pbvs           "${NOISE[@]}" --set seed=$seed
    run "ibvs_noise_$seed" ibvs_4points   "${NOISE[@]}" --set seed=$seed
done

# 4. 2D motion: an off-centre start needing a 141° rotation (target loss?).
OFF=(--set "start.cMo.t_mm=[120,40,450]" --set "start.cMo.rpy_deg=[160,0,140]")
run ltm_offaxis  look_then_move "${PERFECT[@]}" "${OFF[@]}"
run pbvs_offaxis pbvs           "${OFF[@]}"
run ibvs_offaxis ibvs_4points   "${OFF[@]}"

# 5. Large displacements: pure rotations of 150° and 180° about the optical axis.
for a in 150 180; do
    ROT=(--set "start.cMo.t_mm=[0,0,300]" --set "start.cMo.rpy_deg=[180,0,$a]")
    run "ltm_rot$a"  look_then_move "${PERFECT[@]}" "${ROT[@]}"
    run "pbvs_rot$a" pbvs           "${ROT[@]}"
    run "ibvs_rot$a" ibvs_4points   "${ROT[@]}"
done

# 6. Look-then-move imaging only at the looks (1 Hz device, 1 s moves, no pause):
#    is the target lost during the blind move only, or also at the next look?
LOOKS=(--set device.rate_hz=1 --set controller.move_time=1 --set controller.settle_time=0)
run ltmlooks_kin_strong look_then_move "${KIN_STRONG[@]}" "${LOOKS[@]}" --set run.duration=30
run ltmlooks_offaxis    look_then_move "${PERFECT[@]}" "${OFF[@]}" "${LOOKS[@]}"

# ---------------------------------------------------------------------------
# Tables (standard-library Python: metrics.json and timeseries.csv of each run).
python3 - "$OUT" "$NSEEDS" <<'PY'
import csv, json, math, re, statistics, sys
from pathlib import Path

out, nseeds = Path(sys.argv[1]), int(sys.argv[2])
METHODS = [("ltm", "LtM"), ("pbvs", "PBVS"), ("ibvs", "IBVS")]


def metrics(name):
    p = out / name / "metrics.json"
    return json.loads(p.read_text()) if p.exists() else None


def image_and_path(name):
    """Max deviation of the dots' image paths from straight lines (px), closest
    approach of a dot to the image border (px), max deviation of the camera path
    from the start-end straight line (mm)."""
    folder = out / name
    txt = (folder / "scenario.resolved.yaml").read_text()
    W = int(re.search(r"^\s+width: (\d+)", txt, re.M).group(1))
    H = int(re.search(r"^\s+height: (\d+)", txt, re.M).group(1))
    rows = list(csv.DictReader(open(folder / "timeseries.csv")))
    dots = sorted({c[3:-2] for c in rows[0] if c.startswith("px_") and c.endswith("_u")})
    dev, margin = None, math.inf
    for d in dots:
        p = [(float(r[f"px_{d}_u"]), float(r[f"px_{d}_v"])) for r in rows if r[f"px_{d}_u"] != ""]
        if not p:
            continue
        margin = min(margin, min(min(u, W - 1 - u, v, H - 1 - v) for u, v in p))
        if len(p) < 2:  # a single logged tick: no path
            continue
        (ua, va), (ub, vb) = p[0], p[-1]
        L = math.hypot(ub - ua, vb - va) or 1.0
        dev = max(dev or 0.0, max(abs((u - ua) * (vb - va) - (v - va) * (ub - ua)) / L for u, v in p))
    cam = [tuple(1e3 * float(r[c]) for c in ("device_x", "device_y", "device_z")) for r in rows]
    a, b = cam[0], cam[-1]
    ab = [y - x for x, y in zip(a, b)]
    n = math.sqrt(sum(c * c for c in ab))
    if n < 1.0:  # start and end closer than 1 mm: no straight line to compare with
        return dev, margin, None
    pdev = 0.0
    for q in cam:
        aq = [y - x for x, y in zip(a, q)]
        cr = (aq[1] * ab[2] - aq[2] * ab[1], aq[2] * ab[0] - aq[0] * ab[2], aq[0] * ab[1] - aq[1] * ab[0])
        pdev = max(pdev, math.sqrt(sum(c * c for c in cr)) / n)
    return dev, margin, pdev


def f(x, digits=3):
    if x is None:
        return "—"
    if isinstance(x, float):
        if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e4):
            return f"{x:.1e}"
        return f"{x:.{digits}g}"
    return str(x)


CASES = [
    ("no error (baseline)", "base"),
    ("focal +10 %, Euclidean reference (pose)", "focal_pose"),
    ("focal +10 %, taught reference (teach)", "focal_teach"),
    ("hand-eye error 25° about x and z (30 s)", "handeye"),
    ("robot kinematic error 15 %, 5°", "kin"),
    ("robot kinematic error 50 %, 30°", "kin_strong"),
    ("off-centre start, 141° rotation", "offaxis"),
    ("pure rotation 150° about the optical axis", "rot150"),
    ("pure rotation 180° about the optical axis", "rot180"),
]
print("### Runs\n")
print("| case | method | status | t_conv (s) | final pose error (mm / deg) | path ratio | "
      "camera path off straight (mm) | max retreat (mm) | image paths off straight (px) | "
      "closest to border (px) |")
print("|---|---|---|---|---|---|---|---|---|---|")
EXTRA = {"kin_strong": [("LtM, images at looks only", "ltmlooks_kin_strong")],
         "offaxis": [("LtM, images at looks only", "ltmlooks_offaxis")]}
for label, case in CASES:
    for method, name in [(meth, f"{key}_{case}") for key, meth in METHODS] + EXTRA.get(case, []):
        m = metrics(name)
        if m is None:
            print(f"| {label} | {method} | (missing) |||||||| ")
            continue
        dev, margin, pdev = image_and_path(name)
        status = m["status"]
        if status == "target_lost":
            status += " at " + m["status_detail"].rsplit("at t = ", 1)[-1]
        print(f"| {label} | {method} | {status} | {f(m.get('convergence_time_s'))} | "
              f"{f(m.get('final_pose_error_mm'))} / {f(m.get('final_pose_error_deg'))} | "
              f"{f(m.get('path_ratio'), 4)} | {'—' if pdev is None else f'{pdev:.1f}'} | {m.get('max_retreat_mm') or 0.0:.1f} | {'—' if dev is None else f'{dev:.1f}'} | {margin:.0f} |")

print(f"\n### Measurement noise (1 px std, {nseeds} seeds; final pose at 12 s for LtM, 20 s for PBVS and IBVS)\n")
print("| method | final pose error mm: mean ± std (max) | final pose error deg: mean ± std (max) |")
print("|---|---|---|")
for key, method in METHODS:
    ms = [metrics(f"{key}_noise_{s}") for s in range(nseeds)]
    ms = [m for m in ms if m is not None]
    mm = [m["final_pose_error_mm"] for m in ms]
    dg = [m["final_pose_error_deg"] for m in ms]
    sd = (lambda x: statistics.stdev(x) if len(x) > 1 else 0.0)
    print(f"| {method} | {statistics.mean(mm):.2f} ± {sd(mm):.2f} ({max(mm):.2f}) | "
          f"{statistics.mean(dg):.2f} ± {sd(dg):.2f} ({max(dg):.2f}) |")
PY
