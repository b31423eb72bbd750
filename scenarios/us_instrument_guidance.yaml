# Ultrasound guidance of a forceps by its two jaws (Vitrani et al. 2005, 2007; lecture part 3):
# the image plane of a 2D probe cuts the two opened jaws of a forceps in two bright echoes, and
# an IBVS law brings those two points to where they were seen at the desired pose.
# Here the probe moves and the forceps is still (medvs holds one rigid phantom: instrument and
# gel together), the same relative motion as Vitrani's fixed probe and moving instrument; the
# probe stays pressed on the gel all along (a force sensor on the effector watches it).
# Task: s = (x_a, y_a, x_b, y_b), the crossing points (m, probe frame), u = −λ Ĵ⁺ e over the six
# DOF: the points fix mainly vx, vy, ωz and the elevation slide vz; the two DOF left free are
# the null space of L, two rotations (one about the line through the two points), which the
# least-norm law does not use: the run ends with the image matched, 1.3 mm and 9.5° from the
# desired pose. The points come from the envelope image (source: image): each jaw's echo, its
# near wall, minus the model offset to the centre of its section; the reference is taught
# (desired.source: teach), as Vitrani's was clicked in the image.
#   medvs run scenarios/us_instrument_guidance.yaml                                # ≈ 4 s
#   medvs run scenarios/us_instrument_guidance.yaml --set features.0.source=ideal  # geometry
# What to observe: converged at t ≈ 2.7 s (‖e‖ < 0.05 mm, ¼ pixel); the points' paths are
# straight in the image (docs/scenarios/us_instrument_guidance.md); the e_* columns of
# timeseries.csv decay as exp(−2t) to ~0.1 mm, then by pixel steps; force_force_N stays
# between 0.8 N (the start, 0.8 mm in) and 2 N.
name: us_instrument_guidance
description: a 2D probe servoes the two points where a forceps's jaws cross its image
seed: 0
phantom: us_instrument
robots:
  holder: {type: ideal}
devices:
  # A 5 MHz linear probe, 40 x 40 mm at 0.2 mm pixels (bandwidth 0.3: see the docs page), and a
  # force sensor that only watches the contact (no feature), both in the effector
  # frame (x lateral, y along the probe axis into the gel, z elevation).
  probe: {type: us2d, on: holder, depth_mm: 40, width_mm: 40, f0_mhz: 5.0, bandwidth: 0.3, rate_hz: 30}
  force: {type: force_sensor, on: holder, rate_hz: 30, max_force: 20, contact_required: true}
features:
  - {type: us_crossing_points, device: probe, markers: [jaw_a, jaw_b], source: image}
controller: {type: p, robot: holder, lambda: 2.0, interaction: current}
# Desired: the probe above the forceps, pressed 2 mm into the gel (2 N), imaging the plane y = 0.
# Start: 4 mm aside, 3 mm along the elevation, turned 8° about its axis and 6° in plane, 0.8 mm in
# (the probe moved by the exponential of that twist).
start:
  device: probe
  cMo: {t_mm: [-3.6147, -1.1925, -3.2567], thetau_deg: [89.7509, -1.5704, 10.9931]}
desired:
  cMo: {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}
  source: teach
run: {duration: 4.0, stop_error: 5.0e-5}
