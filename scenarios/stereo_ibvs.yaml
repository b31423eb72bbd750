# Stereo IBVS (lecture part 5): two parallel cameras 80 mm apart on one robot,
# the four dots of the planar target in both images, one stacked law
#   Ĵ = [L_l lVe ; L_r rVe]   (16 rows, 6 DOF; the lecture's [L_l lVr ; L_r]
#   is the same law with the right camera as the control frame).
# Start: the rig turned 112° about its own axis and 160 mm too high. With the
# constant L̂ = L(s*) a single camera (the left one alone, same start) moves
# towards the target while it turns, and a dot leaves its image; the stereo law
# keeps every dot of both images at least 16 px inside and converges.
#   medvs run scenarios/stereo_ibvs.yaml                     # stereo: converged
#   medvs run scenarios/stereo_ibvs.yaml --out results/stereo_ibvs_left \
#     --set "features=[{type: point, device: left, markers: [P1, P2, P3, P4]}]"
#                                                            # left camera only: target_lost
# What to observe (image_trajectories_left.png, image_trajectories_right.png): the dots of the
# stereo run curve but stay well inside both images.
name: stereo_ibvs
description: stereo IBVS, 4 points in two cameras 80 mm apart, L̂ = L(s*)
seed: 0
phantom: planar_4dots
robots:
  rig: {type: ideal}
devices:
  # Two 320 × 240 endoscope cameras, f = 300 px, optical axes parallel to the
  # effector's z axis, 40 mm either side of it (pose = eMc).
  left: {type: endoscope, mode: ideal, rate_hz: 30, on: rig, pose: {t_mm: [-40, 0, 0]}}
  right: {type: endoscope, mode: ideal, rate_hz: 30, on: rig, pose: {t_mm: [40, 0, 0]}}
features:
  - {type: point, device: left, markers: [P1, P2, P3, P4]}
  - {type: point, device: right, markers: [P1, P2, P3, P4]}
controller: {type: p, robot: rig, lambda: 0.8, interaction: desired}
# Poses of the phantom in the left camera's frame (start.device). The target
# centre is on the rig's axis, 40 mm to the left camera's +x.
start:
  device: left
  cMo: {t_mm: [40, 0, 460], rpy_deg: [180, 0, -112]}
desired:
  cMo: {t_mm: [40, 0, 300], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 1.0e-5}
