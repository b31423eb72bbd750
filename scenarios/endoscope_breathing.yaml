# An endoscope holds its view of a liver lesion while breathing moves the organ
# (Lujan model: 15 mm peak to peak, 4 s period, n = 2, mostly cranio-caudal),
# with one frame of latency. Compare the disturbance-rejection controllers:
#   medvs compare scenarios/endoscope_breathing.yaml --controllers p,pi,repetitive,predictive
# What to observe: P lags the motion; PI does not help (slightly worse: the motion
# is not a ramp);
# repetitive control (known 4 s period) and the Kalman predictor with a harmonic
# model reject it by one to two orders of magnitude once they have learnt it.
name: endoscope_breathing
description: Endoscope tracking a liver lesion under Lujan breathing, 30 Hz, 1 frame latency
seed: 0
phantom: liver
device:
  type: endoscope
  mode: ideal
  rate_hz: 30
  pixel_noise: 0.1
timing: {delay_frames: 1}
motion:
  - {type: lujan, period: 4.0, amplitude_mm: 15, n: 2, direction: [1, 0, 0.3]}
features:
  - {type: moment_centroid, marker: lesion}
  - {type: moment_area, marker: lesion}     # holds the distance too (30 % of the motion is along the optical axis)
controller: {type: p, lambda: 4.0}
controllers:
  p: {type: p, lambda: 4.0}
  pi: {type: pi, lambda: 4.0, ki: 4.0}
  repetitive: {type: repetitive, lambda: 4.0, period: 4.0}
  predictive: {type: predictive, lambda: 4.0, period: 4.0, harmonics: 3, measurement_noise: 1.0e-7}
start:
  cMo: {t_mm: [18, 8, 80], rpy_deg: [180, 0, 0]}
desired:
  cMo: {t_mm: [18, 8, 80], rpy_deg: [180, 0, 0]}
run: {duration: 60, stop_error: 0, steady_after: 30}
