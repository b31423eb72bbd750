# Quickstart: an endoscope looks at four fiducials glued on a liver phantom and
# an image-based visual servo (IBVS) brings the camera to the desired view.
name: quickstart
description: IBVS on four liver fiducials with a simulated endoscope (ideal features, 0.2 px noise)
seed: 1
phantom: liver
device:
  type: endoscope
  mode: ideal
  intrinsics: {fx: 300, fy: 300, cx: 160, cy: 120, width: 320, height: 240}
  rate_hz: 30
  pixel_noise: 0.2
mount:
  type: eye_in_hand
robot:
  type: ideal
  max_linear_velocity: 0.05
  max_angular_velocity: 0.5
features:
  - {type: point, markers: [F1, F2, F3, F4]}
controller:
  type: p
  lambda: 1.0
  interaction: current
# cMo: pose of the phantom in the camera frame. thetau 180° about x: camera
# looking down at the organ (phantom z up, camera z down).
start:
  cMo: {t_mm: [15, -10, 160], thetau_deg: [165, 15, 20]}
desired:
  cMo: {t_mm: [0, 0, 120], thetau_deg: [180, 0, 0]}
run:
  duration: 10
  stop_error: 0.003   # about 1 px of error spread over the 4 points
