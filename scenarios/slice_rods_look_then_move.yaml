# Look-then-move under CT (lecture part 2, RCM-PAKY): the scanner is fixed in the world, the
# N-localizer (the Brown-Roberts-Wells frame of RCM-PAKY's registration: 3 N's, 9 rods) rides on
# the robot that holds the needle guide. No real-time imaging: at each look one slice is taken,
# the pose of the frame is estimated from its nine rod points (least squares on the crossing
# residuals, docs/slice.md), the whole displacement to the desired pose is computed and executed
# open loop through a robot whose kinematic model is wrong (gain +20 %, 6° about x); then the
# next slice is taken.
# Task: s = (c*t_c, θu(c*R_c)) from the estimated poses (feature rod_pose), δ = −Ĵ⁺ e per look.
# The points come from the rendered slice (source: image): 2 mm slab, 0.5 mm pixels, 10 HU noise.
#   medvs run scenarios/slice_rods_look_then_move.yaml                                   # ≈ 3 s
#   medvs run scenarios/slice_rods_look_then_move.yaml --set features.0.method=n_localizer
#   medvs run scenarios/slice_rods_look_then_move.yaml --set robots.arm.kinematic_error.scale=0 \
#       --set robots.arm.kinematic_error.rotation_deg=[0,0,0]
#   medvs snapshot scenarios/slice_rods_look_then_move.yaml --out results/slice_look     # the first look
# What to observe: converged at the 5th look (t = 4.8 s, final pose error ≈ 0.05 mm, 0.05°); the
# error at each look is ≈ 0.22 of the previous one, the size of the robot's error (‖E − I‖ of
# E = 1.2 R_x(6°): 0.20–0.23); during each blind move it passes near zero and ends on the other side
# (the robot goes 20 % too far). With an exact robot (the third command) it converges at the 3rd
# look: the 2nd finds only the 1.5 mm the constant-twist (screw) move leaves.
name: slice_rods_look_then_move
description: a fixed CT scanner, look-then-move of an N-localizer carried by a robot with a wrong kinematic model
seed: 0
robots:
  arm: {type: ideal, kinematic_error: {scale: 0.2, rotation_deg: [6, 0, 0]}}
devices:
  # The slice plane is z = 0 of the scanner frame (x columns, y rows), fixed in the world.
  ct: {type: slice, on: world, thickness_mm: 2.0, pixel_size: 0.0005, width_mm: 100, height_mm: 100,
       rate_hz: 5, noise: 10.0}
# The N-localizer, held by the robot 80 mm below its mounting plate (eMo).
phantom: {name: n_localizer, on: arm, pose: {t_mm: [0, 0, 80]}}
features:
  - type: rod_pose
    device: ct
    markers: [n1a, n1d, n1b, n2a, n2d, n2b, n3a, n3d, n3b]
    method: least_squares
    source: image
controller: {type: look_then_move, robot: arm, move_time: 1.0, settle_time: 0.2}
# cMo: the frame in the scanner frame. Desired: the slice through the frame's centre, square to
# the rods. Start: 6 mm and −4 mm aside, 10 mm along the rods, tilted 8° and −6°, turned 10°.
start:
  cMo: {t_mm: [6, -4, -10], rpy_deg: [8, -6, 10]}
desired:
  cMo: {t_mm: [0, 0, 0], rpy_deg: [0, 0, 0]}
run: {duration: 8.0, stop_error: 1.0e-3}
