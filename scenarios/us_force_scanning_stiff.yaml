# us_force_scanning on stiff tissue (k = 12000 N/m) with the gains tuned on soft tissue (believed
# stiffness k̂ = 1000 N/m): λ1 Te k/k̂ = 20 · 0.01 · 12 = 2.4 > 2, the discrete force loop's pole
# is 1 − 2.4 = −1.4, and the force error alternates and grows until the probe bounces off:
# contact_lost within a tenth of a second (as us_force_pressing shows for the force alone).
# Only the phantom (scan_stiff: the same anatomy, a stiffer skin) and the start differ: the probe
# starts 0.15 mm into the skin, 1.8 N on this tissue, as on the soft one.
#   medvs run scenarios/us_force_scanning_stiff.yaml                                   # contact_lost
#   medvs run scenarios/us_force_scanning_stiff.yaml --set features.0.stiffness=ideal \
#       --out results/us_force_scanning_stiff_ideal                                    # k̂ = k: completed
# What to observe: e_force_F in timeseries.csv (F − F*: −0.2, +0.29, −0.39, +0.57, … N), the
# status line. docs/scenarios/us_force_scanning_stiff.md has the force plots side by side.
name: us_force_scanning_stiff
description: the scanning task on stiff tissue with the gain tuned for soft tissue - the force loop rings up and the probe bounces off
seed: 0
phantom: scan_stiff
robots:
  holder: {type: ideal}
devices:
  force: {type: force_sensor, on: holder, rate_hz: 100, noise: 0.0, max_force: 20, contact_required: true}
  probe: {type: us2d, on: holder, geometry: convex, radius_mm: 30, fov_deg: 50, depth_mm: 45, pixel_size_mm: 0.3,
          rate_hz: 25}
features:
  - {type: force, device: force, stiffness: 1000.0, desired_N: 2.0}
  - {type: us_target_angle, device: probe, marker: vessel}
  - {type: us_confidence, device: probe}
controller: {type: hierarchical, robot: holder, lambda_1: 20.0, lambda_2: 2.0, priority_rows: [0, 1]}
motion:
  - {type: drift, velocity_mm: [0, 4, 0]}
start:
  device: probe
  cMo: {t_mm: [0, -0.15, 0], thetau_deg: [90, 0, 0]}
desired:
  cMo: {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}
run: {duration: 5.0}
