#!/usr/bin/env bash
# Lab 5 — camera and hand-eye calibration (docs/labs/lab5_calibration.md).
#
# Calibrates lab 1's endoscope twice with `medvs calibrate` (as shipped, then with
# a distorted lens and an offset mount), runs lab 1's PBVS and IBVS with what
# each calibration estimated (its overrides.txt), with the truth and with a
# believed pinhole, then prints the results tables in Markdown. Usage, from anywhere:
#
#   bash docs/labs/lab5_run.sh               # results in results/lab5/, tables on stdout
#   OUT=/tmp/lab5 bash docs/labs/lab5_run.sh
#
# Environment: OUT (results folder, default results/lab5), SCN (folder of the
# shipped scenarios, default the repository's scenarios/), MEDVS_PYTHON (the
# Python interpreter that can `import medvs`, for the tables; default python3).
# 2 calibrations and 9 runs, about 1 minute on two cores.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
SCN=${SCN:-$here/../../scenarios}
OUT=${OUT:-results/lab5}
PY=${MEDVS_PYTHON:-python3}
LAB=lab5_run.sh
. "$here/lab_common.sh"
"$PY" -c "import medvs" 2>/dev/null || { echo "lab5_run.sh: $PY cannot import medvs (set MEDVS_PYTHON)" >&2; exit 1; }

# The lens and mount of part (b): barrel distortion (4.4 mm of final error if ignored, see
# the page) and a hand-eye pose 37 mm and 15° from the identity.
LENS=(--set "device.distortion=[-0.25,0.08,0.001,-0.002,0]" --set "mount.eMc.t_mm=[10,-20,30]"
      --set "mount.eMc.rpy_deg=[5,-8,12]")

# cal NAME [--set ...]: medvs calibrate of lab 1's endoscope into $OUT/NAME
cal() {
    local name=$1
    shift
    echo "+ medvs calibrate pbvs.yaml --out $OUT/$name $*" >&2
    medvs calibrate "$SCN/pbvs.yaml" --out "$OUT/$name" --force --quiet "$@"
}

# (a) Lab 1's endoscope as shipped (a pinhole, eMc the identity).
cal cal_lab1
mapfile -t A < "$OUT/cal_lab1/overrides.txt"
# (b) The same endoscope with a distorted lens and an offset mount.
cal cal_lens "${LENS[@]}"
mapfile -t B < "$OUT/cal_lens/overrides.txt"

for m in pbvs ibvs_4points; do
    k=${m%%_*}
    run "${k}_lab1_calibrated" "$m" "${A[@]/#/--set=}"
    run "${k}_lens_truth"      "$m" "${LENS[@]}"
    run "${k}_lens_pinhole"    "$m" "${LENS[@]}" --set "device.believed.distortion=[0,0,0,0,0]"
    run "${k}_lens_calibrated" "$m" "${LENS[@]}" "${B[@]/#/--set=}"
done
# Lab 1's pbvs_calibration_error: the same true endoscope as pbvs.yaml (its focal +10 % and 25° are
# only believed), so (a) is its calibration; the overrides replace both given errors.
run pbvs_error_calibrated pbvs_calibration_error "${A[@]/#/--set=}"

# ---------------------------------------------------------------------------
"$PY" - "$OUT" "$here" <<'PY'
import sys
from pathlib import Path

import yaml

out = Path(sys.argv[1])
sys.path.insert(0, sys.argv[2])
from lab_tables import fmt, metrics  # noqa: E402

print("### Calibrations\n")
print("| endoscope | views | RMS (px) | fx | fy | cx (px) | cy (px) | k1 | k2 | hand-eye Tsai (deg / mm) "
      "| hand-eye Park (deg / mm) |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for label, name in [("(a) lab 1's, pinhole", "cal_lab1"), ("(b) distorted lens, offset mount", "cal_lens")]:
    r = yaml.safe_load((out / name / "calibration.yaml").read_text())
    e, est, tr = r["errors"], r["estimated"], r["truth"]
    he = {m: f"{v['rotation_deg']:.3f} / {v['translation_mm']:.2f}" for m, v in e["hand_eye"].items()}
    print(f"| {label} | {r['views']['board_found']} | {r['reprojection_rms_px']:.3f} | "
          f"{est['fx']:.2f} ({e['fx_percent']:+.3f} %) | {est['fy']:.2f} ({e['fy_percent']:+.3f} %) | "
          f"{e['cx_px']:+.2f} | {e['cy_px']:+.2f} | {est['distortion'][0]:.4f} (true {tr['distortion'][0]:g}) | "
          f"{est['distortion'][1]:.4f} (true {tr['distortion'][1]:g}) | {he['tsai']} | {he['park']} |")

print("\n### Servoing with the calibrated values (Euclidean reference, desired.source = pose)\n")
print("| case | method | status | t_conv (s) | final pose error (mm / deg) | path ratio |")
print("|---|---|---|---|---|---|")
CASES = [("(a) lab 1's endoscope, calibrated", "lab1_calibrated"),
         ("(b) lens known exactly", "lens_truth"),
         ("(b) lens believed a pinhole", "lens_pinhole"),
         ("(b) lens calibrated", "lens_calibrated")]


def row(label, method, name):
    m = metrics(out, name)
    if m is None:
        print(f"| {label} | {method} | (missing) |||| ")
        return
    print(f"| {label} | {method} | {m['status']} | {fmt(m.get('convergence_time_s'))} | "
          f"{fmt(m['final_pose_error_mm'])} / {fmt(m['final_pose_error_deg'])} | {fmt(m.get('path_ratio'), 4)} |")


for label, case in CASES:
    for key, method in (("pbvs", "PBVS"), ("ibvs", "IBVS")):
        row(label, method, f"{key}_{case}")
row("(a) lab 1's pbvs_calibration_error (focal +10 %, hand-eye 25° given), calibrated", "PBVS",
    "pbvs_error_calibrated")
PY
