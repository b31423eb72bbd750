# Pure rotation of 80° about the optical axis: the classical camera-retreat case
# of IBVS (Chaumette 1998); not 90°: with a square target ½(L + L*) is singular
# there. Run it three times:
#   medvs run scenarios/rotation_optical_axis.yaml                                   # L̂ = L(s)
#   medvs run scenarios/rotation_optical_axis.yaml --set controller.interaction=desired
#   medvs run scenarios/rotation_optical_axis.yaml --set controller.interaction=mean
# What to observe (max_retreat_mm, trajectory_3d.png): with the current L̂ the
# camera backs away along its optical axis before coming back; with the desired
# L̂ it moves towards the target; with the mean L̂ it turns on the spot.
name: rotation_optical_axis
description: IBVS on 4 points, 80° rotation about the optical axis
seed: 0
phantom: planar_4dots
device:
  type: endoscope
  mode: ideal
  rate_hz: 30
features:
  - {type: point, markers: [P1, P2, P3, P4]}
controller: {type: p, lambda: 0.8, interaction: current}
start:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 80]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 1.0e-5}
