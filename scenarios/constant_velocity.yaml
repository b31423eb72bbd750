# A target drifting at constant velocity (5 mm/s across the image), the case
# PI control is made for (lecture part 4): the integral of the robot's motion
# follows a ramp only if the controller integrates too.
#   medvs compare scenarios/constant_velocity.yaml --controllers p,pi
# What to observe: P keeps a constant lag e_ss = ṡ_target / λ (here ≈ 0.0167 for
# the 4 points: 5 mm/s at 0.3 m is 0.0167 /s per x coordinate, λ = 2 /s); PI
# drives it to zero.
name: constant_velocity
description: IBVS on 4 points, target drifting at 5 mm/s, 30 Hz, 1 frame latency
seed: 0
phantom: planar_4dots
device: {type: endoscope, mode: ideal, rate_hz: 30}
timing: {delay_frames: 1}
motion:
  - {type: drift, velocity_mm: [5, 0, 0]}
features:
  - {type: point, markers: [P1, P2, P3, P4]}
controller: {type: p, lambda: 2.0}
controllers:
  p: {type: p, lambda: 2.0}
  pi: {type: pi, lambda: 2.0, ki: 2.0}
start:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}
run: {duration: 20, stop_error: 0, steady_after: 10}
