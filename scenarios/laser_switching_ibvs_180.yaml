# The 180° rotation about the optical axis that defeats plain IBVS (Chaumette 1998), solved by
# paper 004's switching law at the paper's geometry (123 mm, 16 mm part): stage 1A turns the
# camera on the spot, 2 and 3 finish. Compare with plain IBVS on the four corners:
#   medvs compare scenarios/laser_switching_ibvs_180.yaml --controllers switching,ibvs
# What to observe: the switching law converges (≈ 17 s, no retreat); plain IBVS backs away along
# the optical axis and fails in under a second. The ibvs entry also drives the spot and centroid
# rows (the features are shared): 170 mm back the beam leaves the platform, target_lost at 0.6 s.
# With the corners alone it retreats 170 m and ends singular at 0.9 s (tests/test_laser.py).
name: laser_switching_ibvs_180
description: switching IBVS with a laser pointer against plain IBVS, 180° about the optical axis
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
controllers:
  switching: {type: laser_switching, focal_px: 813.5}
  ibvs: {type: p, lambda: 1.0}
start:
  cMo: {t_mm: [-31.97, 0, 123], rpy_deg: [180, 0, 193.7]}
desired:
  cMo: {t_mm: [31.97, 0, 123], rpy_deg: [180, 0, 13.7]}
  source: teach
run: {duration: 30, stop_error: 1.0e-9}
