# Needle steering by duty-cycled spinning (lecture part 2; Krupa 2014, Chatelain 2015), with an
# ideal tip measurement for now (the tip tracked in a 3D ultrasound volume comes next).
# A bevel-tip needle (Webster 2006: tip twist (0, 0, v, κv, 0, ω), deflection towards −y of the tip)
# enters a gel at the origin, pointing down; the 5 mm target is 80 mm deep and 15 mm off the entry
# vertical. The true radius of curvature is 10 cm (κ = 10 /m, ±5 % inhomogeneity every 5 mm); the
# controller believes 13 cm (κ̂ = 7.7 /m: κ = 1.3 κ̂, the +30 % end of the uncertainty).
# Every 1 s cycle (2 mm) the law spins the bevel towards the target (θ) and for a fraction
# DC = 1 − κ_req/κ̂ of the cycle, κ_req from the circle through the tip tangent to it and through the target.
#   medvs run scenarios/needle_steering_3dus.yaml                    # feedback: hits the target
#   medvs run scenarios/needle_steering_3dus.yaml --set controller.mode=open_loop \
#       --out results/needle_steering_open_loop                      # DC planned once from κ̂: misses
#   medvs run scenarios/needle_steering_3dus.yaml --set controller.radius_of_curvature_mm=70   # κ = 0.7 κ̂
# The run ends (status completed) when the tip passes the target's depth.
# What to observe: targeting_error_mm and robot_info (path length, spins) in metrics.json,
# controller_info.plan (t, DC, θ per cycle), needle.png (the path in two planes, θ and v).
name: needle_steering_3dus
description: steer a bevel-tip needle to a 5 mm target 80 mm deep, κ believed 30 % low, ideal tip tracking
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
devices:
  # The tracker frame is the tip frame: z along the shaft, the tip deflecting towards −y.
  tip: {type: needle_tracker, on: needle, rate_hz: 100}
features:
  - {type: needle_target, device: tip, marker: target}
controller:
  type: needle_steering
  robot: needle
  mode: feedback
  insertion_speed_mm: 2
  radius_of_curvature_mm: 130
  cycle_time: 1.0
# Start: the tip at the entry point, pointing down (−z of the phantom). Desired: the tip at the
# target (target at (12, −9, −80) mm in the phantom), so that s* = 0 and e = the target in the tip frame.
start:
  device: tip
  cMo: {t_mm: [0, 0, 0], thetau_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [-12, -9, -80], thetau_deg: [180, 0, 0]}
run: {duration: 60, stop_error: 0}
