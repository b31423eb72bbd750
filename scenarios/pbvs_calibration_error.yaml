# PBVS with the calibration errors of lecture part 2: focal lengths +10 % and a hand-eye
# error of 25° about x and z. The reference is a desired pose (PBVS's natural,
# Euclidean reference) and the pose is estimated by solvePnP with the wrong focal.
# What to observe: PBVS converges, but to the wrong place: the pose estimated
# with the wrong intrinsics is biased, so the final pose error is about 27 mm
# (the distance is overestimated by the focal error);
# the hand-eye error bends the otherwise straight 3D path.
name: pbvs_calibration_error
description: PBVS, focal +10 %, hand-eye error 25° about x and z, Euclidean reference
seed: 0
phantom: planar_4dots
device:
  type: endoscope
  mode: ideal
  rate_hz: 30
  calibration_error: {focal_scale: 0.10}
mount:
  type: eye_in_hand
  error: {thetau_deg: [25, 0, 25]}
features:
  - {type: translation, of: camera_in_desired, pose: pnp}
  - {type: thetau, pose: pnp}
controller: {type: p, lambda: 0.8}
start:
  cMo: {t_mm: [40, -30, 450], rpy_deg: [165, 15, 40]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
  source: pose
run: {duration: 20, stop_error: 1.0e-6}
