# Scanning along the body with a convex 2D-ultrasound probe (scenarios/us_force_scanning.yaml: the
# force held at F* = 2 N, the vessel on the probe axis, the image confidence centred in their null
# space) on soft (k = 1000 N/m) and stiff (k = 12000 N/m) tissue, over the stiffness k̂ the force row
# believes (docs/studies/us_scanning_stiffness.md). The probe starts 0.01 mm into the skin (e₀ ≈ −2 N).
# The discrete force loop is
#   e[n+1] = (1 − λ1 Te k / k̂) e[n]:  stable iff k̂ > λ1 Te k / 2  (100 N/m soft, 1200 N/m stiff),
# which settles in the 2 % band after ⌈ln(0.02 ‖e₀‖ / |e₀|) / ln|1 − λ1 Te k / k̂|⌉ ticks of 10 ms.
#   medvs sweep studies/us_scanning_stiffness.yaml --report         # 16 runs, about 25 s on 2 cores
# What to observe in plots/heatmap_*.png: below k̂ = λ1 Te k / 2 the probe leaves the skin
# (contact_lost) or presses past the sensor's 20 N (force_limit) within 0.1 s; above it the settling
# time grows as k̂ / k. The probe's turning (the confidence task) rolls its convex face, which the
# force row does not model: the force trails by k̂ r / λ1 (r the indentation rate it adds), a floor
# that grows with the believed stiffness, not the true one. The image features do not see k̂: the
# vessel stays on the axis and the confidence angle follows the same path in every cell that keeps
# the contact.
name: us_scanning_stiffness
scenario: ../scenarios/us_force_scanning.yaml
metric: settling_time_s
parameters:
  features.0.stiffness: {grid: [60, 150, 250, 600, 1000, 1500, 3000, 12000]}
  phantom: {values: [scan_soft, scan_stiff]}
  start.cMo.t_mm.1: {values: [-0.01]}
  run.duration: {values: [2.0]}
  # The B-mode without issue 19's artefacts, so that the floor stays the turning of this page: soft,
  # reverberating rib shadows turn the probe more (a force floor up to 0.05 N in us_force_scanning).
  devices.probe.focal_depth: {values: [null]}
  devices.probe.side_lobe_db: {values: [null]}
  devices.probe.soft_shadows: {values: [false]}
  devices.probe.face_reflection: {values: [null]}
  devices.probe.noise_floor_db: {values: [null]}
