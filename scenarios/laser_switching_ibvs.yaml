# Paper 004's switching IBVS with a laser pointer, good calibration (its §IV.A), at the paper's
# geometry: its camera (640 x 480, f = 6.02 mm / 7.4 µm = 813.5 px, principal point (326, 228)),
# its laser (d = 8 mm, α = 72°, on the camera's −x side), its hand-eye ᴱH_C (the camera 189 mm up
# the tool) and a 16 mm part taught 123 mm away, turned 13.7°, the spot on its centre (32 mm off
# axis). The part starts cut by the image border, the spot off the part.
# What to observe (controller_info in metrics.json, docs/laser.md): stage 1B turns the camera
# until the part's visible centroid is under the spot (≤ 10 px) and every corner is in view; 1A
# turns it onto the imaginary features; 2 and 3 follow; the run stops at 3 px in stage 3 (≈ 6 s),
# 6 mm / 3° from the taught pose: what 3 px leaves at 123 mm. The spot stays on the line
# v = cy = 228 px (px_spot_v in timeseries.csv), and laser_Z_hat follows the ray-cast laser_Z.
name: laser_switching_ibvs
description: switching IBVS with a laser pointer (stages 1B, 1A, 2, 3), good calibration
seed: 0
phantom: laser_part
device:
  type: endoscope
  mode: ideal
  rate_hz: 25
  intrinsics: {fx: 813.5, fy: 813.5, cx: 326, cy: 228, width: 640, height: 480}
  laser: {d_mm: 8, alpha_deg: 72, side: -1}
mount:
  type: eye_in_hand
  eMc: {t_mm: [-7, 5, 189], rpy_deg: [-2, 0, -179]}
features:
  - {type: point, markers: [P1, P2, P3, P4], depth: laser, optional: true}
  - {type: laser_spot}
  - {type: visible_centroid, marker: part}
controller: {type: laser_switching, focal_px: 813.5}
start:
  cMo: {t_mm: [45, -10, 121], rpy_deg: [175, 5, -40]}
desired:
  cMo: {t_mm: [31.97, 0, 123], rpy_deg: [180, 0, 13.7]}
  source: teach
run: {duration: 20, stop_error: 1.0e-9}
