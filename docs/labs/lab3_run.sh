#!/usr/bin/env bash
# Lab 3 — ultrasound visual servoing (docs/labs/lab3_ultrasound.md).
#
# Runs every case of the lab with `medvs` (must be on PATH) using only --set
# overrides of the shipped scenarios, asks the simulator for two model checks
# (the sphere's section and the speckle's decorrelation), then prints the
# results tables in Markdown. Usage, from anywhere:
#
#   bash docs/labs/lab3_run.sh               # results in results/lab3/, tables on stdout
#   OUT=/tmp/lab3 bash docs/labs/lab3_run.sh
#
# Environment: OUT (results folder, default results/lab3), SCN (folder of the
# shipped scenarios, default the repository's scenarios/), MEDVS_PYTHON (the
# Python interpreter that can `import medvs`, default python3: the two model
# checks use the library). About 30 runs, 2-3 minutes on two cores.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
SCN=${SCN:-$here/../../scenarios}
OUT=${OUT:-results/lab3}
PY=${MEDVS_PYTHON:-python3}
LAB=lab3_run.sh
. "$here/lab_common.sh"
"$PY" -c "import medvs" 2>/dev/null || { echo "lab3_run.sh: $PY cannot import medvs (set MEDVS_PYTHON)" >&2; exit 1; }

# (a) The section of a sphere: area and its interaction against the closed form, and the rank
#     loss at the equator (gel_box's 7 mm inclusion, the simulator's own sections).
echo "+ $PY (sphere sections)" >&2
"$PY" - > "$OUT/sphere.md" <<'PY'
import numpy as np
from medvs.feature.ultrasound.moments import UsAreaFeature, UsMomentsFeature
from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.phantom import load_phantom

ph = load_phantom("gel_box")                    # sphere: radius 7 mm, centre (−12, 0, −22) mm
probe = Us2d(Us2dParams(), ph, np.random.default_rng(0))
area = UsAreaFeature(UsAreaFeature.Params(marker="sphere"), ph)
six = UsMomentsFeature(UsMomentsFeature.Params(marker="sphere"), ph)
R = 0.007
print("| plane's distance to the centre zc (mm) | area (mm²) | π(R² − zc²) (mm²) | ∂a/∂vz (mm) | 2π zc (mm) "
      "| singular values of L (xg, yg, α, √a) |")
print("|---|---|---|---|---|---|")
for dz in (0.0, 1.0, 3.0, 5.0, 6.5):
    cTo = T_from_pose([0.012, -0.002, -dz * 1e-3], [np.pi / 2, 0, 0])   # the plane y = dz of the phantom
    frame = probe.acquire(cTo, 0.0)
    zc = (cTo @ [-0.012, 0, -0.022, 1])[2]
    (sa,), d = area.measure(frame)
    La = 2 * sa * area.interaction(d)[0]
    _, d6 = six.measure(frame)
    sv = np.linalg.svd(six.interaction(d6)[:4], compute_uv=False)
    print(f"| {zc * 1e3:.1f} | {sa * sa * 1e6:.2f} | {np.pi * (R * R - zc * zc) * 1e6:.2f} | {La[2] * 1e3:.3f} "
          f"| {2 * np.pi * zc * 1e3:.3f} | {', '.join(f'{x:.3g}' for x in sv)} |")
PY

# (b) Speckle decorrelation with the elevation distance, for three slice thicknesses: the
#     curve us_speckle_elevation calibrates on displaced slices, against exp(−d²/2σ²).
echo "+ $PY (speckle decorrelation)" >&2
"$PY" - > "$OUT/speckle.md" <<'PY'
import numpy as np
from medvs.feature.ultrasound.speckle_track import SpeckleElevationFeature
from medvs.geometry import T_from_pose
from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
from medvs.phantom import load_phantom

ph = load_phantom("gel_box")
cTo = T_from_pose([-0.030, -0.002, -0.010], [np.pi / 2, 0, 0])     # plain gel, away from the inclusions
print("| elevation FWHM (mm) | σ (mm) | image | ρ̄ at d = σ/2 | ρ̄ at d = σ | ρ̄ at d = 2σ |")
print("|---|---|---|---|---|---|")
for fwhm in (1e-3, 2e-3, 4e-3):
    sigma = fwhm / np.sqrt(8 * np.log(2))
    probe = Us2d(Us2dParams(elevation_fwhm=fwhm), ph, np.random.default_rng(0))
    frame = probe.acquire(cTo, 0.0)
    for image in ("envelope", "bmode"):
        f = SpeckleElevationFeature(SpeckleElevationFeature.Params(
            roi={"center": [0.0, 0.02], "size": [0.02, 0.02]}, calibration_range=2.5 * sigma,
            calibration_steps=11, image=image), ph)
        f.set_desired(frame)
        d, rho = f.curve["d"], f.curve["rho"]
        at = [np.interp(k * sigma, d, rho) if k * sigma <= d[-1] else float("nan") for k in (0.5, 1, 2)]
        print(f"| {fwhm * 1e3:g} | {sigma * 1e3:.3f} | {image} | {at[0]:.3f} | {at[1]:.3f} | {at[2]:.3f} |")
print(f"| | | exp(−d²/2σ²) | {np.exp(-1 / 8):.3f} | {np.exp(-0.5):.3f} | {np.exp(-2):.3f} |")
PY

# (c) The force loop: pole 1 − λf Te k/k̂ (Te = 10 ms, k̂ = 1000 N/m), soft and stiff pads.
for lam in 5 15 20 150 190 210; do run "force_soft_l$lam" us_force_pressing --set controller.lambda_f=$lam; done
for lam in 5 15 20; do
    run "force_stiff_l$lam" us_force_pressing --set phantom=force_pad_stiff --set controller.lambda_f=$lam
done
run force_stiff_l20_ideal us_force_pressing --set phantom=force_pad_stiff --set features.0.stiffness=ideal

# (d) Positioning on a lesion by its section moments: exact section, the image's, estimated normals.
run lesion_exact     us_lesion_positioning --set features.0.source=ideal
run lesion_image     us_lesion_positioning
run lesion_estimated us_lesion_positioning --set features.0.normals=estimated --set features.0.prior_K=-0.5
run lesion_prior0    us_lesion_positioning --set features.0.normals=estimated

# (e) HIFU motion compensation: P against repetitive, with the true and a wrong period.
comp hifu      us_hifu_motion_compensation p,repetitive
comp hifu_T38  us_hifu_motion_compensation repetitive --set controllers.repetitive.period=3.8

# (f) Intensity-based positioning: the constant desired L against L per frame.
run intensity_desired us_intensity_positioning
run intensity_mean    us_intensity_positioning --set features.0.gradient=current --set controller.interaction=mean

# (g) Force, centring and confidence while scanning: soft tissue, stiff tissue with the soft
#     tissue's gain, stiff tissue with its own stiffness known.
run scan_soft        us_force_scanning
run scan_stiff       us_force_scanning_stiff
run scan_stiff_ideal us_force_scanning_stiff --set features.0.stiffness=ideal

# ---------------------------------------------------------------------------
# Tables (standard-library Python: metrics.json and comparison.csv).
python3 - "$OUT" "$here" <<'PY'
import csv, math, sys
from pathlib import Path

out = Path(sys.argv[1])


sys.path.insert(0, sys.argv[2])
from lab_tables import fmt as f, metrics  # noqa: E402


def m(name):
    return metrics(out, name)


print("### (a) The section of a sphere\n")
print((out / "sphere.md").read_text())
print("### (b) Speckle decorrelation with the elevation distance\n")
print((out / "speckle.md").read_text())

print("### (c) The force loop\n")
print("| pad | k (N/m) | λf (1/s) | pole 1 − λf Te k/k̂ | ticks predicted to ‖e‖ < 1e-4 | status | ticks |")
print("|---|---|---|---|---|---|---|")
cases = [("soft", 1000.0, lam, f"force_soft_l{lam}", 1.85) for lam in (5, 15, 20, 150, 190, 210)]
cases += [("stiff", 12000.0, lam, f"force_stiff_l{lam}", 0.2) for lam in (5, 15, 20)]
for pad, k, lam, name, e0 in cases:
    r = m(name)
    pole = 1 - lam * 0.01 * k / 1000.0
    n = math.log(1e-4 / e0) / math.log(abs(pole)) if 0 < abs(pole) < 1 else None
    print(f"| {pad} | {k:g} | {lam} | {pole:.3g} | {'unstable' if abs(pole) >= 1 else f(n)} | "
          f"{r['status'] if r else '—'} | {r['iterations'] if r else '—'} |")
r = m("force_stiff_l20_ideal")
if r:
    print(f"| stiff, k̂ = k | 12000 | 20 | 0.8 | 34.0 | {r['status']} | {r['iterations']} |")

print("\n### (d) Positioning on a lesion\n")
print("| case | status | time (s) | final error (mm, deg) | path ratio | max cond(Ĵ) |")
print("|---|---|---|---|---|---|")
for label, name in [("exact section, mesh normals", "lesion_exact"), ("image section, mesh normals (shipped)",
                    "lesion_image"), ("image section, normals estimated, prior K = −0.5", "lesion_estimated"),
                    ("image section, normals estimated, prior K = 0", "lesion_prior0")]:
    r = m(name)
    if r:
        print(f"| {label} | {r['status']} | {f(r['simulated_time_s'])} | {f(r.get('final_pose_error_mm'))}, "
              f"{f(r.get('final_pose_error_deg'))} | {f(r.get('path_ratio'))} | {f(r.get('max_cond_J'))} |")

print("\n### (e) HIFU motion compensation\n")
print("| case | controller | RMS ‖e‖ | RMS 3D (mm) | max 3D (mm) | status |")
print("|---|---|---|---|---|---|")
for label, name in [("true period 4 s", "hifu"), ("repetitive told 3.8 s", "hifu_T38")]:
    p = out / name / "comparison.csv"
    for row in (csv.DictReader(open(p)) if p.exists() else []):
        print(f"| {label} | {row['controller']} | {f(row['rms_error'])} | {f(row['rms_error_mm'])} | "
              f"{f(row['max_error_mm'])} | {row['statuses']} |")

print("\n### (f) Intensity-based positioning\n")
print("| case | status | time (s) | final error (mm, deg) | ‖e‖ initial → final |")
print("|---|---|---|---|---|")
for label, name in [("constant L of the desired slice (shipped)", "intensity_desired"),
                    ("L of each slice, mean interaction", "intensity_mean")]:
    r = m(name)
    if r:
        print(f"| {label} | {r['status']} | {f(r['simulated_time_s'])} | {f(r.get('final_pose_error_mm'))}, "
              f"{f(r.get('final_pose_error_deg'))} | {f(r.get('initial_feature_error'))} → "
              f"{f(r.get('final_feature_error'))} |")

print("\n### (g) Scanning: force, centring, confidence\n")
print("| case | status | simulated (s) | final ‖e‖ | max \\|ω\\| (deg/s) |")
print("|---|---|---|---|---|")
for label, name in [("soft tissue", "scan_soft"), ("stiff tissue, soft tissue's k̂", "scan_stiff"),
                    ("stiff tissue, k̂ = k", "scan_stiff_ideal")]:
    r = m(name)
    if r:
        print(f"| {label} | {r['status']} ({r['status_detail']}) | {f(r['simulated_time_s'])} | "
              f"{f(r.get('final_feature_error'))} | {f(r.get('max_angular_velocity_deg_s'))} |")
PY
