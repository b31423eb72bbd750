# IBVS with the calibration errors of lecture part 2: focal lengths +10 % and a hand-eye
# error of 25° about x and z. The desired features are taught by showing (the
# reference is the image seen at the desired pose).
# What to observe: IBVS still converges, to the desired pose (final pose error
# ≈ 0): the image reference absorbs the calibration errors; only the path changes.
# Compare with --set desired.source=pose (a Euclidean reference: now the focal
# error biases the final pose).
name: ibvs_calibration_error
description: IBVS, focal +10 %, hand-eye error 25° about x and z, teach-by-showing reference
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
  - {type: point, markers: [P1, P2, P3, P4]}
controller: {type: p, lambda: 0.8}
start:
  cMo: {t_mm: [40, -30, 450], rpy_deg: [165, 15, 40]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
  source: teach
run: {duration: 20, stop_error: 1.0e-5}
