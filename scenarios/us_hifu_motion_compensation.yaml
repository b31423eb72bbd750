# HIFU-style motion compensation with speckle tracking (Chanel et al. 2015; lecture part 3,
# "visual servoing through tracking"): a linear probe on an ideal robot, pressed 4 mm into the
# abdomen phantom, holds its view of the liver while breathing moves the organ, mostly in the
# image plane (Lujan, 10 mm peak to peak, 4 s period, n = 2, direction [1, 0.05, -0.5] in the
# phantom frame: probe x, depth y, 0.45 mm along the elevation). The feature is the in-plane rigid
# motion (tx, ty, θ) of a 4 × 4 grid of speckle patches in the liver, found by normalised
# cross-correlation in each B-mode slice and fitted by least squares; s* = 0 at the reference
# slice. Only vx, vy and ωz are commanded (L has no out-of-plane columns: the law's minimum-norm
# twist). One frame of latency, 30 Hz, 128 × 128 px of 0.3 mm, 2.5 MHz.
#   medvs run scenarios/us_hifu_motion_compensation.yaml
#   medvs compare scenarios/us_hifu_motion_compensation.yaml --controllers p,repetitive
# What to observe: e_speckle_tx, e_speckle_ty (m) in timeseries.csv: P lags the breathing by
# millimetres; repetitive control (known 4 s period) learns it in one period and then holds the
# tissue to a few hundredths of a millimetre. contact_mm stays positive: the breathing pushes the
# tissue towards the probe (phantom +z), and the servo follows it.
name: us_hifu_motion_compensation
description: speckle-tracking compensation of in-plane breathing motion with a 2D probe, P and repetitive
seed: 0
phantom: abdomen
device:
  type: us2d
  mode: image
  depth_mm: 38.4
  width_mm: 38.4
  pixel_size_mm: 0.3
  # 2.5 MHz, 30 % bandwidth: an axial PSF of σ 0.38 mm, 1.3 px, sampled finely enough that a sub-pixel
  # axial motion moves the speckle instead of changing it (at 3.5 MHz, 60 %, σ is 0.46 px here).
  f0_mhz: 2.5
  bandwidth: 0.3
  rate_hz: 30
timing: {delay_frames: 1}
motion:
  - {type: lujan, period: 4.0, amplitude_mm: 10, n: 2, phase_deg: 90, direction: [1, 0.05, -0.5]}
features:
  # The liver right of the calcification's shadow, around the lesion's top: x 2 … 16 mm, depth 14 … 28 mm.
  - {type: us_speckle_inplane, roi: {center_mm: [9, 21], size_mm: [14, 14]}, grid: [4, 4], patch: 16, search: 8}
controller: {type: p, lambda: 4.0}
controllers:
  p: {type: p, lambda: 4.0}
  repetitive: {type: repetitive, lambda: 4.0, period: 4.0}
start:
  cMo: {t_mm: [0, -4, 0], thetau_deg: [90, 0, 0]}
desired:
  cMo: {t_mm: [0, -4, 0], thetau_deg: [90, 0, 0]}
run: {duration: 16, stop_error: 0, steady_after: 8}
