# Eye-to-hand IBVS with two robots (lecture part 2): a laparoscope held still by
# the robot 'holder' watches the marker plate of a grasper carried by the robot
# 'arm', and the law commands 'arm' (Ŵ = −cVe: the target moves, not the
# camera) until the plate is 135 mm in front of the laparoscope, the jaw tip
# 4 mm above the organ below.
# What to observe: the laparoscope does not move (device_path_length_mm 0, the holder's
# effector fixed in trajectory_3d.png) while the arm's effector, 200 mm back
# along the shaft, swings the instrument in; the dots go straight to their
# desired positions in the image, as in eye-in-hand IBVS.
name: eye_to_hand_instrument
description: a fixed laparoscope servoes an instrument carried by a second robot (eye-to-hand IBVS)
seed: 0
robots:
  # The laparoscope holder: not commanded; its effector 160 mm above the organ
  # (world z = 0), looking straight down.
  holder: {type: ideal, start: {t_mm: [0, 0, 160], thetau_deg: [180, 0, 0]}}
  # The instrument arm: placed by start.cMo, then commanded.
  arm: {type: ideal, max_linear_velocity: 0.1, max_angular_velocity: 1.0}
devices:
  lap: {type: endoscope, mode: ideal, rate_hz: 30, on: holder, pose: {t_mm: [0, 0, 0]}}
# The instrument, held by the arm 200 mm behind its marker plate (eMo).
phantom: {name: instrument, on: arm, pose: {t_mm: [200, 0, 0]}}
features:
  - {type: point, device: lap, markers: [M1, M2, M3, M4]}
controller: {type: p, robot: arm, lambda: 1.0, interaction: current}
# cMo: the plate in the laparoscope frame. Desired: 135 mm in front of it (25 mm
# above the organ), the plate facing the camera and tilted 20° so that the jaws
# (phantom +x) point down: the jaw tip 4 mm above the organ surface.
start:
  cMo: {t_mm: [-25, 18, 115], rpy_deg: [160, -10, 35]}
desired:
  cMo: {t_mm: [0, 0, 135], rpy_deg: [180, -20, 0]}
run: {duration: 15, stop_error: 1.0e-5}
