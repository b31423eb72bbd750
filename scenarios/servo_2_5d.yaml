# 2.5D visual servoing (Malis et al. 1999): image point + log(Z/Z*) + θu.
# What to observe: the reference dot P1 moves along a straight line in the image
# (so it cannot leave the image) while the rotation is controlled in 3D, as in
# PBVS; the camera path is not straight (path ratio ≈ 1.04 here).
name: servo_2_5d
description: 2.5D visual servoing, s = (x, y of P1, log(Z/Z*), θu), pose by solvePnP
seed: 0
phantom: planar_4dots
device:
  type: endoscope
  mode: ideal
  rate_hz: 30
features:
  - {type: point, markers: [P1], depth: pnp}
  - {type: depth, marker: P1, pose: pnp}
  - {type: thetau, pose: pnp}
controller: {type: p, lambda: 0.8}
start:
  cMo: {t_mm: [40, -30, 450], rpy_deg: [165, 15, 40]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 1.0e-6}
