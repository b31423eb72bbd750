# ICaRo (Palmieri et al. 2012): a translating parallel robot carries a camera
# looking straight down and reaches a cylinder on the floor, 300 mm below, to
# grasp it from above. Dynamic look-and-move: at each 25 Hz image the law
# replans a cubic Bézier curve (n = 3, vertical at the end) with a trapezoidal
# speed (vmax 0.1 m/s), and the robot's 1 kHz operational-space PD loop with
# gravity compensation tracks the plan. PBVS plans in Cartesian space on the
# translation PnP gives from the four circles; IBVS plans in the image, from
# the annulus's (u, v, d) to s*. Both features are measured and logged in
# both runs; each law plans on its own (the other's error is a bystander), and ends
# the run converged once its plan is at rest and the image puts the target within
# 0.1 mm (arrive_tolerance): where the gripper would close.
#   medvs run scenarios/icaro_pbvs_vs_ibvs.yaml                        (PBVS)
#   medvs compare scenarios/icaro_pbvs_vs_ibvs.yaml --controllers pbvs,ibvs
# What to observe: both reach the grasping pose 150 mm above the target with
# sub-millimetre error; the planned-against-measured error (plan_error_*_mm)
# is about 1 mm, the friction the PD pushes through at 0.1 m/s; IBVS moves
# sideways earlier than PBVS (docs/icaro.md).
name: icaro_pbvs_vs_ibvs
description: ICaRo dynamic look-and-move, Bézier replanning at 0.1 m/s, PBVS (four circles, PnP) against IBVS (annulus)
seed: 0
phantom: icaro_target
device:
  type: endoscope
  mode: ideal
  rate_hz: 25
  intrinsics: {fx: 600, fy: 600, cx: 320, cy: 240, width: 640, height: 480}
  pixel_noise: 0.02
timing: {control_rate_hz: 100}
robot:
  type: icaro
  # The 0.6 m cube over the floor (world frame = the target's top face at the start).
  workspace: {center_mm: [0, 0, 320], edge_mm: 600}
features:
  - {type: translation, of: object_in_camera, pose: pnp}
  - {type: annulus, marker: annulus, diameter_mm: 40}
controller: {type: bezier, space: cartesian, feature: 0, vmax: 0.1, amax: 0.5}
controllers:
  pbvs: {type: bezier, space: cartesian, feature: 0, vmax: 0.1, amax: 0.5}
  ibvs: {type: bezier, space: image, feature: 1, vmax: 0.1, amax: 0.5}
# The camera starts 450 mm above the target's top face and 134 mm aside; the
# grasping pose is 150 mm above its centre.
start:
  cMo: {t_mm: [-120, 60, 450], rpy_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [0, 0, 150], rpy_deg: [180, 0, 0]}
run: {duration: 6, stop_error: 0}
