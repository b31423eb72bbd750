# Intensity-based ultrasound positioning (Nadeau & Krupa 2013; lecture part 3): the grey levels of
# a 32 × 24 mm region of the B-mode image are the features, and a probe on an ideal 6-DOF robot
# returns to the slice it was shown. No segmentation, no tissue model: s = the region's 1,200
# smoothed intensities (one every 0.8 mm), s* = the same region of the slice recorded at the desired
# pose (the gel box's hyperechoic sphere and hypoechoic egg, and their speckle), and each sample's
# interaction row [∇x, ∇y, ∇z, y∇z, −x∇z, x∇y − y∇x] (plus the smoothing terms of the two
# out-of-plane rotations), ∇z from the two slices 0.25 mm either side in elevation.
# gradient: desired keeps the desired slice's L (the paper's constant L): one slice a tick.
# Start: the probe displaced from the desired pose by 2, −1.5, −2 mm and θu = (2, −2, 2)° (3.5°),
# in its own frame: every DOF is off, and tilts of 2° move the deep samples ≈ 1 mm out of the
# plane, more than the elevation beam width over which the speckle decorrelates.
#   medvs run scenarios/us_intensity_positioning.yaml
#   medvs run scenarios/us_intensity_positioning.yaml --set features.0.gradient=current \
#       --set controller.interaction=mean --out results/us_intensity_mean   # L per frame: 3× the slices
# What to observe: ‖e‖ (grey levels, 1,200 samples) falls from 336 to 25 (0.7 grey level RMS) in
# 2.13 s, the pose error to 0.046 mm and 0.27°; the convergence domain is small (see the docs
# page: 1 mm / 1° in every DOF always converges, 3 mm / 3° mostly does not).
name: us_intensity_positioning
description: intensity-based (Nadeau & Krupa 2013) probe positioning on the gel box, constant desired L
seed: 0
phantom: gel_box
device: {type: us2d, depth_mm: 44, width_mm: 48, rate_hz: 30}
mount: {type: eye_in_hand}
robot: {type: ideal}
features:
  # B-mode grey levels (what a scanner shows; the log compression keeps the bright speckle from
  # dominating the error), smoothed by σ = 0.8 mm so that the gradient is that of the speckle's
  # blobs and the inclusions' edges, not of single grains.
  - {type: us_intensity, roi: {center_mm: [0, 21], size_mm: [32, 24], step_mm: 0.8}, sigma_mm: 0.8,
     dz_mm: 0.25, image: bmode, gradient: desired}
controller: {type: p, lambda: 3.0}
# The desired probe presses 3 mm into the gel's top face, imaging the plane y = 0 (both inclusions);
# start.cMo is that pose displaced as said above.
start:
  cMo: {t_mm: [-1.978, -1.3586, 2.1194], thetau_deg: [87.9802, 0.0, -3.1266]}
desired:
  cMo: {t_mm: [0, -3, 0], thetau_deg: [90, 0, 0]}
# stop_error: 0.72 grey level RMS over the 1,200 samples. Below ≈ 16 (0.46 RMS) the loop cannot go:
# there the image's sub-pixel dependence on the pose is the scatterers' bilinear splat, not a smooth
# shift, and the error stalls 0.03 mm and 0.06° from the goal.
run: {duration: 5, stop_error: 25}
