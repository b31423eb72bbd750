# Organ tracking with a flexible endoscope (Ott et al. 2011): the camera sits on
# a 2-DOF bending tip, controlled in joint space. The 2 x 2 Jacobian from joint
# velocities to the image motion of the lesion is estimated from exploratory
# motions (Ĵ = ΔF ΔR⁺, lecture part 3), the lesion is tracked in the rendered
# image by template matching, and breathing moves the stomach wall.
#   medvs compare scenarios/flexible_endoscope.yaml --controllers p,pi,repetitive
# What to observe: P lags the breathing, PI does not help, repetitive control
# with the breathing period cuts the image error about 16 times once it has
# learnt a period. The 3D error stays ≈ 2.5 mm whatever the law: two bending
# angles can keep the lesion centred but cannot follow the wall's translation.
name: flexible_endoscope
description: 2-DOF flexible endoscope, estimated Jacobian, template tracking, breathing stomach wall
seed: 0
phantom: stomach_wall
device:
  type: endoscope
  mode: image
  rate_hz: 25
  pixel_noise: 0.2
timing: {delay_frames: 1}
robot:
  type: flexible_endoscope
  bending_length_mm: 40
  max_joint_velocity: 1.0
motion:
  - {type: lujan, period: 4.0, amplitude_mm: 6, n: 1, direction: [1, 0.5, 0]}
jacobian: {source: estimated, moves: 6, amplitude: 0.01}
features:
  # The tip light lights the lesion unevenly: match on the high-passed grey (the shading and the highlight's glow are smooth, the lesion's outline and texture are not).
  - {type: template, marker: lesion, search_radius: 40, highpass_px: 8}
controller: {type: p, lambda: 3.0}
controllers:
  p: {type: p, lambda: 3.0}
  pi: {type: pi, lambda: 3.0, ki: 3.0}
  repetitive: {type: repetitive, lambda: 3.0, period: 4.0}
start:
  cMo: {t_mm: [0, 0, 40], rpy_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [0, 0, 40], rpy_deg: [180, 0, 0]}
run: {duration: 30, stop_error: 0, steady_after: 15}
