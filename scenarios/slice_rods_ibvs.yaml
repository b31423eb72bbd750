# IBVS on the points where a Z-frame's seven rods cross a CT/MRI slice (lecture part 2: interventional
# radiology under CT/MRI; the Z-frame of MRI-guided robots). As in RCM-PAKY the scanner is fixed in
# the world and the fiducial frame rides on the robot that holds the needle guide (eye-to-hand): the
# law commands the robot so that the seven points go where they were seen at the desired pose.
# Task: s = (x1, y1, …, x7, y7), the rod crossings (m, slice frame), L of each point from the rod's
# line model (docs/slice.md), u = −λ Ĵ⁺ e with Ĵ = L mapped to the robot (Ŵ for eye-to-hand). The
# four corner rods, normal to the slice, fix the in-plane motion (vx, vy, ωz); the three 45° diagonals
# slide along their faces when the frame moves across the slice, which fixes vz, ωx and ωy: rank 6.
# The points come from the rendered slice (source: image): 2 mm slab, 0.5 mm pixels, 10 HU noise,
# blobs by threshold and connected components, tracked from frame to frame.
#   medvs run scenarios/slice_rods_ibvs.yaml                                  # ≈ 3 s
#   medvs run scenarios/slice_rods_ibvs.yaml --set features.0.source=ideal    # section centroids
#   medvs snapshot scenarios/slice_rods_ibvs.yaml --out results/slice_snap    # the slice at the start
# What to observe: converged at t = 6.0 s (31 slices, ‖e‖ < 20 µm, 0.04 px); ‖e‖ in timeseries.csv
# shrinks by 1 − λ/rate = 0.8 a slice (λ = 1, 5 Hz); the points go straight to their targets
# (plots/slice.png), the corner rod z1, farthest from the turn's centre, 7.5 mm; the final pose
# error is 10 µm and 0.013°: the seven points fix the pose.
name: slice_rods_ibvs
description: a fixed CT/MRI scanner, IBVS of a Z-frame carried by a robot on its seven rod points
seed: 0
robots:
  arm: {type: ideal, max_linear_velocity: 0.05, max_angular_velocity: 0.5}
devices:
  # The slice plane is z = 0 of the scanner frame (x columns, y rows), fixed in the world.
  ct: {type: slice, on: world, thickness_mm: 2.0, pixel_size: 0.0005, width_mm: 80, height_mm: 80,
       rate_hz: 5, noise: 10.0}
# The Z-frame, held by the arm 80 mm above its effector (eMo), below its acrylic mount.
phantom: {name: z_frame, on: arm, pose: {t_mm: [0, 0, 80]}}
features:
  - {type: rod_points, device: ct, markers: [z1, z2, z3, z4, z5, z6, z7], source: image}
controller: {type: p, robot: arm, lambda: 1.0, interaction: current}
# cMo: the frame in the scanner frame. Desired: the slice 5 mm above the frame's centre
# (phantom z = 5 mm), square to the rods. Start: 3 mm and 2 mm aside, 4 mm along the rods,
# tilted 4° and −3° and turned 5° about the rods.
start:
  cMo: {t_mm: [3, -2, -9], rpy_deg: [4, -3, 5]}
desired:
  cMo: {t_mm: [0, 0, -5], rpy_deg: [0, 0, 0]}
run: {duration: 8.0, stop_error: 2.0e-5}
