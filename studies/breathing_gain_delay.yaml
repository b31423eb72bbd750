# The endoscope of scenarios/endoscope_breathing.yaml holding a liver lesion under Lujan breathing
# (4 s period, 15 mm peak to peak), over a gain × latency grid, for the four disturbance-rejection
# laws (docs/studies/breathing_gain_delay.md). 20 s each, the error measured over the last 8 s.
#   medvs sweep studies/breathing_gain_delay.yaml --report          # 160 runs, about a minute on 2 cores
# What to observe in plots/heatmap_*.png: the P law's steady error falls as 1/λ (it lags the motion by
# about its speed over λ) until the latency makes the loop unstable; the boundary is the discrete
# bound λ Te < 2 sin(π / (2(2D + 1))) of a delayed integrator (medvs analyze prints it):
# λ < 60, 30, 18.5 and 10.4 1/s for D = 0, 1, 2, 4 frames at 30 Hz. Repetitive and predictive
# control are one to two orders of magnitude better where they are stable, and lose stability at a
# smaller gain than P for the same latency (smaller margins: medvs analyze).
name: breathing_gain_delay
scenario: ../scenarios/endoscope_breathing.yaml
parameters:
  controller.lambda: {grid: [2, 4, 8, 16, 32]}
  timing.delay_frames: {grid: [0, 1, 2, 4]}
  run.duration: {values: [20.0]}
  run.steady_after: {values: [12.0]}
controllers: [p, pi, repetitive, predictive]
seeds: 2
