# 6-DOF positioning of a 2D ultrasound probe on a lesion by its section moments (Mebarki, Krupa &
# Chaumette 2010; lecture part 3): s = (xg, yg, α, √a, φ1, φ2) of the lesion's cross-section in the
# image plane, IBVS u = −λ L⁺ e with L at the current section. The lesion (phantoms/lesion_gel.yaml)
# has no symmetry plane or axis, so that its sections fix all six DOF (a body of revolution leaves
# the rotation about its axis unobservable). Desired: the probe on the skin above the lesion,
# turned 15° about its own axis (cond(L) = 2.7e4 in SI units, 8.8 with the rows normalised and the
# translations in units of 20 mm). Start: 15.1 mm and 20.0° away (probe x 13 mm, depth 1.5 mm,
# elevation −7.5 mm; rotation 17.9° about its axis and 8.9° about its lateral axis), the lesion in
# the image, the probe pressed in all along.
# The region comes from the image's partial-area label map (source: image; each pixel weighted by
# the fraction of it the lesion covers, so that the moments follow sub-pixel motion), its contour
# from the label map; the out-of-plane terms of L use the mesh normals along that contour
# (normals: mesh, truth a real controller would not have). With normals: estimated the normals are fitted online from the slices and the
# probe motion; that converges from here for most priors but not all: see the docs page.
#   medvs run scenarios/us_lesion_positioning.yaml                                     # converged
#   medvs run scenarios/us_lesion_positioning.yaml --set features.0.normals=estimated \
#       --set features.0.prior_K=-0.5 --out results/us_lesion_positioning_estimated    # converged
#   medvs run scenarios/us_lesion_positioning.yaml --set features.0.normals=estimated \
#       --out results/us_lesion_positioning_prior0   # singular: K = 0 leaves L without out-of-plane columns
# What to observe: the six e_* columns of timeseries.csv decay together and exponentially, at
# −ln(1 − λ/30 Hz)·30 Hz = 1.54 /s (L is exact), down to the stop at ‖e‖ < 1e-5 (6.3 s); the pose
# error in metrics.json ends below 0.001 mm and 0.001°, and plots/ shows the error decay.
name: us_lesion_positioning
description: 6-DOF probe positioning on an asymmetric lesion with the six section-moment features
seed: 0
phantom: lesion_gel
device: {type: us2d, mode: ideal, rate_hz: 30}
robot: {type: ideal}
features:
  - {type: us_moments, marker: lesion, source: image}
controller: {type: p, lambda: 1.5, interaction: current}
start:
  cMo: {t_mm: [-14.752, -2.629, 3.601], thetau_deg: [78.455, -24.312, 26.112]}
desired:
  cMo: {t_mm: [0.0, -2.0, 0.0], thetau_deg: [89.439, -11.775, 11.775]}
run: {duration: 8, stop_error: 1.0e-5}
