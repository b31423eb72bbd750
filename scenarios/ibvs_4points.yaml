# Image-based visual servoing (IBVS) on the four dots of a planar target.
# What to observe: the dots go to their desired positions along nearly straight
# lines in the image, while the camera path in 3D is not a straight line.
name: ibvs_4points
description: IBVS on 4 points, L at the current features, eye-in-hand endoscope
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
  cMo: {t_mm: [40, -30, 450], rpy_deg: [165, 15, 40]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 1.0e-5}
