# Paper 004's bad-calibration case (Table I, §IV.B): believed focal +19.6 % (7.2 mm for 6.02),
# principal point off by (58, 60) px, believed laser d = 6 mm and α = 76° (true 8 mm, 72°), and a
# hand-eye rotation error of (7°, 5°, 1°). The paper's hand-eye translation error (13-21 mm) is left
# out: at 40 mm from the part it stalls stage 1A (docs/laser.md says why).
# What to observe: the run still converges (final pose error < 1 mm) on a distorted image path;
# the triangulated depth laser_Z_hat is biased (≈ 70 mm for 40 mm) and the law does not mind.
name: laser_switching_ibvs_badcalib
description: switching IBVS with a laser pointer, Table I's bad calibration
seed: 0
phantom: laser_part
device:
  type: endoscope
  mode: ideal
  rate_hz: 25
  intrinsics: {fx: 813.5, fy: 813.5, cx: 326, cy: 228, width: 640, height: 480}
  laser: {d_mm: 8, alpha_deg: 72, believed: {d_mm: 6, alpha_deg: 76}}
  calibration_error: {focal_scale: 0.196, principal_point: [58, 60]}
mount:
  type: eye_in_hand
  error: {rpy_deg: [7, 5, 1]}
features:
  - {type: point, markers: [P1, P2, P3, P4], depth: laser, optional: true}
  - {type: laser_spot}
  - {type: visible_centroid, marker: part}
controller: {type: laser_switching, focal_px: 973}
start:
  cMo: {t_mm: [10, -6, 38.6], rpy_deg: [175, 5, -60]}
desired:
  cMo: {t_mm: [-5, 0, 40], rpy_deg: [180, 0, 13.7]}
  source: teach
run: {duration: 20, stop_error: 1.0e-9}
