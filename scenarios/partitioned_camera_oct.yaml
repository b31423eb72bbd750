# Partitioned camera / OCT servoing, eye-to-hand (lecture part 5, FEMTO-ST): a fixed OCT scanner
# and a fixed camera look at a tissue sample carried by the robot 'stage'. The OCT's B-scan plane is
# the sample frame's y-z plane (x its normal); its profile gives s_OCT = (x_a, y_a, θ): where the
# ridge's crest crosses the scan and the surface's tilt (docs/devices.md, "OCT"). The camera sees
# the four dots. Selection matrices on the stage's twist (the sample frame, x along the crest):
#   S_OCT = diag(0, 1, 1, 1, 0, 0)   vy, vz, ωx: the in-plane motion of the B-scan
#   S_cam = diag(1, 0, 0, 0, 1, 1)   vx, ωy, ωz: the rest
#   u = −λ (S_OCT Ĵ_OCT⁺ e_OCT + S_cam Ĵ_cam⁺ e_cam),  Ĵ = L̂ Ŵ, Ŵ = −cVe per device (eye-to-hand)
#   medvs run scenarios/partitioned_camera_oct.yaml                 # the partition: converged, 7.3 s
#   medvs run scenarios/partitioned_camera_oct.yaml \
#     --set 'controller.tasks=[{features: [0], selection: [0, 1, 1, 1, 0, 0], lambda: 1.5}]'   # S_OCT only
#   medvs compare scenarios/partitioned_camera_oct.yaml --controllers oct_alone,camera_alone
#   medvs run scenarios/partitioned_camera_oct.yaml --set devices.oct.mode=image   # OCT features from the B-scan
#   medvs snapshot scenarios/partitioned_camera_oct.yaml            # the B-scan and the image at the start
# What to observe (docs/scenarios/partitioned_camera_oct.md): the partition converges, the pose error
# of all six DOF to zero. With the camera task alone, x, θy and θz reach the goal and the start's
# error on y, z and θx stays (0.5 mm, −0.2 mm, 4.1°); with the OCT task alone, x, θy and θz stay
# (0.56 mm, 3.0°, −5.0°) and y, z, θx go to where the B-scan matches s*: 0.05 mm and 0.03 mm off,
# the bias that the uncorrected x, θz and θy put in the crest's crossing and the surface's depth.
name: partitioned_camera_oct
description: eye-to-hand partitioned servo, an OCT B-scan for vy, vz, ωx and a camera for vx, ωy, ωz
seed: 0
robots:
  # The sample stage: its effector frame is the sample frame (eMo = I), where the selections act.
  stage: {type: ideal, max_linear_velocity: 0.01, max_angular_velocity: 0.5}
devices:
  # Both fixed in the world (wMc): the OCT 1 mm above the sample's top at the goal, its B-scan
  # plane the world's y-z plane (OCT x = −world y, depth y = −world z, normal z = world x);
  # the camera 60 mm above it, looking straight down.
  oct: {type: oct, on: world, rate_hz: 30, pose: {t_mm: [0, 0, 1], rpy_deg: [-90, 0, -90]},
        width_mm: 6, depth_mm: 3, a_lines: 601}
  cam: {type: endoscope, mode: ideal, on: world, rate_hz: 30, pose: {t_mm: [0, 0, 60], rpy_deg: [180, 0, 0]},
        intrinsics: {fx: 600, fy: 600}}
phantom: {name: oct_ridge, on: stage}
features:
  - {type: oct_profile, device: oct}
  - {type: point, device: cam, markers: [D1, D2, D3, D4]}
controller:
  type: partitioned
  robot: stage
  tasks:
    - {features: [0], selection: [0, 1, 1, 1, 0, 0], lambda: 1.5}    # OCT: vy, vz, ωx
    - {features: [1], selection: [1, 0, 0, 0, 1, 1], lambda: 1.5}    # camera: vx, ωy, ωz
controllers:
  oct_alone:
    type: partitioned
    robot: stage
    tasks: [{features: [0], selection: [0, 1, 1, 1, 0, 0], lambda: 1.5}]
  camera_alone:
    type: partitioned
    robot: stage
    tasks: [{features: [1], selection: [1, 0, 0, 0, 1, 1], lambda: 1.5}]
# cMo: the sample in the camera frame. Desired: its top 60 mm below the camera, the crest under the
# OCT. Start: the sample moved by (0.6, 0.5, −0.2) mm and turned by rpy (4, 3, −5)° in its own frame.
start:
  device: cam
  cMo: {t_mm: [0.6, -0.5, 60.2], rpy_deg: [-176, -3, 5]}
desired:
  cMo: {t_mm: [0, 0, 60], rpy_deg: [180, 0, 0]}
run: {duration: 8.0, stop_error: 1.0e-6}
