# Depth-change adaptation in flexible endoscopy (Ott et al. 2011, lecture 000 §4):
# the setting of flexible_endoscope, but breathing also moves the stomach wall
# along the optical axis (the depth swings between 28 and 40 mm, Z/Z* up to
# 1.43) and at 10–14 s the user pulls the endoscope back by 10 mm (Z/Z* up to
# 1.78). The lesion is tracked by a homography (ECC), which also gives its
# relative depth Z/Z*; Ĵ's translational part is rescaled by it every frame,
# and the repetitive memory by the depth ratio between then and now.
#   medvs run scenarios/flexible_endoscope_depth_change.yaml
#   medvs run scenarios/flexible_endoscope_depth_change.yaml --set jacobian.depth=fixed \
#       --set controller.depth_correction=false          # the same run without adaptation
# What to observe: the homography's Z/Z* follows the true depth to 0.7 %; the
# adapted Ĵ stays within 1 % of the true Jacobian, the fixed one is off by up
# to 17 % (25 % after the withdrawal). After the withdrawal the uncorrected
# memory replays the breathing at its old, larger image amplitude: the steady
# RMS image error (10–20 s) is 0.0072 without adaptation, 0.0042 with it.
name: flexible_endoscope_depth_change
description: flexible endoscope, breathing and a withdrawal along the optical axis, depth-adapted Ĵ and memory
seed: 0
phantom: stomach_wall
device:
  type: endoscope
  mode: image
  # The flat image: the lesion's homography is tracked by ECC, which under the tip light (the
  # default, lit image) loses the lesion at 0.12 s from most start poses (issue 19, left open):
  # a scenario about the depth correction should not rest on it.
  appearance: {model: flat}
  rate_hz: 25
  pixel_noise: 0.2
timing: {delay_frames: 1}
robot:
  type: flexible_endoscope
  bending_length_mm: 40
  max_joint_velocity: 1.0
motion:
  - {type: lujan, period: 4.0, amplitude_mm: 13.6, n: 1, direction: [0.5, 0.25, -1]}
  - {type: drift, velocity_mm: [0, 0, -2.5], start_time: 10, end_time: 14}
jacobian: {source: estimated, moves: 6, amplitude: 0.03, depth: homography}
features:
  - {type: template, marker: lesion, search_radius: 40, warp: homography}
controller: {type: repetitive, lambda: 3.0, period: 4.0, depth_correction: true}
controllers:
  p: {type: p, lambda: 3.0}
  repetitive: {type: repetitive, lambda: 3.0, period: 4.0, depth_correction: true}
  repetitive_uncorrected: {type: repetitive, lambda: 3.0, period: 4.0}
start:
  cMo: {t_mm: [0, 0, 40], rpy_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [0, 0, 40], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 0, steady_after: 10}
