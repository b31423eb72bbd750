# Force-regulated pressing of a probe (scenarios/us_force_pressing.yaml, the force loop of the 2D-ultrasound
# scanning scenarios) on a soft (k = 1000 N/m) and a stiff (k = 12000 N/m) pad, over the stiffness k̂ the law
# believes (docs/studies/us_force_stiffness.md). The discrete force loop is
#   e[n+1] = (1 − λf Te k / k̂) e[n]:  stable iff k̂ > λf Te k / 2  (100 N/m soft, 1200 N/m stiff),
# converged after ⌈ln(stop / e0) / ln|1 − λf Te k / k̂|⌉ ticks of 10 ms.
#   medvs sweep studies/us_force_stiffness.yaml --report           # 14 runs, a few seconds
# What to observe in plots/heatmap_*.png: the convergence time is shortest where k̂ ≈ λf Te k (a dead-beat
# pole 0: k̂ = 200 soft, 2400 stiff), grows on either side, and the cells below k̂ = λf Te k / 2 lose the
# contact (contact_lost): a gain tuned for soft tissue bounces off stiff tissue.
name: us_force_stiffness
scenario: ../scenarios/us_force_pressing.yaml
metric: convergence_time_s
parameters:
  features.0.stiffness: {grid: [60, 150, 250, 600, 1500, 3000, 12000]}
  phantom: {values: [force_pad_soft, force_pad_stiff]}
  run.duration: {values: [2.0]}
