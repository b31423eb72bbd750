# Duty-cycled spinning sets the curvature of a bevel-tip needle: κ_eff = κ (1 − DC)
# (Webster 2006 kinematics, tip twist (0, 0, v, κv, 0, ω); Engh/Minhas duty cycling, lecture part 2).
# A needle of natural radius of curvature 10 cm (κ = 10 /m, uniform gel) is inserted 60 mm at 2 mm/s.
# The controller in its fixed mode spins the shaft by one turn during the first DC of every 1 s cycle
# (2 mm of insertion) and holds the bevel the rest: the tip path is an arc of curvature κ (1 − DC).
# A sweep, one run per DC:
#   for dc in 0 0.25 0.5 0.75 0.9; do
#     medvs run scenarios/needle_duty_cycle_curvature.yaml --set controller.duty_cycle=$dc \
#         --out results/needle_dc_$dc; done
# What to observe: robot_info.spins (= number of cycles with DC > 0) and needle.png (the arc); the
# circle fitted to each path (medvs.robot.needle.fit_circle) against κ (1 − DC): docs/scenarios/
# needle_duty_cycle_curvature.md, tests/test_needle.py (within 2 %). Each run takes ≈ 0.3 s.
name: needle_duty_cycle_curvature
description: bevel-tip needle, 60 mm at 2 mm/s, fixed duty cycle DC = 0.5 (sweep DC with --set)
seed: 0
phantom: needle_gel_sweep
robots:
  needle: {type: needle, radius_of_curvature_mm: 100}
devices:
  tip: {type: needle_tracker, on: needle, rate_hz: 100}
features:
  - {type: needle_target, device: tip, marker: far}
controller: {type: needle_steering, robot: needle, mode: fixed, duty_cycle: 0.5, insertion_speed_mm: 2,
             cycle_time: 1.0}
start:
  device: tip
  cMo: {t_mm: [0, 0, 0], thetau_deg: [180, 0, 0]}
# The far point at the tip: s* = 0 (the feature's reference; this run never gets there).
desired:
  cMo: {t_mm: [0, 0, -150], thetau_deg: [180, 0, 0]}
run: {duration: 30, stop_error: 0}
