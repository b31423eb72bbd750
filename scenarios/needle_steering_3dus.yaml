# Needle steering by duty-cycled spinning under 3D ultrasound (lecture part 2; Krupa 2014, Chatelain 2015).
# A bevel-tip needle (Webster 2006: tip twist (0, 0, v, κv, 0, ω), deflection towards −y of the tip)
# enters a gel at the origin, pointing down, already 10 mm in through a straight guide; the 5 mm target is
# 80 mm deep and 15 mm off the entry vertical. The true radius of curvature is 10 cm (κ = 10 /m, ±5 %
# inhomogeneity every 5 mm); the controller believes 13 cm (κ̂ = 7.7 /m: κ = 1.3 κ̂, the +30 % end).
# A 3D probe fixed in the world presses on the gel's side (x = +60 mm) and watches the insertion:
# 90 × 64 × 16 mm of 1 mm voxels at 4 volumes/s. The needle the robot inserts is in the volume (a bright
# steel line with its shadow); the feature needle_us3d finds its tip and axis by RANSAC and a parabola on
# the bright B-mode voxels (image source: what a real system has), the target as its segmented region
# (labels: a lesion outlined before the insertion), and gives the target in the tip frame, the roll about
# the shaft from the insertion device's spin. Every 1 s cycle (2 mm) the law spins the bevel towards the
# target (θ) and for a fraction DC = 1 − κ_req/κ̂ of the cycle, from the latest volume (at most 0.25 s old).
#   medvs run scenarios/needle_steering_3dus.yaml                    # feedback: hits the target (≈ 8 s)
#   medvs run scenarios/needle_steering_3dus.yaml --set controller.mode=open_loop \
#       --out results/needle_steering_open_loop                      # DC planned once from κ̂: misses
#   medvs run scenarios/needle_steering_3dus.yaml \
#       --set 'features=[{type: needle_target, device: tip, marker: target}]' \
#       --out results/needle_steering_ideal                          # the ideal tip tracker instead
# The run ends (status completed) when the measured tip passes the target's depth.
# What to observe: targeting_error_mm and robot_info (path length, spins) in metrics.json,
# controller_info.plan (t, DC, θ per cycle), bmode_probe.png (the volume's slices through the tip at the start
# and the end, the fitted tip and axis in green), timeseries.csv (target_x/y/z: the target in the tip frame).
name: needle_steering_3dus
description: steer a bevel-tip needle to a 5 mm target 80 mm deep, κ believed 30 % low, the tip measured in a 3D ultrasound volume
seed: 0
phantom: needle_gel
robots:
  needle:
    type: needle
    radius_of_curvature_mm: 100
    inhomogeneity: 0.05
    inhomogeneity_length_mm: 5
    seed: 0
    max_insertion_speed_mm: 10
    start_depth_mm: 10
devices:
  # The tip frame (the reference of start, desired and targeting_error_mm): z along the shaft, the tip
  # deflecting towards −y. Its tracker feeds the law only in the ideal variant.
  tip: {type: needle_tracker, on: needle, rate_hz: 100}
  # On the side face, 1 mm into the gel: probe x (lateral) = world z, y (depth) = −x, z (elevation) = −y.
  probe:
    type: us3d
    on: world
    pose: {t_mm: [59, -4.5, -45], thetau_deg: [69.2820323, -69.2820323, 69.2820323]}
    width_mm: 90
    depth_mm: 64
    elevation_mm: 16
    voxel_size_mm: 1
    # A wide aperture (F# 1): the echo of a shaft tilted by the steering stays coherent over the lateral PSF.
    f_number: 1.0
    rate_hz: 4
features:
  # The needle enters from the probe's +x (world +z); threshold 215: +10.6 dB over the RMS speckle, which
  # Rayleigh speckle passes in ~1e-5 of the voxels (< 1 of the 92 160), while the tilted shaft stays above.
  - {type: needle_us3d, device: probe, target: target, entry: [1, 0, 0], threshold: 215}
controller:
  type: needle_steering
  robot: needle
  mode: feedback
  insertion_speed_mm: 2
  radius_of_curvature_mm: 130
  cycle_time: 1.0
# Start: the tip 10 mm under the entry point, pointing down (−z of the phantom). Desired: the tip at the
# target (target at (12, −9, −80) mm in the phantom), so that s* = 0 and e = the target in the tip frame.
start:
  device: tip
  cMo: {t_mm: [0, 0, -10], thetau_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [-12, -9, -80], thetau_deg: [180, 0, 0]}
run: {duration: 60, stop_error: 0}
