# Force-regulated pressing of a probe on a flat pad (lecture part 5, Nadeau & Krupa 2013):
# a force sensor on an ideal robot, the force feature s = F along the probe axis, the
# hybrid law with its force rows only: u = λf Sf Jf⁺ (F* − F), Jf = L = [0, k̂, 0, 0, 0, 0].
# The believed stiffness k̂ = 1000 N/m is the soft pad's; the discrete force loop is
#   e[n+1] = (1 − λf Te k / k̂) e[n],   time constant ≈ k̂ / (k λf)
# (1/(k λf) with λf/k̂ read as the admittance gain, in m/(N·s)).
# Soft pad (k = 1000 N/m): λf Te k/k̂ = 0.2, pole 0.8: converges, τ ≈ 45 ms.
# Stiff pad (k = 12000 N/m), same gain: λf Te k/k̂ = 2.4 > 2, pole −1.4: the force
# oscillates with a growing amplitude until the probe bounces off: contact_lost.
#   medvs run scenarios/us_force_pressing.yaml                                 # soft: converged
#   medvs run scenarios/us_force_pressing.yaml --set phantom=force_pad_stiff \
#       --out results/us_force_pressing_stiff                                  # stiff: contact_lost
#   medvs run scenarios/us_force_pressing.yaml --set phantom=force_pad_stiff \
#       --set features.0.stiffness=ideal --out results/us_force_pressing_stiff_ideal   # k̂ = k: converged
# What to observe: e_F in timeseries.csv (F − F*), force_N and contact_mm.
name: us_force_pressing
description: force-regulated pressing on a flat pad, F* = 2 N, believed stiffness 1000 N/m (the soft pad)
seed: 0
phantom: force_pad_soft
robots:
  holder: {type: ideal}
devices:
  # The sensor frame is the effector frame: y along the probe axis, into the tissue.
  force: {type: force_sensor, on: holder, rate_hz: 100, noise: 0.0, max_force: 20, contact_required: true}
features:
  - {type: force, device: force, stiffness: 1000.0, desired_N: 2.0}
controller: {type: hybrid, robot: holder, lambda_f: 20.0, force_rows: [0]}
# The pad's top face is z = −0.05 mm; the probe's y axis along the phantom's −z.
# Start: 0.15 mm into the pad (0.15 N on the soft pad, 1.8 N on the stiff one).
start:
  device: force
  cMo: {t_mm: [0, -0.2, 0], thetau_deg: [90, 0, 0]}
desired:
  cMo: {t_mm: [0, -2.05, 0], thetau_deg: [90, 0, 0]}
run: {duration: 1.0, stop_error: 1.0e-4}
