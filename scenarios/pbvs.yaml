# Position-based visual servoing (PBVS): s = (c*t_c, θu) from the pose that
# cv2.solvePnP estimates on the four dots.
# What to observe: the camera moves along a straight line in 3D (path ratio ≈ 1)
# while the dots follow curves in the image.
name: pbvs
description: PBVS with s = (c*t_c, θu), pose by solvePnP on 4 points
seed: 0
phantom: planar_4dots
device:
  type: endoscope
  mode: ideal
  rate_hz: 30
features:
  - {type: translation, of: camera_in_desired, pose: pnp}
  - {type: thetau, pose: pnp}
controller: {type: p, lambda: 0.8}
start:
  cMo: {t_mm: [40, -30, 450], rpy_deg: [165, 15, 40]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 1.0e-6}
