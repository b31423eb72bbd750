# Confocal mosaicking (Rosa et al. 2013, lecture 000 §4): a confocal probe in
# contact (0.5 mm field of view, 240 px) scans a spiral 2.4 mm across on a
# tissue that drifts under it (quasi-static tissue and holder deformation,
# 67 µm/s). The probe's motion on the tissue is measured by phase correlation
# of its images and integrated; the frames are pasted where it says.
#   medvs compare scenarios/confocal_mosaicking.yaml --controllers robot_alone,vs
# What to observe (mosaic.png, scan_path.png, mosaic.json): the robot alone
# follows the spiral in its own frame, so on the drifting tissue the turns
# crowd on one side and gape on the other: red holes in the coverage map and
# part of the planned disc missed. Visual servoing (the spiral's velocity fed
# forward, PI on the measured position error) keeps the probe on the spiral in
# the tissue frame: almost the whole disc imaged, no holes.
name: confocal_mosaicking
description: confocal probe scanning a 2.4 mm spiral on drifting tissue, robot alone vs feedforward + PI
seed: 0
phantom: stomach_wall
device: {type: confocal, rate_hz: 30, fov_mm: 0.5, image_px: 240, mosaic_radius_mm: 1.0, tissue_size_mm: 5}
mount: {type: eye_in_hand}
robot: {type: ideal}
motion:
  - {type: drift, velocity: [6.0e-5, 3.0e-5, 0]}
features:
  - {type: confocal_position}
controller: &vs
  type: tracking
  lambda: 2.0
  ki: 1.0
controllers:
  robot_alone: {<<: *vs, lambda: 0.0, ki: 0.0}
  vs: *vs
# The probe on the mucosa (z = 0), looking down into it.
start:
  cMo: {t_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}
# The reference s*(t): a spiral from the start, 0.4 mm between turns, run at 1 mm/s out to 1.2 mm
# (the position feature's units are m); e = s − s*(t) is the tracking error.
desired:
  cMo: {t_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}
  trajectory: {type: spiral, pitch: 4.0e-4, speed: 1.0e-3, radius: 1.2e-3}
run: {duration: 12, stop_error: 0}
