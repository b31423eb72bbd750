# Scanning along the body with a convex probe (lecture part 5, Chatelain et al. 2017): the
# hierarchical law holds the contact force and keeps a vessel on the probe axis (priority task),
# and in what they leave free it turns the probe about the vessel so that the image's confidence
# is centred: the view goes through the middle of the window between two ribs.
#   priority:  force F → F* = 2 N (force_sensor, vy) and the vessel's angle θt → 0 (us_target_angle, vx/ωz)
#   secondary: s_qual = θt − θq → 0 (us_confidence: θq the barycentre of the ray-wise confidence map,
#              θt = 0 here), through (J2 P1)⁺ in the null space of the priority task
# The tissue slides under the probe at 4 mm/s along the probe's elevation (a drift of the phantom:
# the scan along the body); the ribs cross the body at 25° to the scan, so their shadows move
# across the image and the probe keeps turning to look between them.
# Soft tissue (k = 1000 N/m), believed stiffness k̂ = 1000 N/m: force pole 1 − λ1 Te k/k̂ = 0.8.
# The stiff-tissue twin is us_force_scanning_stiff.yaml (same gains: it loses the contact).
#   medvs run scenarios/us_force_scanning.yaml                  # completed, 5 s simulated (≈ 3 s wall)
# What to observe (timeseries.csv): force_force_N at 2 N (within 0.06 N after 0.1 s),
# e_probe_vessel_theta ≈ 0 (within 0.001°), e_probe_qual (rad) from 2.4° to 0 in 0.44 s, then within
# 0.9° (it trails the sliding ribs); the probe turns about the vessel, +3° then down to −15° as
# the window slides (device_tu*: θu of the probe in the world). docs/scenarios/us_force_scanning.md
# shows the B-mode with the confidence map, and these curves.
name: us_force_scanning
description: scanning along the body with a convex probe - contact force and vessel centring first, image confidence in their null space
seed: 0
phantom: scan_soft
robots:
  holder: {type: ideal}
devices:
  # Both sensors on the holder, their frames the effector frame (x lateral, y along the probe axis
  # into the tissue, z elevation).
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
# The probe over the vessel, 1.8 mm into the skin (1.8 N), its image plane the phantom's y = 0.
start:
  device: probe
  cMo: {t_mm: [0, -1.8, 0], thetau_deg: [90, 0, 0]}
desired:
  cMo: {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}
run: {duration: 5.0}
