# Beating-heart motion compensation (Ginhoux et al. 2005): a 500 Hz camera, a
# fast robot (second-order velocity loop, 30 Hz bandwidth) and heartbeat plus
# breathing (a dual Fourier series: 1.2 Hz with 4 harmonics, 0.25 Hz with 2).
#   medvs compare scenarios/beating_heart.yaml --controllers p,pi,repetitive,smith,predictive,gpc
# What to observe: P cannot follow the harmonics of the heartbeat (PI and Smith
# no better); repetitive control with the heart period rejects the heartbeat but
# not the breathing, which is not periodic in the heart period; GPC with
# Ginhoux's periodic noise model rejects the heartbeat better than repetitive
# control, with less effort; the predictive controller, whose harmonic model has
# both fundamentals, rejects both.
name: beating_heart
description: 500 Hz camera on a beating heart (heart 1.2 Hz + breathing 0.25 Hz), 2 ticks latency
seed: 0
phantom: heart_surface
device: {type: endoscope, mode: ideal, rate_hz: 500, pixel_noise: 0.05}
timing: {delay_frames: 1, processing_time: 0.002}
robot:
  type: ideal
  dynamics: {type: second_order, bandwidth: 30.0, damping: 0.7}
motion:
  - {type: heart_breathing, heart_rate: 1.2, breathing_rate: 0.25}
features:
  - {type: point, markers: [M1, M2, M3, M4]}
controller: {type: p, lambda: 30.0}
controllers:
  p: {type: p, lambda: 30.0}
  repetitive: {type: repetitive, lambda: 30.0, period: 0.8333333}
  predictive:
    type: predictive
    lambda: 30.0
    period: 0.8333333
    harmonics: 4
    extra_periods: [4.0]
    extra_harmonics: 2
    measurement_noise: 1.0e-5
  pi: {type: pi, lambda: 30.0, ki: 200.0}
  smith: {type: smith, lambda: 30.0}
  gpc: {type: gpc, period: 0.8333333, n2: 30, nu: 3, lambda: 1000.0, observer: 0.95}
start:
  cMo: {t_mm: [0, 0, 60], rpy_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [0, 0, 60], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 0, steady_after: 10}
