#!/usr/bin/env bash
# Lab 4 — needle steering and slice registration (docs/labs/lab4_needle_slice.md).
#
# Runs every case of the lab with `medvs` (must be on PATH) using only --set
# overrides of the shipped scenarios, asks the library for the pose-from-rods
# checks, then prints the results tables in Markdown. Usage, from anywhere:
#
#   bash docs/labs/lab4_run.sh               # results in results/lab4/, tables on stdout
#   OUT=/tmp/lab4 bash docs/labs/lab4_run.sh
#
# Environment: OUT (results folder, default results/lab4), SCN (folder of the
# shipped scenarios, default the repository's scenarios/), MEDVS_PYTHON (the
# Python interpreter that can `import medvs`, default python3). About 30 runs,
# 2 minutes on two cores (the steering runs measure the tip in 3D ultrasound volumes).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
SCN=${SCN:-$here/../../scenarios}
OUT=${OUT:-results/lab4}
PY=${MEDVS_PYTHON:-python3}
LAB=lab4_run.sh
. "$here/lab_common.sh"
"$PY" -c "import medvs" 2>/dev/null || { echo "lab4_run.sh: $PY cannot import medvs (set MEDVS_PYTHON)" >&2; exit 1; }

# (a) How many rods fix a pose, and how noise on the points becomes pose error: the N-localizer's
#     nine rods, subsets of them, all-parallel rods; then 200 noisy trials per noise level.
echo "+ $PY (pose from rods)" >&2
"$PY" - > "$OUT/rods.md" <<'PY'
import numpy as np
from medvs.feature.ultrasound.points import rod_axis
from medvs.geometry import T_from_pose, inverse
from medvs.geometry.rods import pose_from_n_localizer, pose_from_rods
from medvs.phantom import load_phantom

ph = load_phantom("n_localizer")
names = [m.name for m in ph.spec.meshes]
meshes = dict(zip(names, (m for m, _ in ph.meshes())))
rods = [n for n in names if n[0] == "n" and n[-1] in "adb"]
axes = [rod_axis(meshes[n])[:2] for n in rods]
P0, D = np.array([a[0] for a in axes]), np.array([a[1] for a in axes])
sTf = T_from_pose([0.004, -0.003, 0.0], [0.1, -0.08, 0.12])     # the fiducial frame in the slice frame


def crossings(sTf, idx):
    R, t = sTf[:3, :3], sTf[:3, 3]
    p, d = P0[idx] @ R.T + t, D[idx] @ R.T
    return p[:, :2] - (p[:, 2] / d[:, 2])[:, None] * d[:, :2]


def err(T):
    dT = inverse(sTf) @ T
    ang = np.degrees(np.arccos(np.clip((np.trace(dT[:3, :3]) - 1) / 2, -1, 1)))
    return np.linalg.norm(dT[:3, 3]) * 1e3, ang


print("| rods | status | rank | translation error (mm) | rotation error (deg) |")
print("|---|---|---|---|---|")
for label, idx in [("all nine", list(range(9))), ("five (n1 and two of n2)", [0, 1, 2, 3, 4]),
                   ("four", [0, 1, 3, 4]), ("three", [0, 1, 3]),
                   ("the six parallel ones (no diagonal)", [i for i, n in enumerate(rods) if n[-1] in "ab"])]:
    idx = np.array(idx)
    r = pose_from_rods(crossings(sTf, idx), P0[idx], D[idx], init=T_from_pose([0, 0, 0], [0, 0, 0]))
    e = err(r.sTf) if r.sTf is not None else ("—", "—")
    print(f"| {label} | {r.status} | {r.rank} | {e[0] if isinstance(e[0], str) else f'{e[0]:.2e}'} | "
          f"{e[1] if isinstance(e[1], str) else f'{e[1]:.2e}'} |")

print()
print("| point noise σ (mm) | translation error (mm, RMS of 200 trials) | rotation error (deg, RMS) |")
print("|---|---|---|")
rng = np.random.default_rng(0)
q0 = crossings(sTf, np.arange(9))
for sigma in (0.05, 0.1, 0.2, 0.4):
    e = np.array([err(r.sTf) for r in (pose_from_rods(q0 + rng.normal(0, sigma * 1e-3, q0.shape), P0, D)
                                        for _ in range(200)) if r.sTf is not None])
    print(f"| {sigma} | {np.sqrt((e[:, 0] ** 2).mean()):.3f} | {np.sqrt((e[:, 1] ** 2).mean()):.3f} |")
PY

# (b) Slice registration by IBVS and by look-then-move.
run ibvs_image      slice_rods_ibvs
run ibvs_ideal      slice_rods_ibvs --set features.0.source=ideal
run ibvs_thick      slice_rods_ibvs --set devices.ct.thickness_mm=6
run ltm_shipped     slice_rods_look_then_move
run ltm_nloc        slice_rods_look_then_move --set features.0.method=n_localizer
run ltm_exact_robot slice_rods_look_then_move --set robots.arm.kinematic_error.scale=0 \
    --set "robots.arm.kinematic_error.rotation_deg=[0,0,0]"
run ltm_strong      slice_rods_look_then_move --set robots.arm.kinematic_error.scale=0.5 \
    --set "robots.arm.kinematic_error.rotation_deg=[20,0,0]" --set run.duration=20

# (c) Duty cycle against curvature: fixed DC, 60 mm at 2 mm/s.
for dc in 0 0.25 0.5 0.75 0.9 1; do
    run "dc_$dc" needle_duty_cycle_curvature --set controller.duty_cycle=$dc
done

# (d) Steering with a curvature known to ±30 %: feedback against open loop.
for kr in 70 100 130; do
    run "steer_fb_$kr" needle_steering_3dus --set controller.radius_of_curvature_mm=$kr
    run "steer_ol_$kr" needle_steering_3dus --set controller.radius_of_curvature_mm=$kr --set controller.mode=open_loop
done

# ---------------------------------------------------------------------------
# Tables (metrics.json; the tip paths of timeseries.csv fitted with medvs's fit_circle).
"$PY" - "$OUT" "$here" <<'PY'
import csv, sys
from pathlib import Path

import numpy as np
from medvs.robot.needle import fit_circle

out = Path(sys.argv[1])


sys.path.insert(0, sys.argv[2])
from lab_tables import fmt as f, metrics  # noqa: E402


def m(name):
    return metrics(out, name)


print("### (a) How many rods fix a pose\n")
print((out / "rods.md").read_text())
print("### (b) Slice registration\n")
print("| case | status | time (s) | looks | final error (mm, deg) |")
print("|---|---|---|---|---|")
for label, name in [("IBVS, points from the rendered slice (shipped)", "ibvs_image"),
                    ("IBVS, ideal points", "ibvs_ideal"), ("IBVS, 6 mm slice", "ibvs_thick"),
                    ("look-then-move, least squares (shipped, robot 20 %/6° off)", "ltm_shipped"),
                    ("look-then-move, N-localizer ratios", "ltm_nloc"),
                    ("look-then-move, exact robot", "ltm_exact_robot"),
                    ("look-then-move, robot 50 %/20° off", "ltm_strong")]:
    r = m(name)
    if r:
        looks = (r.get("controller_info") or {}).get("looks", "—")
        print(f"| {label} | {r['status']} | {f(r['simulated_time_s'])} | {looks} | "
              f"{f(r.get('final_pose_error_mm'))}, {f(r.get('final_pose_error_deg'))} |")

print("\n### (c) Duty cycle and curvature\n")
print("| DC | κ(1 − DC) (1/m) | fitted κ (1/m) | relative difference | spins | insertion (mm) |")
print("|---|---|---|---|---|---|")
for dc in ("0", "0.25", "0.5", "0.75", "0.9", "1"):
    r = m(f"dc_{dc}")
    if r:
        info = r.get("robot_info") or {}
        rows = list(csv.DictReader(open(out / f"dc_{dc}" / "timeseries.csv")))
        tip = np.array([[float(row[f"device_{a}"]) for a in "xyz"] for row in rows])
        law = 10 * (1 - float(dc))
        if law > 0:
            fitted = 1 / fit_circle(tip)[1]
            rel = f"{(fitted - law) / law:+.1e}"
        else:
            fitted, rel = 0.0, "(straight: no circle)"
        print(f"| {dc} | {law:.3g} | {fitted:.6g} | {rel} | {f(info.get('spins'))} | {f(info.get('insertion_mm'))} |")

print("\n### (d) Steering with an uncertain curvature\n")
print("| believed radius (mm), true 100 mm | law | status | targeting error (mm) | spins |")
print("|---|---|---|---|---|")
for kr in ("70", "100", "130"):
    for law, name in (("feedback", f"steer_fb_{kr}"), ("open loop", f"steer_ol_{kr}")):
        r = m(name)
        if r:
            print(f"| {kr} | {law} | {r['status']} | {f(r.get('targeting_error_mm'))} | "
                  f"{f((r.get('robot_info') or {}).get('spins'))} |")
PY
