# Eye-in-hand IBVS of a laparoscope about its trocar (lecture: laparoscopy, the remote centre
# of motion). The laparoscope (a 0° scope, camera at the shaft tip, eMc = I) is held by a 4-DOF
# RCM holder: tilt and pan about the trocar, insertion through it, roll about the shaft. The law
# commands the four joint velocities through Ŵ = cVe eJe, eJe the RCM Jacobian; it servoes on
# four fiducials of the liver (8 rows on 4 DOF: least squares). The desired view is one the
# holder reaches (joints (0°, 0°, 70 mm, 0°): the liver straight below, 80 mm away), so the
# least-squares servo converges exactly; start.cMo is the view of q0, which is checked against it.
# What to observe: the shaft turns by 13° and slides 25 mm through the trocar, which stays on
# the shaft's axis to rounding (docs/images/laparoscope_rcm/shaft.png); the dots go nearly
# straight to their targets (within 1.8 px), and the view is reached exactly.
name: laparoscope_rcm
description: eye-in-hand IBVS of a laparoscope pivoting about its trocar (4-DOF RCM holder)
seed: 0
phantom: liver
device:
  type: endoscope
  mode: ideal
  rate_hz: 25
  intrinsics: {fx: 200, fy: 200}   # a 77° field of view across, a laparoscope's
robot:
  type: rcm
  trocar: {t_mm: [0, 0, 150], thetau_deg: [180, 0, 0]}
  # The trocar 150 mm above the liver's dome, entering straight down; its x axis is the tilt axis.
  q0: {tilt_deg: 12, pan_deg: -5, insertion_mm: 45, roll_deg: 40}
  max_cone_deg: 45
  insertion_min_mm: 20
  insertion_max_mm: 140
features:
  - {type: point, markers: [F1, F2, F3, F4]}
controller: {type: p, lambda: 1.0, interaction: current}
# The view from q0 (medvs refuses a pose whose optical axis misses the trocar, and says which is nearest).
start:
  cMo: {t_mm: [29.8424, 15.6707, 101.1638], thetau_deg: [159.9577, -57.3900, -13.0812]}
# The view from the joints (0°, 0°, 70 mm, 0°).
desired:
  cMo: {t_mm: [0, 0, 80], rpy_deg: [180, 0, 0]}
run: {duration: 15, stop_error: 1.0e-5}
