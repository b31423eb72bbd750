# Paper 004's bad-calibration case (§IV.B) with the whole of its Table I: believed focal 7.2 mm
# (+19.6 %, 973 px), principal point (384, 288) (58, 60 px off), believed laser d = 6 mm,
# α = 76° (ᶜH_L = [6 0 0 0 −14 0]; true 8 mm, 72°), and the bad hand-eye ᴱH_C =
# [−20 20 210 5 5 180] against the good [−7 5 189 −2 0 −179]: mount.error is their relative
# pose, (12.7, −15.9, 20.5) mm and rpy (7.0, 5.0, −0.8)°, in the camera frame.
# What to observe: the run still converges (≈ 18 s, final pose error < 1 mm) on a distorted
# image path; the triangulated depth laser_Z_hat is biased (≈ 66 mm for 123 mm) and the law does
# not mind. With the pointer on +x (--set device.laser.side=1) the believed sight and beam never
# meet: no depth, refused when the desired view is taught (docs/laser.md).
name: laser_switching_ibvs_badcalib
description: switching IBVS with a laser pointer, Table I's bad calibration
seed: 0
phantom: laser_part
device:
  type: endoscope
  mode: ideal
  rate_hz: 25
  intrinsics: {fx: 813.5, fy: 813.5, cx: 326, cy: 228, width: 640, height: 480}
  laser: {d_mm: 8, alpha_deg: 72, side: -1, believed: {d_mm: 6, alpha_deg: 76}}
  calibration_error: {focal_scale: 0.196, principal_point: [58, 60]}
mount:
  type: eye_in_hand
  eMc: {t_mm: [-7, 5, 189], rpy_deg: [-2, 0, -179]}
  error: {t_mm: [12.736, -15.948, 20.456], rpy_deg: [7.0074, 5.0318, -0.8245]}
features:
  - {type: point, markers: [P1, P2, P3, P4], depth: laser, optional: true}
  - {type: laser_spot}
  - {type: visible_centroid, marker: part}
controller: {type: laser_switching, focal_px: 973}
start:
  cMo: {t_mm: [45, -10, 121], rpy_deg: [175, 5, -40]}
desired:
  cMo: {t_mm: [31.97, 0, 123], rpy_deg: [180, 0, 13.7]}
  source: teach
run: {duration: 20, stop_error: 1.0e-9}
