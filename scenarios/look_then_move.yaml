# Look-then-move (lecture part 2): estimate the pose, compute the whole motion,
# move open loop through a robot whose kinematic model is wrong (gain +15 %,
# 5° rotation about x), look again.
# What to observe: the error shrinks by a roughly constant factor per look
# (staircase in error_norm.png); it does not converge within one move, and
# nothing controls the motion in between looks.
name: look_then_move
description: Look-then-move with solvePnP poses and a 15 % / 5° robot kinematic-model error
seed: 0
phantom: planar_4dots
device:
  type: endoscope
  mode: ideal
  rate_hz: 30
robot:
  type: ideal
  kinematic_error: {scale: 0.15, rotation_deg: [5, 0, 0]}
features:
  - {type: translation, of: camera_in_desired, pose: pnp}
  - {type: thetau, pose: pnp}
controller: {type: look_then_move, move_time: 1.0, settle_time: 0.2}
start:
  cMo: {t_mm: [40, -30, 450], rpy_deg: [165, 15, 40]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
run: {duration: 12, stop_error: 1.0e-4}
